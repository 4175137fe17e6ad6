//! `cargo xtask compare`: every method × model on fixtures and real grooms, one table.
//!
//! Every row is judged the same way: the rest shape a method produced is settled from the groom
//! under full gravity with its pins (`preload_optimizer::verify`), and the residual is the
//! largest vertex distance to the groom over the strand length. Cost columns count what the
//! method itself used: settle calls and linear solves (numeric factorisations).
//!
//! The material-aware baselines (`preload-baseline`) sit beside the closed-box methods:
//!
//! - `inverse`: inverse statics. Its exact result is rest *strains*; the verify settles them
//!   with `OverrideSettle`, the same Newton settle with the strains carried into the model
//!   (column `verify` = `strains`). Rest positions cannot carry a DER rest twist, so
//! - `inv-pos` verifies the same run's reconstructed rest *positions* with the plain backend
//!   (`verify` = `points`): what a file written from inverse statics gives another simulator.
//!   Mass-spring rest data are positions, so its two rows verify the same thing.
//! - `adjoint`: Gauss–Newton on `½|S(X) - x_goal|²` over rest positions with the model's mixed
//!   derivatives, stopped at the closed-box methods' own tolerance
//!   (`PreloadSettings::tolerance`) so that costs compare like for like.
//!
//! No baseline has a fail-safe: a strand it cannot solve shows in the residual, not as pins.

use anyhow::{Context, Result};
use preload_baseline::{AdjointSettings, InverseSettings, OverrideSettle};
use preload_groom::{GenerateParams, Groom, ReadOptions, Style};
use preload_optimizer::{Method, PreloadSettings};
use preload_pipeline::{Backend, BackendSpec};
use preload_settle::{Load, Settle};
use preload_sim::{Material, ModelKind, NewtonSettings};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// One groom to compare on.
#[derive(Debug, Clone)]
pub struct Case {
    /// Short name for the table.
    pub name: String,
    /// The goal groom (units set).
    pub groom: Groom,
    /// Full gravity.
    pub load: Load,
}

/// A preload method of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MethodKind {
    /// Closed-box Algorithm 1 of the production talk.
    Paper,
    /// Closed-box accelerated method.
    Fast,
    /// Inverse statics (material-aware), verified with its rest strains carried exactly.
    InverseStatics,
    /// The same inverse statics run, verified with its reconstructed rest positions alone.
    InversePositions,
    /// Adjoint Gauss–Newton (material-aware).
    Adjoint,
}

impl MethodKind {
    /// Every method, closed-box first.
    pub const ALL: [MethodKind; 5] = [
        MethodKind::Paper,
        MethodKind::Fast,
        MethodKind::InverseStatics,
        MethodKind::InversePositions,
        MethodKind::Adjoint,
    ];

    /// Table label.
    pub fn label(self) -> &'static str {
        match self {
            MethodKind::Paper => "paper",
            MethodKind::Fast => "fast",
            MethodKind::InverseStatics => "inverse",
            MethodKind::InversePositions => "inv-pos",
            MethodKind::Adjoint => "adjoint",
        }
    }

    /// What the verify settles: `points` (rest positions, the plain backend) or `strains`
    /// (rest strains carried into the model by `preload_baseline::OverrideSettle`).
    pub fn verified_by(self) -> &'static str {
        match self {
            MethodKind::InverseStatics => "strains",
            _ => "points",
        }
    }

    /// Whether the method sees only the closed box.
    pub fn closed_box(self) -> bool {
        matches!(self, MethodKind::Paper | MethodKind::Fast)
    }
}

/// One line of the comparison table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    /// Groom name.
    pub groom: String,
    /// Rod model.
    pub model: String,
    /// Settle backend.
    pub backend: String,
    /// Method.
    pub method: MethodKind,
    /// Whether the method is closed-box.
    pub closed_box: bool,
    /// What the verify settled: `points` or `strains` (see [`MethodKind::verified_by`]).
    pub verified_by: String,
    /// Strands.
    pub strands: usize,
    /// Largest verify residual over all strands, relative to strand length.
    pub max_residual: f64,
    /// Median verify residual over strands.
    pub median_residual: f64,
    /// Strands whose verify failed (residual above 1e-5 L or settle not converged).
    pub failed_strands: usize,
    /// Strands with fail-safe pins.
    pub pinned_strands: usize,
    /// Settle calls the method made.
    pub settles: u64,
    /// Linear solves (numeric factorisations) the method made.
    pub linear_solves: u64,
    /// Wall time of the method, s (not of the verify).
    pub wall_seconds: f64,
}

