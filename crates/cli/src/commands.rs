//! The subcommands.

use crate::SimArgs;
use crate::files::{Files, Output, check_f32_output};
use crate::output::{
    Outcome, Progress, Verbosity, errln, fmt_num, out, outln, write_json_atomic, write_with_report,
};
use anyhow::{Context, Result, bail};
use preload_groom::Groom;
use preload_pipeline::{BackendKind, Config, PreloadOverrides, SimContext, max_residual};
use preload_settle::Pins;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How every command reads its grooms.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct ReadArgs {
    /// Drop degenerate strands (shorter than the reader's threshold) instead of failing.
    #[arg(long)]
    pub drop_degenerate: bool,
}

/// Read a groom, applying the degenerate-strand policy (and saying what it dropped).
pub(crate) fn load_groom(path: &Path, read: ReadArgs, verbosity: Verbosity) -> Result<Groom> {
    let options = preload_groom::ReadOptions {
        drop_degenerate: read.drop_degenerate,
        ..Default::default()
    };
    let (groom, read) = preload_groom::read_with(path, &options)?;
    let dropped = read.dropped_strands();
    if !dropped.is_empty() && verbosity.normal() {
        errln!(
            "{}: dropped {} degenerate strand(s): {:?}",
            path.display(),
            dropped.len(),
            dropped
        );
    }
    if !read.not_read.is_empty() && verbosity.normal() {
        const SHOWN: usize = 8;
        let more = read.not_read.len().saturating_sub(SHOWN);
        errln!(
            "warning: {}: not read, so not in any output: {}{}",
            path.display(),
            read.not_read[..read.not_read.len().min(SHOWN)].join("; "),
            if more > 0 {
                format!("; and {more} more")
            } else {
                String::new()
            }
        );
    }
    Ok(groom)
}

/// Warn about what the output format cannot store.
fn warn_unstorable(groom: &Groom, output: &Path, verbosity: Verbosity) {
    if let Ok(format) = preload_groom::Format::from_path(output)
        && verbosity.normal()
    {
        for lost in preload_groom::unstorable_data(format, groom) {
            errln!("warning: {} cannot store {lost}", output.display());
        }
    }
}

/// `preload info`: as the diagnostic command it describes a file with degenerate strands too
/// (reading with the drop policy) and counts them, where every other command refuses the file
/// unless `--drop-degenerate` is given.
pub fn info(file: &Path, json: bool, read: ReadArgs) -> Result<Outcome> {
    let options = preload_groom::ReadOptions {
        drop_degenerate: true,
        ..Default::default()
    };
    let (groom, report) = preload_groom::read_with(file, &options)?;
    let summary = groom.summary();
    let degenerate = report.dropped.len();
    if json {
        let mut value = serde_json::to_value(&summary)?;
        if let Some(object) = value.as_object_mut() {
            object.insert("degenerate_strands".into(), degenerate.into());
            object.insert("not_read".into(), report.not_read.clone().into());
        }
        outln!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        outln!("{}", file.display());
        out!("{summary}");
        for note in &report.not_read {
            outln!("not read           {note}");
        }
        if degenerate > 0 {
            let first = &report.dropped[0];
            outln!(
                "degenerate strands {degenerate} (not counted above; e.g. strand {}: {}){}",
                first.strand,
                first.reason,
                if read.drop_degenerate {
                    ""
                } else {
                    "; other commands need --drop-degenerate"
                }
            );
        }
    }
    Ok(Outcome::Success)
}

/// `preload convert`.
pub fn convert(
    input: &Path,
    output: &Path,
    read: ReadArgs,
    verbosity: Verbosity,
) -> Result<Outcome> {
    Files::new()
        .read("input", Some(input))
        .write(
            "output",
            Some(output),
            Output::Groom {
                holds_preload: false,
            },
        )
        .check()?;
    let groom = load_groom(input, read, verbosity)?;
    warn_unstorable(&groom, output, verbosity);
    preload_groom::write(&groom, output)?;
    if verbosity.normal() {
        errln!(
            "wrote {} ({} strands, {} vertices)",
            output.display(),
            groom.strand_count(),
            groom.vertex_count()
        );
    }
    Ok(Outcome::Success)
}

