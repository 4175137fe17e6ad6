//! The subcommands.

use crate::SimArgs;
use crate::config::{BackendKind, Config};
use crate::output::{Outcome, Progress, Verbosity, fmt_num, write_json_atomic};
use anyhow::{Context, Result, bail};
use preload_groom::Groom;
use preload_settle::{Load, Pins, Settle};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Read a groom, applying the degenerate-strand policy.
fn load_groom(path: &Path, drop_degenerate: bool, verbosity: Verbosity) -> Result<Groom> {
    let options = preload_groom::ReadOptions {
        drop_degenerate,
        ..Default::default()
    };
    let (groom, read) = preload_groom::read_with(path, &options)?;
    let dropped = read.dropped_strands();
    if !dropped.is_empty() && verbosity.normal() {
        eprintln!(
            "{}: dropped {} degenerate strand(s): {:?}",
            path.display(),
            dropped.len(),
            dropped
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
            eprintln!("warning: {} cannot store {lost}", output.display());
        }
    }
}

/// `preload info`.
pub fn info(file: &Path, json: bool, drop_degenerate: bool) -> Result<Outcome> {
    let groom = load_groom(file, drop_degenerate, Verbosity::Normal)?;
    let summary = groom.summary();
    if json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("{}", file.display());
        print!("{summary}");
    }
    Ok(Outcome::Success)
}

