//! `cargo xtask scale`: what one vertex costs as grooms grow.
//!
//! Every case is a synthetic groom of a given style, vertex count and points per strand (seed 11,
//! the CLI's `preload generate` defaults otherwise): `wavy` (length 0.1 m, strands that stand
//! on their own) and `curly` (upright helices of 0.2 m, the hardest groom: every strand needs
//! fail-safe pins). The 10k / 25 case is 400 strands of 25 points. Each case is run with the default configuration (DER, Newton), as the
//! CLI runs it, in two phases:
//!
//! - `settle`: one full settle of the groom from its points as rest shape (`preload settle`);
//! - `fast` (and `paper` on request): the preload (`preload run --method fast`).
//!
//! Every phase runs in its own child process (the xtask binary re-invoked with the hidden
//! subcommand `scale-case`, with `RAYON_NUM_THREADS` set), so that its peak resident set
//! (`VmHWM` of `/proc/self/status`) is that phase's alone. The child prints one
//! [`Measure`] as JSON on standard output.

use anyhow::{Context, Result, bail};
use preload_groom::{GenerateParams, Groom, Style};
use preload_optimizer::Method;
use preload_pipeline::{Config, PreloadOverrides, SimContext};
use preload_settle::Pins;
use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Strand length of the wavy scale grooms, m.
pub const LENGTH: f64 = 0.1;
/// Strand length of the curly scale grooms, m.
pub const CURLY_LENGTH: f64 = 0.2;
/// Seed of every scale groom.
pub const SEED: u64 = 11;
/// The groom styles of a full run.
pub const STYLES: [ScaleStyle; 2] = [ScaleStyle::Wavy, ScaleStyle::Curly];

/// The style of a scale groom.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScaleStyle {
    /// `wavy`, [`LENGTH`].
    Wavy,
    /// `curly`, [`CURLY_LENGTH`].
    Curly,
}

impl ScaleStyle {
    /// The label of the command line and the table.
    pub fn label(self) -> &'static str {
        match self {
            ScaleStyle::Wavy => "wavy",
            ScaleStyle::Curly => "curly",
        }
    }

    /// Parse a label.
    pub fn parse(label: &str) -> Result<ScaleStyle> {
        STYLES
            .into_iter()
            .find(|s| s.label() == label)
            .with_context(|| format!("unknown scale style `{label}` (wavy or curly)"))
    }
}
/// The vertex counts of a full run.
pub const SIZES: [usize; 3] = [10_000, 100_000, 1_000_000];
/// Points per strand of a full run.
pub const POINTS: [usize; 2] = [25, 100];
/// `RAYON_NUM_THREADS` of a full run.
pub const THREADS: [usize; 2] = [1, 2];

/// The groom of `style` with `vertices` vertices at `points` points per strand
/// (`vertices / points` strands, at least one), seed [`SEED`].
pub fn groom(style: ScaleStyle, vertices: usize, points: usize) -> Result<Groom> {
    let (style, length) = match style {
        ScaleStyle::Wavy => (Style::Wavy, LENGTH),
        ScaleStyle::Curly => (Style::Curly, CURLY_LENGTH),
    };
    Ok(preload_groom::generate(&GenerateParams {
        strands: (vertices / points).max(1),
        points,
        length,
        seed: SEED,
        ..GenerateParams::for_style(style)
    })?)
}

/// What a phase measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// One settle of the whole groom (its points as rest shape, no pins).
    Settle,
    /// The fast preload.
    Fast,
    /// The paper preload.
    Paper,
}

impl Phase {
    /// The label of the command line and the table.
    pub fn label(self) -> &'static str {
        match self {
            Phase::Settle => "settle",
            Phase::Fast => "fast",
            Phase::Paper => "paper",
        }
    }

    /// Parse a label.
    pub fn parse(label: &str) -> Result<Phase> {
        [Phase::Settle, Phase::Fast, Phase::Paper]
            .into_iter()
            .find(|p| p.label() == label)
            .with_context(|| format!("unknown phase `{label}` (settle, fast or paper)"))
    }
}

