//! `preload figure`: the Figure 1 triptych.

use crate::SimArgs;
use crate::files::{Files, Output};
use crate::output::{Outcome, Verbosity, fmt_num, outln, write_with_report};
use anyhow::Result;
use std::path::PathBuf;

use super::*;

/// Arguments of `preload figure`.
#[derive(Debug, clap::Args)]
pub struct FigureArgs {
    /// The groom.
    pub input: PathBuf,
    #[command(flatten)]
    pub image: ImageArgs,
    #[command(flatten)]
    pub preload: PreloadArgs,
    /// Extra caption line under every panel (e.g. a model credit).
    #[arg(long)]
    pub credit: Option<String>,
    /// Figure 2 instead: simulate under this motion (a preset or a TOML motion file) and draw
    /// `--frames` without preload (top row) above the same frames with preload.
    #[arg(long)]
    pub motion: Option<String>,
    /// The frames `--motion` draws (1 is the start, 24 fps by default), e.g. `1,24,48,96`.
    #[arg(
        long,
        value_delimiter = ',',
        requires = "motion",
        default_value = "1,24,48,96"
    )]
    pub frames: Vec<usize>,
    #[command(flatten)]
    pub sim: SimArgs,
}

/// `preload figure`: groom, settled with preload, settled without, with residuals (or with
/// `--motion` the frames of two simulations, see `simulate::figure_motion`).
pub fn figure(args: &FigureArgs, verbosity: Verbosity) -> Result<Outcome> {
    if let Some(motion) = &args.motion {
        return crate::commands::simulate::figure_motion(args, motion, verbosity);
    }
    let mut files = Files::new();
    files
        .read("input", Some(&args.input))
        .write("figure", Some(&args.image.output), Output::Image)
        .sim(&args.sim)
        .check()?;
    // The triptych: groom, settled with preload, settled without.
    let size = args.image.checked_size(3)?;
    let mut groom = load_groom(&args.input, args.sim.read, verbosity)?;
    let ctx = sim_context(&args.sim, &mut groom, &mut files)?;
    let settings = preload_settings(&ctx.config, args.preload.method.as_deref(), None)?;
    let preload = with_progress(&settings, groom.strand_count(), verbosity, |progress| {
        ctx.preload(&groom, &settings, args.preload.map.as_deref(), progress)
    })?;
    let triptych = ctx.triptych(&groom, preload)?;
    let scene = load_scene(args.sim.colliders.as_deref(), &mut files)?;
    let panels = triptych.panels(&file_name(&args.input), args.credit.as_deref());
    let (png, w, h) = draw(panels, size, &args.image, scene.as_ref())?;
    let report = RunReport {
        command: "figure",
        input: args.input.display().to_string(),
        output: args.image.output.display().to_string(),
        map: args.preload.map.as_deref(),
        config: &ctx.config,
        preload: &triptych.preload.report,
    };
    write_with_report(
        &png,
        &args.image.output,
        args.sim.report.as_deref().map(|p| (p, &report)),
    )?;
    if verbosity.normal() {
        let report = &triptych.preload.report;
        outln!(
            "figure  {}  ->  {} ({w}x{h})",
            args.input.display(),
            args.image.output.display()
        );
        outln!(
            "  with preload     max residual {} L ({} settle calls, {} s)",
            fmt_num(triptych.with_preload.max_residual()),
            report.totals.settle_calls,
            fmt_num(report.wall_seconds)
        );
        outln!(
            "  without preload  max residual {} L",
            fmt_num(triptych.without_preload.max_residual())
        );
    }
    Ok(Outcome::from_ok(!triptych.preload.any_failed()))
}
