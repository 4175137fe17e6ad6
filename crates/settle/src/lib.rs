//! The closed box `S(X, f) -> x` of `preload`.
//!
//! A [`Settle`] backend takes rest positions `X`, a load `f` (gravity scaled by a ramp factor),
//! a root clamp and Dirichlet pins, and returns the static equilibrium `x` with a per-strand
//! [`SettleStatus`] and counts. The preload optimizer sees nothing but this trait, so it works with
//! any rod model and any backend. Strands are independent: the per-strand entry point
//! [`Settle::settle_strand`] is the primitive, and [`Settle::settle`] runs a whole groom in
//! parallel.

use preload_model::Groom;
use rayon::prelude::*;

/// A uniform body-force acceleration (gravity) scaled by a ramp factor.
///
/// The force on a vertex is `factor * m_i * gravity`, where the lumped mass `m_i` is the
/// backend's business (it knows the material).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Load {
    /// Gravitational acceleration in m/s², expressed in the groom's axes (e.g. `[0, -9.81, 0]`).
    pub gravity: [f64; 3],
    /// Scale of the load, 0 (none) to 1 (full gravity); the paper's ramp sets `i / n`.
    pub factor: f64,
}

impl Load {
    /// No external force.
    pub const NONE: Load = Load {
        gravity: [0.0; 3],
        factor: 0.0,
    };

    /// Full gravity of magnitude `g` m/s² along minus `up`.
    pub fn gravity_down(up: [f64; 3], g: f64) -> Load {
        Load {
            gravity: [-up[0] * g, -up[1] * g, -up[2] * g],
            factor: 1.0,
        }
    }

    /// The same gravity scaled by `factor`.
    pub fn scaled(self, factor: f64) -> Load {
        Load { factor, ..self }
    }

    /// The effective acceleration `factor * gravity`, m/s².
    pub fn acceleration(&self) -> [f64; 3] {
        [
            self.gravity[0] * self.factor,
            self.gravity[1] * self.factor,
            self.gravity[2] * self.factor,
        ]
    }
}

/// A Dirichlet condition: vertex `vertex` (index within its strand) is held at `position`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pin {
    /// Vertex index within the strand (0 is the root, which the clamp always holds).
    pub vertex: usize,
    /// Where the vertex is held, in the groom's units.
    pub position: [f64; 3],
}

/// The root clamp of a strand: the root vertex is held at `root`, and the direction of the first
/// segment is held along `tangent` (for rod models with material frames, the first frame too).
///
/// The clamp is a boundary condition (the scalp), distinct from the rest shape: a rest shape
/// whose first segment is not along `tangent` has a rest bend at the root.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Clamp {
    /// Root position, groom units.
    pub root: [f64; 3],
    /// Unit root tangent.
    pub tangent: [f64; 3],
}

impl Clamp {
    /// The clamp of a polyline: its first point and the direction of its first segment.
    ///
    /// Returns `None` when the polyline has fewer than 2 points or a zero-length first segment.
    pub fn of_polyline(points: &[[f64; 3]]) -> Option<Clamp> {
        if points.len() < 2 {
            return None;
        }
        let d = [
            points[1][0] - points[0][0],
            points[1][1] - points[0][1],
            points[1][2] - points[0][2],
        ];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if !(n > 0.0 && n.is_finite()) {
            return None;
        }
        Some(Clamp {
            root: points[0],
            tangent: [d[0] / n, d[1] / n, d[2] / n],
        })
    }
}

/// One strand's settle problem.
#[derive(Debug, Clone, Copy)]
pub struct StrandProblem<'a> {
    /// The strand's index in its groom (for reports and error messages).
    pub strand: usize,
    /// Rest positions `X`, root first, in the groom's units.
    pub rest: &'a [[f64; 3]],
    /// Optional per-vertex radii in the groom's units (from the groom's widths); `None` uses the
    /// backend's material radius.
    pub radii: Option<&'a [f64]>,
    /// Length units per metre of `rest` (materials are SI).
    pub units_per_meter: f64,
    /// The external load.
    pub load: Load,
    /// The root clamp.
    pub clamp: Clamp,
    /// Further Dirichlet pins, sorted by vertex, without the root.
    pub pins: &'a [Pin],
}

