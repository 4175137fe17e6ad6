//! The closed-box preload optimizer.
//!
//! Given a groom (the goal shape `x_goal`) and a [`Settle`] backend `S(X, f) -> x`, [`preload`]
//! finds rest shapes `X` such that the settle under full gravity returns the goal. It sees the
//! simulator only through [`Settle::settle_strand`], so it works with any material model and
//! any backend; this crate depends on the groom and settle-interface crates only.
//!
//! # Methods
//!
//! **Paper** ([`Method::Paper`], Algorithm 1 of the production talk): for `i = 1..=n` the load is
//! `f_ext · i/n`; at each step every strand iterates `dx = x_goal − S(X, f)`,
//! `X += α F⁻¹ dx` at every free vertex until the largest free-vertex distance is at most `h·L`
//! (`L` the strand length). `F` is the per-vertex deformation gradient from positions alone (see
//! [`deformation`]). The root never moves: it is the goal's root. Each settle is warm-started
//! from the strand's previous settled state (at full load, from the goal, as `verify` starts).
//! Strands run in parallel (rayon), each through all its outer steps; progress counts
//! strand-steps as "step i of n".
//!
//! **Clamp.** Every settle is clamped at the goal's root and root tangent
//! (`Clamp::of_polyline(goal strand)`): the clamp is the scalp, the rest shape is free to leave
//! it, so an optimised rest shape may carry a rest bend at the root.
//!
//! **Fail-safe.** An inner-loop attempt fails on the iteration cap
//! ([`PreloadSettings::max_inner_iterations`]), on a residual that grew for
//! [`PreloadSettings::growth_limit`] consecutive iterations, on a stall (no 1 % improvement in
//! [`PreloadSettings::stall_iterations`]), or on a settle whose status is not converged. Then the
//! strand's rest shape and warm start are reset to where the step began, the next free vertex
//! from the root is pinned at its goal (a Dirichlet [`Pin`](preload_settle::Pin)), and the step is
//! tried again, until it converges. Pins stay for the rest of the run. A strand whose settle
//! fails with every free vertex pinned is [`StrandOutcome::Failed`]. Every non-converged settle
//! is counted by status in its strand's report.
//!
//! **Artist map.** Per-vertex values in [0, 1] (else [`PreloadError::InvalidMap`] naming strand
//! and vertex); without a map, 1 everywhere. At outer step `i` a vertex whose value is below
//! `i/n` is held at its goal in the inner loop, so its rest shape stops being updated after step
//! `floor(value·n)` and compensates about that fraction of gravity. Held vertices (map or
//! fail-safe) are excluded from the residual: they sit at the goal by construction. Fail-safe
//! pins are a prefix from the root; the map may hold any set (a map that falls towards the tip,
//! the usual artist's choice for hair that should sag a little at its ends, holds a suffix).
//!
//! **Pins and compensation in the result.** [`PreloadResult::pinned`] holds the fail-safe pins
//! only: they are what a simulation must hold. A vertex with map value below 1 is held at the
//! goal during the optimisation, but the artist asked for its partial sag, so it is released in
//! the result; [`PreloadResult::compensation`] (written as the primvar
//! [`COMPENSATION_PRIMVAR`]) records the fraction of gravity its rest shape compensates, and
//! [`PreloadResult::pin_kinds`] how the optimizer held each vertex. [`verify`] settles with the
//! map vertices released and reports their strands as partial (their sag), not failed;
//! [`VerifySettings::hold_map`] holds them as the optimizer did.
//!
//! **Fast** ([`Method::Fast`], still closed-box): the same inputs, fixed point and final
//! tolerance, with far fewer settles. Per strand: an adaptive ramp (first step
//! [`FastSettings::initial_step`] of the load, doubled after each accepted step except in a ramp
//! check, halved after a rejected one, never finer than the paper's `1/n`), exact stops at full
//! load and at the ramp fractions where the artist map freezes vertices (so map-held rest
//! shapes match the paper's); a loose tolerance on the other steps; a secant predictor of the
//! rest shape; type-II Anderson acceleration (small memory, least squares by QR, safeguarded by
//! rejecting iterates that do not lower the best residual, which stay in the history as
//! secants) of the fixed-point map `G(X) = X + F⁻¹(x_goal − S(X, f))`, or, for an attempt whose
//! first settle sagged more than [`FastSettings::intrinsic_above`], of its form in intrinsic
//! coordinates (each edge's length and turn from its parent corrected for the load's moment;
//! the same fixed point, [`intrinsic_update`]); warm-started settles and per-strand early exit.
//! When an attempt at a mandatory stop (full load, a map stop) fails, the fail-safe pin count
//! is searched once, at that stop (bisection on whether an accelerated test converges, each
//! test warm-started from the rest shape of the smallest count that converged, then a polish to
//! the tolerance), and a search that added few pins is checked against a load ramp with the
//! pins from before it ([`FastSettings::ramp_check_fraction`]); an attempt whose best residual
//! has not halved within [`FastSettings::stall_window`] settles fails, and a strand that the
//! load turned over ([`FastSettings::topple_limit`], [`FastSettings::topple_abandon_limit`]) is
//! searched without halving the step first. It stops at the same `h·L` at full load.
//!
//! # Verification
//!
//! [`verify`] settles a groom's `rest_points` under the full load with its `pinned` flags
//! (clamped at `points`) and reports, per strand, the largest distance from `points` over the
//! strand length, pass or fail against a tolerance.
//!
//! # Example
//!
//! Any [`Settle`] backend will do; here a mock one under which every free vertex sags by 1 mm
//! per m/s² of load (the real rod models live in `preload-sim`, which this crate cannot see).
//!
//! ```
//! # use preload_model::{GenerateParams, Style, generate};
//! # use preload_optimizer::{PreloadSettings, preload, verify};
//! # use preload_settle::{
//! #     Load, Settle, SettleError, SettleStatus, StrandProblem, StrandReport, StrandSettled,
//! #     StrandState,
//! # };
//! # struct Sag;
//! # impl Settle for Sag {
//! #     fn name(&self) -> String {
//! #         "mock/sag".into()
//! #     }
//! #     fn settle_strand(
//! #         &self,
//! #         problem: &StrandProblem<'_>,
//! #         _warm: Option<&StrandState>,
//! #     ) -> Result<StrandSettled, SettleError> {
//! #         let a = problem.load.acceleration();
//! #         let mut positions: Vec<[f64; 3]> = problem.rest.iter()
//! #             .map(|x| [x[0] + 1e-3 * a[0], x[1] + 1e-3 * a[1], x[2] + 1e-3 * a[2]])
//! #             .collect();
//! #         positions[0] = problem.clamp.root;
//! #         for pin in problem.pins {
//! #             positions[pin.vertex] = pin.position;
//! #         }
//! #         let state = StrandState { positions, internal: Vec::new() };
//! #         let report = StrandReport { status: SettleStatus::Converged, ..Default::default() };
//! #         Ok(StrandSettled { state, report })
//! #     }
//! # }
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let goal = generate(&GenerateParams::for_style(Style::Cantilever))?;
//! let backend = Sag;
//! let load = Load::gravity_down(goal.up_axis.vector(), 9.81);
//! let result = preload(&goal, &backend, load, &PreloadSettings::fast(), None, &|_| {})?;
//! let check = verify(&result.to_groom(&goal), &backend, load, 1e-5)?;
//! assert!(check.passed);
//! # Ok(())
//! # }
//! ```

