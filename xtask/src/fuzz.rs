//! `cargo xtask fuzz`: build the cargo-fuzz targets of `fuzz/` and run each for a fixed time,
//! one at a time, seeded from the committed corpus, and report executions and coverage.
//!
//! The fuzz crate needs `cargo-fuzz` and a nightly compiler: `cargo +nightly fuzz` when
//! `rustup toolchain list` shows a nightly toolchain, else the stable compiler with
//! `RUSTC_BOOTSTRAP=1` (which unlocks the unstable `-Z sanitizer` flags cargo-fuzz passes).
//! CI never runs this; it runs the replay test `crates/pipeline/tests/fuzz_replay.rs`.

use anyhow::{Context, Result, bail};
use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Every fuzz target of `fuzz/Cargo.toml`, with its default `-max_len` (bytes).
pub const TARGETS: [(&str, usize); 11] = [
    ("groom_json", 16_384),
    ("groom_obj", 16_384),
    ("groom_hair", 16_384),
    ("groom_tfx", 16_384),
    ("groom_usda", 65_536),
    ("groom_usdc", 65_536),
    ("groom_usdz", 65_536),
    ("groom_abc", 65_536),
    ("config", 4_096),
    ("scene", 4_096),
    ("obj_triangles", 8_192),
];

/// libFuzzer's limits for every run: a run that exceeds them is a finding (oom, timeout).
pub const LIBFUZZER_LIMITS: [&str; 3] =
    ["-rss_limit_mb=2048", "-timeout=10", "-print_final_stats=1"];

/// libFuzzer's fork mode with one worker, going on after crashes, timeouts and ooms.
pub const FORK_FLAGS: [&str; 4] = [
    "-fork=1",
    "-ignore_crashes=1",
    "-ignore_timeouts=1",
    "-ignore_ooms=1",
];

/// How `cargo fuzz` gets a nightly compiler on this machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Toolchain {
    /// `cargo +nightly fuzz` (a nightly toolchain is installed).
    Nightly,
    /// `RUSTC_BOOTSTRAP=1 cargo fuzz` on the default (stable) toolchain.
    Bootstrap,
}

impl Toolchain {
    /// Nightly if `rustup toolchain list` shows one, else [`Toolchain::Bootstrap`].
    pub fn detect() -> Toolchain {
        let nightly = Command::new("rustup")
            .args(["toolchain", "list"])
            .output()
            .is_ok_and(|o| {
                String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .any(|l| l.starts_with("nightly"))
            });
        if nightly {
            Toolchain::Nightly
        } else {
            Toolchain::Bootstrap
        }
    }

    /// A `cargo fuzz <subcommand>` command for this toolchain, run in `fuzz_dir`.
    pub fn cargo_fuzz(self, fuzz_dir: &Path, subcommand: &str) -> Command {
        let mut cmd = Command::new("cargo");
        match self {
            Toolchain::Nightly => {
                cmd.arg("+nightly");
            }
            Toolchain::Bootstrap => {
                cmd.env("RUSTC_BOOTSTRAP", "1");
            }
        }
        cmd.args(["fuzz", subcommand]).current_dir(fuzz_dir);
        cmd
    }

    /// How the command line starts, for printing.
    pub fn label(self) -> &'static str {
        match self {
            Toolchain::Nightly => "cargo +nightly fuzz",
            Toolchain::Bootstrap => "RUSTC_BOOTSTRAP=1 cargo fuzz",
        }
    }
}

/// What one fuzz run reported.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunStats {
    /// `stat::number_of_executed_units`.
    pub executions: Option<u64>,
    /// `stat::average_exec_per_sec`.
    pub exec_per_sec: Option<u64>,
    /// The last `cov:` (covered code edges) of a status line.
    pub cov: Option<u64>,
    /// The last `ft:` (features) of a status line.
    pub ft: Option<u64>,
    /// The last `corp:` (corpus units) of a status line.
    pub corpus: Option<u64>,
    /// `stat::peak_rss_mb`.
    pub peak_rss_mb: Option<u64>,
    /// libFuzzer's `SUMMARY:` line of a finding (crash, timeout, oom, leak), if any.
    pub finding: Option<String>,
    /// The file the finding was written to (`Test unit written to ...`).
    pub artifact: Option<String>,
    /// Fork mode (`--keep-going`): the last `oom/timeout/crash: a/b/c` counts.
    pub oom_timeout_crash: Option<[u64; 3]>,
    /// Files that appeared in the target's artifact folder during the run.
    pub new_artifacts: Vec<PathBuf>,
}

