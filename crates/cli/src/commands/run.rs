//! `preload run`: the preloaded rest shape.

use crate::SimArgs;
use crate::files::{Files, Output, check_f32_output};
use crate::output::{Outcome, Verbosity, out, outln, write_with_report};
use anyhow::{Context, Result};
use preload_pipeline::Config;
use std::path::PathBuf;

use super::*;

/// The preload method and artist map, shared by `preload run` and `preload figure`.
#[derive(Debug, Clone, clap::Args)]
pub struct PreloadArgs {
    /// Method (overrides `preload.method`, default `fast`): `paper` (Algorithm 1)
    /// or `fast` (accelerated).
    #[arg(long, value_parser = ["paper", "fast"])]
    pub method: Option<String>,
    /// Per-vertex primvar in [0, 1] (it may rise or fall along a strand): how much gravity each
    /// vertex compensates.
    #[arg(long, value_name = "NAME")]
    pub map: Option<String>,
}

/// Arguments of `preload run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The groom (the goal shape).
    pub input: PathBuf,
    /// Output groom: points untouched, rest points and fail-safe pins added.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub preload: PreloadArgs,
    /// Gravity ramp steps n (overrides `preload.steps`).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Step size α (overrides `preload.step_size`).
    #[arg(long)]
    pub step_size: Option<f64>,
    /// Residual threshold h relative to strand length (overrides `preload.tolerance`).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Preload only strands A..B (0-based, B excluded) and write them as a shard (`-o` names a
    /// `.json` shard), for a farm: `preload merge` joins the shards into the whole groom.
    #[arg(long, value_name = "A..B")]
    pub strands: Option<crate::commands::merge::StrandRange>,
    #[command(flatten)]
    pub sim: SimArgs,
}

/// JSON report of `preload run` (and `figure`, `merge`).
#[derive(Debug, serde::Serialize)]
pub(crate) struct RunReport<'a> {
    /// The command that wrote it.
    pub command: &'static str,
    /// The input groom.
    pub input: String,
    /// The output file.
    pub output: String,
    /// The artist map, if any.
    pub map: Option<&'a str>,
    /// The effective configuration.
    pub config: &'a Config,
    /// The preload report.
    #[serde(flatten)]
    pub preload: &'a preload_optimizer::PreloadReport,
}

/// `preload run`.
pub fn run(args: &RunArgs, verbosity: Verbosity) -> Result<Outcome> {
    // Also: a run that fails can never replace its input with its failed result.
    // A result the output cannot hold would be computed and then lost: refuse up front.
    let output_kind = match args.strands {
        Some(_) => Output::Json,
        None => Output::Groom {
            holds_preload: true,
        },
    };
    let mut files = Files::new();
    files
        .read("input", Some(&args.input))
        .write("output", Some(&args.output), output_kind)
        .sim(&args.sim)
        .check()?;
    let mut groom = load_groom(&args.input, args.sim.read, verbosity)?;
    if args.strands.is_none() {
        check_f32_output(&groom, "output", &args.output)?;
    }
    let ctx = sim_context(&args.sim, &mut groom, &mut files)?;
    if args.strands.is_none() {
        ctx.config
            .output
            .usd_names()
            .check_for(&groom)
            .with_context(|| format!("{}: the result cannot be written", args.output.display()))?;
    }
    let settings = preload_settings(&ctx.config, args.preload.method.as_deref(), Some(args))?;
    let goal = crate::commands::merge::select(&groom, args.strands)?;
    let mut result = with_progress(&settings, goal.strand_count(), verbosity, |progress| {
        ctx.preload(&goal, &settings, args.preload.map.as_deref(), progress)
    })
    .with_context(|| format!("{}: preload failed", args.input.display()))?;
    let bytes = if let Some(range) = args.strands {
        result.offset_strands(range.start);
        let mut shard = new_shard(
            crate::commands::merge::ShardKind::Run,
            &args.input,
            &args.sim,
            &ctx,
            range,
            &groom,
        )?;
        shard.map = args.preload.map.clone();
        shard.preload = Some(result.clone());
        shard.encode()?
    } else {
        let names = ctx.config.output.usd_names();
        preload_groom::encode_for_path(&result.to_groom(&groom), &args.output, &names)?
    };
    let report = RunReport {
        command: "run",
        input: args.input.display().to_string(),
        output: args.output.display().to_string(),
        map: args.preload.map.as_deref(),
        config: &ctx.config,
        preload: &result.report,
    };
    write_with_report(
        &bytes,
        &args.output,
        args.sim.report.as_deref().map(|p| (p, &report)),
    )?;
    let title = format!(
        "run  {}  ->  {}",
        args.input.display(),
        args.output.display()
    );
    print_preload_summary(&title, &result, verbosity);
    Ok(Outcome::from_ok(!result.any_failed()))
}

/// Print a preload's summary under `title` (ten strand rows, all with `-v`; nothing with `-q`).
pub(crate) fn print_preload_summary(
    title: &str,
    result: &preload_optimizer::PreloadResult,
    verbosity: Verbosity,
) {
    if verbosity.normal() {
        outln!("{title}");
        let rows = if verbosity.verbose() { usize::MAX } else { 10 };
        out!(
            "{}",
            preload_optimizer::format_summary(&result.report, rows)
        );
    }
}