/// `preload convert`.
pub fn convert(
    input: &Path,
    output: &Path,
    drop_degenerate: bool,
    verbosity: Verbosity,
) -> Result<Outcome> {
    let groom = load_groom(input, drop_degenerate, verbosity)?;
    warn_unstorable(&groom, output, verbosity);
    preload_groom::write(&groom, output)?;
    if verbosity.normal() {
        eprintln!(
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
    /// Style: straight, wavy, curly (on a scalp sphere), cantilever (+X), column (+Y).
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
    }
    preload_groom::write(&groom, &args.output)?;
    if verbosity.normal() {
        eprintln!(
            "wrote {} ({} strands, {} vertices)",
            args.output.display(),
            groom.strand_count(),
            groom.vertex_count()
        );
    }
    Ok(Outcome::Success)
}

/// `preload config`.
pub fn print_config(config: Option<&Path>, overrides: &[String]) -> Result<Outcome> {
    let config = Config::load(config, overrides)?;
    print!("{}", config.to_toml());
    Ok(Outcome::Success)
}

/// What every simulating command needs: the effective config, the backend and the full load.
pub struct SimContext {
    /// Effective configuration.
    pub config: Config,
    /// The closed box.
    pub backend: Box<dyn Settle + Send + Sync>,
    /// Full gravity.
    pub load: Load,
}

/// Build the backend for `groom` (whose units may be overridden by the config).
pub fn sim_context(sim: &SimArgs, groom: &mut Groom) -> Result<SimContext> {
    let mut config = Config::load(sim.config.as_deref(), &sim.overrides)?;
    if let Some(backend) = sim.backend {
        config.settle.backend = backend;
    } else if sim.colliders.is_some() {
        config.settle.backend = BackendKind::Qp;
    }
    if let Some(u) = config.scene.units_per_meter {
        groom.units_per_meter = u;
    }
    let material = config.material.material();
    let kind = config.material.model;
    let backend: Box<dyn Settle + Send + Sync> = match config.settle.backend {
        BackendKind::Newton => {
            if let Some(c) = &sim.colliders {
                bail!(
                    "{}: colliders need the qp backend (--backend qp)",
                    c.display()
                );
            }
            let settings = preload_sim::NewtonSettings {
                tolerance: config.settle.tolerance,
                max_iterations: config.settle.max_iterations,
                ..Default::default()
            };
            settings.validate().map_err(anyhow::Error::msg)?;
            preload_sim::settle_backend(kind, material, settings)
        }
        BackendKind::Qp => {
            let scene = match &sim.colliders {
                Some(path) => preload_qp::Scene::load(path)?,
                None => preload_qp::Scene::default(),
            };
            let settings = preload_qp::QpSettings {
                residual_tolerance: config.settle.tolerance,
                max_iterations: config.settle.max_iterations,
                ..Default::default()
            };
            settings.validate().map_err(anyhow::Error::msg)?;
            preload_qp::qp_backend(kind, material, settings, scene)
        }
    };
    let load = Load {
        gravity: config.gravity(groom.up_axis.vector()),
        factor: 1.0,
    };
    Ok(SimContext {
        config,
        backend,
        load,
    })
}

/// The groom the backend sees: widths dropped unless the config says they are fibre diameters.
fn physical_view(groom: &Groom, config: &Config) -> Groom {
    let mut g = groom.clone();
    if !config.material.use_widths {
        g.widths = None;
    }
    g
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
    let mut groom = load_groom(input, sim.drop_degenerate, verbosity)?;
    let ctx = sim_context(sim, &mut groom)?;
    let pins = Pins::from_groom_flags(&groom);
    let started = Instant::now();
    let settled = ctx
        .backend
        .settle(&physical_view(&groom, &ctx.config), &ctx.load, &pins, None)
        .with_context(|| format!("{}: cannot settle", input.display()))?;
    let wall = started.elapsed().as_secs_f64();
    let mut out = groom.clone();
    out.rest_points = Some(groom.rest_or_points().to_vec());
    out.points = settled.positions();
    preload_groom::write(&out, output)?;
    let totals = settled.totals();
    if let Some(path) = &sim.report {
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
        write_json_atomic(&report, path)?;
    }
    let failed: Vec<(usize, &'static str)> = settled
        .strands
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.report.status.is_converged())
        .map(|(i, s)| (i, s.report.status.label()))
        .collect();
    if verbosity.normal() {
        println!("settle  {}  ->  {}", input.display(), output.display());
        println!("  backend            {}", ctx.backend.name());
        println!(
            "  strands            {} ({} converged)",
            totals.strands, totals.converged
        );
        println!(
            "  solver iterations  {} ({} per strand)",
            totals.solver_iterations,
            fmt_num(totals.solver_iterations as f64 / totals.strands.max(1) as f64)
        );
        println!("  factorisations     {}", totals.factorizations);
        println!("  saddle escapes     {}", totals.saddle_escapes);
        println!("  max force residual {}", fmt_num(totals.max_residual));
        println!("  wall time          {} s", fmt_num(wall));
    }
    for (i, label) in failed
        .iter()
        .take(if verbosity.verbose() { usize::MAX } else { 10 })
    {
        eprintln!("strand {i}: {label}");
    }
    if failed.len() > 10 && !verbosity.verbose() {
        eprintln!(
            "... and {} more strands not converged (-v lists all)",
            failed.len() - 10
        );
    }
    Ok(Outcome::from_ok(failed.is_empty()))
}

/// Arguments of `preload run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The groom (the goal shape).
    pub input: PathBuf,
    /// Output groom: points untouched, rest points and fail-safe pins added.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Method (overrides `preload.method`): `paper` (Algorithm 1) or `fast` (accelerated).
    #[arg(long, value_parser = ["paper", "fast"])]
    pub method: Option<String>,
    /// Per-vertex primvar in [0, 1], non-decreasing root to tip: how much gravity each vertex
    /// compensates.
    #[arg(long, value_name = "NAME")]
    pub map: Option<String>,
    /// Gravity ramp steps n (overrides `preload.steps`).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Step size α (overrides `preload.step_size`).
    #[arg(long)]
    pub step_size: Option<f64>,
    /// Residual threshold h relative to strand length (overrides `preload.tolerance`).
    #[arg(long)]
    pub tolerance: Option<f64>,
    #[command(flatten)]
    pub sim: SimArgs,
}

/// JSON report of `preload run`.
#[derive(Debug, serde::Serialize)]
struct RunReport<'a> {
    command: &'static str,
    input: String,
    output: String,
    map: Option<&'a str>,
    config: &'a Config,
    #[serde(flatten)]
    preload: &'a preload_optimizer::PreloadReport,
}

/// Compute the preload of `groom` with the context's settings; returns the result.
fn run_preload(
    groom: &Groom,
    ctx: &SimContext,
    settings: &preload_optimizer::PreloadSettings,
    map: Option<&str>,
    verbosity: Verbosity,
) -> Result<preload_optimizer::PreloadResult> {
    let map_values = match map {
        Some(name) => Some(groom.primvars.get(name).map(Vec::as_slice).ok_or_else(|| {
            let known: Vec<&str> = groom.primvars.keys().map(String::as_str).collect();
            anyhow::anyhow!(
                "--map {name}: no such primvar (the groom has: {})",
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            )
        })?),
        None => None,
    };
    let physical = physical_view(groom, &ctx.config);
    let strands = groom.strand_count() as u64;
    let steps = match settings.method {
        preload_optimizer::Method::Paper => settings.steps as u64,
        preload_optimizer::Method::Fast => 1,
    };
    let progress = Progress::new(settings.method.label(), steps * strands, verbosity);
    let result = preload_optimizer::preload(
        &physical,
        ctx.backend.as_ref(),
        ctx.load,
        settings,
        map_values,
        &|p: &preload_optimizer::Progress| {
            let pos = (p.step.saturating_sub(1) * p.strands + p.strands_done) as u64;
            let message = format!(
                "step {}/{} strands {}/{}",
                p.step, p.steps, p.strands_done, p.strands
            );
            progress.update(pos, (p.steps * p.strands) as u64, &message);
        },
    );
    progress.finish();
    Ok(result?)
}

