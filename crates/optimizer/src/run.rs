//! One strand's optimisation: settles, the paper's damped inner loop, the Anderson-accelerated
//! inner loop, the fail-safe, and the two ramps (paper and adaptive).
//!
//! Ramp positions `t` are measured in paper steps (`0..=steps`, load factor `t / steps`), so that
//! the paper's steps are exact integers and the fast method's halved steps exact dyadic numbers:
//! the artist-map test `t > last_free` is then exact and agrees with the paper's `m < i / n`.

use crate::deformation::{BodyLoad, StrandDeformation};
use crate::report::{
    FailureReason, InnerFailureCounts, PinKind, SettleFailureCounts, StrandFailure, StrandOutcome,
    StrandPreloadReport,
};
use crate::{Method, PreloadError, PreloadSettings, Progress};
use preload_math::vec3::{Vec3, add, distance, is_finite, scale, sub};
use preload_settle::{
    BatchEntry, Clamp, Load, Pin, Settle, SettleError, SettleStatus, StrandProblem, StrandReport,
    StrandSettled, StrandState,
};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};
use std::task::{Context as TaskContext, Poll};

/// What a pin-search test starts from: rest shape, warm start, residual, last settle status.
type SearchState = (Vec<[f64; 3]>, Option<StrandState>, f64, SettleStatus);

/// A pin-search test's start: the state, and the pin count of the converged test that left it
/// (`None`: the state the search began with).
#[derive(Clone, Copy)]
struct TestStart<'s> {
    state: &'s SearchState,
    pins: Option<usize>,
}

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

/// A strand's settle as it waits for its round's batch: the problem (owned, since the strand's
/// task is suspended while the batch runs) and, once the batch is back, the answer.
#[derive(Default)]
pub(crate) struct Slot {
    pub request: Option<SettleRequest>,
    pub answer: Option<Result<StrandSettled, SettleError>>,
}

/// What an accelerated attempt is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AttemptKind {
    /// A ramp step without the pin search, a polish or a damped-fallback pin count: it ends
    /// only by its rejections, its stall window or its cap. A rejected iterate is kept in the
    /// history as a secant of the map (relative to the best iterate), and the next iterate is
    /// the Anderson step from the best one: measured against dropping the history and taking
    /// a damped plain step, the draped 0.3 m groom pins 90 strands (420 vertices) instead of
    /// 122 (620) for 18 % fewer Newton iterations, Ratboy 752 (11,803) instead of 777 (11,981)
    /// for 1.4 % more, Sintel 1 (2) instead of 2 (6); the 10k wavy groom unchanged at 25
    /// points, 10 % more iterations at 100 points (16,290 → 17,990).
    Full,
    /// A ramp step with the pin search (`fast.pin_search`): as `Full`, and it also ends at its
    /// first settle that does not converge (a strand that falls over under the load makes
    /// Newton run to its cap settle after settle) or that the load turned over
    /// (`fast.fall_limit`): the pin search answers both, not a retry.
    Ramp,
    /// A ramp step of a ramp check (`fast.ramp_check_fraction`): as `Ramp`, and the fall test
    /// (`fast.fall_limit`) ends it at any settle, not only the first; the check then halves
    /// its step as after any failed attempt, and searches after `fast.ramp_check_failures` in
    /// a row. The check ramps a strand the search found pins for, near the load it stops
    /// standing at, and an iterate that turned it over does not come back: measured on Ratboy
    /// against the first settle only, 181,171 Newton iterations instead of 198,377, the same
    /// strands pinned (753). The test comes before the safeguard's rejection, so one
    /// overshooting Anderson step ends the attempt where the safeguard might have recovered
    /// from its best iterate: that is the trade measured. Ordinary ramp steps keep the
    /// first-settle test: there the same rule pinned 8 more vertices on the draped 0.3 m
    /// groom for 2.5 % more iterations.
    Check,
    /// A test of the pin search: `fast.search_rejections` rejections end it, and so do a
    /// settle that does not converge and a settle that the load turned the free part over in
    /// (`fast.topple_limit`: the new free vertices cannot stand; at any settle, not only the
    /// first: measured on Ratboy with the checks' rule above, 171,318 Newton iterations
    /// instead of 181,171, 11,935 pinned vertices instead of 11,931; as for `Check`, before
    /// the safeguard's rejection). A test only has to tell a pin count that converges from
    /// one that does not, so a rejection drops the history and halves the plain step, which
    /// ends a failing test sooner (keeping the secants in tests too: Ratboy 177,811 Newton
    /// iterations instead of 163,464 for 11,599 pinned vertices instead of 11,935; the
    /// straight 0.25 m groom 29,751 instead of 29,709 for 6,699 instead of 6,697).
    Test,
}

/// What a test of the pin search is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PinTest {
    /// An accelerated attempt to the loose intermediate tolerance that gives up after
    /// `fast.search_rejections` rejections, a settle that does not converge or one that
    /// toppled the free part (`fast.topple_limit`).
    Quick,
    /// A full attempt to the tolerance.
    Polish,
    /// A polish from the state a quick test at this very count converged to: it does not ask
    /// that test's last settle again.
    PolishOfTested,
}

/// A ramp check under way (`fast.ramp_check_fraction`): the stop it ramps to and the pin
/// search's result there, which its own search must beat.
struct RampCheck {
    stop: f64,
    failsafe: usize,
    state: SearchState,
}

/// An owned [`StrandProblem`] with its warm start.
pub(crate) struct SettleRequest {
    strand: usize,
    rest: Vec<[f64; 3]>,
    radii: Option<Vec<f64>>,
    units_per_meter: f64,
    load: Load,
    clamp: Clamp,
    pins: Vec<Pin>,
    warm: Option<StrandState>,
}