/// Arguments of `preload generate`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// Style: straight, wavy, curly (on a scalp sphere), draped (long hair lying on the scalp
    /// sphere and hanging down), cantilever (+X), column (+Y).
    #[arg(long)]
    pub style: preload_groom::Style,
    /// Number of strands (default 100; cantilever and column always have one).
    #[arg(long)]
    pub strands: Option<usize>,
    /// Points per strand.
    #[arg(long)]
    pub points: usize,
    /// Strand length, in the groom's units (metres unless --units-per-meter says otherwise).
    #[arg(long)]
    pub length: f64,
    /// Units of the written groom per metre (100: centimetres, 1000: millimetres). The length
    /// is read in these units, positions and widths are written in them, and the file records
    /// them (where its format can: `.usda` `metersPerUnit`, `.json` `units_per_meter`).
    #[arg(long, default_value_t = 1.0, value_name = "U")]
    pub units_per_meter: f64,
    /// Random seed (deterministic output).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output file.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// `preload generate`.
pub fn generate(args: &GenerateArgs, verbosity: Verbosity) -> Result<Outcome> {
    let units = args.units_per_meter;
    if !(units.is_finite() && units > 0.0) {
        bail!("--units-per-meter must be finite and positive, got {units}");
    }
    Files::new()
        .write(
            "output",
            Some(&args.output),
            Output::Groom {
                holds_preload: false,
            },
        )
        .check()?;
    let defaults = preload_groom::GenerateParams::for_style(args.style);
    let params = preload_groom::GenerateParams {
        strands: args.strands.unwrap_or(defaults.strands),
        points: args.points,
        // The generator works in metres (its scalp, waves and widths are physical sizes).
        length: args.length / units,
        seed: args.seed,
        ..defaults
    };
    let mut groom = preload_groom::generate(&params)?;
    if units != 1.0 {
        let scale = |x: &mut f64| *x *= units;
        groom.points.iter_mut().flatten().for_each(scale);
        groom.widths.iter_mut().flatten().for_each(scale);
        groom.units_per_meter = units;
        // The generator works in metres: units far from 1 can push its metres out of f64.
        if let Err(e) = groom.validate() {
            bail!(
                "--length {} with --units-per-meter {units:e} is {:e} m, which the generator cannot \
                 build in f64 ({e})",
                args.length,
                args.length / units
            );
        }
    }
    preload_groom::write(&groom, &args.output)?;
    if verbosity.normal() {
        errln!(
            "wrote {} ({} strands, {} vertices)",
            args.output.display(),
            groom.strand_count(),
            groom.vertex_count()
        );
    }
    Ok(Outcome::Success)
}

/// `preload config`.
pub fn print_config(config: Option<&Path>, overrides: &[String], expert: bool) -> Result<Outcome> {
    let config = Config::load(config, overrides)?;
    if expert {
        out!("{}", config.to_toml());
    } else {
        out!("{}", config.to_toml_user_tier());
    }
    Ok(Outcome::Success)
}

/// The effective configuration of a simulating command: file, `--set`, then `--settle-cmd`
/// (the external backend's server, selecting it), `--backend`, and colliders (selecting `qp`).
pub(crate) fn sim_config(sim: &SimArgs) -> Result<Config> {
    let mut config = Config::load(sim.config.as_deref(), &sim.overrides)?;
    if let Some(command) = &sim.settle_cmd {
        config.settle.command.clone_from(command);
        if let Some(backend) = sim.backend.filter(|b| *b != BackendKind::External) {
            bail!(
                "--settle-cmd is the external backend's server, but --backend is {}",
                backend.label()
            );
        }
    }
    if let Some(backend) = sim.backend {
        config.settle.backend = backend;
    } else if sim.settle_cmd.is_some() {
        config.settle.backend = BackendKind::External;
    } else if sim.colliders.is_some() {
        config.settle.backend = BackendKind::Qp;
    }
    config.validate()?;
    Ok(config)
}