pub mod certificate;
pub mod deformation;
mod error;
mod input;
mod report;
mod run;
mod settings;
mod shard;
mod summary;

pub use deformation::{
    BodyLoad, EXTENDED_PRELOAD_LIMIT, EdgeDeformation, Frame, IDENTITY, MIN_STRETCH, Mat3,
    StrandDeformation, bishop_frames, curve_from_local_edges, extend_preload, intrinsic_update,
    local_edges, vertex_deformation_gradients,
};
pub use error::PreloadError;
pub use report::{
    COMPENSATION_PRIMVAR, InnerFailureCounts, PinKind, PreloadReport, PreloadResult, PreloadTotals,
    Progress, SettleFailureCounts, StrandFailure, StrandOutcome, StrandPreloadReport, StrandVerify,
    VerifyFailure, VerifyReport,
};
pub use settings::{
    FastSettings, MIN_STEP_SIZE, Method, PreloadSettings, REMOVED_KEYS, StudySwitches,
};
pub use shard::{join_preload_results, join_verify_reports};
// VerifyStart is defined below, beside `verify`.
pub use summary::{format_summary, format_verify_summary, round_sci, vertex_ranges};

use preload_model::Groom;
use preload_settle::{Drive, Load, Pins, Settle};
use rayon::prelude::*;
use run::{Context, ProgressState, StrandRun};
use std::sync::atomic::{AtomicU64, AtomicUsize};
use std::time::Instant;

