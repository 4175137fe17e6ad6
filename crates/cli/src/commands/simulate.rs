//! `preload simulate`: the groom in time under a rigid scalp motion (backward Euler), written
//! as `.usda` with time-sampled points or `.json` with `frames`, with a per-frame report.

use crate::SimArgs;
use crate::commands::load_groom;
use crate::files::{Files, Output};
use crate::output::{Outcome, Progress, Verbosity, errln, fmt_num, outln, write_with_report};
use anyhow::{Context, Result, bail};
use preload_groom::Groom;
use preload_pipeline::{Config, DynamicsContext, FrameReport, Motion, Simulation, StrandSummary};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `preload simulate`.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// Input groom: its `rest_points` are the rest shape (else its points), its `pinned` flags
    /// the pins, its points the start (at rest).
    pub input: PathBuf,
    /// Output: `.usda`, `.usdc` or `.usd` (time-sampled points) or `.json` (the groom plus
    /// `frames`).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Frames to write; frame 1 is the start (t = 0), frame N is at (N − 1) / fps s.
    #[arg(long, default_value_t = 49)]
    pub frames: usize,
    /// Frames per second (overrides `dynamics.fps`, default 24).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Backward-Euler steps per frame (overrides `dynamics.substeps`, default 1).
    #[arg(long)]
    pub substeps: Option<u32>,
    /// Scalp motion: a preset (`still`, `turn`, `nod`, `shake`) or a TOML motion file.
    #[arg(long, default_value = "still")]
    pub motion: String,
    /// A strand counts as off the groom at the end when its last frame is more than this many
    /// strand lengths from the groom (it left the groom's basin).
    #[arg(long, default_value_t = 1e-3)]
    pub basin_tolerance: f64,
    #[command(flatten)]
    pub sim: SimArgs,
}

/// The effective configuration of a simulating command (file, `--set`, `--backend`, colliders
/// select `qp`), with `--fps` and `--substeps` applied and validated.
pub(crate) fn dynamics_config(
    sim: &SimArgs,
    fps: Option<f64>,
    substeps: Option<u32>,
) -> Result<Config> {
    let mut config = crate::commands::sim_config(sim)?;
    if let Some(f) = fps {
        config.dynamics.fps = f;
    }
    if let Some(k) = substeps {
        config.dynamics.substeps = k;
    }
    config.validate()?;
    Ok(config)
}

/// The dynamics context for `groom`; the meshes its collider scene read join the command's
/// `files` and are checked with them.
pub(crate) fn dynamics_context(
    config: Config,
    sim: &SimArgs,
    groom: &mut Groom,
    files: &mut Files,
) -> Result<DynamicsContext> {
    let ctx = DynamicsContext::new(config, sim.colliders.as_deref(), groom)
        .with_context(|| files.input_name())?;
    files.add_collider_meshes(&ctx.collider_meshes)?;
    for warning in &ctx.warnings {
        errln!("warning: {warning}");
    }
    Ok(ctx)
}

/// Simulate with a progress bar by frame.
pub(crate) fn simulate_with_progress(
    ctx: &DynamicsContext,
    groom: &Groom,
    motion: &Motion,
    frames: usize,
    label: &str,
    verbosity: Verbosity,
) -> Result<Simulation> {
    let progress = Progress::new(label, frames as u64, verbosity);
    let result = ctx.simulate(groom, motion, frames, &|frame, total| {
        progress.update(
            frame as u64,
            total as u64,
            &format!("frame {frame}/{total}"),
        );
    });
    progress.finish();
    Ok(result?)
}