/// The gravity (along −up) giving a strand of `length` metres the load parameter `beta`.
fn gravity_for(material: &Material, length: f64, beta: f64) -> f64 {
    let s = material.section(material.radius);
    beta * s.bend / length.powi(3) / s.mass_per_length
}

/// The small cases of `--quick` (and of the snapshot test): a cantilever at qL³/EI = 3 and a
/// wavy 8-strand groom, in metres.
pub fn quick_cases() -> Result<Vec<Case>> {
    let material = Material::default();
    let mut cantilever = preload_groom::generate(&GenerateParams {
        points: 21,
        length: 0.05,
        ..GenerateParams::for_style(Style::Cantilever)
    })?;
    cantilever.widths = None;
    let mut wavy = preload_groom::generate(&GenerateParams {
        strands: 8,
        points: 16,
        length: 0.08,
        seed: 7,
        ..GenerateParams::for_style(Style::Wavy)
    })?;
    wavy.widths = None;
    let g = gravity_for(&material, 0.05, 3.0);
    Ok(vec![
        Case {
            name: "cantilever-b3".into(),
            groom: cantilever,
            load: Load {
                gravity: [0.0, -g, 0.0],
                factor: 1.0,
            },
        },
        Case {
            name: "wavy-8".into(),
            groom: wavy,
            load: Load::gravity_down([0.0, 1.0, 0.0], 9.81),
        },
    ])
}

/// The real grooms of `fixtures/grooms`, with the units stated in the closing notes: Sintel in
/// centimetres (a bust about 50 cm tall), Ratboy in metres (degenerate stubs dropped),
/// Curly-Cue in millimetres (strands 61–100 mm).
///
/// With `sample = Some(k)` each groom keeps only `k` strands evenly spaced through the file
/// (see [`sample_strands`]): the paper method costs minutes per hundred strands, so a full
/// run of every method on all 2,545 strands takes hours, while a sample keeps every method ×
/// model on every groom within minutes. The case name then says `name[k/total]`.
pub fn real_cases(grooms: &Path, sample: Option<usize>) -> Result<Vec<Case>> {
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let read = |rel: &str, units: f64| -> Result<Groom> {
        let path = grooms.join(rel);
        let options = ReadOptions {
            drop_degenerate: true,
            ..Default::default()
        };
        let (mut g, _) = preload_groom::read_with(&path, &options)
            .with_context(|| path.display().to_string())?;
        g.units_per_meter = units;
        g.widths = None;
        Ok(g)
    };
    let named = |name: &str, groom: Groom| -> Case {
        let total = groom.strand_count();
        match sample {
            Some(k) if k < total => Case {
                name: format!("{name}[{k}/{total}]"),
                groom: sample_strands(&groom, k),
                load,
            },
            _ => Case {
                name: name.into(),
                groom,
                load,
            },
        }
    };
    Ok(vec![
        named("sintel", read("sintel/sintel_hair.tfx", 100.0)?),
        named("ratboy", read("ratboy/ratboy_mohawk.tfx", 1.0)?),
        named("curlycue", read("curlycue/swatch_frame00.obj", 1000.0)?),
    ])
}

/// The groom reduced to `k` strands (at least 1) evenly spaced through it: strand
/// `⌊(j + ½) n / k⌋` for `j < k`, so the sample spans the whole file (grooms are usually stored
/// region by region) and is the same on every machine.
pub fn sample_strands(groom: &Groom, k: usize) -> Groom {
    let n = groom.strand_count();
    let k = k.clamp(1, n.max(1));
    let mut keep = vec![false; n];
    for j in 0..k {
        keep[((2 * j + 1) * n) / (2 * k)] = true;
    }
    let drop: Vec<usize> = (0..n).filter(|&s| !keep[s]).collect();
    let mut sampled = groom.clone();
    sampled.remove_strands(&drop);
    sampled
}

/// The closed-box methods' settings used by a comparison (the adjoint stops at the fast
/// method's tolerance, so that costs compare like for like).
#[derive(Debug, Clone, PartialEq)]
pub struct CompareSettings {
    /// The paper method's settings; default [`PreloadSettings::paper`].
    pub paper: PreloadSettings,
    /// The fast method's settings; default [`PreloadSettings::fast`].
    pub fast: PreloadSettings,
}