impl SettleRequest {
    fn of(problem: &StrandProblem<'_>, warm: Option<&StrandState>) -> SettleRequest {
        SettleRequest {
            strand: problem.strand,
            rest: problem.rest.to_vec(),
            radii: problem.radii.map(<[f64]>::to_vec),
            units_per_meter: problem.units_per_meter,
            load: problem.load,
            clamp: problem.clamp,
            pins: problem.pins.to_vec(),
            warm: warm.cloned(),
        }
    }

    /// The batch entry this request stands for.
    pub fn entry(&self) -> BatchEntry<'_> {
        BatchEntry {
            problem: StrandProblem {
                strand: self.strand,
                rest: &self.rest,
                radii: self.radii.as_deref(),
                units_per_meter: self.units_per_meter,
                load: self.load,
                clamp: self.clamp,
                pins: &self.pins,
            },
            warm: self.warm.as_ref(),
        }
    }
}

/// A settle of the lock-step drive: the first poll leaves the request in the strand's slot and
/// waits; the driver runs the round's batch and puts the answer there; the next poll takes it.
struct LockStepSettle<'c> {
    slot: &'c Mutex<Slot>,
    request: Option<SettleRequest>,
}

impl Future for LockStepSettle<'_> {
    type Output = Result<StrandSettled, SettleError>;

    fn poll(mut self: std::pin::Pin<&mut Self>, _: &mut TaskContext<'_>) -> Poll<Self::Output> {
        let request = self.request.take();
        // A poisoned slot only means another strand's task panicked; the data is whole.
        let mut slot = self.slot.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(request) = request {
            slot.request = Some(request);
            return Poll::Pending;
        }
        match slot.answer.take() {
            Some(answer) => Poll::Ready(answer),
            None => Poll::Pending,
        }
    }
}

/// How far a preload is, over all strands and threads; the callback hears of it when a strand
/// (or strand-step) finishes and after every settle in between, so that a long strand (pins, a
/// 1,000-point strand) shows it is working. A settle takes far longer than the callback (the
/// CLI's throttles its output), so telling it every settle costs nothing measurable.
pub(crate) struct ProgressState<'a> {
    pub callback: &'a (dyn Fn(&Progress) + Sync),
    pub method: Method,
    pub strands: usize,
    /// Paper: the ramp steps; fast: 1.
    pub steps: usize,
    /// Strand-steps (paper) or strands (fast) finished.
    pub completed: AtomicUsize,
    /// Settles so far.
    pub settles: AtomicU64,
}

impl ProgressState<'_> {
    /// Count one settle and tell the callback.
    fn settled(&self) {
        let n = self.settles.fetch_add(1, Ordering::Relaxed) + 1;
        self.tell(self.completed.load(Ordering::Relaxed), n, false);
    }

    /// Count one finished strand (fast) or strand-step (paper) and tell the callback.
    pub fn completed_one(&self) {
        let c = self.completed.fetch_add(1, Ordering::Relaxed) + 1;
        self.tell(c, self.settles.load(Ordering::Relaxed), true);
    }

    fn tell(&self, completed: usize, settles: u64, finished: bool) {
        let strands = self.strands.max(1);
        // Paper: "step i, d strands done" of the strand-steps completed.
        let (step, strands_done) = match (self.method, completed) {
            (Method::Paper, 0) => (1, 0),
            (Method::Paper, c) => ((c - 1) / strands + 1, (c - 1) % strands + 1),
            (Method::Fast, c) => (1, c),
        };
        (self.callback)(&Progress {
            method: self.method,
            step,
            steps: self.steps,
            strands_done,
            strands: self.strands,
            settles,
            finished,
        });
    }
}

impl Context<'_> {
    fn steps(&self) -> f64 {
        self.settings.steps as f64
    }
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

/// Where an accelerated attempt resumes another one's iteration: the settle of its last
/// iterate (which the new attempt's first settle would repeat) and, where that attempt
/// iterated the map the new one will (the position update), its Anderson history and the
/// iterate before its last, so that the first step of the new attempt is already a
/// secant step.
struct Resume {
    evaluation: Evaluation,
    memory: Option<AndersonMemory>,
}