/// Totals of a simulation report.
#[derive(Debug, serde::Serialize)]
pub(crate) struct SimulationTotals {
    /// Frames written.
    pub frames: usize,
    /// Strands.
    pub strands: usize,
    /// Vertices.
    pub vertices: usize,
    /// Backward-Euler steps per strand.
    pub steps: usize,
    /// Step length, s.
    pub step_seconds: f64,
    /// Newton (or SQP) iterations, summed over strands and steps.
    pub solver_iterations: u64,
    /// Strand steps whose solve did not converge (after splitting).
    pub failed_steps: usize,
    /// Step splits (a step whose solve did not converge retried as two half steps).
    pub splits: usize,
    /// Wall time of the stepping, s.
    pub wall_seconds: f64,
    /// Wall time per frame per 1,000 vertices, ms.
    pub ms_per_frame_per_1000_vertices: f64,
    /// Largest displacement from the groom over strand length, over every strand and frame.
    pub max_sag: f64,
    /// Median over strands of each strand's largest displacement over the run.
    pub median_max_sag: f64,
    /// Time the motion stops, s.
    pub motion_end: f64,
    /// Largest kinetic energy of a frame after the motion stopped, J (0 when no frame is).
    pub max_kinetic_energy_after_motion: f64,
    /// Kinetic energy of the last frame, J.
    pub final_kinetic_energy: f64,
    /// The strand-length tolerance of `off_groom`.
    pub basin_tolerance: f64,
    /// Strands whose last frame is more than `basin_tolerance` from the groom.
    pub off_groom: usize,
}

/// The totals of `sim`.
pub(crate) fn totals(
    sim: &Simulation,
    groom: &Groom,
    motion: &Motion,
    step_seconds: f64,
    substeps: u32,
    wall_seconds: f64,
    basin_tolerance: f64,
) -> SimulationTotals {
    let frames = sim.reports.len();
    let vertices = groom.points.len();
    let mut max_sag: Vec<f64> = sim.strands.iter().map(|s| s.max_sag).collect();
    max_sag.sort_by(f64::total_cmp);
    let median_max_sag = match max_sag.len() {
        0 => 0.0,
        n if n % 2 == 1 => max_sag[n / 2],
        n => 0.5 * (max_sag[n / 2 - 1] + max_sag[n / 2]),
    };
    let motion_end = motion.end_time();
    let stepped = frames.saturating_sub(1).max(1) as f64;
    SimulationTotals {
        frames,
        strands: groom.strand_count(),
        vertices,
        steps: frames.saturating_sub(1) * substeps as usize,
        step_seconds,
        solver_iterations: sim.solver_iterations(),
        failed_steps: sim.failed_steps(),
        splits: sim.splits(),
        wall_seconds,
        ms_per_frame_per_1000_vertices: 1e3 * wall_seconds / stepped / (vertices as f64 / 1e3),
        max_sag: max_sag.last().copied().unwrap_or(0.0),
        median_max_sag,
        motion_end,
        max_kinetic_energy_after_motion: sim
            .reports
            .iter()
            .filter(|r| r.time > motion_end)
            .map(|r| r.kinetic_energy)
            .fold(0.0, f64::max),
        final_kinetic_energy: sim.reports.last().map_or(0.0, |r| r.kinetic_energy),
        basin_tolerance,
        off_groom: sim.off_groom(basin_tolerance).len(),
    }
}

/// The JSON report of `preload simulate`.
#[derive(Debug, serde::Serialize)]
struct SimulateReport<'a> {
    command: &'static str,
    input: String,
    output: String,
    backend: String,
    motion: &'a Motion,
    config: &'a Config,
    totals: SimulationTotals,
    frames: &'a [FrameReport],
    /// Strands off the groom at the end: `(strand, displacement over length)`.
    off_groom: Vec<(usize, f64)>,
    strands: &'a [StrandSummary],
}

/// The most points (frames × vertices) a simulation holds: its frames stay in memory until
/// they are written, 24 bytes a point (about 3 GiB at the limit).
pub(crate) const MAX_ANIMATION_POINTS: usize = 1 << 27;

/// Refuse, before any work, `simulations` of `frames` each of a groom of `vertices` points
/// that do not fit in [`MAX_ANIMATION_POINTS`].
fn check_animation_fits(simulations: usize, frames: usize, vertices: usize) -> Result<()> {
    let per_frame = vertices.max(1).saturating_mul(simulations);
    let points = frames.saturating_mul(per_frame);
    if points > MAX_ANIMATION_POINTS {
        bail!(
            "{frames} frames of {vertices} vertices{} are {points} points, more than the \
             {MAX_ANIMATION_POINTS} held in memory: simulate at most {} frames, or a smaller \
             groom",
            if simulations > 1 {
                format!(" in {simulations} simulations")
            } else {
                String::new()
            },
            MAX_ANIMATION_POINTS / per_frame
        );
    }
    Ok(())
}