/// The tolerance `verify` is held to by the project (residual over strand length); the
/// optimizer's default [`PreloadSettings::tolerance`] is half of it.
pub const VERIFY_TOLERANCE: f64 = 1e-5;

fn validate_load(load: &Load) -> Result<(), PreloadError> {
    if !(load.gravity.iter().all(|g| g.is_finite()) && load.factor.is_finite()) {
        return Err(PreloadError::InvalidLoad(format!(
            "gravity {:?} and factor {} must be finite",
            load.gravity, load.factor
        )));
    }
    Ok(())
}

/// Per-vertex radii from the groom's widths (diameters), as the settle interface expects.
fn radii(groom: &Groom) -> Option<Vec<f64>> {
    groom
        .widths
        .as_ref()
        .map(|w| w.iter().map(|d| 0.5 * d).collect())
}

/// Preload `goal`: find rest shapes that `settle` under `gravity` (the full load) brings back to
/// `goal.points`.
///
/// - `map`: optional artist map, one value per vertex (e.g. a groom primvar), see the crate docs.
/// - `progress`: called from worker threads after each strand finishes an outer step (paper) or
///   its ramp (fast), and every few settles in between (a long strand shows it works); keep it
///   cheap.
///
/// Existing `rest_points` and `pinned` flags of `goal` are ignored: the goal is `points`.
/// Bad input is an error; numerical trouble is in the per-strand reports. The result does not
/// depend on the number of threads.
pub fn preload(
    goal: &Groom,
    settle: &dyn Settle,
    gravity: Load,
    settings: &PreloadSettings,
    map: Option<&[f64]>,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<PreloadResult, PreloadError> {
    let start = Instant::now();
    settings.validate()?;
    validate_load(&gravity)?;
    input::validate_groom(goal, false)?;
    let last_free = input::last_free_steps(goal, map, settings.steps)?;
    let ranges = goal.strand_ranges();
    let radii = radii(goal);
    let mut ctx = Context {
        settle,
        full_load: gravity,
        settings,
        units_per_meter: goal.units_per_meter,
        progress: ProgressState {
            callback: progress,
            method: settings.method,
            strands: ranges.len(),
            steps: match settings.method {
                Method::Paper => settings.steps,
                Method::Fast => 1,
            },
            completed: AtomicUsize::new(0),
            settles: AtomicU64::new(0),
        },
        rounds: None,
    };
    let mut runs: Vec<StrandRun<'_>> = ranges
        .iter()
        .enumerate()
        .map(|(s, r)| {
            StrandRun::new(
                s,
                &goal.points[r.clone()],
                radii.as_ref().map(|w| w[r.clone()].to_vec()),
                &last_free[r.clone()],
            )
        })
        .collect();
    let strands = runs.len();
    let drive = settle.drive();
    let mut rounds = run::lock_step::Rounds::default();
    match drive {
        Drive::PerStrand => match settings.method {
            Method::Paper => {
                // Strands are independent, so each runs all its outer steps in one task: a
                // strand that needs many fail-safe attempts at one step then holds up only
                // itself, not a barrier of every strand at every step (one Ratboy mohawk strand
                // kept the second core idle for most of a run). The result is the same, step
                // for step. A strand stops at its own error only (no early abort of the
                // others), so that the error reported, the first in strand order, does not
                // depend on the schedule.
                runs.par_iter_mut()
                    .for_each(|run| run::lock_step::run_now(paper_run(run, &ctx)));
            }
            Method::Fast => {
                runs.par_iter_mut()
                    .for_each(|run| run::lock_step::run_now(fast_run(run, &ctx)));
            }
        },
        Drive::LockStep => {
            ctx.rounds = Some((0..strands).map(|_| Default::default()).collect());
            let ctx = &ctx;
            let tasks: Vec<Option<run::lock_step::Task<'_>>> = runs
                .iter_mut()
                .map(|run| -> Option<run::lock_step::Task<'_>> {
                    Some(match settings.method {
                        Method::Paper => Box::pin(paper_run(run, ctx)),
                        Method::Fast => Box::pin(fast_run(run, ctx)),
                    })
                })
                .collect();
            rounds = run::lock_step::lock_step(ctx, tasks);
        }
    }
    // The first error in strand order, whatever the thread schedule was.
    if let Some(e) = runs.iter_mut().find_map(|r| r.error.take()) {
        return Err(e);
    }
    let mut rest_points = Vec::with_capacity(goal.vertex_count());
    let mut pin_kinds = Vec::with_capacity(goal.vertex_count());
    let mut reports = Vec::with_capacity(strands);
    for run in runs {
        let (report, rest, kinds) = run.finish(settings.steps);
        rest_points.extend(rest);
        pin_kinds.extend(kinds);
        reports.push(report);
    }
    let pinned = pin_kinds.iter().map(|k| *k == PinKind::FailSafe).collect();
    let steps = settings.steps as f64;
    let compensation = pin_kinds
        .iter()
        .zip(&last_free)
        .map(|(kind, &free)| {
            if *kind == PinKind::Map {
                free as f64 / steps
            } else {
                1.0
            }
        })
        .collect();
    let totals = PreloadTotals::of(&reports);
    Ok(PreloadResult {
        rest_points,
        pinned,
        pin_kinds,
        compensation,
        report: PreloadReport {
            method: settings.method,
            backend: settle.name(),
            settings: settings.clone(),
            load: gravity,
            strands: reports,
            totals,
            drive,
            rounds: rounds.count,
            largest_round: rounds.largest,
            wall_seconds: start.elapsed().as_secs_f64(),
        },
    })
}