impl Default for CompareSettings {
    fn default() -> Self {
        CompareSettings {
            paper: PreloadSettings::paper(),
            fast: PreloadSettings::fast(),
        }
    }
}

/// What a method produced, before the verify.
struct Produced {
    rest: Vec<[f64; 3]>,
    pinned: Vec<bool>,
    settles: u64,
    linear_solves: u64,
    wall_seconds: f64,
    /// Inverse statics: its rest strains, for the `strains` verify.
    strains: Option<OverrideSettle>,
}

/// Run `method` (for the inverse-statics pair, the one inverse statics run both rows share).
fn produce(
    case: &Case,
    model: ModelKind,
    method: MethodKind,
    backend: &dyn Settle,
    compare: &CompareSettings,
) -> Result<Produced> {
    let material = Material::default();
    let started = Instant::now();
    let mut strains = None;
    let (rest, pinned, settles, linear_solves) = match method {
        MethodKind::Paper | MethodKind::Fast => {
            let settings = if method == MethodKind::Paper {
                &compare.paper
            } else {
                &compare.fast
            };
            debug_assert_eq!(
                settings.method == Method::Paper,
                method == MethodKind::Paper
            );
            let r = preload_optimizer::preload(
                &case.groom,
                backend,
                case.load,
                settings,
                None,
                &|_| {},
            )?;
            let t = &r.report.totals;
            (r.rest_points, r.pinned, t.settle_calls, t.factorizations)
        }
        MethodKind::InverseStatics | MethodKind::InversePositions => {
            let r = preload_baseline::inverse_statics(
                &case.groom,
                model,
                material,
                case.load,
                &InverseSettings::default(),
            )?;
            strains = Some(r.override_settle(material, NewtonSettings::default()));
            let t = &r.report.totals;
            let pinned = vec![false; r.rest_points.len()];
            (r.rest_points, pinned, t.settle_calls, t.factorizations)
        }
        MethodKind::Adjoint => {
            let settings = AdjointSettings {
                tolerance: compare.fast.tolerance,
                ..AdjointSettings::default()
            };
            let r = preload_baseline::adjoint(&case.groom, model, material, case.load, &settings)?;
            let t = &r.report.totals;
            let pinned = vec![false; r.rest_points.len()];
            (r.rest_points, pinned, t.settle_calls, t.factorizations)
        }
    };
    Ok(Produced {
        rest,
        pinned,
        settles,
        linear_solves,
        wall_seconds: started.elapsed().as_secs_f64(),
        strains,
    })
}

/// Verify what `method` produced and make its row: the plain backend settles the rest
/// points, except for `inverse`, whose rest strains `OverrideSettle` settles.
fn judge(
    case: &Case,
    model: ModelKind,
    method: MethodKind,
    backend: &dyn Settle,
    produced: &Produced,
) -> Result<Row> {
    let mut result = case.groom.clone();
    result.rest_points = Some(produced.rest.clone());
    result.pinned = Some(produced.pinned.clone());
    let verifier: &dyn Settle = match (&produced.strains, method) {
        (Some(over), MethodKind::InverseStatics) => over,
        _ => backend,
    };
    let check = preload_optimizer::verify(
        &result,
        verifier,
        case.load,
        preload_optimizer::VERIFY_TOLERANCE,
    )?;
    let mut residuals: Vec<f64> = check.strands.iter().map(|s| s.residual).collect();
    residuals.sort_by(f64::total_cmp);
    let median = residuals.get(residuals.len() / 2).copied().unwrap_or(0.0);
    Ok(Row {
        groom: case.name.clone(),
        model: model.label().into(),
        backend: verifier.name(),
        method,
        closed_box: method.closed_box(),
        verified_by: method.verified_by().into(),
        strands: case.groom.strand_count(),
        max_residual: check.max_residual,
        median_residual: median,
        failed_strands: check.failed_strands,
        pinned_strands: check.pinned_strands,
        settles: produced.settles,
        linear_solves: produced.linear_solves,
        wall_seconds: produced.wall_seconds,
    })
}

/// The backend every row of `model` is produced and verified with: Newton, default material
/// and settings.
fn backend(model: ModelKind) -> Result<Backend> {
    Ok(BackendSpec::newton(model, Material::default()).build()?)
}