/// `preload simulate`.
pub fn simulate(args: &SimulateArgs, verbosity: Verbosity) -> Result<Outcome> {
    let mut files = Files::new();
    files
        .read("input", Some(&args.input))
        .motion(&args.motion)
        .write(
            "output",
            Some(&args.output),
            Output::Groom {
                holds_preload: true,
            },
        )
        .sim(&args.sim)
        .check()?;
    let extension = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(extension.as_deref(), Some("usda" | "usdc" | "usd" | "json")) {
        bail!(
            "{}: simulate writes an animation as .usda, .usdc or .usd (time-sampled points) or \
             .json (frames)",
            args.output.display()
        );
    }
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    if !(args.basin_tolerance.is_finite() && args.basin_tolerance > 0.0) {
        bail!(
            "--basin-tolerance must be finite and positive, got {}",
            args.basin_tolerance
        );
    }
    let config = dynamics_config(&args.sim, args.fps, args.substeps)?;
    let mut groom = load_groom(&args.input, args.sim.read, verbosity)?;
    crate::files::check_f32_output(&groom, "output", &args.output)?;
    check_animation_fits(1, args.frames, groom.vertex_count())?;
    let motion = preload_pipeline::load_motion(&args.motion, &groom)?;
    let ctx = dynamics_context(config, &args.sim, &mut groom, &mut files)?;
    let started = Instant::now();
    let sim = simulate_with_progress(&ctx, &groom, &motion, args.frames, "simulate", verbosity)?;
    let wall = started.elapsed().as_secs_f64();
    let step = ctx.config.dynamics.step();
    let fps = ctx.config.dynamics.fps;
    let animation = preload_groom::usda::Animation {
        frames: &sim.frames,
        fps,
        start: 1.0,
    };
    let encoded = match extension.as_deref() {
        Some("usda") => {
            preload_groom::usda::write_string_animated(&groom, &animation).map(String::into_bytes)
        }
        // `.usd` is written as a crate file, as every other command writes it.
        Some("usdc" | "usd") => preload_groom::usdc::write_bytes_animated(&groom, &animation),
        _ => preload_groom::json::write_string_with_frames(&groom, &sim.frames)
            .map(String::into_bytes),
    };
    let bytes = encoded.with_context(|| format!("{}: cannot be written", args.output.display()))?;
    let substeps = ctx.config.dynamics.substeps;
    let totals = totals(
        &sim,
        &groom,
        &motion,
        step,
        substeps,
        wall,
        args.basin_tolerance,
    );
    let off = sim.off_groom(args.basin_tolerance);
    if verbosity.normal() {
        outln!(
            "simulate  {}  ->  {}",
            args.input.display(),
            args.output.display()
        );
        outln!("  backend            {}", ctx.dynamics.name());
        outln!(
            "  frames             {} at {} fps, {} step(s) per frame ({} s)",
            totals.frames,
            fmt_num(fps),
            ctx.config.dynamics.substeps,
            fmt_num(step)
        );
        outln!(
            "  strands            {} ({} vertices)",
            totals.strands,
            totals.vertices
        );
        outln!(
            "  solver iterations  {} ({} step splits, {} steps did not converge)",
            totals.solver_iterations,
            totals.splits,
            totals.failed_steps
        );
        outln!(
            "  max sag            {} L (median over strands {} L)",
            fmt_num(totals.max_sag),
            fmt_num(totals.median_max_sag)
        );
        outln!(
            "  kinetic energy     {} J at the end ({} J at most after the motion stopped at {} s)",
            fmt_num(totals.final_kinetic_energy),
            fmt_num(totals.max_kinetic_energy_after_motion),
            fmt_num(totals.motion_end)
        );
        outln!(
            "  off the groom      {} strand(s) more than {} L away at the end",
            off.len(),
            fmt_num(args.basin_tolerance)
        );
        outln!(
            "  wall time          {} s ({} ms per frame per 1,000 vertices)",
            fmt_num(wall),
            fmt_num(totals.ms_per_frame_per_1000_vertices)
        );
    }
    if verbosity.verbose() {
        for (s, v) in &off {
            outln!("  strand {s}: {} L from the groom at the end", fmt_num(*v));
        }
    }
    let report = SimulateReport {
        command: "simulate",
        input: args.input.display().to_string(),
        output: args.output.display().to_string(),
        backend: ctx.dynamics.name(),
        motion: &motion,
        config: &ctx.config,
        totals,
        frames: &sim.reports,
        off_groom: off,
        strands: &sim.strands,
    };
    write_with_report(
        &bytes,
        &args.output,
        args.sim.report.as_deref().map(|p| (p, &report)),
    )?;
    let failed = sim.failed_steps();
    if failed > 0 {
        for s in sim.strands.iter().filter(|s| s.failed_steps > 0).take(10) {
            errln!(
                "strand {}: {} step(s) failed (first: {}; largest stretch {} of a segment's \
                 length)",
                s.strand,
                s.failed_steps,
                s.first_failure.as_deref().unwrap_or("?"),
                fmt_num(s.max_stretch)
            );
        }
        if sim
            .strands
            .iter()
            .any(|s| s.first_failure.as_deref() == Some("overstretched"))
        {
            errln!(
                "overstretched: a step stretched a segment by more than {} of its length, which \
                 no head motion does to hair; check the motion's translations and key times",
                fmt_num(preload_pipeline::MAX_STEP_STRETCH)
            );
        }
    }
    Ok(Outcome::from_ok(failed == 0))
}

