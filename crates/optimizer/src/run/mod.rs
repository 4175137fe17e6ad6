//! One strand's optimisation, split by phase: this module holds the strand's state and its
//! settle ([`StrandRun::evaluate`]); `paper` the paper's damped loop and step-by-step fail-safe,
//! `anderson` the accelerated attempt, `pin_search` the fast fail-safe, `ramp` the adaptive
//! ramp, `certify` the second-start certificate; `lock_step` and `progress` the machinery
//! every strand shares.
//!
//! Ramp positions `t` are measured in paper steps (`0..=steps`, load factor `t / steps`), so that
//! the paper's steps are exact integers and the fast method's halved steps exact dyadic numbers:
//! the artist-map test `t > last_free` is then exact and agrees with the paper's `m < i / n`.

mod anderson;
mod certify;
pub(crate) mod lock_step;
mod paper;
mod pin_search;
mod progress;
mod ramp;

pub(crate) use lock_step::Slot;
pub(crate) use progress::ProgressState;

use crate::deformation::StrandDeformation;
use crate::report::{
    CostByAttempt, FailureReason, InnerFailureCounts, PinKind, SettleFailureCounts, StrandFailure,
    StrandOutcome, StrandPreloadReport,
};
use crate::{PreloadError, PreloadSettings};
use anderson::AndersonMemory;
use lock_step::LockStepSettle;
use pin_search::SearchState;
use preload_math::vec3::{Vec3, distance, sub};
use preload_settle::{
    BatchEntry, Clamp, Load, OwnedProblem, Pin, Settle, SettleStatus, StrandProblem, StrandSettled,
    StrandState,
};
use std::sync::Mutex;

/// What every strand shares.
pub(crate) struct Context<'a> {
    pub settle: &'a dyn Settle,
    pub full_load: Load,
    pub settings: &'a PreloadSettings,
    pub units_per_meter: f64,
    /// The caller's progress callback and the counts it is told.
    pub progress: ProgressState<'a>,
    /// The lock-step drive ([`preload_settle::Drive::LockStep`]): one request slot per strand (the strand's
    /// index in the run), through which its settles go into the round's batch. `None`: each
    /// strand calls [`Settle::settle_strand`] itself.
    pub rounds: Option<Vec<Mutex<Slot>>>,
}

impl Context<'_> {
    fn steps(&self) -> f64 {
        self.settings.steps as f64
    }
}

/// The kind of attempt a settle is for (the trace of [`CostByAttempt`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Paper,
    Ramp,
    RampCheck,
    SearchTest,
    Polish,
    Certificate,
}

/// Outcome of one inner-loop attempt.
enum Attempt {
    Converged,
    Failed(FailureReason),
}

/// A settle's result with its residual over the free vertices.
struct Evaluation {
    settled: StrandSettled,
    residual: f64,
}

/// One strand's state through the whole run.
pub(crate) struct StrandRun<'a> {
    strand: usize,
    goal: &'a [[f64; 3]],
    /// The goal as a settle start (every full-load settle starts there, as `verify` does).
    goal_start: StrandState,
    radii: Option<Vec<f64>>,
    length: f64,
    clamp: Clamp,
    /// Per vertex: the last ramp position at which the artist map leaves it free.
    last_free: Vec<f64>,
    /// The ramp position after which the map holds every vertex, so the rest shape is final
    /// (`steps` unless the map stays below 1 along the whole strand).
    final_position: f64,
    /// Current rest shape `X`.
    pub rest: Vec<[f64; 3]>,
    /// Last converged settled state (warm start of the next settle).
    warm: Option<StrandState>,
    /// Fail-safe pins: vertices `1..=failsafe` are pinned at the goal.
    failsafe: usize,
    /// Why the strand failed, once it has (`None` while it has not).
    failure: Option<StrandFailure>,
    /// The certificate's consistency (see [`StrandRun::certify`]).
    consistency: Option<f64>,
    /// The status of the certificate's settle.
    certificate_status: Option<SettleStatus>,
    pub error: Option<PreloadError>,
    residual: f64,
    final_status: SettleStatus,
    settle_calls: u64,
    solver_iterations: u64,
    factorizations: u64,
    settle_failures: SettleFailureCounts,
    inner_failures: InnerFailureCounts,
    ramp_steps: u64,
    rejected_steps: u64,
    pin_searches: u64,
    search_tests: u64,
    ramp_checks: u64,
    /// The kind of attempt the next settles are for.
    phase: Phase,
    cost_by_attempt: CostByAttempt,
    /// Whether the first settle of the last accelerated attempt left the free part beyond
    /// `fast.topple_limit` (see [`StrandRun::fell`]).
    toppled: bool,
    /// Per vertex, its share of the strand's mass for the moment correction: the goal's
    /// Voronoi length, times the radius squared where the groom has radii (the settle's
    /// lumped masses follow the rest lengths, which the goal's approximate).
    mass_shares: Vec<f64>,
    /// The Anderson memory of the last pin-search test that converged, where it iterated the
    /// position update: the polish of its count resumes it ([`Resume`]).
    test_memory: Option<AndersonMemory>,
}