/// Run one method with one model on one case.
pub fn run(case: &Case, model: ModelKind, method: MethodKind) -> Result<Row> {
    let backend = backend(model)?;
    let produced = produce(
        case,
        model,
        method,
        backend.as_ref(),
        &CompareSettings::default(),
    )?;
    judge(case, model, method, backend.as_ref(), &produced)
}

/// Both rod models, in table order.
pub const MODELS: [ModelKind; 2] = [ModelKind::Der, ModelKind::MassSpring];

/// Every method × model of `models` on `cases`. The `inverse` and `inv-pos` rows share one
/// inverse statics run (same cost columns), verified two ways.
pub fn run_all(cases: &[Case], models: &[ModelKind], progress: &dyn Fn(&Row)) -> Result<Vec<Row>> {
    run_all_with(cases, models, &CompareSettings::default(), progress)
}

/// [`run_all`] with other closed-box settings.
pub fn run_all_with(
    cases: &[Case],
    models: &[ModelKind],
    settings: &CompareSettings,
    progress: &dyn Fn(&Row),
) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for case in cases {
        for &model in models {
            let backend = backend(model)?;
            let mut inverse: Option<Produced> = None;
            for method in MethodKind::ALL {
                let context = || format!("{} / {} / {}", case.name, model.label(), method.label());
                let produced = match (method, inverse.take()) {
                    (MethodKind::InversePositions, Some(p)) => p,
                    _ => produce(case, model, method, backend.as_ref(), settings)
                        .with_context(context)?,
                };
                let row = judge(case, model, method, backend.as_ref(), &produced)
                    .with_context(context)?;
                if method == MethodKind::InverseStatics {
                    inverse = Some(produced);
                }
                progress(&row);
                rows.push(row);
            }
        }
    }
    Ok(rows)
}

fn sci(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.1e}")
    }
}

/// The text table's columns: header, width, right-aligned.
const COLUMNS: [(&str, usize, bool); 11] = [
    ("groom", 14, false),
    ("model", 12, false),
    ("method", 8, false),
    ("strands", 7, true),
    ("max r/L", 9, true),
    ("median", 9, true),
    ("failed", 6, true),
    ("pinned", 7, true),
    ("settles", 9, true),
    ("solves", 9, true),
    ("verify", 8, true),
];

/// One line of the text table: `cells` padded to [`COLUMNS`], separated by a space.
fn aligned<S: AsRef<str>>(cells: impl IntoIterator<Item = S>) -> String {
    COLUMNS
        .iter()
        .zip(cells)
        .map(|(&(_, width, right), cell)| {
            if right {
                format!("{:>width$}", cell.as_ref())
            } else {
                format!("{:<width$}", cell.as_ref())
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

impl Row {
    /// The row's cells in [`COLUMNS`] order, shared by the text and the markdown table.
    fn cells(&self) -> [String; 11] {
        [
            self.groom.clone(),
            self.model.clone(),
            self.method.label().into(),
            self.strands.to_string(),
            sci(self.max_residual),
            sci(self.median_residual),
            self.failed_strands.to_string(),
            self.pinned_strands.to_string(),
            self.settles.to_string(),
            self.linear_solves.to_string(),
            self.verified_by.clone(),
        ]
    }
}

/// The table as aligned text; `with_time` adds the wall-time column (left out of snapshots,
/// since it is the one measure that varies between runs).
pub fn format_table(rows: &[Row], with_time: bool) -> String {
    let mut out = aligned(COLUMNS.map(|(header, _, _)| header));
    if with_time {
        let _ = write!(out, " {:>9}", "wall s");
    }
    out.push('\n');
    for r in rows {
        out.push_str(&aligned(r.cells()));
        if with_time {
            let _ = write!(out, " {:>9.3}", r.wall_seconds);
        }
        out.push('\n');
    }
    out
}

/// The table as GitHub markdown, with wall time.
pub fn format_markdown(rows: &[Row]) -> String {
    let mut out = String::from(
        "| groom | model | method | closed-box | strands | max residual / L | median | failed | pinned strands | settles | linear solves | verify | wall s |\n|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|---:|\n",
    );
    for r in rows {
        let mut cells = r.cells().to_vec();
        cells.insert(3, if r.closed_box { "yes" } else { "no" }.into());
        cells.push(format!("{:.3}", r.wall_seconds));
        let _ = writeln!(out, "| {} |", cells.join(" | "));
    }
    out
}