/// A settled state of one strand, usable as a warm start.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct StrandState {
    /// Vertex positions, groom units.
    pub positions: Vec<[f64; 3]>,
    /// Internal degrees of freedom of the model (e.g. one DER twist angle per edge); opaque to
    /// callers, meaningful only to the backend that produced them. `state` in the settle
    /// protocol.
    #[serde(rename = "state")]
    pub internal: Vec<f64>,
}

/// The outcome of one strand's settle: a numerical status, never an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SettleStatus {
    /// Force residual below tolerance and the Hessian positive definite at the solution.
    #[default]
    Converged,
    /// The Newton iteration cap was reached first.
    IterationCap,
    /// The line search found no decrease of the energy.
    LineSearchStalled,
    /// The linear system could not be factorised, even regularised.
    FactorizationFailed,
    /// A non-finite value appeared in the state, energy or forces.
    NonFinite,
    /// An equilibrium was found but it is not stable (indefinite Hessian) and could not be left.
    Unstable,
}

impl SettleStatus {
    /// Whether the status is [`SettleStatus::Converged`].
    pub fn is_converged(self) -> bool {
        self == SettleStatus::Converged
    }

    /// A short snake_case label for tables.
    pub fn label(self) -> &'static str {
        match self {
            SettleStatus::Converged => "converged",
            SettleStatus::IterationCap => "iteration_cap",
            SettleStatus::LineSearchStalled => "line_search_stalled",
            SettleStatus::FactorizationFailed => "factorization_failed",
            SettleStatus::NonFinite => "non_finite",
            SettleStatus::Unstable => "unstable",
        }
    }
}

/// Counts and outcome of one strand's settle, the way a profiler reports them.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct StrandReport {
    /// Outcome.
    pub status: SettleStatus,
    /// Iterations of the backend's nonlinear solver (Newton steps for `newton`, SQP steps for
    /// `qp`).
    pub solver_iterations: u32,
    /// Numeric factorisations of the system matrix (including regularised retries).
    pub factorizations: u32,
    /// Backtracking line-search step reductions.
    pub line_search_steps: u32,
    /// Regularised retries after a failed or indefinite factorisation.
    pub regularizations: u32,
    /// Escapes from a saddle point along a negative-curvature direction.
    pub saddle_escapes: u32,
    /// Final force residual: inf-norm of the net force on free DOFs over the strand's weight
    /// (or over a unit force scale when unloaded).
    pub residual: f64,
    /// Vertices in active contact with a collider (constrained backends only; 0 otherwise).
    pub contacts: u32,
    /// Largest contact force magnitude in newtons (constrained backends; 0 otherwise).
    pub max_contact_force: f64,
    /// Smallest contact force multiplier in newtons; negative would mean a pulling contact.
    pub min_contact_force: f64,
}

/// One strand's settled state and report.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct StrandSettled {
    /// The equilibrium reached (or the last iterate when not converged).
    pub state: StrandState,
    /// Outcome and counts.
    pub report: StrandReport,
}

/// Settled states of a whole groom.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Settled {
    /// One per strand, in groom order.
    pub strands: Vec<StrandSettled>,
}

impl Settled {
    /// All settled positions, strand after strand (the groom's flat layout).
    pub fn positions(&self) -> Vec<[f64; 3]> {
        self.strands
            .iter()
            .flat_map(|s| s.state.positions.iter().copied())
            .collect()
    }

    /// Sum of the per-strand counts, and how many strands converged.
    pub fn totals(&self) -> SettleTotals {
        let mut t = SettleTotals {
            strands: self.strands.len(),
            ..Default::default()
        };
        for s in &self.strands {
            let r = &s.report;
            t.converged += usize::from(r.status.is_converged());
            t.solver_iterations += u64::from(r.solver_iterations);
            t.factorizations += u64::from(r.factorizations);
            t.line_search_steps += u64::from(r.line_search_steps);
            t.regularizations += u64::from(r.regularizations);
            t.saddle_escapes += u64::from(r.saddle_escapes);
            t.max_residual = t.max_residual.max(r.residual);
        }
        t
    }
}

/// Totals over the strands of a settle.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct SettleTotals {
    /// Strands settled.
    pub strands: usize,
    /// Strands whose status is converged.
    pub converged: usize,
    /// Solver iterations, all strands.
    pub solver_iterations: u64,
    /// Numeric factorisations, all strands.
    pub factorizations: u64,
    /// Line-search step reductions, all strands.
    pub line_search_steps: u64,
    /// Regularised retries, all strands.
    pub regularizations: u64,
    /// Saddle escapes, all strands.
    pub saddle_escapes: u64,
    /// Largest final force residual.
    pub max_residual: f64,
}