/// An accelerated attempt's Anderson history and its last accepted iterate before the one
/// it ended at (`z`, `G(z) - z`).
struct AndersonMemory {
    history: AndersonHistory,
    previous: (Vec<f64>, Vec<f64>),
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
    fallbacks: u64,
    pin_searches: u64,
    search_tests: u64,
    ramp_checks: u64,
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
            fallbacks: 0,
            pin_searches: 0,
            search_tests: 0,
            ramp_checks: 0,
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
                    request: Some(SettleRequest::of(&problem, warm)),
                }
                .await?
            }
        };
        ctx.progress.settled();
        self.settle_calls += 1;
        self.solver_iterations += u64::from(settled.report.solver_iterations);
        self.factorizations += u64::from(settled.report.factorizations);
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

    /// The accelerated loop's fixed-point residual `G(X) - X` at the `free` vertices: the rest
    /// shape's change by the update in intrinsic coordinates
    /// ([`crate::deformation::intrinsic_update`], with the moment correction of the gravity
    /// `moment_gravity`) when `intrinsic`, else `F⁻¹ (x_goal - x)`.
    fn fast_corrections(
        &self,
        x: &[[f64; 3]],
        free: &[usize],
        intrinsic: bool,
        moment_gravity: Option<[f64; 3]>,
    ) -> Vec<Vec3> {
        if intrinsic {
            let mut is_free = vec![false; self.vertex_count()];
            for &j in free {
                is_free[j] = true;
            }
            if let Some(updated) = crate::deformation::intrinsic_update(
                &self.rest,
                x,
                self.goal,
                &is_free,
                self.clamp.tangent,
                moment_gravity.map(|acceleration| BodyLoad {
                    acceleration,
                    weights: &self.mass_shares,
                }),
            ) {
                return free
                    .iter()
                    .map(|&j| sub(updated[j], self.rest[j]))
                    .collect();
            }
        }
        self.corrections(x, free)
    }

    /// Whether a settle `residual` (over `L`) left a free vertex farther from its goal than
    /// `limit` times the length of the strand's free part, the part that hangs from the last
    /// fail-safe pin (the whole strand without pins): see `fast.fall_limit` and
    /// `fast.topple_limit`.
    fn fell(&self, residual: f64, limit: f64) -> bool {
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

    /// The paper's damped inner loop at ramp position `t`: settle, stop when the residual is at
    /// most `tolerance`, else `X += α F⁻¹ dx` at the free vertices.
    async fn damped_attempt(
        &mut self,
        ctx: &Context<'_>,
        t: f64,
        tolerance: f64,
    ) -> Result<Attempt, PreloadError> {
        let s = ctx.settings;
        let free = self.free_vertices(t);
        let mut previous = f64::INFINITY;
        let mut increases = 0;
        let mut best = f64::INFINITY;
        let mut since_best = 0;
        for iteration in 0..=s.max_inner_iterations {
            let ev = self.evaluate(ctx, t, &free).await?;
            if !ev.settled.report.status.is_converged() {
                return Ok(Attempt::Failed(FailureReason::SettleStatus));
            }
            if !ev.residual.is_finite() || !ev.settled.state.positions.iter().all(|p| is_finite(*p))
            {
                return Ok(Attempt::Failed(FailureReason::NonFinite));
            }
            // With nothing free the residual is vacuous: keep the one of the step that fixed
            // the rest shape.
            if !free.is_empty() {
                self.residual = ev.residual;
            }
            if ev.residual <= tolerance {
                self.warm = Some(ev.settled.state);
                return Ok(Attempt::Converged);
            }
            if iteration == s.max_inner_iterations {
                return Ok(Attempt::Failed(FailureReason::IterationCap));
            }
            increases = if ev.residual > previous {
                increases + 1
            } else {
                0
            };
            if increases >= s.growth_limit {
                return Ok(Attempt::Failed(FailureReason::Growing));
            }
            previous = ev.residual;
            if ev.residual < 0.99 * best {
                best = ev.residual;
                since_best = 0;
            } else {
                since_best += 1;
                if s.stall_iterations > 0 && since_best >= s.stall_iterations {
                    return Ok(Attempt::Failed(FailureReason::Stalled));
                }
            }
            let corrections = self.corrections(&ev.settled.state.positions, &free);
            for (c, &j) in corrections.into_iter().zip(&free) {
                self.rest[j] = add(self.rest[j], scale(c, s.step_size));
            }
            self.warm = Some(ev.settled.state);
        }
        Ok(Attempt::Failed(FailureReason::IterationCap))
    }

    /// Anderson-accelerated (type II) inner loop at ramp position `t` on the fixed-point map
    /// `G(X) = X + F⁻¹ (x_goal - S(X))` or its form in intrinsic coordinates (see
    /// [`StrandRun::fast_corrections`]; chosen by the first settle), safeguarded: an iterate
    /// that does not lower the best residual (or whose settle fails) is rejected and the next
    /// iterate starts from the best one; consecutive rejections (`growth_limit`, a test's
    /// `fast.search_rejections`) fail the attempt, and so does a best residual that has not
    /// halved in `fast.stall_window` settles. With `resume`, the first settle is its
    /// evaluation instead of a new one (it must be the settle the current rest shape would
    /// get), and the Anderson history starts from its memory where the first settle picks the
    /// map that memory was built on (the position update). What else ends it, and how a
    /// rejection is followed, depends on `kind` (see [`AttemptKind`]). A test that converges
    /// leaves its memory in `test_memory`.
    async fn anderson_attempt(
        &mut self,
        ctx: &Context<'_>,
        t: f64,
        tolerance: f64,
        kind: AttemptKind,
        resume: Option<Resume>,
    ) -> Result<Attempt, PreloadError> {
        let s = ctx.settings;
        let rejection_limit = match kind {
            AttemptKind::Test => s.fast.search_rejections.min(s.growth_limit),
            AttemptKind::Full | AttemptKind::Ramp | AttemptKind::Check => s.growth_limit,
        };
        let status_ends = kind != AttemptKind::Full;
        let beta = s.fast.mixing;
        let free = self.free_vertices(t);
        let mut z = pack(free.iter().map(|&j| &self.rest[j]));
        let mut history = AndersonHistory::new(s.fast.memory);
        let mut previous: Option<(Vec<f64>, Vec<f64>)> = None;
        let (mut reuse, memory) = match resume {
            Some(r) => (Some(r.evaluation), r.memory),
            None => (None, None),
        };
        if let Some(m) = memory {
            // The memory of the test at the same pin count and stop: the same free vertices.
            debug_assert_eq!(m.previous.0.len(), z.len());
            history = m.history;
            previous = Some(m.previous);
        }
        let mut best: Option<(Vec<f64>, Vec<f64>, f64)> = None;
        let mut rejected = 0;
        // The best residual after each settle of this attempt (for `fast.stall_window`).
        let mut best_after: Vec<f64> = Vec::new();
        // Which fixed-point map this attempt iterates (see `fast.intrinsic_above` and
        // `fast.moment_correction`), decided by its first settle so that every secant in the
        // history is one of the same map.
        let mut intrinsic = false;
        let mut moment_corrected = false;
        for settle in 0..s.fast.max_iterations {
            unpack(&z, &free, &mut self.rest);
            let ev = match reuse.take() {
                Some(ev) => ev,
                None => self.evaluate(ctx, t, &free).await?,
            };
            if settle == 0 {
                self.toppled = self.fell(ev.residual, s.fast.topple_limit);
            }
            let fell = match kind {
                AttemptKind::Ramp if settle == 0 => self.fell(ev.residual, s.fast.fall_limit),
                AttemptKind::Check => self.fell(ev.residual, s.fast.fall_limit),
                AttemptKind::Test => self.fell(ev.residual, s.fast.topple_limit),
                AttemptKind::Ramp | AttemptKind::Full => false,
            };
            if fell {
                return Ok(Attempt::Failed(FailureReason::Fell));
            }
            if settle == 0 {
                intrinsic = ev.residual > s.fast.intrinsic_above;
                if intrinsic {
                    // A resumed memory holds secants of the position update only.
                    history.clear();
                    previous = None;
                }
                // Not in the pin search's tests, nor after a topple: there the settled shape's
                // moment is that of a strand falling, not of one holding itself up.
                moment_corrected = intrinsic
                    && s.fast.moment_correction
                    && kind != AttemptKind::Test
                    && !self.toppled;
            }
            let usable = ev.settled.report.status.is_converged()
                && ev.residual.is_finite()
                && ev.settled.state.positions.iter().all(|p| is_finite(*p));
            if usable && ev.residual <= tolerance {
                if !free.is_empty() {
                    self.residual = ev.residual;
                }
                if kind == AttemptKind::Test {
                    self.test_memory = previous
                        .filter(|_| !intrinsic)
                        .map(|previous| AndersonMemory { history, previous });
                }
                self.warm = Some(ev.settled.state);
                return Ok(Attempt::Converged);
            }
            let improved = usable && best.as_ref().is_none_or(|b| ev.residual < b.2);
            let best_now = if improved {
                ev.residual
            } else {
                best.as_ref().map_or(f64::INFINITY, |b| b.2)
            };
            best_after.push(best_now);
            let window = s.fast.stall_window;
            if window > 0 && settle >= window && best_now > 0.5 * best_after[settle - window] {
                // Not halved in `window` settles: this load is not converging at the rate an
                // attempt that gets there does; a halved step or the pin search answers it
                // sooner than the attempt cap would.
                return Ok(Attempt::Failed(FailureReason::Stalled));
            }
            if improved {
                rejected = 0;
                self.residual = ev.residual;
                let g = pack(&self.fast_corrections(
                    &ev.settled.state.positions,
                    &free,
                    intrinsic,
                    moment_corrected.then_some(ctx.full_load.gravity),
                ));
                self.warm = Some(ev.settled.state);
                if let Some((pz, pg)) = &previous {
                    history.push(difference(&z, pz), difference(&g, pg));
                }
                let next = history.step(&z, &g, beta);
                previous = Some((z.clone(), g.clone()));
                best = Some((z, g, ev.residual));
                z = next;
            } else {
                rejected += 1;
                let failure = if usable {
                    FailureReason::Growing
                } else {
                    FailureReason::SettleStatus
                };
                // Without a best iterate (the very first settle failed) there is nothing to fall
                // back on.
                let give_up = rejected >= rejection_limit
                    || (status_ends && !ev.settled.report.status.is_converged());
                let Some((bz, bg, _)) = best.as_ref().filter(|_| !give_up) else {
                    return Ok(Attempt::Failed(failure));
                };
                previous = Some((bz.clone(), bg.clone()));
                if usable && kind != AttemptKind::Test {
                    // The rejected iterate is still a secant of the map: keep it (relative to
                    // the best iterate) and take the Anderson step from the best one.
                    let g = pack(&self.fast_corrections(
                        &ev.settled.state.positions,
                        &free,
                        intrinsic,
                        moment_corrected.then_some(ctx.full_load.gravity),
                    ));
                    history.push(difference(&z, bz), difference(&g, bg));
                    z = history.step(bz, bg, beta);
                } else {
                    history.clear();
                    let damping = beta * 0.5_f64.powi(rejected as i32);
                    z = bz.iter().zip(bg).map(|(a, b)| a + damping * b).collect();
                }
            }
        }
        Ok(Attempt::Failed(FailureReason::IterationCap))
    }

    /// Solve ramp position `t`, pinning free vertices one at a time from the root while the inner
    /// loop fails (each retry starts again from the rest shape and warm start the step began
    /// with). With `accelerated`, each pin count first tries the Anderson loop, then the paper's
    /// damped loop (unless `fast.damped_fallback` is off).
    async fn solve_with_failsafe(
        &mut self,
        ctx: &Context<'_>,
        t: f64,
        tolerance: f64,
        accelerated: bool,
    ) -> Result<(), PreloadError> {
        let saved_rest = self.rest.clone();
        let saved_warm = self.warm.clone();
        loop {
            if accelerated {
                match self
                    .anderson_attempt(ctx, t, tolerance, AttemptKind::Full, None)
                    .await?
                {
                    Attempt::Converged => return Ok(()),
                    Attempt::Failed(reason) => {
                        self.inner_failures.record(reason);
                        self.rest.clone_from(&saved_rest);
                        self.warm.clone_from(&saved_warm);
                    }
                }
            }
            // With `damped_fallback` off the accelerated method goes straight to the pin search.
            if !accelerated || ctx.settings.fast.damped_fallback {
                match self.damped_attempt(ctx, t, tolerance).await? {
                    Attempt::Converged => return Ok(()),
                    Attempt::Failed(reason) => self.inner_failures.record(reason),
                }
            }
            let Some(next_pin) = self.next_failsafe_pin(t) else {
                // Every vertex is held and the settle still fails.
                self.fail(StrandFailure::Unsettled);
                return Ok(());
            };
            if accelerated
                && self
                    .search_failsafe_pins(ctx, t, tolerance, &saved_rest, &saved_warm)
                    .await?
            {
                return Ok(());
            }
            self.failsafe = next_pin;
            self.rest.clone_from(&saved_rest);
            self.warm.clone_from(&saved_warm);
        }
    }

    /// Accelerated fail-safe: find the smallest fail-safe pin count whose Anderson loop converges
    /// at ramp position `t` by galloping (1, 2, 4, ... more pins) and then bisection, instead of
    /// one pin at a time — about `2 log₂ n` attempts instead of up to `n` (Ratboy's upright
    /// strands need 10 to 20 pins). Returns `true` with the state of the converged attempt and
    /// `failsafe` set; `false` (state restored) when even every vertex pinned fails, so that the
    /// paper's one-at-a-time loop decides. Fail-safe pins stay a prefix from the root, as in the
    /// paper.
    async fn search_failsafe_pins(
        &mut self,
        ctx: &Context<'_>,
        t: f64,
        tolerance: f64,
        saved_rest: &[[f64; 3]],
        saved_warm: &Option<StrandState>,
    ) -> Result<bool, PreloadError> {
        // Pins below the first vertex a pin would add are held already.
        let Some(next_pin) = self.next_failsafe_pin(t) else {
            return Ok(false);
        };
        let last = self.vertex_count() - 1;
        let base = self.failsafe;
        // Galloping: `failed` fails, `ok` converges.
        let mut failed = (next_pin - 1).max(base);
        let mut step = 1;
        let mut ok = loop {
            let pins = (failed + step).min(last);
            if pins <= failed {
                self.failsafe = base;
                self.rest.copy_from_slice(saved_rest);
                self.warm.clone_from(saved_warm);
                return Ok(false);
            }
            if self
                .gallop_attempt(ctx, t, tolerance, pins, saved_rest, saved_warm)
                .await?
            {
                break pins;
            }
            failed = pins;
            step *= 2;
        };
        // Everything a converged attempt leaves behind, so that a later failed bisection attempt
        // cannot leak its residual or status into the result.
        let mut state = self.solve_state();
        while ok - failed > 1 {
            let mid = failed + (ok - failed) / 2;
            if self
                .gallop_attempt(ctx, t, tolerance, mid, saved_rest, saved_warm)
                .await?
            {
                ok = mid;
                state = self.solve_state();
            } else {
                failed = mid;
            }
        }
        self.failsafe = ok;
        self.restore_state(&state);
        Ok(true)
    }

    /// One attempt of the accelerated fail-safe with `pins` fail-safe pins, from the state the
    /// step began with: `true` when its Anderson loop converges.
    async fn gallop_attempt(
        &mut self,
        ctx: &Context<'_>,
        t: f64,
        tolerance: f64,
        pins: usize,
        saved_rest: &[[f64; 3]],
        saved_warm: &Option<StrandState>,
    ) -> Result<bool, PreloadError> {
        self.failsafe = pins;
        self.rest.copy_from_slice(saved_rest);
        self.warm.clone_from(saved_warm);
        match self
            .anderson_attempt(ctx, t, tolerance, AttemptKind::Full, None)
            .await?
        {
            Attempt::Converged => Ok(true),
            Attempt::Failed(reason) => {
                self.inner_failures.record(reason);
                Ok(false)
            }
        }
    }

    /// Fast fail-safe (`fast.pin_search`): the smallest fail-safe pin count (at least the
    /// current one, pins stay) whose accelerated loop converges at the mandatory stop `stop`,
    /// found once there instead of raised step by step with the load.
    ///
    /// Bisection over `failsafe..=last` (`last`: every vertex after the root pinned, which
    /// holds the whole strand) on "a test converges". A test is an accelerated attempt at
    /// `stop` to the loose `fast.intermediate_tolerance`, failed after
    /// `fast.search_rejections` consecutive rejected iterates (the settle status not converged,
    /// or the residual not lowered); it starts from the rest shape (and warm start) of the
    /// smallest count that converged so far, so the part of the strand that count left free is
    /// preloaded already and only the vertices it pinned are new (their edges first get that
    /// preload extended onto them, `fast.extend_preload`): a continuation in the pin count,
    /// which needs no load ramp. The count found is then polished to `tolerance` from its
    /// rest shape; where that fails, counts above it are tried in turn (each a full-limit
    /// attempt at `tolerance`). Returns with `failsafe`, rest shape, warm start, residual and
    /// status of the accepted attempt, or `failed` when even the whole strand pinned does not
    /// converge.
    ///
    /// With `below`, only counts below it are searched (a ramp check's own search, which only
    /// matters where it pins fewer than the first search did), and `failed` means that none of
    /// them converged.
    async fn search_pins_at_stop(
        &mut self,
        ctx: &Context<'_>,
        stop: f64,
        tolerance: f64,
        below: Option<usize>,
    ) -> Result<(), PreloadError> {
        self.pin_searches += 1;
        // The counts searched are `failsafe..end`: up to every vertex after the root pinned
        // (which holds the whole strand), or below `below`.
        let end = below.map_or(self.vertex_count(), |b| b.min(self.vertex_count()));
        if end <= self.failsafe {
            self.fail(StrandFailure::Unsettled);
            return Ok(());
        }
        let last = end - 1;
        // The state every test starts from: the smallest count that converged so far (its rest
        // shape, warm start, residual and status), else the state the search began with.
        let mut from = self.solve_state();
        // Invariant: the smallest converging count lies in `lo..=hi` (if any does); `hi`
        // converged loosely (from `from`), or is `last` and untested.
        let (mut lo, mut hi) = (self.failsafe, last);
        let mut hi_tested = false;
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self
                .pin_test(
                    ctx,
                    stop,
                    tolerance,
                    mid,
                    PinTest::Quick,
                    TestStart {
                        state: &from,
                        pins: hi_tested.then_some(hi),
                    },
                )
                .await?
            {
                hi = mid;
                hi_tested = true;
                from = self.solve_state();
            } else {
                lo = mid + 1;
            }
        }
        // Polish `hi` to the tolerance (a loose test that already met it is accepted as it
        // is); where it does not get there, more pins, one at a time, each with the full limit.
        let mut pins = hi;
        loop {
            let converged = if hi_tested && pins == hi && from.2 <= tolerance {
                self.restore_state(&from);
                self.failsafe = pins;
                true
            } else {
                let kind = if hi_tested && pins == hi {
                    PinTest::PolishOfTested
                } else {
                    PinTest::Polish
                };
                self.pin_test(
                    ctx,
                    stop,
                    tolerance,
                    pins,
                    kind,
                    TestStart {
                        state: &from,
                        pins: hi_tested.then_some(hi),
                    },
                )
                .await?
            };
            if converged {
                return Ok(());
            }
            if pins == last {
                self.fail(StrandFailure::Unsettled);
                return Ok(());
            }
            pins += 1;
        }
    }

    /// One test of the pin search at `stop` with `pins` fail-safe pins, from `start` (see
    /// [`PinTest`]). `true` when it converges. Where it frees vertices that `start`'s count
    /// held, their edges first get the preload of the free part extended onto them
    /// (`fast.extend_preload`).
    async fn pin_test(
        &mut self,
        ctx: &Context<'_>,
        stop: f64,
        tolerance: f64,
        pins: usize,
        test: PinTest,
        start: TestStart<'_>,
    ) -> Result<bool, PreloadError> {
        let s = ctx.settings;
        let from = start.state;
        self.failsafe = pins;
        self.restore_state(from);
        self.search_tests += 1;
        // Not where the artist map holds a vertex at the stop: the extension rebuilds the rest
        // shape from the root, and a map-held vertex must keep its rest position.
        if s.fast.extend_preload
            && let Some(held) = start.pins
            && (pins + 1..self.vertex_count()).all(|j| !self.map_holds(j, stop))
            && let Some(extended) = crate::deformation::extend_preload(
                &self.rest,
                self.goal,
                self.radii.as_deref(),
                pins + 1,
                held + 1,
                self.clamp.tangent,
                BodyLoad {
                    acceleration: ctx.full_load.gravity,
                    weights: &self.mass_shares,
                },
            )
        {
            self.rest = extended;
        }
        let (tol, kind) = if test == PinTest::Quick {
            (
                s.fast.intermediate_tolerance.max(tolerance),
                AttemptKind::Test,
            )
        } else {
            (tolerance, AttemptKind::Full)
        };
        // A polish of the count the last converged test was at, at a stop where every settle
        // starts from the groom, would repeat that test's last settle: the same rest shape,
        // pins, load and start. Its result is in `from` (the warm start is that settle's
        // state), so the polish starts from it instead, and goes on with that test's Anderson
        // history (`fast.resume_polish`).
        let last = self.vertex_count() - 1;
        let resume = (test == PinTest::PolishOfTested
            && pins < last
            && stop >= self.final_position.min(ctx.steps()))
        .then(|| from.1.clone())
        .flatten()
        .map(|state| Resume {
            evaluation: Evaluation {
                settled: StrandSettled {
                    state,
                    report: StrandReport {
                        status: from.3,
                        ..StrandReport::default()
                    },
                },
                residual: from.2,
            },
            memory: self.test_memory.take().filter(|_| s.fast.resume_polish),
        });
        match self.anderson_attempt(ctx, stop, tol, kind, resume).await? {
            Attempt::Converged => Ok(true),
            Attempt::Failed(reason) => {
                self.inner_failures.record(reason);
                Ok(false)
            }
        }
    }

    /// Paper method, outer step `i` (1-based).
    pub async fn paper_step(&mut self, ctx: &Context<'_>, i: usize) {
        if !self.active() {
            return;
        }
        match self
            .solve_with_failsafe(ctx, i as f64, ctx.settings.tolerance, false)
            .await
        {
            Ok(()) => self.ramp_steps += u64::from(!self.failed()),
            Err(e) => self.error = Some(e),
        }
    }

    /// Fast method: the whole adaptive ramp of this strand.
    pub async fn fast(&mut self, ctx: &Context<'_>) {
        if let Err(e) = self.fast_ramp(ctx).await {
            self.error = Some(e);
        }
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

    /// The secant predictor of the adaptive ramp: the free vertices' rest positions at `target`
    /// extrapolated from `saved_rest` at `t` and the rest shape at the accepted position before
    /// it (`previous`, if any).
    fn predict_rest(
        &mut self,
        previous: Option<&(f64, Vec<[f64; 3]>)>,
        t: f64,
        target: f64,
        saved_rest: &[[f64; 3]],
    ) {
        if let Some((t_prev, rest_prev)) = previous {
            let w = (target - t) / (t - t_prev);
            for j in self.free_vertices(target) {
                self.rest[j] = add(saved_rest[j], scale(sub(saved_rest[j], rest_prev[j]), w));
            }
        }
    }

    async fn fast_ramp(&mut self, ctx: &Context<'_>) -> Result<(), PreloadError> {
        let s = ctx.settings;
        let n = ctx.steps();
        // The ramp goes on to full load after the map has frozen every vertex: the rest shape
        // no longer changes, but those settles (released, from the groom) certify that the
        // strand stands there, and call the fail-safe where it does not, as verify would find.
        // Mandatory, tight stops: the last free step of every map value, and full load, so that
        // map-held vertices freeze exactly where the paper freezes them.
        let mut stops: Vec<f64> = self.last_free[1..]
            .iter()
            .copied()
            .filter(|&v| v > 0.0 && v < n)
            .collect();
        stops.push(n);
        stops.sort_by(f64::total_cmp);
        stops.dedup();
        let mut t = 0.0;
        let mut dt = (s.fast.initial_step * n).max(1.0);
        // The last accepted ramp position and its rest shape (for the predictor).
        let mut previous: Option<(f64, Vec<[f64; 3]>)> = None;
        // Failed attempts since the last accepted step (see `search_after_rejections`).
        let mut failed_in_a_row = 0;
        // A ramp check under way: the search's result it must beat (see `ramp_check_fraction`).
        let mut check: Option<RampCheck> = None;
        while t < n && self.active() {
            let next_stop = stops.iter().copied().find(|&v| v > t).unwrap_or(n);
            let target = (t + dt).min(next_stop);
            let tolerance = if target == next_stop {
                s.tolerance
            } else {
                s.fast.intermediate_tolerance.max(s.tolerance)
            };
            let saved_rest = self.rest.clone();
            let saved_warm = self.warm.clone();
            if s.fast.predictor {
                self.predict_rest(previous.as_ref(), t, target, &saved_rest);
            }
            match self
                .anderson_attempt(
                    ctx,
                    target,
                    tolerance,
                    if !s.fast.pin_search {
                        AttemptKind::Full
                    } else if check.is_some() {
                        AttemptKind::Check
                    } else {
                        AttemptKind::Ramp
                    },
                    None,
                )
                .await?
            {
                Attempt::Converged => {
                    previous = Some((t, saved_rest));
                    t = target;
                    self.ramp_steps += 1;
                    // A ramp check's step does not grow again: the check ramps a strand near
                    // the load it stops standing at, where a step that had to be halved once
                    // fails again when doubled. Measured against doubling (Newton iterations;
                    // strands, vertices pinned): Ratboy 171,318 → 166,670 (753, 11,935 both),
                    // draped on the head sphere, all 400 strands (qp) 120,769 → 119,183 (107,
                    // 463 both), Sintel 12,240 → 11,699, draped without the sphere 343,971 →
                    // 332,537 (91 strands both; 434 → 440 vertices).
                    if check.is_none() {
                        dt = (dt * 2.0).min(n);
                    }
                    failed_in_a_row = 0;
                    if check.as_ref().is_some_and(|c| c.stop == t) {
                        // The ramp carried the strand to the stop without the search's pins.
                        check = None;
                    }
                }
                Attempt::Failed(reason) => {
                    self.inner_failures.record(reason);
                    self.rest = saved_rest;
                    self.warm = saved_warm;
                    let tried = target - t;
                    failed_in_a_row += 1;
                    // A strand that the load turned over (see `fast.fall_limit` and
                    // `fast.topple_limit`) needs pins, not a smaller load step.
                    let fell = reason == FailureReason::Fell || self.toppled;
                    let search_now = if check.is_some() {
                        failed_in_a_row >= s.fast.ramp_check_failures
                    } else if s.fast.search_after_rejections == 0 || fell {
                        target == next_stop
                    } else {
                        failed_in_a_row > s.fast.search_after_rejections
                    };
                    if s.fast.pin_search && (search_now || tried / 2.0 < 1.0) {
                        failed_in_a_row = 0;
                        // A failed stop (or a step at the paper's resolution): search the pin
                        // count once, at the stop, and go there (no halving down to the load
                        // the strand still stands at).
                        let before = self.rest.clone();
                        let unpinned = self.solve_state();
                        let base = self.failsafe;
                        self.search_pins_at_stop(
                            ctx,
                            next_stop,
                            s.tolerance,
                            check.as_ref().map(|c| c.failsafe),
                        )
                        .await?;
                        // Only the search's own polish resumes a test's history (tests run
                        // only in searches): drop what is left for the rest of the run.
                        self.test_memory = None;
                        if let Some(first) = check.take() {
                            // The ramp check's own search, from where its ramp got to, over the
                            // counts below the first search's: keep the first search's result
                            // unless it found one.
                            debug_assert!(self.failed() || self.failsafe < first.failsafe);
                            if self.failed() {
                                self.failure = None;
                                self.failsafe = first.failsafe;
                                self.restore_state(&first.state);
                            }
                        } else if !self.failed() {
                            let added = self.failsafe - base;
                            let last = (self.vertex_count() - 1) as f64;
                            if added > 0
                                && s.fast.ramp_check_failures > 0
                                && added as f64 <= s.fast.ramp_check_fraction * last
                            {
                                // Few pins: the strand stands nearly on its own, where a load
                                // ramp (which preloads the root side step by step, as the pin
                                // continuation cannot) may carry it with fewer or none. Go on
                                // from where the failed step began with the pins from before,
                                // halving the step as a rejected one.
                                check = Some(RampCheck {
                                    stop: next_stop,
                                    failsafe: self.failsafe,
                                    state: self.solve_state(),
                                });
                                self.ramp_checks += 1;
                                self.failsafe = base;
                                self.restore_state(&unpinned);
                                self.rejected_steps += 1;
                                dt = tried / 2.0;
                                continue;
                            }
                        }
                        if self.failed() {
                            break;
                        }
                        previous = Some((t, before));
                        t = next_stop;
                        self.ramp_steps += 1;
                        dt = dt.max(1.0);
                        if self.failsafe == self.vertex_count() - 1 {
                            // Pinned entirely: nothing is left to preload or to certify.
                            break;
                        }
                    } else if tried / 2.0 >= 1.0 {
                        self.rejected_steps += 1;
                        dt = tried / 2.0;
                    } else {
                        // Already at the paper's resolution: its damped loop and the fail-safe.
                        self.fallbacks += 1;
                        let before = self.rest.clone();
                        self.solve_with_failsafe(ctx, target, tolerance, true)
                            .await?;
                        if self.failed() {
                            break;
                        }
                        previous = Some((t, before));
                        t = target;
                        self.ramp_steps += 1;
                        dt = 1.0;
                    }
                }
            }
        }
        Ok(())
    }

    /// The strand's certificate, at the end of its run: a strand the fail-safe pinned at every
    /// vertex fails (the box did not converge even with one free segment); any other strand
    /// that converged is settled once more at full load, in the configuration of its last
    /// settle, from the second start of [`crate::certificate`], and fails unless that answer
    /// converged and lies within the tolerance of the last settle's (from the groom). The rest
    /// shape is not changed.
    pub async fn certify(&mut self, ctx: &Context<'_>) {
        if !self.active() {
            return;
        }
        if self.failsafe + 1 >= self.vertex_count() {
            self.fail(StrandFailure::FullyPinned);
            return;
        }
        let t = ctx.steps();
        let free = self.free_vertices(t);
        // The statuses the run ends with are its own, not the certificate's settles'.
        let final_status = self.final_status;
        // The last accepted settle, at full load from the groom (settled again should a run
        // ever end without one).
        let first = match self.warm.as_ref() {
            Some(w) => w.positions.clone(),
            None => match self.evaluate(ctx, t, &free).await {
                Ok(ev) => ev.settled.state.positions,
                Err(e) => {
                    self.error = Some(e);
                    return;
                }
            },
        };
        let start = StrandState {
            positions: crate::certificate::second_start(
                self.goal,
                &self.rest,
                self.failsafe,
                self.clamp.tangent,
            ),
            internal: Vec::new(),
        };
        let ev = match self.evaluate_from(ctx, t, &free, Some(&start)).await {
            Ok(ev) => ev,
            Err(e) => {
                self.error = Some(e);
                return;
            }
        };
        let difference = crate::certificate::largest_difference(
            &first,
            &ev.settled.state.positions,
            self.length,
        );
        self.consistency = Some(difference);
        self.certificate_status = Some(ev.settled.report.status);
        self.final_status = final_status;
        if !(ev.settled.report.status.is_converged()
            && crate::certificate::consistent(difference, ctx.settings.tolerance))
        {
            self.fail(StrandFailure::Inconsistent);
        }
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
            fallbacks: self.fallbacks,
            pin_searches: self.pin_searches,
            search_tests: self.search_tests,
            ramp_checks: self.ramp_checks,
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

fn pack<'p>(points: impl IntoIterator<Item = &'p [f64; 3]>) -> Vec<f64> {
    points.into_iter().flat_map(|p| p.iter().copied()).collect()
}

/// Write `z` (as [`pack`] made it) back into `points` at `indices`.
fn unpack(z: &[f64], indices: &[usize], points: &mut [[f64; 3]]) {
    for (&j, c) in indices.iter().zip(z.chunks_exact(3)) {
        points[j] = [c[0], c[1], c[2]];
    }
}

fn difference(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

/// The differences of the last iterates and fixed-point residuals, oldest first.
struct AndersonHistory {
    memory: usize,
    dz: VecDeque<Vec<f64>>,
    dg: VecDeque<Vec<f64>>,
}

impl AndersonHistory {
    fn new(memory: usize) -> AndersonHistory {
        AndersonHistory {
            memory,
            dz: VecDeque::new(),
            dg: VecDeque::new(),
        }
    }

    fn clear(&mut self) {
        self.dz.clear();
        self.dg.clear();
    }

    fn push(&mut self, dz: Vec<f64>, dg: Vec<f64>) {
        if self.dz.len() == self.memory {
            self.dz.pop_front();
            self.dg.pop_front();
        }
        self.dz.push_back(dz);
        self.dg.push_back(dg);
    }

    /// Type-II Anderson step: `γ = argmin |g - ΔG γ|`, `z + β g - (ΔZ + β ΔG) γ`. The least-squares
    /// problem is solved by modified Gram-Schmidt QR; while it is ill-conditioned the oldest
    /// column is dropped.
    fn step(&mut self, z: &[f64], g: &[f64], beta: f64) -> Vec<f64> {
        loop {
            let m = self.dg.len();
            if m == 0 {
                return z.iter().zip(g).map(|(a, b)| a + beta * b).collect();
            }
            if let Some(gamma) = least_squares(&self.dg, g) {
                let mut out: Vec<f64> = z.iter().zip(g).map(|(a, b)| a + beta * b).collect();
                for (k, gk) in gamma.iter().enumerate() {
                    for (i, o) in out.iter_mut().enumerate() {
                        *o -= gk * (self.dz[k][i] + beta * self.dg[k][i]);
                    }
                }
                return out;
            }
            self.dz.pop_front();
            self.dg.pop_front();
        }
    }
}

/// Least squares `min |b - A γ|` for the columns `a` by modified Gram-Schmidt, or `None` when the
/// columns are nearly dependent (a diagonal of R below 1e-10 of the largest column norm).
fn least_squares(a: &VecDeque<Vec<f64>>, b: &[f64]) -> Option<Vec<f64>> {
    let m = a.len();
    let mut q: Vec<Vec<f64>> = a.iter().cloned().collect();
    let mut r = vec![vec![0.0; m]; m];
    let largest = a
        .iter()
        .map(|c| c.iter().map(|x| x * x).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    if !(largest > 0.0 && largest.is_finite()) {
        return None;
    }
    for k in 0..m {
        for i in 0..k {
            let d: f64 = q[i].iter().zip(&q[k]).map(|(x, y)| x * y).sum();
            r[i][k] = d;
            let (head, tail) = q.split_at_mut(k);
            for (y, x) in tail[0].iter_mut().zip(&head[i]) {
                *y -= d * x;
            }
        }
        let norm = q[k].iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm.is_nan() || norm <= 1e-10 * largest {
            return None;
        }
        r[k][k] = norm;
        for x in &mut q[k] {
            *x /= norm;
        }
    }
    let rhs: Vec<f64> = q
        .iter()
        .map(|c| c.iter().zip(b).map(|(x, y)| x * y).sum())
        .collect();
    let mut gamma = vec![0.0; m];
    for k in (0..m).rev() {
        let mut v = rhs[k];
        for i in k + 1..m {
            v -= r[k][i] * gamma[i];
        }
        gamma[k] = v / r[k][k];
    }
    gamma.iter().all(|x| x.is_finite()).then_some(gamma)
}