/// The preload settings: config, then command-line overrides.
fn preload_settings(config: &Config, args: &RunArgs) -> Result<preload_optimizer::PreloadSettings> {
    let mut settings = config.preload.clone();
    if let Some(m) = &args.method {
        settings.method = if m == "fast" {
            preload_optimizer::Method::Fast
        } else {
            preload_optimizer::Method::Paper
        };
    }
    if let Some(n) = args.steps {
        settings.steps = n;
    }
    if let Some(a) = args.step_size {
        settings.step_size = a;
    }
    if let Some(h) = args.tolerance {
        settings.tolerance = h;
    }
    settings.validate()?;
    Ok(settings)
}

/// `preload run`.
pub fn run(args: &RunArgs, verbosity: Verbosity) -> Result<Outcome> {
    let mut groom = load_groom(&args.input, args.sim.drop_degenerate, verbosity)?;
    let ctx = sim_context(&args.sim, &mut groom)?;
    let settings = preload_settings(&ctx.config, args)?;
    let result = run_preload(&groom, &ctx, &settings, args.map.as_deref(), verbosity)
        .with_context(|| format!("{}: preload failed", args.input.display()))?;
    let out = result.to_groom(&groom);
    preload_groom::write(&out, &args.output)?;
    if let Some(path) = &args.sim.report {
        let report = RunReport {
            command: "run",
            input: args.input.display().to_string(),
            output: args.output.display().to_string(),
            map: args.map.as_deref(),
            config: &ctx.config,
            preload: &result.report,
        };
        write_json_atomic(&report, path)?;
    }
    if verbosity.normal() {
        println!(
            "run  {}  ->  {}",
            args.input.display(),
            args.output.display()
        );
        print!(
            "{}",
            preload_optimizer::format_summary(
                &result.report,
                if verbosity.verbose() { usize::MAX } else { 10 }
            )
        );
    }
    Ok(Outcome::from_ok(!result.any_failed()))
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
    #[command(flatten)]
    pub sim: SimArgs,
}