/// The effective config (file, `--set`, then `--backend`; colliders select `qp` by default)
/// and the simulation context for `groom` (whose units the config may override). The meshes the
/// collider scene read join the command's `files` and are checked with them before any work.
pub fn sim_context(sim: &SimArgs, groom: &mut Groom, files: &mut Files) -> Result<SimContext> {
    let config = sim_config(sim)?;
    let ctx = SimContext::new(config, sim.colliders.as_deref(), groom)
        .with_context(|| files.input_name())?;
    files.add_collider_meshes(&ctx.collider_meshes)?;
    for warning in &ctx.warnings {
        errln!("warning: {warning}");
    }
    Ok(ctx)
}

/// A shard of `kind` for strands `range` of `groom` (read from `input` with `sim`'s policy),
/// computed in `ctx`; the caller sets its result.
fn new_shard(
    kind: crate::shard::ShardKind,
    input: &Path,
    sim: &SimArgs,
    ctx: &SimContext,
    range: crate::shard::StrandRange,
    groom: &Groom,
) -> Result<crate::shard::Shard> {
    let source = preload_pipeline::shard::ShardSource {
        input,
        drop_degenerate: sim.read.drop_degenerate,
        colliders: sim.colliders.as_deref(),
        meshes: &ctx.collider_meshes,
    };
    Ok(crate::shard::Shard::new(
        kind,
        &source,
        &ctx.config,
        range,
        groom.strand_count(),
    )?)
}

/// Per-strand line of a settle report.
#[derive(Debug, serde::Serialize)]
struct SettleStrandLine {
    strand: usize,
    #[serde(flatten)]
    report: preload_settle::StrandReport,
}

/// JSON report of `preload settle`.
#[derive(Debug, serde::Serialize)]
struct SettleReport<'a> {
    command: &'static str,
    input: String,
    backend: String,
    config: &'a Config,
    totals: preload_settle::SettleTotals,
    wall_seconds: f64,
    strands: Vec<SettleStrandLine>,
}