/// One phase of one case, measured in its own process.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Measure {
    /// The groom's style.
    pub style: ScaleStyle,
    /// The phase.
    pub phase: Phase,
    /// Strands of the groom.
    pub strands: usize,
    /// Vertices of the groom.
    pub vertices: usize,
    /// Points per strand.
    pub points: usize,
    /// Rayon's worker threads.
    pub threads: usize,
    /// Wall time of the phase alone (not the generation), s.
    pub wall_seconds: f64,
    /// CPU time (user + system, every thread) of the phase alone, s: what the phase costs on
    /// a machine shared with other work, where wall time also counts waiting for a core.
    pub cpu_seconds: f64,
    /// Settle calls (1 per strand for `settle`).
    pub settles: u64,
    /// Newton / solver iterations over every settle.
    pub solver_iterations: u64,
    /// Numeric factorisations over every settle.
    pub factorizations: u64,
    /// Strands not converged (settle) or failed (preload).
    pub failed_strands: usize,
    /// Strands with fail-safe pins (preload only).
    pub pinned_strands: usize,
    /// Resident set after the groom was generated and the context built, before the phase, kB.
    pub rss_before_kb: u64,
    /// Peak resident set of the process, kB (`VmHWM`).
    pub peak_rss_kb: u64,
}

/// A field of `/proc/self/status` in kB (`VmHWM`, `VmRSS`); 0 where it cannot be read.
pub fn proc_status_kb(field: &str) -> u64 {
    let Ok(text) = std::fs::read_to_string("/proc/self/status") else {
        return 0;
    };
    text.lines()
        .find_map(|line| {
            let rest = line.strip_prefix(field)?.strip_prefix(':')?;
            rest.split_whitespace().next()?.parse().ok()
        })
        .unwrap_or(0)
}

/// CPU time of this process so far (user + system, every thread), s, from `/proc/self/stat`
/// (clock ticks of 1/100 s, Linux's `USER_HZ`); 0 where it cannot be read.
pub fn process_cpu_seconds() -> f64 {
    let Ok(text) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the command name (which may hold spaces) start at field 3 (state).
    let Some((_, rest)) = text.rsplit_once(')') else {
        return 0.0;
    };
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<u64>().ok())
            .unwrap_or(0)
    };
    // utime is field 14, stime field 15: indices 11 and 12 from field 3.
    (tick(11) + tick(12)) as f64 / 100.0
}

/// Run one phase in this process (the child's side of [`run_case`]).
pub fn measure(style: ScaleStyle, vertices: usize, points: usize, phase: Phase) -> Result<Measure> {
    let mut groom = groom(style, vertices, points)?;
    let config = Config::load(None, &[])?;
    let ctx = SimContext::new(config, None, &mut groom)?;
    let threads = rayon_threads();
    let rss_before_kb = proc_status_kb("VmRSS");
    let cpu_before = process_cpu_seconds();
    let started = Instant::now();
    let (settles, solver_iterations, factorizations, failed_strands, pinned_strands) = match phase {
        Phase::Settle => {
            let pins = Pins::from_groom_flags(&groom);
            let settled = ctx
                .backend
                .settle(&ctx.physical_view(&groom), &ctx.load, &pins, None)?;
            let t = settled.totals();
            (
                t.strands as u64,
                t.solver_iterations,
                t.factorizations,
                t.strands - t.converged,
                0,
            )
        }
        Phase::Fast | Phase::Paper => {
            let method = if phase == Phase::Fast {
                Method::Fast
            } else {
                Method::Paper
            };
            let settings = ctx.config.preload_settings(&PreloadOverrides {
                method: Some(method),
                ..Default::default()
            })?;
            let r = ctx.preload(&groom, &settings, None, &|_| {})?;
            let t = &r.report.totals;
            let pinned = r
                .report
                .strands
                .iter()
                .filter(|s| !s.failsafe_pins.is_empty())
                .count();
            (
                t.settle_calls,
                t.solver_iterations,
                t.factorizations,
                t.failed,
                pinned,
            )
        }
    };
    let wall_seconds = started.elapsed().as_secs_f64();
    let cpu_seconds = process_cpu_seconds() - cpu_before;
    Ok(Measure {
        style,
        phase,
        strands: groom.strand_count(),
        vertices: groom.vertex_count(),
        points,
        threads,
        wall_seconds,
        cpu_seconds,
        settles,
        solver_iterations,
        factorizations,
        failed_strands,
        pinned_strands,
        rss_before_kb,
        peak_rss_kb: proc_status_kb("VmHWM"),
    })
}