/// Dirichlet pins of a whole groom, per strand.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Pins {
    /// For each strand, its pins sorted by vertex (the root excluded: the clamp holds it).
    pub per_strand: Vec<Vec<Pin>>,
}

impl Pins {
    /// No pins on `strands` strands.
    pub fn none(strands: usize) -> Pins {
        Pins {
            per_strand: vec![Vec::new(); strands],
        }
    }

    /// Pins from the groom's `pinned` flags, each held at the groom's `points` (the goal).
    pub fn from_groom_flags(groom: &Groom) -> Pins {
        let mut pins = Pins::none(groom.strand_count());
        if let Some(flags) = &groom.pinned {
            for (s, range) in groom.strand_ranges().into_iter().enumerate() {
                for (local, global) in range.enumerate() {
                    if local > 0 && flags[global] {
                        pins.per_strand[s].push(Pin {
                            vertex: local,
                            position: groom.points[global],
                        });
                    }
                }
            }
        }
        pins
    }

    /// Total number of pinned vertices.
    pub fn count(&self) -> usize {
        self.per_strand.iter().map(Vec::len).sum()
    }
}

/// Misuse or bad input to a settle (numerical trouble is a [`SettleStatus`], not an error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettleError {
    /// The problem is malformed: too few vertices, mismatched lengths, non-finite input, a pin
    /// out of range, a degenerate segment.
    #[error("strand {strand}{}: {message}", .vertex.map(|v| format!(", vertex {v}")).unwrap_or_default())]
    InvalidInput {
        /// The strand concerned.
        strand: usize,
        /// The vertex concerned, where it applies.
        vertex: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// The backend's configuration cannot serve this problem.
    #[error("{0}")]
    Unsupported(String),
    /// The backend failed as a whole or broke its contract (an external settle process that
    /// exited, timed out or answered outside the protocol). Not a numerical outcome: the job
    /// cannot go on.
    #[error("{0}")]
    Backend(String),
}

/// One entry of a batch of settles: a strand's problem and the warm start to begin from.
#[derive(Debug, Clone, Copy)]
pub struct BatchEntry<'a> {
    /// The problem.
    pub problem: StrandProblem<'a>,
    /// Where to start (a state this backend returned earlier), else the rest shape.
    pub warm: Option<&'a StrandState>,
}

/// A [`BatchEntry`] that owns its data: what a caller keeps while its settle waits (a strand of
/// a lock-step round) and what the settle protocol sends (its serde form is the protocol's
/// strand problem: the strand's index is `id`, the warm start's internal state `state`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OwnedProblem {
    /// The strand's index in the caller's groom.
    #[serde(rename = "id")]
    pub strand: usize,
    /// Rest positions `X`, root first, groom units.
    pub rest: Vec<[f64; 3]>,
    /// Length units per metre of every position (materials are SI).
    pub units_per_meter: f64,
    /// The root clamp.
    pub clamp: Clamp,
    /// Further Dirichlet pins, sorted by vertex, the root excluded.
    pub pins: Vec<Pin>,
    /// The load.
    pub load: Load,
    /// Per-vertex radii in groom units, or `None` for the material's radius.
    pub radii: Option<Vec<f64>>,
    /// Where to start (a state the backend returned earlier, or positions of the caller's
    /// choosing with an empty internal state), else the rest shape.
    pub warm: Option<StrandState>,
}

impl OwnedProblem {
    /// An owned copy of `entry`.
    pub fn of(entry: &BatchEntry<'_>) -> OwnedProblem {
        let p = &entry.problem;
        OwnedProblem {
            strand: p.strand,
            rest: p.rest.to_vec(),
            units_per_meter: p.units_per_meter,
            clamp: p.clamp,
            pins: p.pins.to_vec(),
            load: p.load,
            radii: p.radii.map(<[f64]>::to_vec),
            warm: entry.warm.cloned(),
        }
    }

