//! `preload merge`: the shards of a farm job (see [`preload_pipeline::shard`]) joined into the
//! result `run` or `verify` would have written for the whole groom.

use crate::files::{Files, Output};
use crate::output::{Outcome, Verbosity};
use crate::output::{fmt_num, write_json_atomic};
use anyhow::{Context, Result, bail};
pub use preload_pipeline::shard::{
    FileDigest, Shard, ShardKind, StrandRange, VerifyOptions, select,
};
use std::path::{Path, PathBuf};

/// Arguments of `preload merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shards, in any order (from `run --strands` or `verify --strands`).
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    /// The merged result: for `run` shards a groom (`.usdc`, `.usda`, `.usd`, `.usdz` or
    /// `.json`, as `run` writes it), for `verify` shards the verify report (`.json`).
    #[arg(short, long)]
    pub output: PathBuf,
    /// The input groom, where it is not at the path the shards recorded (a farm that moved
    /// it); its bytes must be the ones the shards read.
    #[arg(long, value_name = "FILE")]
    pub input: Option<PathBuf>,
    /// `run` shards: also write the merged preload report (JSON) here.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
}

/// `preload merge`.
pub fn merge(args: &MergeArgs, verbosity: Verbosity) -> Result<Outcome> {
    let mut shards = Vec::with_capacity(args.parts.len());
    for path in &args.parts {
        shards.push((path.clone(), Shard::read(path)?));
    }
    shards.sort_by_key(|(_, s)| s.strands.start);
    let (first_path, first) = &shards[0];
    for (path, shard) in &shards[1..] {
        if let Some(what) = first.agrees_with(shard) {
            bail!(
                "{} and {} differ in their {what}: they are not parts of one result",
                first_path.display(),
                path.display()
            );
        }
    }
    // Cover 0..total exactly once.
    let mut next = 0;
    let mut previous: Option<&Path> = None;
    for (path, shard) in &shards {
        let r = shard.strands;
        if r.start < next {
            bail!(
                "{} (strands {r}) overlaps {} (up to strand {next})",
                path.display(),
                previous.map_or_else(String::new, |p| p.display().to_string())
            );
        }
        if r.start > next {
            bail!("no part covers strands {next}..{}", r.start);
        }
        next = r.end;
        previous = Some(path);
    }
    if next != first.total_strands {
        bail!(
            "no part covers strands {next}..{} (the groom has {} strands)",
            first.total_strands,
            first.total_strands
        );
    }
    match first.kind {
        ShardKind::Run => merge_runs(args, shards, verbosity),
        ShardKind::Verify => merge_verifies(args, shards, verbosity),
    }
}

/// The registry of a merge's parts (every output is checked against them).
fn merge_files(shards: &[(PathBuf, Shard)]) -> Files {
    let mut files = Files::new();
    for (path, _) in shards {
        files.read("part", Some(path));
    }
    files
}

/// Join `run` shards into the groom `run` would have written.
fn merge_runs(
    args: &MergeArgs,
    shards: Vec<(PathBuf, Shard)>,
    verbosity: Verbosity,
) -> Result<Outcome> {
    let first = shards[0].1.clone();
    let input = args
        .input
        .clone()
        .unwrap_or_else(|| PathBuf::from(&first.input.path));
    let mut files = merge_files(&shards);
    files
        .read("input", Some(&input))
        .write(
            "output",
            Some(&args.output),
            Output::Groom {
                holds_preload: true,
            },
        )
        .write("report", args.report.as_deref(), Output::Report)
        .check()?;
    let found = FileDigest::of(&input).with_context(|| {
        if args.input.is_some() {
            "the input groom cannot be read".to_string()
        } else {
            "the groom the shards recorded cannot be read: give it with --input".to_string()
        }
    })?;
    if found.digest != first.input.digest {
        bail!(
            "{}: its bytes are not those of the groom the shards read (recorded as {}); give \
             the original with --input",
            input.display(),
            first.input.path
        );
    }
    let options = preload_groom::ReadOptions {
        drop_degenerate: first.drop_degenerate,
        ..Default::default()
    };
    let (mut groom, _) = preload_groom::read_with(&input, &options)?;
    crate::files::check_f32_output(&groom, "output", &args.output)?;
    first.config.apply_units(&mut groom);
    let parts = shards
        .into_iter()
        .map(|(path, s)| {
            (
                path.display().to_string(),
                s.preload.expect("checked on reading"),
            )
        })
        .collect();
    let result = preload_optimizer::join_preload_results(parts)?;
    if result.rest_points.len() != groom.vertex_count() {
        bail!(
            "the shards hold {} vertices, the groom {}",
            result.rest_points.len(),
            groom.vertex_count()
        );
    }
    let names = first.config.output.usd_names();
    let bytes = preload_groom::encode_for_path(&result.to_groom(&groom), &args.output, &names)?;
    let report = crate::commands::RunReport {
        command: "merge",
        input: input.display().to_string(),
        output: args.output.display().to_string(),
        map: first.map.as_deref(),
        config: &first.config,
        preload: &result.report,
    };
    crate::output::write_with_report(
        &bytes,
        &args.output,
        args.report.as_deref().map(|p| (p, &report)),
    )?;
    let title = format!(
        "merge  {} parts  ->  {}",
        args.parts.len(),
        args.output.display()
    );
    crate::commands::print_preload_summary(&title, &result, verbosity);
    Ok(Outcome::from_ok(!result.any_failed()))
}

/// Join `verify` shards into the report `verify` would have written.
fn merge_verifies(
    args: &MergeArgs,
    shards: Vec<(PathBuf, Shard)>,
    verbosity: Verbosity,
) -> Result<Outcome> {
    if let Some(report) = &args.report {
        bail!(
            "{}: --report is for `run` shards; the merged verify report is the output ({})",
            report.display(),
            args.output.display()
        );
    }
    merge_files(&shards)
        .write("output", Some(&args.output), Output::Json)
        .check()?;
    let parts = shards
        .into_iter()
        .map(|(path, s)| {
            (
                path.display().to_string(),
                s.verify_report.expect("checked on reading"),
            )
        })
        .collect();
    let report = preload_optimizer::join_verify_reports(parts)?;
    write_json_atomic(&report, &args.output)?;
    let title = format!(
        "merge  {} verify parts  ->  {} (max residual {} L)",
        args.parts.len(),
        args.output.display(),
        fmt_num(report.max_residual)
    );
    crate::commands::print_verify_summary(&title, &report, verbosity);
    Ok(Outcome::from_ok(report.passed))
}