/// Rayon's worker-thread count in this process.
fn rayon_threads() -> usize {
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Run one phase in a child process of `exe` (the xtask binary, whose hidden `scale-case`
/// subcommand calls [`measure`]) with `RAYON_NUM_THREADS = threads`; `timeout` ends the child
/// (by its process id) and returns an error saying so.
pub fn run_case(
    exe: &Path,
    style: ScaleStyle,
    vertices: usize,
    points: usize,
    threads: usize,
    phase: Phase,
    timeout: Option<Duration>,
) -> Result<Measure> {
    let mut child = Command::new(exe)
        .args([
            "scale-case",
            "--style",
            style.label(),
            "--vertices",
            &vertices.to_string(),
            "--points",
            &points.to_string(),
            "--phase",
            phase.label(),
        ])
        .env("RAYON_NUM_THREADS", threads.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .with_context(|| format!("{}: cannot start", exe.display()))?;
    let started = Instant::now();
    loop {
        if child.try_wait()?.is_some() {
            break;
        }
        if timeout.is_some_and(|t| started.elapsed() > t) {
            child.kill()?;
            child.wait()?;
            bail!(
                "{} {vertices} vertices / {points} points / {threads} threads / {}: timed out after {:.0} s",
                style.label(),
                phase.label(),
                started.elapsed().as_secs_f64()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let output = child.wait_with_output()?;
    if !output.status.success() {
        bail!(
            "{} {vertices} vertices / {points} points / {threads} threads / {}: child failed ({})",
            style.label(),
            phase.label(),
            output.status
        );
    }
    let text = String::from_utf8(output.stdout)?;
    serde_json::from_str(text.trim()).with_context(|| format!("cannot read the child's {text:?}"))
}

/// One line of the scale table: a case (size, points, threads) with its settle and preload.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Row {
    /// The one full settle.
    pub settle: Measure,
    /// The preload (`fast` or `paper`).
    pub preload: Measure,
    /// The 1-thread row's preload wall time over 2 × this one's (this row's threads = 2 and a
    /// 1-thread row of the same case exists): parallel efficiency.
    pub parallel_efficiency: Option<f64>,
}

impl Row {
    /// Preload wall time per vertex, µs.
    pub fn micros_per_vertex(&self) -> f64 {
        1e6 * self.preload.wall_seconds / self.preload.vertices as f64
    }

    /// Preload CPU time per vertex, µs.
    pub fn cpu_micros_per_vertex(&self) -> f64 {
        1e6 * self.preload.cpu_seconds / self.preload.vertices as f64
    }

    /// Preload wall time over settle wall time.
    pub fn ratio(&self) -> f64 {
        self.preload.wall_seconds / self.settle.wall_seconds
    }

    /// Peak resident set of the preload per vertex, bytes.
    pub fn bytes_per_vertex(&self) -> f64 {
        1024.0 * self.preload.peak_rss_kb as f64 / self.preload.vertices as f64
    }
}

/// Fill in [`Row::parallel_efficiency`] for the rows with more than one thread: the same case
/// (style, vertices, points, method) on one thread, over the thread count times this row's time.
pub fn fill_efficiency(rows: &mut [Row]) {
    let single: Vec<(ScaleStyle, usize, usize, Phase, f64)> = rows
        .iter()
        .filter(|r| r.preload.threads == 1)
        .map(|r| {
            (
                r.preload.style,
                r.preload.vertices,
                r.preload.points,
                r.preload.phase,
                r.preload.wall_seconds,
            )
        })
        .collect();
    for r in rows.iter_mut().filter(|r| r.preload.threads > 1) {
        let p = &r.preload;
        r.parallel_efficiency = single
            .iter()
            .find(|s| (s.0, s.1, s.2, s.3) == (p.style, p.vertices, p.points, p.phase))
            .map(|s| s.4 / (p.threads as f64 * p.wall_seconds));
    }
}

/// The table as GitHub markdown.
pub fn format_markdown(rows: &[Row]) -> String {
    let mut out = String::from(
        "| groom | vertices | points | strands | threads | method | settle s | preload s | preload / settle | settles | Newton its | pinned | failed | µs / vertex | CPU µs / vertex | peak RSS MB | bytes / vertex | parallel eff. |\n\
         |---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let p = &r.preload;
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {:.3} | {:.3} | {:.1} | {} | {} | {} | {} | {:.1} | {:.1} | {:.1} | {:.0} | {} |",
            p.style.label(),
            p.vertices,
            p.points,
            p.strands,
            p.threads,
            p.phase.label(),
            r.settle.wall_seconds,
            p.wall_seconds,
            r.ratio(),
            p.settles,
            p.solver_iterations,
            p.pinned_strands,
            p.failed_strands,
            r.micros_per_vertex(),
            r.cpu_micros_per_vertex(),
            p.peak_rss_kb as f64 / 1024.0,
            r.bytes_per_vertex(),
            r.parallel_efficiency
                .map_or_else(|| "–".to_string(), |e| format!("{:.2}", e)),
        );
    }
    out
}

/// Parse a size: a count with an optional `k` (thousand) or `m` (million) suffix.
pub fn parse_size(text: &str) -> Result<usize> {
    let t = text.trim().to_ascii_lowercase();
    let (digits, factor) = match t.strip_suffix('k') {
        Some(d) => (d, 1_000),
        None => match t.strip_suffix('m') {
            Some(d) => (d, 1_000_000),
            None => (t.as_str(), 1),
        },
    };
    let n: usize = digits
        .parse()
        .with_context(|| format!("bad size `{text}` (e.g. 10k, 100k, 1m, 2500)"))?;
    if n == 0 {
        bail!("bad size `{text}`: at least one vertex");
    }
    Ok(n * factor)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_suffixes() {
        assert_eq!(parse_size("10k").unwrap(), 10_000);
        assert_eq!(parse_size("1M").unwrap(), 1_000_000);
        assert_eq!(parse_size("2500").unwrap(), 2500);
        assert!(parse_size("0").is_err());
        assert!(parse_size("ten").is_err());
    }

    #[test]
    fn the_small_case_is_400_wavy_strands_of_25_points() {
        let g = groom(ScaleStyle::Wavy, 10_000, 25).unwrap();
        assert_eq!((g.strand_count(), g.vertex_count()), (400, 10_000));
        let strands = groom(ScaleStyle::Wavy, 1_000_000, 100)
            .unwrap()
            .strand_count();
        assert_eq!(strands, 10_000);
        let curly = groom(ScaleStyle::Curly, 10_000, 25).unwrap();
        assert_eq!(curly.vertex_count(), 10_000);
        assert_eq!(ScaleStyle::parse("curly").unwrap(), ScaleStyle::Curly);
        assert!(ScaleStyle::parse("frizzy").is_err());
    }

    #[test]
    fn a_phase_measures_in_process() {
        let m = measure(ScaleStyle::Wavy, 60, 20, Phase::Settle).unwrap();
        assert_eq!((m.strands, m.vertices, m.settles), (3, 60, 3));
        assert_eq!(m.failed_strands, 0);
        assert!(m.solver_iterations >= 3 && m.wall_seconds > 0.0);
        assert!(m.peak_rss_kb >= m.rss_before_kb && m.peak_rss_kb > 0);
    }

    #[test]
    fn efficiency_pairs_the_one_thread_row() {
        let m = |threads, wall_seconds| Measure {
            style: ScaleStyle::Wavy,
            phase: Phase::Fast,
            strands: 4,
            vertices: 100,
            points: 25,
            threads,
            wall_seconds,
            cpu_seconds: wall_seconds,
            settles: 0,
            solver_iterations: 0,
            factorizations: 0,
            failed_strands: 0,
            pinned_strands: 0,
            rss_before_kb: 0,
            peak_rss_kb: 1000,
        };
        let mut rows = vec![
            Row {
                settle: m(1, 1.0),
                preload: m(1, 4.0),
                parallel_efficiency: None,
            },
            Row {
                settle: m(2, 0.5),
                preload: m(2, 2.5),
                parallel_efficiency: None,
            },
        ];
        fill_efficiency(&mut rows);
        assert_eq!(rows[0].parallel_efficiency, None);
        assert_eq!(rows[1].parallel_efficiency, Some(0.8));
        assert_eq!(rows[1].micros_per_vertex(), 25_000.0);
        assert_eq!(rows[1].bytes_per_vertex(), 10_240.0);
        let table = format_markdown(&rows);
        assert!(
            table.contains("| 100 | 25 | 4 | 2 | fast | 0.500 | 2.500 | 5.0 |"),
            "{table}"
        );
    }
}
