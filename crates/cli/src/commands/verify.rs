//! `preload verify`: a preloaded groom settled and measured.

use crate::SimArgs;
use crate::files::{Files, Output};
use crate::output::{Outcome, Verbosity, errln, out, outln, write_json_atomic, write_with_report};
use anyhow::{Context, Result, bail};
use std::path::PathBuf;

use super::*;

/// Arguments of `preload verify`.
#[derive(Debug, clap::Args)]
pub struct VerifyArgs {
    /// A preloaded groom (rest points and pins).
    pub file: PathBuf,
    /// Largest allowed residual relative to strand length.
    #[arg(long, default_value_t = preload_optimizer::VERIFY_TOLERANCE)]
    pub tolerance: f64,
    /// Start the settle from the rest shape (a cold start) instead of the groom's points: also
    /// checks that Newton reaches the groom from the rest shape.
    #[arg(long)]
    pub from_rest: bool,
    /// Hold the vertices the artist map held (`preload:compensation` below 1) at the goal, as
    /// the optimizer did, and judge their strands by the tolerance (debugging). Without it
    /// they are released, as a simulation releases them, and their strands are reported as
    /// partial with their sag.
    #[arg(long)]
    pub hold_map: bool,
    /// Verify only strands A..B (0-based, B excluded) and write them as a shard to `-o`, for a
    /// farm: `preload merge` joins the shards into the whole verify report.
    #[arg(long, value_name = "A..B", requires = "output")]
    pub strands: Option<crate::commands::merge::StrandRange>,
    /// With `--strands`: the shard to write (`.json`).
    #[arg(short, long, requires = "strands")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub sim: SimArgs,
}

/// `preload verify`.
pub fn verify(args: &VerifyArgs, verbosity: Verbosity) -> Result<Outcome> {
    if !(args.tolerance > 0.0 && args.tolerance < 1.0) {
        bail!(
            "--tolerance {}: must be in (0, 1) (a residual relative to the strand length)",
            args.tolerance
        );
    }
    let mut files = Files::new();
    files
        .read("input", Some(&args.file))
        .write("output", args.output.as_deref(), Output::Json)
        .sim(&args.sim)
        .check()?;
    let mut groom = load_groom(&args.file, args.sim.read, verbosity)?;
    let ctx = sim_context(&args.sim, &mut groom, &mut files)?;
    if groom.rest_points.is_none() && verbosity.normal() {
        errln!(
            "warning: {} has no rest points: verifying the groom itself as rest shape",
            args.file.display()
        );
    }
    let settings = preload_optimizer::VerifySettings {
        tolerance: args.tolerance,
        start: if args.from_rest {
            preload_optimizer::VerifyStart::Rest
        } else {
            preload_optimizer::VerifyStart::Groom
        },
        hold_map: args.hold_map,
    };
    let checked = crate::commands::merge::select(&groom, args.strands)?;
    let mut report = ctx
        .verify(&checked, &settings)
        .with_context(|| format!("{}: verify failed", args.file.display()))?;
    if let (Some(range), Some(output)) = (args.strands, &args.output) {
        report.offset_strands(range.start);
        let mut shard = new_shard(
            crate::commands::merge::ShardKind::Verify,
            &args.file,
            &args.sim,
            &ctx,
            range,
            &groom,
        )?;
        shard.verify = Some(crate::commands::merge::VerifyOptions {
            tolerance: args.tolerance,
            from_rest: args.from_rest,
            hold_map: args.hold_map,
        });
        shard.verify_report = Some(report.clone());
        let bytes = shard.encode()?;
        write_with_report(
            &bytes,
            output,
            args.sim.report.as_deref().map(|p| (p, &report)),
        )?;
    } else if let Some(path) = &args.sim.report {
        write_json_atomic(&report, path)?;
    }
    print_verify_summary(
        &format!("verify  {}", args.file.display()),
        &report,
        verbosity,
    );
    Ok(Outcome::from_ok(report.passed))
}

/// Print `title` and the summary of a verify `report` (every strand with `-v`, else the ten
/// most notable), unless quiet.
pub(crate) fn print_verify_summary(
    title: &str,
    report: &preload_optimizer::VerifyReport,
    verbosity: Verbosity,
) {
    if verbosity.normal() {
        outln!("{title}");
        let rows = if verbosity.verbose() { usize::MAX } else { 10 };
        out!("{}", preload_optimizer::format_verify_summary(report, rows));
    }
}