/// `preload verify`.
pub fn verify(args: &VerifyArgs, verbosity: Verbosity) -> Result<Outcome> {
    let mut groom = load_groom(&args.file, args.sim.drop_degenerate, verbosity)?;
    let ctx = sim_context(&args.sim, &mut groom)?;
    if groom.rest_points.is_none() && verbosity.normal() {
        eprintln!(
            "warning: {} has no rest points: verifying the groom itself as rest shape",
            args.file.display()
        );
    }
    let start = if args.from_rest {
        preload_optimizer::VerifyStart::Rest
    } else {
        preload_optimizer::VerifyStart::Groom
    };
    let report = preload_optimizer::verify_from(
        &physical_view(&groom, &ctx.config),
        ctx.backend.as_ref(),
        ctx.load,
        args.tolerance,
        start,
    )
    .with_context(|| format!("{}: verify failed", args.file.display()))?;
    if let Some(path) = &args.sim.report {
        write_json_atomic(&report, path)?;
    }
    if verbosity.normal() {
        println!("verify  {}", args.file.display());
        print!(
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

/// Arguments of `preload render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// Grooms to draw, one panel each.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Camera.
    #[arg(long, default_value = "front")]
    pub view: preload_render::View,
    /// Whole image size, WxH pixels (default 600 per panel by 720).
    #[arg(long)]
    pub size: Option<String>,
    /// Colouring.
    #[arg(long, value_enum, default_value_t = ColourBy::Uniform)]
    pub colour: ColourBy,
    /// Goal groom the residual colouring measures against (same strands and vertices).
    #[arg(long, value_name = "FILE")]
    pub reference: Option<PathBuf>,
    /// Collider scene to draw (TOML, groom units).
    #[arg(long, value_name = "FILE")]
    pub colliders: Option<PathBuf>,
    /// Drop degenerate strands instead of failing.
    #[arg(long)]
    pub drop_degenerate: bool,
}

/// Per-vertex distance of `groom.points` to `reference.points`, over each strand's reference length.
fn residuals(groom: &Groom, reference: &Groom) -> Result<Vec<f64>> {
    if groom.curve_vertex_counts != reference.curve_vertex_counts {
        bail!("the reference has other strands or vertex counts than the groom");
    }
    let mut out = vec![0.0; groom.vertex_count()];
    for (s, range) in reference.strand_ranges().into_iter().enumerate() {
        let length = reference.strand_length(s);
        for i in range {
            let d: f64 = (0..3)
                .map(|k| (groom.points[i][k] - reference.points[i][k]).powi(2))
                .sum::<f64>()
                .sqrt();
            out[i] = d / length;
        }
    }
    Ok(out)
}

fn image_size(size: Option<&str>, panels: usize) -> Result<(u32, u32)> {
    Ok(match size {
        Some(s) => preload_render::parse_size(s)?,
        None => preload_render::default_size(panels),
    })
}

/// `preload render`.
pub fn render(args: &RenderArgs, verbosity: Verbosity) -> Result<Outcome> {
    let grooms: Vec<Groom> = args
        .files
        .iter()
        .map(|f| load_groom(f, args.drop_degenerate, verbosity))
        .collect::<Result<_>>()?;
    let reference = match (&args.reference, args.colour) {
        (Some(path), _) => Some(load_groom(path, args.drop_degenerate, verbosity)?),
        (None, ColourBy::Residual) => bail!("--colour residual needs --reference GOAL"),
        (None, _) => None,
    };
    let mut panels = Vec::new();
    let mut scale = 0.0f64;
    let mut all_residuals = Vec::new();
    for (groom, file) in grooms.iter().zip(&args.files) {
        let r = match &reference {
            Some(reference) => {
                Some(residuals(groom, reference).with_context(|| format!("{}", file.display()))?)
            }
            None => None,
        };
        if let Some(r) = &r {
            scale = scale.max(r.iter().copied().fold(0.0, f64::max));
        }
        all_residuals.push(r);
    }
    for ((groom, file), r) in grooms.iter().zip(&args.files).zip(all_residuals) {
        let name = file
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let mut panel = preload_render::Panel::new(name, groom);
        if let Some(r) = r {
            let max = r.iter().copied().fold(0.0, f64::max);
            panel = panel.with_caption(format!("max residual {} L", fmt_num(max)));
            if args.colour == ColourBy::Residual {
                panel = panel.with_colouring(preload_render::Colouring::ByResidual {
                    values: r,
                    scale_max: Some(scale),
                });
            }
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
    let (w, h) = image_size(args.size.as_deref(), panels.len())?;
    let mut figure = preload_render::Figure::new(panels, w, h);
    figure.view = args.view;
    if let Some(path) = &args.colliders {
        figure.colliders = collider_shapes(path)?;
    }
    preload_render::render_to_file(&figure, &args.output)?;
    if verbosity.normal() {
        println!(
            "render  {} panel(s)  ->  {} ({w}x{h}, {} view)",
            figure.panels.len(),
            args.output.display(),
            args.view.name()
        );
    }
    Ok(Outcome::Success)
}

/// Arguments of `preload figure`.
#[derive(Debug, clap::Args)]
pub struct FigureArgs {
    /// The groom.
    pub input: PathBuf,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Camera.
    #[arg(long, default_value = "front")]
    pub view: preload_render::View,
    /// Whole image size, WxH pixels (default 1800x720).
    #[arg(long)]
    pub size: Option<String>,
    /// Method (overrides `preload.method`; default here `fast`).
    #[arg(long, value_parser = ["paper", "fast"])]
    pub method: Option<String>,
    /// Artist map primvar.
    #[arg(long, value_name = "NAME")]
    pub map: Option<String>,
    /// Extra caption line under every panel (e.g. a model credit).
    #[arg(long)]
    pub credit: Option<String>,
    #[command(flatten)]
    pub sim: SimArgs,
}

/// `preload figure`: groom, settled with preload, settled without, with residuals.
pub fn figure(args: &FigureArgs, verbosity: Verbosity) -> Result<Outcome> {
    let mut groom = load_groom(&args.input, args.sim.drop_degenerate, verbosity)?;
    let ctx = sim_context(&args.sim, &mut groom)?;
    let run_args = RunArgs {
        input: args.input.clone(),
        output: args.output.clone(),
        method: Some(args.method.clone().unwrap_or_else(|| "fast".into())),
        map: args.map.clone(),
        steps: None,
        step_size: None,
        tolerance: None,
        sim: args.sim.clone(),
    };
    let settings = preload_settings(&ctx.config, &run_args)?;
    let result = run_preload(&groom, &ctx, &settings, args.map.as_deref(), verbosity)?;
    let preloaded = result.to_groom(&groom);
    let physical = physical_view(&preloaded, &ctx.config);
    let with = ctx.backend.settle(
        &physical,
        &ctx.load,
        &Pins::from_groom_flags(&preloaded),
        None,
    )?;
    let mut plain = physical_view(&groom, &ctx.config);
    plain.rest_points = None;
    plain.pinned = None;
    let without = ctx
        .backend
        .settle(&plain, &ctx.load, &Pins::none(groom.strand_count()), None)?;
    let mut with_groom = groom.clone();
    with_groom.points = with.positions();
    with_groom.pinned = preloaded.pinned.clone();
    let mut without_groom = groom.clone();
    without_groom.points = without.positions();
    let r_with = residuals(&with_groom, &groom)?;
    let r_without = residuals(&without_groom, &groom)?;
    let max_with = r_with.iter().copied().fold(0.0, f64::max);
    let max_without = r_without.iter().copied().fold(0.0, f64::max);
    let name = args
        .input
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let unconverged = |s: &preload_settle::Settled| {
        s.strands
            .iter()
            .filter(|s| !s.report.status.is_converged())
            .count()
    };
    let mut panels = vec![
        preload_render::Panel::new(format!("{name}: groom"), &groom).with_caption("the goal shape"),
        preload_render::Panel::new("settled, preloaded rest", &with_groom)
            .with_caption(format!("max residual {} L", fmt_num(max_with)))
            .with_caption(format!(
                "{} fail-safe/map pins, {} settles",
                result.report.totals.failsafe_pins + result.report.totals.map_held,
                result.report.totals.settle_calls
            )),
        preload_render::Panel::new("settled, groom as rest", &without_groom)
            .with_caption(format!("max residual {} L", fmt_num(max_without)))
            .with_caption(format!("{} strands not converged", unconverged(&without))),
    ];
    if let Some(credit) = &args.credit {
        panels = panels
            .into_iter()
            .map(|p| p.with_caption(credit.clone()))
            .collect();
    }
    let (w, h) = image_size(args.size.as_deref(), 3)?;
    let mut figure = preload_render::Figure::new(panels, w, h);
    figure.view = args.view;
    if let Some(path) = &args.sim.colliders {
        figure.colliders = collider_shapes(path)?;
    }
    preload_render::render_to_file(&figure, &args.output)?;
    if verbosity.normal() {
        println!(
            "figure  {}  ->  {} ({w}x{h})",
            args.input.display(),
            args.output.display()
        );
        println!(
            "  with preload     max residual {} L ({} settle calls, {} s)",
            fmt_num(max_with),
            result.report.totals.settle_calls,
            fmt_num(result.report.wall_seconds)
        );
        println!("  without preload  max residual {} L", fmt_num(max_without));
    }
    Ok(Outcome::from_ok(!result.any_failed()))
}

/// The shapes of a collider scene, for drawing.
fn collider_shapes(path: &Path) -> Result<Vec<preload_render::ColliderShape>> {
    let scene = preload_qp::Scene::load(path)?;
    Ok(scene
        .colliders
        .iter()
        .map(|c| match c.shape_data() {
            preload_qp::ColliderShapeData::Sphere { center, radius } => {
                preload_render::ColliderShape::Sphere {
                    center,
                    radius: radius + c.offset(),
                }
            }
            preload_qp::ColliderShapeData::Capsule { a, b, radius } => {
                preload_render::ColliderShape::Capsule {
                    a,
                    b,
                    radius: radius + c.offset(),
                }
            }
            preload_qp::ColliderShapeData::Plane { point, normal } => {
                preload_render::ColliderShape::Plane { point, normal }
            }
            preload_qp::ColliderShapeData::Mesh {
                vertices,
                triangles,
            } => preload_render::ColliderShape::Mesh {
                vertices,
                triangles,
            },
        })
        .collect())
}