/// The number after `key` in `line` (`cov: 123` gives 123).
fn number_after(line: &str, key: &str) -> Option<u64> {
    let rest = &line[line.find(key)? + key.len()..];
    let digits: String = rest
        .trim_start()
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().ok()
}

impl RunStats {
    /// Fold one line of libFuzzer's output into the statistics.
    pub fn observe(&mut self, line: &str) {
        if line.starts_with('#') && line.contains(" cov: ") {
            // `#N` counts the executions so far (the only count fork mode prints).
            if let Some(n) = number_after(line, "#") {
                self.executions = Some(n);
            }
            if let Some(at) = line.find("oom/timeout/crash: ") {
                let counts: Vec<u64> = line[at + "oom/timeout/crash: ".len()..]
                    .split_whitespace()
                    .next()
                    .unwrap_or("")
                    .split('/')
                    .filter_map(|n| n.parse().ok())
                    .collect();
                if let [o, t, c] = counts[..] {
                    self.oom_timeout_crash = Some([o, t, c]);
                }
            }
            self.cov = number_after(line, " cov:").or(self.cov);
            self.ft = number_after(line, " ft:").or(self.ft);
            self.corpus = number_after(line, " corp:").or(self.corpus);
            // Overwritten by the final `stat::average_exec_per_sec` where libFuzzer prints it.
            self.exec_per_sec = number_after(line, " exec/s:").or(self.exec_per_sec);
        } else if let Some(rest) = line.strip_prefix("stat::") {
            let value = rest.split(':').nth(1).and_then(|v| v.trim().parse().ok());
            if rest.starts_with("number_of_executed_units") {
                self.executions = value;
            } else if rest.starts_with("average_exec_per_sec") {
                self.exec_per_sec = value;
            } else if rest.starts_with("peak_rss_mb") {
                self.peak_rss_mb = value;
            }
        } else if line.starts_with("SUMMARY: ") {
            self.finding = Some(line.trim().to_string());
        } else if let Some(at) = line.find("Test unit written to ") {
            self.artifact = Some(
                line[at + "Test unit written to ".len()..]
                    .trim()
                    .to_string(),
            );
        }
    }

    /// Parse a whole log.
    pub fn parse(log: &str) -> RunStats {
        let mut stats = RunStats::default();
        for line in log.lines() {
            stats.observe(line);
        }
        stats
    }
}

/// Options of `cargo xtask fuzz`.
#[derive(Debug, Clone)]
pub struct FuzzOptions {
    /// Seconds per target (`-max_total_time`).
    pub seconds: u64,
    /// Run only these targets (all when empty).
    pub targets: Vec<String>,
    /// Override every target's `-max_len`.
    pub max_len: Option<usize>,
    /// Only build the targets.
    pub build_only: bool,
    /// Keep fuzzing after a finding: libFuzzer's fork mode with one worker (`-fork=1
    /// -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1`), every finding saved.
    pub keep_going: bool,
}

/// The host target triple (`rustc -vV`), which names cargo fuzz's build folder.
fn host_triple() -> Result<String> {
    let out = Command::new("rustc")
        .arg("-vV")
        .output()
        .context("cannot run rustc -vV")?;
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
        .context("rustc -vV names no host")
}

/// The files in `dir` (none if it does not exist).
fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.sort();
    files
}