/// One strand's paper method: every outer step, the progress told after each.
async fn paper_run(run: &mut StrandRun<'_>, ctx: &Context<'_>) {
    for i in 1..=ctx.settings.steps {
        run.paper_step(ctx, i).await;
        if run.error.is_some() {
            return;
        }
        if i == ctx.settings.steps {
            run.certify(ctx).await;
        }
        ctx.progress.completed_one();
    }
}

/// One strand's fast method, the progress told at its end.
async fn fast_run(run: &mut StrandRun<'_>, ctx: &Context<'_>) {
    run.fast(ctx).await;
    run.certify(ctx).await;
    ctx.progress.completed_one();
}

/// Where a verify settle starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VerifyStart {
    /// From the groom's `points`, as a simulation starts from the groomed pose: passes when the
    /// groom is a stable equilibrium of the rest shape (a saddle is escaped and fails).
    #[default]
    Groom,
    /// From the rest shape (a cold start): stricter, it also asks that the groom is the
    /// equilibrium Newton reaches from the rest shape; strands with several equilibria under full
    /// load (e.g. pinned upright strands) may settle on another one.
    Rest,
}

/// Per vertex of one strand, the distance of `settled` from `goal` over the goal's polyline
/// length: the residual [`verify`] judges (a strand's residual is the largest of them) and
/// figures colour by. Dividing each distance by the length gives the same largest value, bit for
/// bit, as dividing the largest distance (rounding is monotone).
pub fn strand_residuals<'a>(
    goal: &'a [[f64; 3]],
    settled: &'a [[f64; 3]],
) -> impl Iterator<Item = f64> + 'a {
    let length = preload_model::polyline_length(goal);
    goal.iter()
        .zip(settled)
        .map(move |(a, b)| preload_math::vec3::distance(*a, *b) / length)
}