    /// The entry this problem stands for, borrowing it.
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

/// `results` of a batch of `asked` entries as the batch's answer: unchanged when there is one
/// per entry, else the error saying how many came back, for every entry (a backend that
/// returns another count is broken as a whole).
pub fn batch_results(
    results: Vec<Result<StrandSettled, SettleError>>,
    asked: usize,
) -> Vec<Result<StrandSettled, SettleError>> {
    if results.len() == asked {
        return results;
    }
    let message = format!(
        "returned {} results for a batch of {asked} strands",
        results.len()
    );
    vec![Err(SettleError::Backend(message)); asked]
}

/// A backend whose primitive is a batch of strands (an external server, a Python function):
/// implementing this makes it a [`Settle`] driven in lock-step rounds ([`Drive::LockStep`]:
/// one batch a round of the optimizer), a single strand's settle a batch of one.
pub trait BatchSettle: Sync {
    /// As [`Settle::name`].
    fn name(&self) -> String;

    /// As [`Settle::settle_batch`]: one result per entry, in entry order.
    fn settle_batch(&self, batch: &[BatchEntry<'_>]) -> Vec<Result<StrandSettled, SettleError>>;
}

impl<T: BatchSettle> Settle for T {
    fn name(&self) -> String {
        BatchSettle::name(self)
    }

    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        let entry = BatchEntry {
            problem: *problem,
            warm,
        };
        BatchSettle::settle_batch(self, std::slice::from_ref(&entry))
            .pop()
            .unwrap_or_else(|| Err(SettleError::Backend("a batch of one gave no result".into())))
    }

    fn settle_batch(&self, batch: &[BatchEntry<'_>]) -> Vec<Result<StrandSettled, SettleError>> {
        BatchSettle::settle_batch(self, batch)
    }

    fn drive(&self) -> Drive {
        Drive::LockStep
    }
}

/// A test a problem must pass before it reaches a backend (see [`Checked`]).
pub trait ProblemCheck: Sync {
    /// `Ok` to settle `problem`, else the error it gets instead.
    fn check(&self, problem: &StrandProblem<'_>) -> Result<(), SettleError>;
}

impl<F: Fn(&StrandProblem<'_>) -> Result<(), SettleError> + Sync> ProblemCheck for F {
    fn check(&self, problem: &StrandProblem<'_>) -> Result<(), SettleError> {
        self(problem)
    }
}

/// A backend whose every problem is checked first: a problem `check` refuses gets its error,
/// the others go to `inner` (a batch's as one batch, as they would unchecked). Everything
/// else (name, drive, masses) is `inner`'s.
pub struct Checked<S, C> {
    /// The backend that settles what passes.
    pub inner: S,
    /// The test.
    pub check: C,
}

impl<S, C> Settle for Checked<S, C>
where
    S: std::ops::Deref + Sync,
    S::Target: Settle,
    C: ProblemCheck,
{
    fn name(&self) -> String {
        self.inner.name()
    }

    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        self.check.check(problem)?;
        self.inner.settle_strand(problem, warm)
    }

    fn settle_batch(&self, batch: &[BatchEntry<'_>]) -> Vec<Result<StrandSettled, SettleError>> {
        let checks: Vec<Result<(), SettleError>> =
            batch.iter().map(|e| self.check.check(&e.problem)).collect();
        let passed: Vec<BatchEntry<'_>> = batch
            .iter()
            .zip(&checks)
            .filter(|(_, c)| c.is_ok())
            .map(|(e, _)| *e)
            .collect();
        let settled = if passed.is_empty() {
            Vec::new()
        } else {
            batch_results(self.inner.settle_batch(&passed), passed.len())
        };
        let mut settled = settled.into_iter();
        checks
            .into_iter()
            .map(|c| c.and_then(|()| settled.next().expect("one result per passed entry")))
            .collect()
    }

    fn drive(&self) -> Drive {
        self.inner.drive()
    }

    fn vertex_masses(&self, problem: &StrandProblem<'_>) -> Option<Vec<f64>> {
        self.inner.vertex_masses(problem)
    }
}

/// A shared backend is a backend (the same box behind an `Arc`).
impl<T: Settle + Send + ?Sized> Settle for std::sync::Arc<T> {
    fn name(&self) -> String {
        (**self).name()
    }
    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        (**self).settle_strand(problem, warm)
    }
    fn settle_batch(&self, batch: &[BatchEntry<'_>]) -> Vec<Result<StrandSettled, SettleError>> {
        (**self).settle_batch(batch)
    }
    fn drive(&self) -> Drive {
        (**self).drive()
    }
    fn vertex_masses(&self, problem: &StrandProblem<'_>) -> Option<Vec<f64>> {
        (**self).vertex_masses(problem)
    }
}

/// How a backend prefers its caller to drive the strands of a groom.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Drive {
    /// Each strand runs on its own (in parallel) and calls [`Settle::settle_strand`] whenever it
    /// needs a settle: best for in-process backends, where a call costs nothing.
    #[default]
    PerStrand,
    /// Strands advance in lock-step rounds: each round, every unfinished strand's next settle
    /// goes into one [`Settle::settle_batch`] call. For backends where a call is expensive (a
    /// process round trip) or that settle many strands at once (GPU solvers, hair-hair contact).
    LockStep,
}

/// The closed box `S(X, f) -> x`.
///
/// Object-safe: the optimizer takes `&dyn Settle`. Implementations must be deterministic for a
/// given input (whatever the thread count) and must not parallelise inside
/// [`Settle::settle_strand`] in ways that depend on the caller; the caller parallelises strands.
pub trait Settle: Sync {
    /// A short name of the backend and model for reports, e.g. `newton/der`.
    fn name(&self) -> String;

    /// Static equilibrium of one strand, starting from `warm` when given (else from the rest
    /// shape). Numerical failure is reported in the status; `Err` is for bad input.
    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError>;

    /// Static equilibria of a batch of strands, one result per entry in entry order. The
    /// default settles each entry with [`Settle::settle_strand`], in parallel; a backend that
    /// settles many strands at once overrides it. A failure of the backend as a whole (an
    /// external process that died) is an error on every entry.
    fn settle_batch(&self, batch: &[BatchEntry<'_>]) -> Vec<Result<StrandSettled, SettleError>> {
        batch
            .par_iter()
            .map(|entry| self.settle_strand(&entry.problem, entry.warm))
            .collect()
    }

    /// How this backend prefers to be driven (see [`Drive`]); the default is per strand.
    fn drive(&self) -> Drive {
        Drive::PerStrand
    }

    /// Lumped mass of every vertex of a strand, in kg: what a load's force is computed from.
    ///
    /// Closed-box callers use this only for reporting; the default returns `None`.
    fn vertex_masses(&self, _problem: &StrandProblem<'_>) -> Option<Vec<f64>> {
        None
    }

    /// Static equilibrium of every strand of `groom`: rest positions are
    /// `groom.rest_or_points()`, the clamp comes from `groom.points` (the groomed root and root
    /// direction), radii from `groom.widths`. One [`Settle::settle_batch`] call (strands in
    /// parallel by default); the error returned is the first in strand order.
    fn settle(
        &self,
        groom: &Groom,
        load: &Load,
        pins: &Pins,
        warm: Option<&Settled>,
    ) -> Result<Settled, SettleError> {
        let ranges = groom.strand_ranges();
        if pins.per_strand.len() != ranges.len() {
            return Err(SettleError::Unsupported(format!(
                "pins are given for {} strands but the groom has {}",
                pins.per_strand.len(),
                ranges.len()
            )));
        }
        let rest = groom.rest_or_points();
        let radii: Option<Vec<f64>> = groom
            .widths
            .as_ref()
            .map(|w| w.iter().map(|d| 0.5 * d).collect());
        let batch = ranges
            .into_iter()
            .enumerate()
            .map(|(s, range)| {
                let clamp = Clamp::of_polyline(&groom.points[range.clone()]).ok_or_else(|| {
                    SettleError::InvalidInput {
                        strand: s,
                        vertex: Some(0),
                        message: "first segment has zero length or the strand has under 2 points"
                            .into(),
                    }
                })?;
                Ok(BatchEntry {
                    problem: StrandProblem {
                        strand: s,
                        rest: &rest[range.clone()],
                        radii: radii.as_ref().map(|r| &r[range.clone()]),
                        units_per_meter: groom.units_per_meter,
                        load: *load,
                        clamp,
                        pins: &pins.per_strand[s],
                    },
                    warm: warm.and_then(|w| w.strands.get(s)).map(|w| &w.state),
                })
            })
            .collect::<Result<Vec<_>, SettleError>>()?;
        let settled = batch_results(self.settle_batch(&batch), batch.len());
        let strands = settled.into_iter().collect::<Result<Vec<_>, _>>()?;
        Ok(Settled { strands })
    }
}
