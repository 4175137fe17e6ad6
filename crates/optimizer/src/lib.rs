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
mod verify;

pub use deformation::{
    BodyLoad, EXTENDED_PRELOAD_LIMIT, EdgeDeformation, Frame, IDENTITY, MIN_STRETCH, Mat3,
    StrandDeformation, bishop_frames, curve_from_local_edges, extend_preload, intrinsic_update,
    local_edges, vertex_deformation_gradients,
};
pub use error::PreloadError;
pub use report::{
    AttemptCost, COMPENSATION_PRIMVAR, CostByAttempt, InnerFailureCounts, PinKind, PreloadReport,
    PreloadResult, PreloadTotals, Progress, SettleFailureCounts, StrandFailure, StrandOutcome,
    StrandPreloadReport, StrandVerify, VerifyFailure, VerifyReport,
};
pub use settings::{
    FastSettings, MIN_STEP_SIZE, Method, PreloadSettings, REMOVED_KEYS, StudySwitches,
};
pub use shard::{join_preload_results, join_verify_reports};
pub use summary::{format_summary, format_verify_summary, round_sci, vertex_ranges};
pub use verify::{VerifySettings, VerifyStart, strand_residuals, verify, verify_from, verify_with};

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
    run.repin_if_bistable(ctx).await;
    ctx.progress.completed_one();
}