/// How [`verify_with`] settles a groom and judges its strands.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VerifySettings {
    /// Largest vertex distance from the goal over strand length that passes. Default
    /// [`VERIFY_TOLERANCE`] (1e-5).
    pub tolerance: f64,
    /// Where the settle starts. Default [`VerifyStart::Groom`].
    pub start: VerifyStart,
    /// Settle once, in the configuration the optimizer converged in: the map's frozen vertices
    /// (compensation below 1, see [`COMPENSATION_PRIMVAR`]) before a strand's last fully
    /// compensated vertex held at the goal; for debugging. Default false: the main settle
    /// releases them, as a simulation does, and reports each partial strand's sag, and a second
    /// settle in the optimizer's configuration judges its fully compensated part.
    pub hold_map: bool,
}

impl Default for VerifySettings {
    fn default() -> Self {
        VerifySettings {
            tolerance: VERIFY_TOLERANCE,
            start: VerifyStart::Groom,
            hold_map: false,
        }
    }
}

/// Settle `groom`'s rest shape (`rest_points`, or `points` when absent) under `load` with its
/// `pinned` flags held at `points`, clamped at `points`, starting from the groom's points (see
/// [`VerifyStart::Groom`]), and compare with `points`: per strand the largest vertex distance over
/// the strand length, passed when at most `tolerance` and the settle converged. Strands the
/// artist map left partly compensated are released and reported as partial (see
/// [`VerifySettings::hold_map`]).
pub fn verify(
    groom: &Groom,
    settle: &dyn Settle,
    load: Load,
    tolerance: f64,
) -> Result<VerifyReport, PreloadError> {
    verify_from(groom, settle, load, tolerance, VerifyStart::Groom)
}

/// [`verify`] with a chosen starting point.
pub fn verify_from(
    groom: &Groom,
    settle: &dyn Settle,
    load: Load,
    tolerance: f64,
    from: VerifyStart,
) -> Result<VerifyReport, PreloadError> {
    let settings = VerifySettings {
        tolerance,
        start: from,
        ..VerifySettings::default()
    };
    verify_with(groom, settle, load, &settings)
}

/// The groom's [`COMPENSATION_PRIMVAR`], checked (one value per vertex in [0, 1]); `None` when
/// the groom has none (every vertex fully compensated).
fn compensation(groom: &Groom) -> Result<Option<&[f64]>, PreloadError> {
    let Some(values) = groom.primvars.get(COMPENSATION_PRIMVAR) else {
        return Ok(None);
    };
    let bad = |strand, vertex, message: String| PreloadError::InvalidGroom {
        strand,
        vertex,
        message: format!("primvar {COMPENSATION_PRIMVAR}: {message}"),
    };
    if values.len() != groom.vertex_count() {
        return Err(bad(
            None,
            None,
            format!(
                "has {} values but the groom has {} vertices",
                values.len(),
                groom.vertex_count()
            ),
        ));
    }
    for (s, range) in groom.strand_ranges().into_iter().enumerate() {
        for (v, &c) in values[range].iter().enumerate() {
            if !(0.0..=1.0).contains(&c) {
                return Err(bad(Some(s), Some(v), format!("value {c} is not in [0, 1]")));
            }
        }
    }
    Ok(Some(values))
}

/// The largest of `residuals` (0 when empty). NaN must not hide behind `max()`: one NaN makes
/// the result NaN.
fn largest(residuals: impl Iterator<Item = f64>) -> f64 {
    residuals.fold(0.0, |worst: f64, r| {
        if r.is_nan() || worst.is_nan() {
            f64::NAN
        } else {
            worst.max(r)
        }
    })
}