/// `preload settle`.
pub fn settle(input: &Path, output: &Path, sim: &SimArgs, verbosity: Verbosity) -> Result<Outcome> {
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
    pub strands: Option<crate::shard::StrandRange>,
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

/// Run `preload` with a progress display of a preload of `strands` strands with `settings`.
pub(crate) fn with_progress<T>(
    settings: &preload_optimizer::PreloadSettings,
    strands: usize,
    verbosity: Verbosity,
    preload: impl FnOnce(&(dyn Fn(&preload_optimizer::Progress) + Sync)) -> T,
) -> T {
    let steps = match settings.method {
        preload_optimizer::Method::Paper => settings.steps as u64,
        preload_optimizer::Method::Fast => 1,
    };
    let progress = Progress::new(settings.method.label(), steps * strands as u64, verbosity);
    let out = preload(&|p: &preload_optimizer::Progress| {
        let pos = (p.step.saturating_sub(1) * p.strands + p.strands_done) as u64;
        let message = format!(
            "step {}/{} strands {}/{} ({} settles)",
            p.step, p.steps, p.strands_done, p.strands, p.settles
        );
        progress.update(pos, (p.steps * p.strands) as u64, &message);
    });
    progress.finish();
    out
}

/// The preload settings: config, then `--method` and (for `run`) `--steps`, `--step-size`,
/// `--tolerance`.
pub(crate) fn preload_settings(
    config: &Config,
    method: Option<&str>,
    args: Option<&RunArgs>,
) -> Result<preload_optimizer::PreloadSettings> {
    let overrides = PreloadOverrides {
        // clap accepts only `paper` and `fast`, which `Method` parses.
        method: method.map(str::parse).transpose()?,
        steps: args.and_then(|a| a.steps),
        step_size: args.and_then(|a| a.step_size),
        tolerance: args.and_then(|a| a.tolerance),
    };
    Ok(config.preload_settings(&overrides)?)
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
    let goal = crate::shard::select(&groom, args.strands)?;
    let mut result = with_progress(&settings, goal.strand_count(), verbosity, |progress| {
        ctx.preload(&goal, &settings, args.preload.map.as_deref(), progress)
    })
    .with_context(|| format!("{}: preload failed", args.input.display()))?;
    let bytes = if let Some(range) = args.strands {
        result.offset_strands(range.start);
        let mut shard = new_shard(
            crate::shard::ShardKind::Run,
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
    pub strands: Option<crate::shard::StrandRange>,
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
    let checked = crate::shard::select(&groom, args.strands)?;
    let mut report = ctx
        .verify(&checked, &settings)
        .with_context(|| format!("{}: verify failed", args.file.display()))?;
    if let (Some(range), Some(output)) = (args.strands, &args.output) {
        report.offset_strands(range.start);
        let mut shard = new_shard(
            crate::shard::ShardKind::Verify,
            &args.file,
            &args.sim,
            &ctx,
            range,
            &groom,
        )?;
        shard.verify = Some(crate::shard::VerifyOptions {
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
    if verbosity.normal() {
        outln!("verify  {}", args.file.display());
        out!(
            "{}",
            preload_optimizer::format_verify_summary(
                &report,
                if verbosity.verbose() { usize::MAX } else { 10 }
            )
        );
    }
    Ok(Outcome::from_ok(report.passed))
}

/// How `preload render` colours strands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ColourBy {
    /// One colour.
    Uniform,
    /// Per-vertex distance to `--reference`, relative to strand length.
    Residual,
    /// Pinned vertices in red.
    Pinned,
}

/// The image of `preload render` and `preload figure`.
#[derive(Debug, clap::Args)]
pub struct ImageArgs {
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Camera.
    #[arg(long, default_value = "front")]
    pub view: preload_render::View,
    /// Whole image size, WxH pixels (default 600 per panel by 720: 1800x720 for `figure`).
    #[arg(long)]
    pub size: Option<String>,
}

impl ImageArgs {
    /// The whole image size for `panels` panels in one row (`--size`, else the default),
    /// checked that the panels fit, so that a bad size is refused before any work.
    pub(crate) fn checked_size(&self, panels: usize) -> Result<(u32, u32)> {
        let (w, h) = match self.size.as_deref() {
            Some(s) => preload_render::parse_size(s)?,
            None => preload_render::default_size(panels),
        };
        preload_render::Layout::new(w, h, panels)?;
        Ok((w, h))
    }
}

/// Arguments of `preload render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// Grooms to draw, one panel each.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub image: ImageArgs,
    /// Colouring.
    #[arg(long, value_enum, default_value_t = ColourBy::Uniform)]
    pub colour: ColourBy,
    /// Goal groom the residual colouring measures against (same strands and vertices).
    #[arg(long, value_name = "FILE")]
    pub reference: Option<PathBuf>,
    /// Colour by this per-vertex primvar, in [0, 1] (the artist map, or `preload:compensation`
    /// of a preloaded file: how much gravity each vertex compensates); instead of `--colour`.
    #[arg(long, value_name = "NAME")]
    pub map: Option<String>,
    /// Collider scene to draw (TOML, groom units).
    #[arg(long, value_name = "FILE")]
    pub colliders: Option<PathBuf>,
    #[command(flatten)]
    pub read: ReadArgs,
}

/// Draw `panels` as `image` says (size by panel count unless given), with the collider scene
/// file `colliders` behind the strands. Returns the image size.
fn draw(
    panels: Vec<preload_render::Panel<'_>>,
    (w, h): (u32, u32),
    image: &ImageArgs,
    colliders: Option<&preload_qp::Scene>,
) -> Result<(Vec<u8>, u32, u32)> {
    let mut figure = preload_render::Figure::new(panels, w, h);
    figure.view = image.view;
    if let Some(scene) = colliders {
        figure.colliders = preload_pipeline::collider_shapes(scene);
    }
    Ok((preload_render::render_png(&figure)?, w, h))
}

/// The collider scene at `path`, its meshes registered with the command's `files` (and
/// checked against its outputs) before anything is drawn.
fn load_scene(path: Option<&Path>, files: &mut Files) -> Result<Option<preload_qp::Scene>> {
    let Some(path) = path else {
        return Ok(None);
    };
    let scene = preload_qp::Scene::load(path)?;
    files.add_collider_meshes(&scene.mesh_files)?;
    Ok(Some(scene))
}

/// `preload render`.
pub fn render(args: &RenderArgs, verbosity: Verbosity) -> Result<Outcome> {
    let mut files = Files::new();
    for file in &args.files {
        files.read("input", Some(file));
    }
    files
        .read("reference", args.reference.as_deref())
        .read("collider scene", args.colliders.as_deref())
        .write("image", Some(&args.image.output), Output::Image)
        .check()?;
    let size = args.image.checked_size(args.files.len())?;
    let scene = load_scene(args.colliders.as_deref(), &mut files)?;
    let grooms: Vec<Groom> = args
        .files
        .iter()
        .map(|f| load_groom(f, args.read, verbosity))
        .collect::<Result<_>>()?;
    let reference = match (&args.reference, args.colour) {
        (Some(path), _) => Some(load_groom(path, args.read, verbosity)?),
        (None, ColourBy::Residual) => bail!("--colour residual needs --reference GOAL"),
        (None, _) => None,
    };
    if args.map.is_some() && args.colour != ColourBy::Uniform {
        bail!("--map colours by the map: it cannot be combined with --colour");
    }
    let mut panels = Vec::new();
    let mut scale = 0.0f64;
    let mut all_residuals = Vec::new();
    for (groom, file) in grooms.iter().zip(&args.files) {
        let r = match &reference {
            Some(reference) => Some(
                preload_pipeline::residuals(groom, reference)
                    .with_context(|| format!("{}", file.display()))?,
            ),
            None => None,
        };
        if let Some(r) = &r {
            scale = scale.max(max_residual(r));
        }
        all_residuals.push(r);
    }
    for ((groom, file), r) in grooms.iter().zip(&args.files).zip(all_residuals) {
        let mut panel = preload_render::Panel::new(file_name(file), groom);
        if let Some(r) = r {
            panel = panel.with_caption(format!("max residual {} L", fmt_num(max_residual(&r))));
            if args.colour == ColourBy::Residual {
                panel = panel.with_colouring(preload_render::Colouring::ByResidual {
                    values: r,
                    scale_max: Some(scale),
                });
            }
        }
        if let Some(name) = &args.map {
            // A preload that compensated everything writes no compensation primvar: all 1.
            let all_compensated;
            let values = if name == preload_optimizer::COMPENSATION_PRIMVAR
                && !groom.primvars.contains_key(name)
            {
                all_compensated = vec![1.0; groom.vertex_count()];
                &all_compensated[..]
            } else {
                preload_pipeline::primvar(groom, name)
                    .with_context(|| file.display().to_string())?
            };
            let (lo, hi) = values
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                });
            for (s, range) in groom.strand_ranges().into_iter().enumerate() {
                let start = range.start;
                if let Some(i) = range.clone().find(|&i| !(0.0..=1.0).contains(&values[i])) {
                    bail!(
                        "{}: --map {name}: strand {s}, vertex {}: {} is not in [0, 1]",
                        file.display(),
                        i - start,
                        values[i]
                    );
                }
            }
            panel = panel
                .with_colouring(preload_render::Colouring::ByResidual {
                    values: values.to_vec(),
                    scale_max: Some(1.0),
                })
                .with_caption(format!("{name}: {} to {}", fmt_num(lo), fmt_num(hi)));
        }
        if args.colour == ColourBy::Pinned {
            let pinned = groom
                .pinned
                .as_ref()
                .map(|p| p.iter().filter(|&&b| b).count())
                .unwrap_or(0);
            panel = panel
                .with_colouring(preload_render::Colouring::ByPinned)
                .with_caption(format!("{pinned} pinned vertices"));
        }
        panels.push(panel);
    }
    let count = panels.len();
    let (png, w, h) = draw(panels, size, &args.image, scene.as_ref())?;
    crate::output::write_bytes_atomic(&png, &args.image.output)?;
    if verbosity.normal() {
        outln!(
            "render  {count} panel(s)  ->  {} ({w}x{h}, {} view)",
            args.image.output.display(),
            args.image.view.name()
        );
    }
    Ok(Outcome::Success)
}

/// The file name of `path` (empty when it has none), as a panel title.
fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default()
}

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
        return crate::simulate::figure_motion(args, motion, verbosity);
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
