//! Mock `Settle` boxes whose inverse is known analytically, for the optimizer's tests.
//!
//! None of them knows anything about the optimizer: each maps a rest shape, a load, a clamp and
//! pins to a "settled" shape by a fixed rule.

#![allow(dead_code)]

use preload_model::Groom;
use preload_settle::{
    Load, Settle, SettleError, SettleStatus, StrandProblem, StrandReport, StrandSettled,
    StrandState,
};
use std::sync::atomic::{AtomicU64, Ordering};

// Not every test binary that includes this module uses every helper.
#[allow(unused_imports)]
pub use preload_math::vec3::{Vec3 as V3, add, distance as dist, norm, scale, sub};

/// Rotation about +z by `angle`.
pub fn rot_z(v: V3, angle: f64) -> V3 {
    let (s, c) = angle.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

/// How many vertices `1..=p` are pinned (the pinned prefix from the root).
pub fn pinned_prefix(problem: &StrandProblem<'_>) -> usize {
    let mut p = 0;
    for pin in problem.pins {
        if pin.vertex == p + 1 {
            p += 1;
        } else {
            break;
        }
    }
    p
}

fn settled(positions: Vec<V3>, status: SettleStatus) -> StrandSettled {
    StrandSettled {
        state: StrandState {
            positions,
            internal: Vec::new(),
        },
        report: StrandReport {
            status,
            solver_iterations: 2,
            factorizations: 1,
            ..Default::default()
        },
    }
}

/// Apply the problem's pins to `x` (pinned vertices sit at their pin positions).
fn apply_pins(problem: &StrandProblem<'_>, x: &mut [V3]) {
    for pin in problem.pins {
        x[pin.vertex] = pin.position;
    }
}

/// `impl Settle` for a mock box from its name and the body of its `settle_strand` (with `this`
/// for `self`): the boxes differ only there.
macro_rules! mock_settle {
    ($box:ty, $name:literal, |$this:ident, $problem:ident, $warm:ident| $body:block) => {
        impl Settle for $box {
            fn name(&self) -> String {
                $name.into()
            }

            fn settle_strand(
                &self,
                $problem: &StrandProblem<'_>,
                $warm: Option<&StrandState>,
            ) -> Result<StrandSettled, SettleError> {
                let $this = self;
                $body
            }
        }
    };
}

/// A linear sag: `x_j = X_j + c · a · w_j` with `a` the effective acceleration and
/// `w_j = Σ_{k=1..=j} (n − k)` (the vertices distal to each edge up to vertex j). Pinned vertices
/// sit at their pins, the root at the clamp. Exact inverse: `X_j = x_goal_j − c · a · w_j`.
pub struct SagBox {
    /// Compliance, s² (displacement per unit acceleration and unit weight count).
    pub c: f64,
    pub calls: AtomicU64,
}

impl SagBox {
    pub fn new(c: f64) -> SagBox {
        SagBox {
            c,
            calls: AtomicU64::new(0),
        }
    }

    /// `w_j` of a strand of `n` vertices.
    pub fn weight(n: usize, j: usize) -> f64 {
        (1..=j).map(|k| (n - k) as f64).sum()
    }

    /// The displacement of vertex j under `load`.
    pub fn sag(&self, load: &Load, n: usize, j: usize) -> V3 {
        scale(load.acceleration(), self.c * Self::weight(n, j))
    }
}

mock_settle!(SagBox, "mock/sag", |this, problem, _warm| {
    this.calls.fetch_add(1, Ordering::Relaxed);
    let n = problem.rest.len();
    let mut x: Vec<V3> = (0..n)
        .map(|j| add(problem.rest[j], this.sag(&problem.load, n, j)))
        .collect();
    x[0] = problem.clamp.root;
    apply_pins(problem, &mut x);
    Ok(settled(x, SettleStatus::Converged))
});

/// A crude nonlinear rod: every edge is rotated about +z by `−θ_k` and stretched by `1 + σ_k`,
/// with `θ_k = c·|a|·d_k`, `σ_k = stretch·|a|·d_k`, `d_k = n − 1 − k` the vertices distal to edge
/// k. The chain is rebuilt from the clamp root; a pinned vertex jumps to its pin and the chain
/// continues from there. Exact inverse: `ē_k = R_z(θ_k) e_k / (1 + σ_k)`.
pub struct BendBox {
    /// Bend compliance, rad per (m/s²) per distal vertex.
    pub c: f64,
    /// Stretch compliance, per (m/s²) per distal vertex.
    pub stretch: f64,
    pub calls: AtomicU64,
}

impl BendBox {
    pub fn new(c: f64, stretch: f64) -> BendBox {
        BendBox {
            c,
            stretch,
            calls: AtomicU64::new(0),
        }
    }

    fn angle_and_stretch(&self, load: &Load, n: usize, k: usize) -> (f64, f64) {
        let a = norm(load.acceleration());
        let d = (n - 1 - k) as f64;
        (self.c * a * d, 1.0 + self.stretch * a * d)
    }

    /// The chain from the clamp root with the given pins.
    pub fn shape(&self, problem: &StrandProblem<'_>) -> Vec<V3> {
        let n = problem.rest.len();
        let mut x = vec![problem.clamp.root; n];
        let mut pins = problem.pins.iter().peekable();
        for k in 0..n - 1 {
            let (theta, s) = self.angle_and_stretch(&problem.load, n, k);
            let rest_edge = sub(problem.rest[k + 1], problem.rest[k]);
            x[k + 1] = add(x[k], scale(rot_z(rest_edge, -theta), s));
            if let Some(pin) = pins.peek()
                && pin.vertex == k + 1
            {
                x[k + 1] = pin.position;
                pins.next();
            }
        }
        x
    }

    /// The exact rest shape whose settle under `load` (no pins) is `goal`.
    pub fn inverse(&self, goal: &[V3], load: &Load) -> Vec<V3> {
        let n = goal.len();
        let mut rest = vec![goal[0]; n];
        for k in 0..n - 1 {
            let (theta, s) = self.angle_and_stretch(load, n, k);
            let e = sub(goal[k + 1], goal[k]);
            rest[k + 1] = add(rest[k], scale(rot_z(e, theta), 1.0 / s));
        }
        rest
    }
}

mock_settle!(BendBox, "mock/bend", |this, problem, _warm| {
    this.calls.fetch_add(1, Ordering::Relaxed);
    Ok(settled(this.shape(problem), SettleStatus::Converged))
});

/// A planar rod under a moment that does not depend on its shape: in the xy-plane every edge
/// turns from its parent by `−c·|a|` more than it does at rest (edge `k` turns by
/// `−c·|a|·(k + 1)` in all), lengths unchanged, so the tip of a long strand swings through a
/// large angle while every edge's local shape changes by the same small amount. The chain is
/// rebuilt from the clamp root; a pinned vertex jumps to its pin. Exact inverse: the goal with
/// every edge `k` turned by `+c·|a|·(k + 1)`.
pub struct MomentBox {
    /// Turn per edge, rad per (m/s²).
    pub c: f64,
    pub calls: AtomicU64,
}

impl MomentBox {
    pub fn new(c: f64) -> MomentBox {
        MomentBox {
            c,
            calls: AtomicU64::new(0),
        }
    }
}

mock_settle!(MomentBox, "mock/moment", |this, problem, _warm| {
    this.calls.fetch_add(1, Ordering::Relaxed);
    let n = problem.rest.len();
    let turn = this.c * norm(problem.load.acceleration());
    let mut x = vec![problem.clamp.root; n];
    for k in 0..n - 1 {
        let rest_edge = sub(problem.rest[k + 1], problem.rest[k]);
        x[k + 1] = add(x[k], rot_z(rest_edge, -turn * (k + 1) as f64));
    }
    apply_pins(problem, &mut x);
    Ok(settled(x, SettleStatus::Converged))
});

/// A "buckling" strand on top of [`BendBox`]: above `critical_factor` of the load, unless the
/// first `support` vertices are pinned, everything beyond the first free vertex hangs straight
/// down from it in segments of `segment`, whatever the rest shape (a rest shape alone cannot hold
/// it). The settle still reports convergence: only the residual shows the trouble.
pub struct BucklingBox {
    pub inner: BendBox,
    pub critical_factor: f64,
    pub support: usize,
    pub segment: f64,
}

mock_settle!(BucklingBox, "mock/buckling", |this, problem, warm| {
    let mut out = this.inner.settle_strand(problem, warm)?;
    let p = pinned_prefix(problem);
    if problem.load.factor > this.critical_factor && p < this.support {
        let x = &mut out.state.positions;
        let first_free = p + 1;
        for j in first_free + 1..x.len() {
            x[j] = add(
                x[first_free],
                [0.0, -this.segment * (j - first_free) as f64, 0.0],
            );
        }
        apply_pins(problem, x);
    }
    Ok(out)
});

/// The buckling box of the fail-safe tests: a mild bend that buckles above half the load
/// unless three vertices are pinned.
pub fn buckling() -> BucklingBox {
    BucklingBox {
        inner: BendBox::new(0.004, 0.0),
        critical_factor: 0.5,
        support: 3,
        segment: 0.1,
    }
}

/// A strand that needs more pins the heavier the load, as an upright strand above Greenhill's
/// load does: at load factor `λ` it needs the first `support(λ) = ceil(full_support · λ)`
/// vertices pinned once `λ > onset` (none below). With fewer, `status` `None` makes everything
/// beyond the first free vertex hang straight down from it (the settle says converged: only
/// the residual shows it), `Some(status)` makes the settle report that status instead (the
/// shape of [`BendBox`]). The minimal pin count at full load is `full_support`.
pub struct RisingSupportBox {
    pub inner: BendBox,
    pub onset: f64,
    pub full_support: usize,
    pub status: Option<SettleStatus>,
}

impl RisingSupportBox {
    /// Pins needed at load factor `factor`.
    pub fn support(&self, factor: f64) -> usize {
        if factor > self.onset {
            (self.full_support as f64 * factor).ceil() as usize
        } else {
            0
        }
    }
}

mock_settle!(
    RisingSupportBox,
    "mock/rising-support",
    |this, problem, warm| {
        let mut out = this.inner.settle_strand(problem, warm)?;
        let p = pinned_prefix(problem);
        if p < this.support(problem.load.factor) {
            match this.status {
                Some(status) => out.report.status = status,
                None => {
                    let x = &mut out.state.positions;
                    let first_free = p + 1;
                    for j in first_free + 1..x.len() {
                        x[j] = add(x[first_free], [0.0, -0.05 * (j - first_free) as f64, 0.0]);
                    }
                    apply_pins(problem, x);
                }
            }
        }
        Ok(out)
    }
);

/// A strand that stands without pins but needs a load ramp to get there, as a strand near its
/// critical load does: on top of [`BendBox`], the settle reports `IterationCap` when the load
/// factor exceeds by more than `max_jump` the load its rest shape's first edge is preloaded
/// for (read off the edge's angle to the clamp tangent, which the bend box makes
/// `c |a| λ (n − 1)`), unless the first vertex is pinned.
pub struct RampNeedingBox {
    pub inner: BendBox,
    pub max_jump: f64,
}

mock_settle!(
    RampNeedingBox,
    "mock/ramp-needing",
    |this, problem, warm| {
        let mut out = this.inner.settle_strand(problem, warm)?;
        let n = problem.rest.len();
        let edge = sub(problem.rest[1], problem.rest[0]);
        let t = problem.clamp.tangent;
        let cos = (edge[0] * t[0] + edge[1] * t[1] + edge[2] * t[2]) / (norm(edge) * norm(t));
        let preloaded_for = cos.clamp(-1.0, 1.0).acos() / (this.inner.c * 9.81 * (n - 1) as f64);
        if pinned_prefix(problem) == 0 && problem.load.factor - preloaded_for > this.max_jump {
            out.report.status = SettleStatus::IterationCap;
        }
        Ok(out)
    }
);

/// [`BendBox`] whose settle reports `IterationCap` above `above_factor` of the load unless the
/// first `support` vertices are pinned (`support == usize::MAX`: never recovers).
pub struct StatusBox {
    pub inner: BendBox,
    pub above_factor: f64,
    pub support: usize,
}

mock_settle!(StatusBox, "mock/status", |this, problem, warm| {
    let mut out = this.inner.settle_strand(problem, warm)?;
    if problem.load.factor > this.above_factor && pinned_prefix(problem) < this.support {
        out.report.status = SettleStatus::IterationCap;
    }
    Ok(out)
});

/// The status box of the fail-safe tests: a mild bend whose settle fails above half the load
/// unless `support` vertices are pinned.
pub fn status_box(support: usize) -> StatusBox {
    StatusBox {
        inner: BendBox::new(0.004, 0.0),
        above_factor: 0.5,
        support,
    }
}

/// Rejects one strand as bad input.
pub struct RejectingBox {
    pub inner: SagBox,
    pub bad_strand: usize,
}

mock_settle!(RejectingBox, "mock/rejecting", |this, problem, warm| {
    if problem.strand == this.bad_strand {
        return Err(SettleError::InvalidInput {
            strand: problem.strand,
            vertex: Some(1),
            message: "rejected by the mock".into(),
        });
    }
    this.inner.settle_strand(problem, warm)
});

/// Gravity of 9.81 m/s² along −y, full load.
pub fn gravity() -> Load {
    Load::gravity_down([0.0, 1.0, 0.0], 9.81)
}

/// Two strands 1 apart along z, each of `n` vertices 0.1 apart: a straight one and a wavy one.
pub fn straight_and_wavy(n: usize) -> Groom {
    groom_of(&[
        horizontal([0.0; 3], n, 0.1),
        wavy([0.0, 0.0, 1.0], n, 0.1, 0.5),
    ])
}

/// Two straight strands 1 apart along z, of `n0` and `n1` vertices 0.1 apart.
pub fn two_straight(n0: usize, n1: usize) -> Groom {
    groom_of(&[
        horizontal([0.0; 3], n0, 0.1),
        horizontal([0.0, 0.0, 1.0], n1, 0.1),
    ])
}

/// A horizontal strand along +x from `origin` with `n` vertices `spacing` apart.
pub fn horizontal(origin: V3, n: usize, spacing: f64) -> Vec<V3> {
    (0..n)
        .map(|j| add(origin, [spacing * j as f64, 0.0, 0.0]))
        .collect()
}

/// A wavy 3D strand (not planar, not straight), roughly along +x.
pub fn wavy(origin: V3, n: usize, spacing: f64, phase: f64) -> Vec<V3> {
    (0..n)
        .map(|j| {
            let t = j as f64;
            add(
                origin,
                [
                    spacing * t,
                    0.3 * spacing * (0.9 * t + phase).sin(),
                    0.3 * spacing * (0.7 * t + phase).cos() - 0.3 * spacing * phase.cos(),
                ],
            )
        })
        .collect()
}

/// A groom of the given strands (metres, Y up).
pub fn groom_of(strands: &[Vec<V3>]) -> Groom {
    Groom::from_curves(
        strands.iter().map(Vec::len).collect(),
        strands.iter().flatten().copied().collect(),
    )
}

/// Wraps a box and counts settles that were not warm-started, warm starts that were neither a
/// state this box returned for the same strand nor the strand's goal, and full-load settles that
/// did not start from the goal (the optimizer must start those from the groom, as `verify` does).
pub struct WarmCheck<S> {
    pub inner: S,
    pub goals: Vec<Vec<V3>>,
    pub cold: AtomicU64,
    pub foreign: AtomicU64,
    pub from_goal: AtomicU64,
    pub full_load_not_from_goal: AtomicU64,
    pub returned: std::sync::Mutex<Vec<(usize, Vec<V3>)>>,
}

impl<S> WarmCheck<S> {
    pub fn new(inner: S, goal: &Groom) -> WarmCheck<S> {
        WarmCheck {
            inner,
            goals: (0..goal.strand_count())
                .map(|s| goal.strand_points(s).to_vec())
                .collect(),
            cold: AtomicU64::new(0),
            foreign: AtomicU64::new(0),
            from_goal: AtomicU64::new(0),
            full_load_not_from_goal: AtomicU64::new(0),
            returned: std::sync::Mutex::new(Vec::new()),
        }
    }
}

impl<S: Settle> Settle for WarmCheck<S> {
    fn name(&self) -> String {
        self.inner.name()
    }

    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        let goal = &self.goals[problem.strand];
        let starts_at_goal = warm.is_some_and(|w| w.positions == *goal);
        if problem.load.factor == 1.0 && !starts_at_goal {
            self.full_load_not_from_goal.fetch_add(1, Ordering::Relaxed);
        }
        match warm {
            None => {
                self.cold.fetch_add(1, Ordering::Relaxed);
            }
            Some(_) if starts_at_goal => {
                self.from_goal.fetch_add(1, Ordering::Relaxed);
            }
            Some(w) => {
                let returned = self.returned.lock().unwrap();
                if !returned
                    .iter()
                    .any(|(s, x)| *s == problem.strand && *x == w.positions)
                {
                    self.foreign.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        let out = self.inner.settle_strand(problem, warm)?;
        self.returned
            .lock()
            .unwrap()
            .push((problem.strand, out.state.positions.clone()));
        Ok(out)
    }
}

/// `inner` driven in lock-step rounds ([`Drive::LockStep`]): its batches go through the default
/// `settle_batch` (each entry by `settle_strand`), and their sizes and strands are recorded.
pub struct LockStep<S> {
    pub inner: S,
    /// Per batch call, the strands it held, in order.
    pub batches: std::sync::Mutex<Vec<Vec<usize>>>,
}

impl<S> LockStep<S> {
    pub fn new(inner: S) -> LockStep<S> {
        LockStep {
            inner,
            batches: std::sync::Mutex::new(Vec::new()),
        }
    }
}

impl<S: Settle> Settle for LockStep<S> {
    fn name(&self) -> String {
        self.inner.name()
    }

    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        self.inner.settle_strand(problem, warm)
    }

    fn settle_batch(
        &self,
        batch: &[preload_settle::BatchEntry<'_>],
    ) -> Vec<Result<StrandSettled, SettleError>> {
        self.batches
            .lock()
            .unwrap()
            .push(batch.iter().map(|e| e.problem.strand).collect());
        batch
            .iter()
            .map(|e| self.inner.settle_strand(&e.problem, e.warm))
            .collect()
    }

    fn drive(&self) -> preload_settle::Drive {
        preload_settle::Drive::LockStep
    }
}

/// Every strand of `result` names a failure exactly when it failed, and the totals count the
/// failures by kind.
pub fn assert_failures_named(result: &preload_optimizer::PreloadResult) {
    use preload_optimizer::{StrandFailure, StrandOutcome};
    for s in &result.report.strands {
        assert_eq!(
            s.failure.is_some(),
            s.outcome == StrandOutcome::Failed,
            "strand {}: outcome {:?} with failure {:?}",
            s.strand,
            s.outcome,
            s.failure
        );
    }
    let count = |kind| {
        result
            .report
            .strands
            .iter()
            .filter(|s| s.failure == Some(kind))
            .count()
    };
    assert_eq!(
        count(StrandFailure::Inconsistent),
        result.report.totals.inconsistent
    );
    assert_eq!(
        count(StrandFailure::FullyPinned),
        result.report.totals.fully_pinned
    );
}