/// `settle` on `groom`, checked for the shape of its answer (one state per strand, one position
/// per vertex): a backend that breaks it is an error, not a verdict.
fn checked_settle(
    settle: &dyn Settle,
    groom: &Groom,
    load: &Load,
    pins: &Pins,
    warm: Option<&preload_settle::Settled>,
) -> Result<preload_settle::Settled, PreloadError> {
    let settled = settle.settle(groom, load, pins, warm)?;
    let ranges = groom.strand_ranges();
    if settled.strands.len() != ranges.len() {
        return Err(PreloadError::Backend {
            strand: settled.strands.len().min(ranges.len()),
            message: format!(
                "returned {} strands for a groom of {}",
                settled.strands.len(),
                ranges.len()
            ),
        });
    }
    for (s, (range, result)) in ranges.iter().zip(&settled.strands).enumerate() {
        if result.state.positions.len() != range.len() {
            return Err(PreloadError::Backend {
                strand: s,
                message: format!(
                    "returned {} positions for a strand of {} vertices",
                    result.state.positions.len(),
                    range.len()
                ),
            });
        }
    }
    Ok(settled)
}

/// [`verify`] with every setting chosen.
pub fn verify_with(
    groom: &Groom,
    settle: &dyn Settle,
    load: Load,
    settings: &VerifySettings,
) -> Result<VerifyReport, PreloadError> {
    let start = Instant::now();
    let (tolerance, from) = (settings.tolerance, settings.start);
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(PreloadError::InvalidSettings {
            field: "verify.tolerance",
            message: "must be positive and finite".into(),
        });
    }
    validate_load(&load)?;
    input::validate_groom(groom, true)?;
    let compensation = compensation(groom)?;
    let partly_compensated = |i: usize| compensation.is_some_and(|c| c[i] < 1.0);
    let ranges = groom.strand_ranges();
    // Per strand, the last vertex after the root the map left fully compensated (0: none). The
    // optimizer held the map's vertices before it and let those beyond it hang (see
    // `run::StrandRun::evaluate`); the root's value does not count (the clamp holds it).
    let last_full: Vec<usize> = ranges
        .iter()
        .map(|r| {
            (1..r.len())
                .rev()
                .find(|&local| !partly_compensated(r.start + local))
                .unwrap_or(0)
        })
        .collect();
    let released_pins = Pins::from_groom_flags(groom);
    // The optimizer's final configuration: the fail-safe pins and the map's frozen vertices
    // before the last fully compensated one.
    let mut held_pins = released_pins.clone();
    if compensation.is_some() {
        for (s, range) in ranges.iter().enumerate() {
            let strand_pins = &mut held_pins.per_strand[s];
            for (local, global) in range.clone().enumerate().take(last_full[s]).skip(1) {
                if partly_compensated(global) && !strand_pins.iter().any(|p| p.vertex == local) {
                    strand_pins.push(preload_settle::Pin {
                        vertex: local,
                        position: groom.points[global],
                    });
                }
            }
            strand_pins.sort_by_key(|p| p.vertex);
        }
    }
    let warm = match from {
        VerifyStart::Rest => None,
        VerifyStart::Groom => Some(preload_settle::Settled {
            strands: groom
                .strand_ranges()
                .into_iter()
                .map(|r| preload_settle::StrandSettled {
                    state: preload_settle::StrandState {
                        positions: groom.points[r].to_vec(),
                        internal: Vec::new(),
                    },
                    report: Default::default(),
                })
                .collect(),
        }),
    };
    let pins = if settings.hold_map {
        &held_pins
    } else {
        &released_pins
    };
    let settled = checked_settle(settle, groom, &load, pins, warm.as_ref())?;
    // A strand the map froze is judged in the configuration the optimizer converged in (its
    // fully compensated part must sit on the goal there); the main settle gives its sag.
    // Where the optimizer held nothing the main settle released (a map that only froze tips),
    // that configuration is the main settle's: no second settle.
    let in_optimizer_configuration = if !settings.hold_map && held_pins != released_pins {
        Some(checked_settle(
            settle,
            groom,
            &load,
            &held_pins,
            warm.as_ref(),
        )?)
    } else {
        None
    };
    let judged_settle = in_optimizer_configuration.as_ref().unwrap_or(&settled);
    // The certificate's second settle: the same rest shape and pins as the settle the verdict
    // comes from (the optimizer's configuration for partial strands), from the second start
    // (see `certificate`); its answer must agree with that settle's.
    let certified_pins = if in_optimizer_configuration.is_some() {
        &held_pins
    } else {
        pins
    };
    let rest = groom.rest_or_points();
    let second_start = preload_settle::Settled {
        strands: ranges
            .iter()
            .enumerate()
            .map(|(s, r)| {
                let goal = &groom.points[r.clone()];
                let held = certified_pins.per_strand[s].last().map_or(0, |p| p.vertex);
                let tangent =
                    preload_settle::Clamp::of_polyline(goal).map_or([1.0, 0.0, 0.0], |c| c.tangent);
                preload_settle::StrandSettled {
                    state: preload_settle::StrandState {
                        positions: certificate::second_start(goal, &rest[r.clone()], held, tangent),
                        internal: Vec::new(),
                    },
                    report: Default::default(),
                }
            })
            .collect(),
    };
    let from_second_start =
        checked_settle(settle, groom, &load, certified_pins, Some(&second_start))?;
    let mut strands = Vec::with_capacity(ranges.len());
    let mut solver_iterations = 0;
    for (s, (range, result)) in ranges.iter().zip(&settled.strands).enumerate() {
        let goal = &groom.points[range.clone()];
        let x = &result.state.positions;
        let length = preload_model::polyline_length(goal);
        let residual = largest(strand_residuals(goal, x));
        let status = result.report.status;
        solver_iterations += u64::from(result.report.solver_iterations);
        let second = &from_second_start.strands[s];
        solver_iterations += u64::from(second.report.solver_iterations);
        // Held at every vertex by fail-safe pins (the map's holds are the artist's).
        let fully_pinned = released_pins.per_strand[s].len() + 1 >= range.len();
        let consistency = (!fully_pinned).then(|| {
            certificate::largest_difference(
                &judged_settle.strands[s].state.positions,
                &second.state.positions,
                length,
            )
        });
        // The map's frozen vertices sag by design (the main settle's residual is their sag):
        // such a strand is judged on its fully compensated part, root to the last fully
        // compensated vertex, in the optimizer's configuration.
        let partial = range.clone().skip(1).any(partly_compensated);
        let (free_residual, judged_converged) = if partial {
            let judged = &judged_settle.strands[s];
            let worst =
                largest(strand_residuals(goal, &judged.state.positions).take(last_full[s] + 1));
            (Some(worst), judged.report.status.is_converged())
        } else {
            (None, true)
        };
        let judged = free_residual.unwrap_or(residual);
        let failure = if !(status.is_converged() && judged_converged) {
            Some(VerifyFailure::NotConverged)
        } else if fully_pinned {
            Some(VerifyFailure::FullyPinned)
        } else if !(second.report.status.is_converged()
            && consistency.is_some_and(|c| certificate::consistent(c, tolerance)))
        {
            Some(VerifyFailure::Inconsistent)
        } else if judged.is_nan() || judged > tolerance {
            Some(VerifyFailure::Residual)
        } else {
            None
        };
        strands.push(StrandVerify {
            strand: s,
            residual,
            length,
            pinned: pins.per_strand[s].len(),
            status,
            partial,
            free_residual,
            passed: failure.is_none(),
            failure,
            consistency,
            certificate_status: (!fully_pinned).then_some(second.report.status),
            box_residual: result.report.residual,
        });
    }
    if let Some(second) = &in_optimizer_configuration {
        solver_iterations += second
            .strands
            .iter()
            .map(|r| u64::from(r.report.solver_iterations))
            .sum::<u64>();
    }
    let mut report = VerifyReport {
        start: from,
        backend: settle.name(),
        load,
        tolerance,
        rest_points_present: groom.rest_points.is_some(),
        passed: false,
        failed_strands: 0,
        pinned_strands: 0,
        pinned_vertices: 0,
        partial_strands: 0,
        max_partial_sag: 0.0,
        hold_map: settings.hold_map && compensation.is_some(),
        inconsistent_strands: 0,
        fully_pinned_strands: 0,
        max_consistency: 0.0,
        max_box_residual: 0.0,
        settles: 2 + u64::from(in_optimizer_configuration.is_some()),
        max_residual: 0.0,
        worst_strand: None,
        solver_iterations,
        strands,
        wall_seconds: start.elapsed().as_secs_f64(),
    };
    report.recount();
    Ok(report)
}