/// The whole size of the motion figure of `columns` frames in two rows (`--size`, else 450
/// pixels a frame by 1120), checked before any work. The rows are drawn as one row of twice
/// the width and half the height, cut in two, so that row must fit the renderer's limits.
fn motion_figure_size(image: &crate::commands::ImageArgs, columns: usize) -> Result<(u32, u32)> {
    let (w, h) = match image.size.as_deref() {
        Some(s) => preload_render::parse_size(s)?,
        None => (
            450 * u32::try_from(columns).unwrap_or(u32::MAX / 450).min(32),
            2 * 560,
        ),
    };
    if preload_render::Layout::new(w * 2, h / 2, 2 * columns).is_err() {
        bail!(
            "image size {w}x{h}: {columns} frames in two rows need a width of at most {} and at \
             least {} pixels a frame, and a height of at least {}",
            preload_render::MAX_IMAGE_SIDE / 2,
            preload_render::MIN_PANEL_WIDTH,
            2 * preload_render::MIN_IMAGE_SIDE
        );
    }
    Ok((w, h))
}

/// `preload figure IN --motion M --frames 1,24,48,96`: the talk's Figure 2. The groom is
/// simulated twice under `motion`: with the groom as its own rest shape (no pins; top row) and
/// with its preload (bottom row): IN's `rest_points` and `pinned` when it has rest points, else
/// the preload `preload run` would compute (with `--method`, `--map`). Each panel shows one
/// selected frame, all with one camera, captioned with the frame and the largest displacement
/// from the groom on the moving scalp over strand length.
pub fn figure_motion(
    args: &crate::commands::FigureArgs,
    motion_spec: &str,
    verbosity: Verbosity,
) -> Result<Outcome> {
    let mut files = Files::new();
    files
        .read("input", Some(&args.input))
        .motion(motion_spec)
        .write("figure", Some(&args.image.output), Output::Image)
        .sim(&args.sim)
        .check()?;
    let selected = &args.frames;
    if selected.is_empty() || selected.contains(&0) {
        bail!("--frames lists frames from 1 (the start), e.g. 1,24,48,96");
    }
    let last = selected.iter().copied().max().unwrap_or(1);
    let (w, h) = motion_figure_size(&args.image, selected.len())?;
    let config = dynamics_config(&args.sim, None, None)?;
    let mut groom = load_groom(&args.input, args.sim.read, verbosity)?;
    // Both simulations are held until the figure is drawn.
    check_animation_fits(2, last, groom.vertex_count())?;
    let motion = preload_pipeline::load_motion(motion_spec, &groom)?;
    let ctx = dynamics_context(config, &args.sim, &mut groom, &mut files)?;
    // The preloaded groom: IN as it is when it has a rest shape, else its preload.
    let preloaded = if groom.rest_points.is_some() {
        groom.clone()
    } else {
        let settle = crate::commands::sim_context(&args.sim, &mut groom.clone(), &mut files)?;
        let settings = crate::commands::preload_settings(
            &settle.config,
            args.preload.method.as_deref(),
            None,
        )?;
        let result = crate::commands::with_progress(
            &settings,
            groom.strand_count(),
            verbosity,
            |progress| settle.preload(&groom, &settings, args.preload.map.as_deref(), progress),
        )?;
        if result.any_failed() {
            errln!("warning: the preload of some strands failed; they are drawn as preloaded");
        }
        result.to_groom(&groom)
    };
    let mut plain = groom.clone();
    plain.rest_points = None;
    plain.pinned = None;
    let without =
        simulate_with_progress(&ctx, &plain, &motion, last, "without preload", verbosity)?;
    let with = simulate_with_progress(&ctx, &preloaded, &motion, last, "with preload", verbosity)?;
    let fps = ctx.config.dynamics.fps;
    let frame_groom = |sim: &Simulation, base: &Groom, k: usize| {
        let mut g = base.clone();
        g.points = sim.frames[k - 1].clone();
        g
    };
    let rows: Vec<(&str, &Simulation, Vec<Groom>)> = vec![
        (
            "groom as rest",
            &without,
            selected
                .iter()
                .map(|&k| frame_groom(&without, &plain, k))
                .collect(),
        ),
        (
            "preloaded",
            &with,
            selected
                .iter()
                .map(|&k| frame_groom(&with, &preloaded, k))
                .collect(),
        ),
    ];
    let name = args
        .input
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut panels = Vec::new();
    for (label, sim, grooms) in &rows {
        for (g, &k) in grooms.iter().zip(selected) {
            let r = &sim.reports[k - 1];
            let mut panel = preload_render::Panel::new(
                format!("{name}, {label}: frame {k} ({} s)", fmt_num(r.time)),
                g,
            )
            .with_caption(format!(
                "max sag {} L, median {} L",
                fmt_num(r.max_sag),
                fmt_num(r.median_sag)
            ));
            if let Some(credit) = &args.credit {
                panel = panel.with_caption(credit.clone());
            }
            panels.push(panel);
        }
    }
    let mut figure = preload_render::Figure::new(panels, w * 2, h / 2);
    figure.view = args.image.view;
    if let Some(path) = &args.sim.colliders {
        figure.colliders = preload_pipeline::collider_shapes(&preload_qp::Scene::load(path)?);
    }
    let png = preload_render::render_rows(&figure, 2)?
        .encode_png()
        .map_err(|e| {
            anyhow::anyhow!(
                "{}: cannot encode the PNG: {e}",
                args.image.output.display()
            )
        })?;
    {
        #[derive(serde::Serialize)]
        struct FigureReport<'a> {
            command: &'static str,
            input: String,
            output: String,
            motion: &'a Motion,
            frames: &'a [usize],
            without_preload: Vec<&'a FrameReport>,
            with_preload: Vec<&'a FrameReport>,
        }
        let pick = |sim: &'_ Simulation| -> Vec<FrameReport> {
            selected
                .iter()
                .map(|&k| sim.reports[k - 1].clone())
                .collect()
        };
        let (a, b) = (pick(&without), pick(&with));
        let report = FigureReport {
            command: "figure",
            input: args.input.display().to_string(),
            output: args.image.output.display().to_string(),
            motion: &motion,
            frames: selected,
            without_preload: a.iter().collect(),
            with_preload: b.iter().collect(),
        };
        write_with_report(
            &png,
            &args.image.output,
            args.sim.report.as_deref().map(|p| (p, &report)),
        )?;
    }
    if verbosity.normal() {
        outln!(
            "figure  {}  ->  {} ({} frames at {} fps, motion {motion_spec})",
            args.input.display(),
            args.image.output.display(),
            selected.len(),
            fmt_num(fps)
        );
        for (label, sim, _) in &rows {
            let sags: Vec<String> = selected
                .iter()
                .map(|&k| fmt_num(sim.reports[k - 1].max_sag))
                .collect();
            outln!("  {label:<14} max sag by frame {} L", sags.join(", "));
        }
    }
    let failed = without.failed_steps() + with.failed_steps();
    if failed > 0 {
        errln!("{failed} strand steps did not converge");
    }
    Ok(Outcome::from_ok(failed == 0))
}