impl<'a> StrandRun<'a> {
    pub fn new(
        strand: usize,
        goal: &'a [[f64; 3]],
        radii: Option<Vec<f64>>,
        last_free: &[usize],
    ) -> StrandRun<'a> {
        // The groom was validated: at least 2 points and a non-degenerate first segment.
        let clamp = Clamp::of_polyline(goal).unwrap_or(Clamp {
            root: goal[0],
            tangent: [1.0, 0.0, 0.0],
        });
        let mass_shares = mass_shares(goal, radii.as_deref());
        StrandRun {
            strand,
            goal,
            goal_start: StrandState {
                positions: goal.to_vec(),
                internal: Vec::new(),
            },
            radii,
            length: preload_model::polyline_length(goal),
            clamp,
            last_free: last_free.iter().map(|&i| i as f64).collect(),
            final_position: last_free[1..].iter().copied().max().unwrap_or(0) as f64,
            rest: goal.to_vec(),
            warm: None,
            failsafe: 0,
            failure: None,
            consistency: None,
            certificate_status: None,
            error: None,
            residual: 0.0,
            final_status: SettleStatus::Converged,
            settle_calls: 0,
            solver_iterations: 0,
            factorizations: 0,
            settle_failures: SettleFailureCounts::default(),
            inner_failures: InnerFailureCounts::default(),
            ramp_steps: 0,
            rejected_steps: 0,
            pin_searches: 0,
            search_tests: 0,
            ramp_checks: 0,
            phase: Phase::Paper,
            cost_by_attempt: CostByAttempt::default(),
            toppled: false,
            test_memory: None,
            mass_shares,
        }
    }

    /// Whether the strand still runs (not failed, no error).
    pub fn active(&self) -> bool {
        !self.failed() && self.error.is_none()
    }

    fn vertex_count(&self) -> usize {
        self.goal.len()
    }

    /// Whether the artist map holds vertex `j` at ramp position `t` (`t > last_free`).
    fn map_holds(&self, j: usize, t: f64) -> bool {
        t > self.last_free[j]
    }

    /// The vertices free at ramp position `t`, ascending: neither a fail-safe pin (`1..=failsafe`,
    /// a prefix from the root) nor held by the artist map (any set: the map may fall towards
    /// the tip). The root is never free: the clamp holds it.
    fn free_vertices(&self, t: f64) -> Vec<usize> {
        (self.failsafe + 1..self.vertex_count())
            .filter(|&j| !self.map_holds(j, t))
            .collect()
    }

    /// The vertex a new fail-safe pin holds at ramp position `t`: the first after the fail-safe
    /// prefix that is not held already (free, or frozen beyond the last free vertex and
    /// hanging); `None` when the settle holds every vertex.
    fn next_failsafe_pin(&self, t: f64) -> Option<usize> {
        let free = self.free_vertices(t);
        let last_free = free.last().copied().unwrap_or(0);
        (self.failsafe + 1..self.vertex_count())
            .find(|&j| j > last_free || free.binary_search(&j).is_ok())
    }

    /// Settle the current rest shape at ramp position `t` with `free` (ascending) free and the
    /// other vertices pinned at the goal — except the map-frozen vertices beyond the last free
    /// one, which hang from it as they will in a simulation. Holding them too would turn the
    /// free part into a span held at both ends (a map falling towards the tip), whose rest
    /// shape the closed-box update cannot pin down: the pin reaction, not the rest shape,
    /// would carry the tip. Frozen vertices before a free one are held: the free part beyond
    /// them is preloaded relative to the goal, as the paper's map does.
    async fn evaluate(
        &mut self,
        ctx: &Context<'_>,
        t: f64,
        free: &[usize],
    ) -> Result<Evaluation, PreloadError> {
        self.evaluate_from(ctx, t, free, None).await
    }

    /// [`StrandRun::evaluate`] from `start` when given, instead of the start the ramp position
    /// chooses (the groom at full load, else the last settled state).
    async fn evaluate_from(
        &mut self,
        ctx: &Context<'_>,
        t: f64,
        free: &[usize],
        start: Option<&StrandState>,
    ) -> Result<Evaluation, PreloadError> {
        let held_up_to = free.last().copied().unwrap_or(0).max(self.failsafe);
        let mut free_iter = free.iter().peekable();
        let pins: Vec<Pin> = (1..=held_up_to.min(self.vertex_count() - 1))
            .filter(|&j| {
                let is_free = free_iter.next_if_eq(&&j).is_some();
                !is_free
            })
            .map(|j| Pin {
                vertex: j,
                position: self.goal[j],
            })
            .collect();
        let problem = StrandProblem {
            strand: self.strand,
            rest: &self.rest,
            radii: self.radii.as_deref(),
            units_per_meter: ctx.units_per_meter,
            load: ctx.full_load.scaled(ctx.full_load.factor * t / ctx.steps()),
            clamp: self.clamp,
            pins: &pins,
        };
        // At full load every settle starts from the groom, as `verify` (and a simulation) does:
        // a rest shape is accepted only if the groom settles back onto itself, not merely if
        // the chain of warm starts found an equilibrium near it (an upright strand above the
        // buckling load can have several). Where the artist map freezes the whole strand
        // before full load, its last free step is the one that fixes the rest shape, so it is
        // certified the same way (a map constant at c then is the preload at c times gravity,
        // settle for settle).
        let warm = if start.is_some() {
            start
        } else if t >= self.final_position.min(ctx.steps()) {
            Some(&self.goal_start)
        } else {
            self.warm.as_ref()
        };
        let settled = match &ctx.rounds {
            None => ctx.settle.settle_strand(&problem, warm)?,
            Some(slots) => {
                LockStepSettle {
                    slot: &slots[self.strand],
                    request: Some(OwnedProblem::of(&BatchEntry { problem, warm })),
                }
                .await?
            }
        };
        ctx.progress.settled();
        self.settle_calls += 1;
        self.solver_iterations += u64::from(settled.report.solver_iterations);
        self.factorizations += u64::from(settled.report.factorizations);
        let cost = match self.phase {
            Phase::Paper => &mut self.cost_by_attempt.paper,
            Phase::Ramp => &mut self.cost_by_attempt.ramp,
            Phase::RampCheck => &mut self.cost_by_attempt.ramp_check,
            Phase::SearchTest => &mut self.cost_by_attempt.search_test,
            Phase::Polish => &mut self.cost_by_attempt.polish,
            Phase::Certificate => &mut self.cost_by_attempt.certificate,
        };
        cost.settles += 1;
        cost.solver_iterations += u64::from(settled.report.solver_iterations);
        self.settle_failures.record(settled.report.status);
        self.final_status = settled.report.status;
        let x = &settled.state.positions;
        if x.len() != self.vertex_count() {
            return Err(PreloadError::Backend {
                strand: self.strand,
                message: format!(
                    "returned {} positions for a strand of {} vertices",
                    x.len(),
                    self.vertex_count()
                ),
            });
        }
        let mut residual: f64 = 0.0;
        for &j in free {
            let d = distance(self.goal[j], x[j]);
            if d.is_nan() {
                // NaN must not hide behind max().
                residual = f64::NAN;
                break;
            }
            residual = residual.max(d);
        }
        Ok(Evaluation {
            settled,
            residual: residual / self.length,
        })
    }

    /// Whether a settle `residual` (over `L`) left a free vertex farther from its goal than
    /// `limit` times the length of the strand's free part, the part that hangs from the last
    /// fail-safe pin (the whole strand without pins): the topple measure of
    /// `fast.topple_limit` and `fast.topple_abandon_limit` (`None`: never).
    fn fell(&self, residual: f64, limit: Option<f64>) -> bool {
        let Some(limit) = limit else {
            return false;
        };
        let free_length = preload_model::polyline_length(&self.goal[self.failsafe..]);
        residual * self.length > limit * free_length
    }

    /// `F⁻¹ (x_goal - x)` at the `free` vertices, from the current rest shape to `x`.
    fn corrections(&self, x: &[[f64; 3]], free: &[usize]) -> Vec<Vec3> {
        let def = StrandDeformation::new(&self.rest, x, self.clamp.tangent);
        free.iter()
            .map(|&j| {
                let dx = sub(self.goal[j], x[j]);
                match &def {
                    Some(d) => d.apply_inverse_at_vertex(j, dx),
                    None => dx,
                }
            })
            .collect()
    }

    /// Everything an attempt leaves behind that a search or a check may have to take back:
    /// rest shape, warm start, residual and status.
    fn solve_state(&self) -> SearchState {
        (
            self.rest.clone(),
            self.warm.clone(),
            self.residual,
            self.final_status,
        )
    }

    /// Go back to `state` (from [`StrandRun::solve_state`]).
    fn restore_state(&mut self, state: &SearchState) {
        self.rest.clone_from(&state.0);
        self.warm.clone_from(&state.1);
        self.residual = state.2;
        self.final_status = state.3;
    }

    /// Mark the strand failed for `why` (the first reason stands).
    fn fail(&mut self, why: StrandFailure) {
        self.failure.get_or_insert(why);
    }

    /// Whether the strand has failed.
    fn failed(&self) -> bool {
        self.failure.is_some()
    }

    /// This strand's report, rest shape and pin flags at the end of the run.
    pub fn finish(self, steps: usize) -> (StrandPreloadReport, Vec<[f64; 3]>, Vec<PinKind>) {
        let t = steps as f64;
        let mut kinds = vec![PinKind::Free; self.vertex_count()];
        for (j, kind) in kinds.iter_mut().enumerate().skip(1) {
            if j <= self.failsafe {
                *kind = PinKind::FailSafe;
            } else if self.map_holds(j, t) {
                *kind = PinKind::Map;
            }
        }
        let outcome = if self.failed() {
            StrandOutcome::Failed
        } else if self.failsafe > 0 {
            StrandOutcome::ConvergedWithPins
        } else {
            StrandOutcome::Converged
        };
        let report = StrandPreloadReport {
            strand: self.strand,
            outcome,
            converged: !self.failed(),
            residual: self.residual,
            length: self.length,
            failsafe_pins: (1..=self.failsafe).collect(),
            map_held: (1..self.vertex_count())
                .filter(|&j| kinds[j] == PinKind::Map)
                .collect(),
            settle_calls: self.settle_calls,
            solver_iterations: self.solver_iterations,
            factorizations: self.factorizations,
            settle_failures: self.settle_failures,
            inner_failures: self.inner_failures,
            ramp_steps: self.ramp_steps,
            rejected_steps: self.rejected_steps,
            pin_searches: self.pin_searches,
            search_tests: self.search_tests,
            ramp_checks: self.ramp_checks,
            cost_by_attempt: self.cost_by_attempt,
            final_status: self.final_status,
            failure: self.failure,
            consistency: self.consistency,
            certificate_status: self.certificate_status,
        };
        (report, self.rest, kinds)
    }
}

/// Each vertex's share of a strand's mass: its Voronoi length (half of each adjacent edge) in
/// `points`, times its radius squared where `radii` are given.
fn mass_shares(points: &[[f64; 3]], radii: Option<&[f64]>) -> Vec<f64> {
    let mut shares = crate::deformation::voronoi_lengths(points);
    if let Some(radii) = radii.filter(|r| r.len() == points.len()) {
        for (share, r) in shares.iter_mut().zip(radii) {
            *share *= r * r;
        }
    }
    shares
}
