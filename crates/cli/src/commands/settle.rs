//! `preload settle`: a groom settled under gravity from its rest shape.

use crate::SimArgs;
use crate::files::{Files, Output, check_f32_output};
use crate::output::{Outcome, Verbosity, errln, fmt_num, outln, write_with_report};
use anyhow::{Context, Result};
use preload_pipeline::Config;
use preload_settle::Pins;
use std::path::PathBuf;
use std::time::Instant;

use super::*;

/// Arguments of `preload settle`.
#[derive(Debug, clap::Args)]
pub struct SettleArgs {
    /// Input groom.
    pub input: PathBuf,
    /// Output groom: settled positions as points, rest points and pins kept.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub sim: SimArgs,
}

/// Per-strand line of a settle report.
#[derive(Debug, serde::Serialize)]
pub(crate) struct SettleStrandLine {
    strand: usize,
    #[serde(flatten)]
    report: preload_settle::StrandReport,
}

/// JSON report of `preload settle`.
#[derive(Debug, serde::Serialize)]
pub(crate) struct SettleReport<'a> {
    command: &'static str,
    input: String,
    backend: String,
    config: &'a Config,
    totals: preload_settle::SettleTotals,
    wall_seconds: f64,
    strands: Vec<SettleStrandLine>,
}

/// `preload settle`.
pub fn settle(args: &SettleArgs, verbosity: Verbosity) -> Result<Outcome> {
    let (input, output, sim) = (args.input.as_path(), args.output.as_path(), &args.sim);
    // The settled groom keeps its rest shape and pins beside the settled points.
    let mut files = Files::new();
    files
        .read("input", Some(input))
        .write(
            "output",
            Some(output),
            Output::Groom {
                holds_preload: true,
            },
        )
        .sim(sim)
        .check()?;
    let mut groom = load_groom(input, sim.read, verbosity)?;
    check_f32_output(&groom, "output", output)?;
    let ctx = sim_context(sim, &mut groom, &mut files)?;
    let pins = Pins::from_groom_flags(&groom);
    let started = Instant::now();
    let settled = ctx
        .backend
        .settle(&ctx.physical_view(&groom), &ctx.load, &pins, None)
        .with_context(|| format!("{}: cannot settle", input.display()))?;
    let wall = started.elapsed().as_secs_f64();
    let mut out = groom.clone();
    out.rest_points = Some(groom.rest_or_points().to_vec());
    out.points = settled.positions();
    let bytes = preload_groom::encode_for_path(&out, output, &ctx.config.output.usd_names())?;
    let totals = settled.totals();
    {
        let report = SettleReport {
            command: "settle",
            input: input.display().to_string(),
            backend: ctx.backend.name(),
            config: &ctx.config,
            totals: totals.clone(),
            wall_seconds: wall,
            strands: settled
                .strands
                .iter()
                .enumerate()
                .map(|(strand, s)| SettleStrandLine {
                    strand,
                    report: s.report.clone(),
                })
                .collect(),
        };
        write_with_report(&bytes, output, sim.report.as_deref().map(|p| (p, &report)))?;
    }
    let failed: Vec<(usize, &'static str)> = settled
        .strands
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.report.status.is_converged())
        .map(|(i, s)| (i, s.report.status.label()))
        .collect();
    if verbosity.normal() {
        outln!("settle  {}  ->  {}", input.display(), output.display());
        outln!("  backend            {}", ctx.backend.name());
        outln!(
            "  strands            {} ({} converged)",
            totals.strands,
            totals.converged
        );
        outln!(
            "  solver iterations  {} ({} per strand)",
            totals.solver_iterations,
            fmt_num(totals.solver_iterations as f64 / totals.strands.max(1) as f64)
        );
        outln!("  factorisations     {}", totals.factorizations);
        outln!("  saddle escapes     {}", totals.saddle_escapes);
        outln!("  max force residual {}", fmt_num(totals.max_residual));
        outln!("  wall time          {} s", fmt_num(wall));
    }
    for (i, label) in failed
        .iter()
        .take(if verbosity.verbose() { usize::MAX } else { 10 })
    {
        errln!("strand {i}: {label}");
    }
    if failed.len() > 10 && !verbosity.verbose() {
        errln!(
            "... and {} more strands not converged (-v lists all)",
            failed.len() - 10
        );
    }
    Ok(Outcome::from_ok(failed.is_empty()))
}