/// Build every target once, then run the chosen ones in turn. Returns the statistics per target.
pub fn run(workspace: &Path, options: &FuzzOptions) -> Result<Vec<(String, RunStats)>> {
    let fuzz_dir = workspace.join("fuzz");
    let has_cargo_fuzz = Command::new("cargo")
        .args(["fuzz", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_cargo_fuzz {
        bail!("cargo-fuzz is not installed: cargo install cargo-fuzz --locked");
    }
    let selected: Vec<(&str, usize)> = if options.targets.is_empty() {
        TARGETS.to_vec()
    } else {
        options
            .targets
            .iter()
            .map(|name| {
                TARGETS
                    .into_iter()
                    .find(|(t, _)| t == name)
                    .with_context(|| {
                        format!(
                            "unknown fuzz target `{name}` (targets: {})",
                            TARGETS.map(|(t, _)| t).join(", ")
                        )
                    })
            })
            .collect::<Result<_>>()?
    };
    let toolchain = Toolchain::detect();
    eprintln!("building the fuzz targets with {} build", toolchain.label());
    let status = toolchain
        .cargo_fuzz(&fuzz_dir, "build")
        .args(["--release", "--debug-assertions"])
        .status()
        .context("cannot run cargo fuzz build")?;
    if !status.success() {
        bail!("cargo fuzz build failed");
    }
    if options.build_only {
        return Ok(Vec::new());
    }
    let host = host_triple()?;
    let mut results = Vec::new();
    for (target, default_len) in selected {
        let max_len = options.max_len.unwrap_or(default_len);
        // New units go to the first (scratch) folder; the committed seeds and regression inputs
        // are only read.
        let scratch = fuzz_dir.join("target/corpus").join(target);
        std::fs::create_dir_all(&scratch)?;
        let artifacts = fuzz_dir.join("artifacts").join(target);
        std::fs::create_dir_all(&artifacts)?;
        let logs = fuzz_dir.join("target/logs");
        std::fs::create_dir_all(&logs)?;
        let log_path = logs.join(format!("{target}.log"));
        let mut corpora: Vec<PathBuf> = vec![scratch, fuzz_dir.join("corpus").join(target)];
        let regressions = workspace.join("fixtures/fuzz").join(target);
        if regressions.is_dir() {
            corpora.push(regressions);
        }
        // The binary `cargo fuzz build` made, run directly (not through `cargo fuzz run`, which
        // rebuilds first): every target of one invocation fuzzes the code built at its start,
        // even if sources change meanwhile.
        let binary = fuzz_dir
            .join("target")
            .join(&host)
            .join("release")
            .join(target);
        let mut cmd = Command::new(&binary);
        cmd.args(&corpora)
            .arg(format!("-max_total_time={}", options.seconds))
            .arg(format!("-max_len={max_len}"))
            .args(LIBFUZZER_LIMITS)
            .arg(format!("-artifact_prefix={}/", artifacts.display()));
        if options.keep_going {
            cmd.args(FORK_FLAGS);
        }
        if std::env::var_os("ASAN_OPTIONS").is_none() {
            // As cargo fuzz run sets it for Rust binaries.
            cmd.env("ASAN_OPTIONS", "detect_odr_violation=0");
        }
        let before = listing(&artifacts);
        let command_line = format!(
            "{} {}",
            binary.display(),
            cmd.get_args()
                .map(|a| a.to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join(" ")
        );
        eprintln!(
            "fuzzing {target} for {} s (log: {}): {command_line}",
            options.seconds,
            log_path.display()
        );
        let mut child = cmd
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .context("cannot run cargo fuzz run")?;
        let mut log = std::fs::File::create(&log_path)?;
        let mut stats = RunStats::default();
        // libFuzzer may print bytes of an input: read lines as bytes, not UTF-8.
        for line in BufReader::new(child.stderr.take().context("no stderr")?).split(b'\n') {
            let line = String::from_utf8_lossy(&line?).into_owned();
            use std::io::Write as _;
            writeln!(log, "{line}")?;
            stats.observe(&line);
        }
        let status = child.wait()?;
        stats.new_artifacts = listing(&artifacts)
            .into_iter()
            .filter(|p| !before.contains(p))
            .collect();
        if stats.finding.is_none() {
            if !stats.new_artifacts.is_empty() {
                stats.finding = Some(format!("{} new artifacts", stats.new_artifacts.len()));
            } else if !status.success() {
                stats.finding = Some(format!("cargo fuzz run exited with {status}"));
            }
        }
        for artifact in &stats.new_artifacts {
            eprintln!("  finding: {}", artifact.display());
        }
        eprintln!("  {}", format_row(target, &stats));
        results.push((target.to_string(), stats));
    }
    Ok(results)
}

fn opt(v: Option<u64>) -> String {
    v.map_or("-".into(), |v| v.to_string())
}

/// One line of the report.
pub fn format_row(target: &str, s: &RunStats) -> String {
    format!(
        "{target:<14} {:>12} {:>9} {:>7} {:>8} {:>7} {:>8} {:>9}  {}",
        opt(s.executions),
        opt(s.exec_per_sec),
        opt(s.cov),
        opt(s.ft),
        opt(s.corpus),
        opt(s.peak_rss_mb),
        s.oom_timeout_crash
            .map_or("-".into(), |[o, t, c]| format!("{o}/{t}/{c}")),
        match (&s.finding, &s.artifact) {
            (Some(f), Some(a)) => format!("{f} -> {a}"),
            (Some(f), None) => f.clone(),
            _ => "no finding".into(),
        }
    )
}

/// The report table.
pub fn format_table(results: &[(String, RunStats)]) -> String {
    let mut s = format!(
        "{:<14} {:>12} {:>9} {:>7} {:>8} {:>7} {:>8} {:>9}  finding\n",
        "target", "executions", "exec/s", "cov", "ft", "corpus", "rss MB", "oom/to/cr"
    );
    for (target, stats) in results {
        s.push_str(&format_row(target, stats));
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_libfuzzer_output() {
        let log = "\
INFO: Seed: 1
#2\tINITED cov: 10 ft: 11 corp: 1/1b exec/s: 0 rss: 30Mb
#1024\tNEW    cov: 812 ft: 2001 corp: 40/2Kb lim: 4096 exec/s: 512 rss: 41Mb
#654321\tDONE   cov: 845 ft: 2103 corp: 52/3Kb lim: 4096 exec/s: 1090 rss: 60Mb
Done 654321 runs in 600 second(s)
stat::number_of_executed_units: 654321
stat::average_exec_per_sec:     1090
stat::new_units_added:          51
stat::slowest_unit_time_sec:    0
stat::peak_rss_mb:              61
";
        let s = RunStats::parse(log);
        assert_eq!(s.executions, Some(654_321));
        assert_eq!(s.exec_per_sec, Some(1090));
        assert_eq!((s.cov, s.ft, s.corpus), (Some(845), Some(2103), Some(52)));
        assert_eq!(s.peak_rss_mb, Some(61));
        assert_eq!(s.finding, None);
    }

    #[test]
    fn parses_a_crash() {
        let log = "\
#300\tNEW    cov: 900 ft: 3000 corp: 60/9Kb lim: 65536 exec/s: 100 rss: 80Mb
==123== ERROR: libFuzzer: deadly signal
MS: 1 InsertRepeatedBytes-; base unit: 0
artifact_prefix='fuzz/artifacts/groom_usda/'; Test unit written to fuzz/artifacts/groom_usda/crash-abc
SUMMARY: libFuzzer: deadly signal
stat::number_of_executed_units: 301
";
        let s = RunStats::parse(log);
        assert_eq!(s.executions, Some(301));
        let fork = RunStats::parse(
            "#52311: cov: 1400 ft: 4100 corp: 300 exec/s: 870 oom/timeout/crash: 0/1/2 time: 60s job: 3 dft_time: 0\n",
        );
        assert_eq!(fork.executions, Some(52_311));
        assert_eq!((fork.cov, fork.ft), (Some(1400), Some(4100)));
        assert_eq!(fork.oom_timeout_crash, Some([0, 1, 2]));
        assert_eq!(fork.exec_per_sec, Some(870));
        assert_eq!(s.cov, Some(900));
        assert_eq!(
            s.finding.as_deref(),
            Some("SUMMARY: libFuzzer: deadly signal")
        );
        assert_eq!(
            s.artifact.as_deref(),
            Some("fuzz/artifacts/groom_usda/crash-abc")
        );
    }
}
