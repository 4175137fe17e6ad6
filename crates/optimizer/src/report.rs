//! Results and reports of a preload run and of a verification.

use crate::{Method, PreloadSettings};
use preload_model::Groom;
use preload_settle::{Drive, Load, SettleStatus};

/// How a strand's preload ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrandOutcome {
    /// Reached the tolerance at full load without fail-safe pins (map-held vertices allowed).
    Converged,
    /// Reached the tolerance at full load, but only after the fail-safe pinned vertices.
    ConvergedWithPins,
    /// Not preloaded: see [`StrandPreloadReport::failure`] for why (the settle failed even
    /// with every free vertex pinned, it converged only with every vertex pinned, or the box
    /// answered differently from a second start). The strand's rest shape is the last one
    /// tried; do not trust it.
    Failed,
}

/// Why a strand failed ([`StrandOutcome::Failed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrandFailure {
    /// A settle did not converge even with every free vertex pinned.
    Unsettled,
    /// The fail-safe pinned every vertex: the box did not converge even with one free segment,
    /// so nothing of the strand was preloaded. A box that fails most of its settles (see the
    /// report's non-converged settles) ends here.
    FullyPinned,
    /// The box answered differently from a second start (see [`crate::certificate`]): its
    /// answers depend on where it starts, so the rest shape is only as good as its inexact
    /// settle. More iterations or a tighter force tolerance in the box, or a looser
    /// `preload.tolerance`, answer it.
    Inconsistent,
}

impl StrandFailure {
    /// A short snake_case label for tables.
    pub fn label(self) -> &'static str {
        match self {
            StrandFailure::Unsettled => "unsettled",
            StrandFailure::FullyPinned => "fully_pinned",
            StrandFailure::Inconsistent => "inconsistent",
        }
    }
}

impl StrandOutcome {
    /// A short snake_case label for tables.
    pub fn label(self) -> &'static str {
        match self {
            StrandOutcome::Converged => "converged",
            StrandOutcome::ConvergedWithPins => "pinned",
            StrandOutcome::Failed => "failed",
        }
    }
}

/// Why a vertex is pinned in the result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PinKind {
    /// Not pinned (the root, clamped rather than pinned, is `Free` too).
    #[default]
    Free,
    /// Pinned by the fail-safe: the strand could not be held by its rest shape alone.
    FailSafe,
    /// Held by the artist map at full load (map value below 1): the optimizer converged with it
    /// held at the goal, so it is pinned in the result for the verify settle to reproduce that
    /// configuration. A simulation that wants the artist's partial sag releases these vertices.
    Map,
}

/// Settles and their solver iterations in one kind of attempt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct AttemptCost {
    /// Settles.
    pub settles: u64,
    /// Their solver (Newton or SQP) iterations.
    pub solver_iterations: u64,
}

impl AttemptCost {
    fn add(&mut self, other: &AttemptCost) {
        self.settles += other.settles;
        self.solver_iterations += other.solver_iterations;
    }
}

/// Where a strand's settles went, by the kind of attempt that asked for them: the trace of a
/// run's cost (the kinds sum to `settle_calls` and `solver_iterations`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct CostByAttempt {
    /// The paper method's damped loop.
    pub paper: AttemptCost,
    /// The fast method's ramp steps (accepted or rejected).
    pub ramp: AttemptCost,
    /// The ramp checks' steps.
    pub ramp_check: AttemptCost,
    /// The pin searches' quick tests.
    pub search_test: AttemptCost,
    /// The pin searches' polishes to the tolerance.
    pub polish: AttemptCost,
    /// The certificate's settles from the second start.
    pub certificate: AttemptCost,
}

impl CostByAttempt {
    /// Add `other`, kind by kind.
    pub fn add(&mut self, other: &CostByAttempt) {
        self.paper.add(&other.paper);
        self.ramp.add(&other.ramp);
        self.ramp_check.add(&other.ramp_check);
        self.search_test.add(&other.search_test);
        self.polish.add(&other.polish);
        self.certificate.add(&other.certificate);
    }
}

/// Counts of non-converged settle statuses, by status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct SettleFailureCounts {
    /// Settles that hit the backend's iteration cap.
    pub iteration_cap: u64,
    /// Settles whose line search stalled.
    pub line_search_stalled: u64,
    /// Settles whose system could not be factorised.
    pub factorization_failed: u64,
    /// Settles that produced non-finite values.
    pub non_finite: u64,
    /// Settles that ended on an unstable equilibrium.
    pub unstable: u64,
}

impl SettleFailureCounts {
    /// Count one settle with `status` (converged settles are not counted).
    pub fn record(&mut self, status: SettleStatus) {
        match status {
            SettleStatus::Converged => {}
            SettleStatus::IterationCap => self.iteration_cap += 1,
            SettleStatus::LineSearchStalled => self.line_search_stalled += 1,
            SettleStatus::FactorizationFailed => self.factorization_failed += 1,
            SettleStatus::NonFinite => self.non_finite += 1,
            SettleStatus::Unstable => self.unstable += 1,
        }
    }

    /// All non-converged settles.
    pub fn total(&self) -> u64 {
        self.iteration_cap
            + self.line_search_stalled
            + self.factorization_failed
            + self.non_finite
            + self.unstable
    }

    /// Add `other`'s counts.
    pub fn add(&mut self, other: &SettleFailureCounts) {
        self.iteration_cap += other.iteration_cap;
        self.line_search_stalled += other.line_search_stalled;
        self.factorization_failed += other.factorization_failed;
        self.non_finite += other.non_finite;
        self.unstable += other.unstable;
    }

    /// `status=count` pairs of the non-zero counts, comma separated, or `-`.
    pub fn describe(&self) -> String {
        let parts: Vec<String> = [
            ("iteration_cap", self.iteration_cap),
            ("line_search_stalled", self.line_search_stalled),
            ("factorization_failed", self.factorization_failed),
            ("non_finite", self.non_finite),
            ("unstable", self.unstable),
        ]
        .iter()
        .filter(|(_, n)| *n > 0)
        .map(|(k, n)| format!("{k}={n}"))
        .collect();
        if parts.is_empty() {
            "-".into()
        } else {
            parts.join(",")
        }
    }
}

/// Why an inner-loop attempt (one ramp step at one pin count) failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FailureReason {
    IterationCap,
    Growing,
    Stalled,
    SettleStatus,
    NonFinite,
    Fell,
}

/// Counts of failed inner-loop attempts, by reason. In the paper method each one is followed by
/// a fail-safe pin; in the fast method by a halved ramp step or the paper fallback.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct InnerFailureCounts {
    /// The iteration cap was reached.
    pub iteration_cap: u64,
    /// The residual grew for `growth_limit` consecutive iterations.
    pub growing: u64,
    /// The residual stopped improving (`stall_iterations`).
    pub stalled: u64,
    /// A settle returned a non-converged status.
    pub settle_status: u64,
    /// The settled positions were not finite.
    pub non_finite: u64,
    /// A settle of a ramp attempt (its first; any of a ramp check's) or of a pin-search test
    /// was above `fast.topple_abandon_limit` (`fast.topple_limit`) on the topple measure: the
    /// load turned the free part over (fast method).
    #[serde(default)]
    pub fell: u64,
}

impl InnerFailureCounts {
    pub(crate) fn record(&mut self, reason: FailureReason) {
        match reason {
            FailureReason::IterationCap => self.iteration_cap += 1,
            FailureReason::Growing => self.growing += 1,
            FailureReason::Stalled => self.stalled += 1,
            FailureReason::SettleStatus => self.settle_status += 1,
            FailureReason::NonFinite => self.non_finite += 1,
            FailureReason::Fell => self.fell += 1,
        }
    }

    /// All failed attempts.
    pub fn total(&self) -> u64 {
        self.iteration_cap
            + self.growing
            + self.stalled
            + self.settle_status
            + self.non_finite
            + self.fell
    }
}

/// One strand's preload report.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StrandPreloadReport {
    /// Strand index in the groom.
    pub strand: usize,
    /// How it ended.
    pub outcome: StrandOutcome,
    /// Whether the final residual is within the tolerance (outcome is not `Failed`).
    pub converged: bool,
    /// Final residual: the largest distance of a vertex that is not pinned from its goal, over the
    /// strand length, from the last settle at full load. For a `Failed` strand: from its last
    /// settle that converged, which may be at a lower load.
    pub residual: f64,
    /// Strand length `L` (polyline length of the goal), groom units.
    pub length: f64,
    /// Vertices (indices within the strand) pinned by the fail-safe, root side first.
    pub failsafe_pins: Vec<usize>,
    /// Vertices held by the artist map at full load (not counted in `failsafe_pins`).
    pub map_held: Vec<usize>,
    /// Settle calls.
    pub settle_calls: u64,
    /// Sum of the settles' solver iterations (Newton or SQP, whatever the backend iterates).
    pub solver_iterations: u64,
    /// Sum of the settles' numeric factorisations.
    pub factorizations: u64,
    /// Settles that returned a non-converged status, by status.
    pub settle_failures: SettleFailureCounts,
    /// Failed inner-loop attempts, by reason.
    pub inner_failures: InnerFailureCounts,
    /// Ramp steps completed (paper: `steps`; fast: accepted adaptive steps).
    pub ramp_steps: u64,
    /// Fast method: ramp steps rejected and retried smaller.
    pub rejected_steps: u64,
    /// Fast method: pin-count searches run (one per stop that needed
    /// more pins).
    #[serde(default)]
    pub pin_searches: u64,
    /// Fast method: accelerated attempts the pin searches made (tests
    /// and polishes; their settles are in `settle_calls`).
    #[serde(default)]
    pub search_tests: u64,
    /// Fast method: ramp checks run after a search that added few pins
    /// (see `FastSettings::ramp_check_fraction`); their settles are in `settle_calls`, their
    /// failed steps in `rejected_steps`.
    #[serde(default)]
    pub ramp_checks: u64,
    /// Where the settles went, by the kind of attempt (see [`CostByAttempt`]).
    #[serde(default)]
    pub cost_by_attempt: CostByAttempt,
    /// Status of the last settle.
    pub final_status: SettleStatus,
    /// Why the strand failed (`None` unless the outcome is `Failed`).
    #[serde(default)]
    pub failure: Option<StrandFailure>,
    /// The certificate's consistency: the largest distance, over `length`, between the final
    /// settle at full load (from the groom) and a settle of the same rest shape from a second
    /// start (see [`crate::certificate`]); at most the tolerance for a strand that did not fail.
    /// `None` where no such settle ran (a strand that failed before it, or held at every
    /// vertex). Its settle is counted in `settle_calls`.
    #[serde(default)]
    pub consistency: Option<f64>,
    /// The status of the certificate's settle from the second start (`None` where it did not
    /// run): a strand whose second settle did not converge fails as inconsistent whatever its
    /// `consistency`.
    #[serde(default)]
    pub certificate_status: Option<SettleStatus>,
}

/// Totals over all strands of a preload run.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PreloadTotals {
    /// Strands.
    pub strands: usize,
    /// Strands converged without fail-safe pins.
    pub converged: usize,
    /// Strands converged with fail-safe pins.
    pub converged_with_pins: usize,
    /// Strands that failed (every reason, see [`StrandFailure`]).
    pub failed: usize,
    /// Of the failed strands, those the fail-safe pinned at every vertex.
    #[serde(default)]
    pub fully_pinned: usize,
    /// Of the failed strands, those the box answered differently for from a second start.
    #[serde(default)]
    pub inconsistent: usize,
    /// Largest certificate consistency over strand length (0 when none ran).
    #[serde(default)]
    pub max_consistency: f64,
    /// Fail-safe pinned vertices, all strands.
    pub failsafe_pins: usize,
    /// Map-held vertices at full load, all strands.
    pub map_held: usize,
    /// Settle calls, all strands.
    pub settle_calls: u64,
    /// Solver iterations, all strands.
    pub solver_iterations: u64,
    /// Numeric factorisations, all strands.
    pub factorizations: u64,
    /// Non-converged settles by status, all strands.
    pub settle_failures: SettleFailureCounts,
    /// Where the settles went, by the kind of attempt, all strands.
    #[serde(default)]
    pub cost_by_attempt: CostByAttempt,
    /// Largest final residual over strand length.
    pub max_residual: f64,
    /// The strand with the largest final residual (`None` without strands).
    pub worst_strand: Option<usize>,
}

/// Whether residual `new` ranks worse than `old`; NaN (a broken strand) ranks worst of all.
pub(crate) fn worse(new: f64, old: f64) -> bool {
    !old.is_nan() && (new.is_nan() || new > old)
}

impl PreloadTotals {
    pub(crate) fn of(strands: &[StrandPreloadReport]) -> PreloadTotals {
        let mut t = PreloadTotals {
            strands: strands.len(),
            ..Default::default()
        };
        for s in strands {
            match s.outcome {
                StrandOutcome::Converged => t.converged += 1,
                StrandOutcome::ConvergedWithPins => t.converged_with_pins += 1,
                StrandOutcome::Failed => t.failed += 1,
            }
            match s.failure {
                Some(StrandFailure::FullyPinned) => t.fully_pinned += 1,
                Some(StrandFailure::Inconsistent) => t.inconsistent += 1,
                Some(StrandFailure::Unsettled) | None => {}
            }
            if let Some(c) = s.consistency
                && worse(c, t.max_consistency)
            {
                t.max_consistency = c;
            }
            t.failsafe_pins += s.failsafe_pins.len();
            t.map_held += s.map_held.len();
            t.settle_calls += s.settle_calls;
            t.solver_iterations += s.solver_iterations;
            t.factorizations += s.factorizations;
            t.settle_failures.add(&s.settle_failures);
            t.cost_by_attempt.add(&s.cost_by_attempt);
            // NaN residuals (a broken strand) rank as worst.
            if t.worst_strand.is_none() || worse(s.residual, t.max_residual) {
                t.max_residual = s.residual;
                t.worst_strand = Some(s.strand);
            }
        }
        t
    }
}

/// The report of a preload run (what the CLI writes as JSON).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PreloadReport {
    /// The method that ran.
    pub method: Method,
    /// The settle backend's name.
    pub backend: String,
    /// The settings used.
    pub settings: PreloadSettings,
    /// The full load.
    pub load: Load,
    /// Per strand, in groom order.
    pub strands: Vec<StrandPreloadReport>,
    /// Totals.
    pub totals: PreloadTotals,
    /// How the strands were driven: the backend's preference ([`preload_settle::Settle::drive`]).
    #[serde(default)]
    pub drive: Drive,
    /// Rounds of the lock-step drive, each one `settle_batch` call (0 when driven per strand;
    /// an external server that limits its batch size receives more requests than rounds).
    #[serde(default)]
    pub rounds: u64,
    /// Strands in the largest round of the lock-step drive (0 when driven per strand).
    #[serde(default)]
    pub largest_round: usize,
    /// Wall time of the run in seconds (not deterministic; summaries omit it).
    pub wall_seconds: f64,
}

/// The per-vertex primvar that records how much gravity each vertex's rest shape compensates
/// ([`PreloadResult::compensation`]); USD `primvars:preload:compensation`. [`crate::verify`]
/// reads it to tell strands the artist map left partly compensated from failed ones.
pub const COMPENSATION_PRIMVAR: &str = "preload:compensation";

/// The result of a preload run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PreloadResult {
    /// Rest positions, strand after strand (the groom's flat layout). Roots equal the goal's.
    pub rest_points: Vec<[f64; 3]>,
    /// Per vertex: a fail-safe pin ([`PinKind::FailSafe`]), which a simulation must hold at the
    /// goal. Map-held vertices are *not* pinned: the artist asked for their partial sag, and a
    /// simulator that froze them would do the opposite (see [`PreloadResult::compensation`]).
    pub pinned: Vec<bool>,
    /// Per vertex: how the optimizer held it at the end of the run (free, fail-safe, map).
    pub pin_kinds: Vec<PinKind>,
    /// Per vertex: the fraction of gravity its rest shape compensates, in [0, 1]. The ramp
    /// fraction `i/n` of the last step at which the artist map left it free (its rest position
    /// froze there), 1 where the map never held it (fail-safe pins and roots included: they
    /// sit at the goal whatever the load). Written as the primvar [`COMPENSATION_PRIMVAR`] when
    /// any value is below 1.
    pub compensation: Vec<f64>,
    /// The report.
    pub report: PreloadReport,
}

impl PreloadResult {
    /// `goal` with `rest_points`, `pinned` (fail-safe pins only) and, where the artist map held
    /// vertices, the [`COMPENSATION_PRIMVAR`] primvar set from this result (everything else
    /// untouched): what the CLI writes and what [`crate::verify`] takes. A compensation primvar
    /// the goal carried from an earlier run is replaced (or removed when this run compensated
    /// everything), so the file always describes this result.
    pub fn to_groom(&self, goal: &Groom) -> Groom {
        let mut g = goal.clone();
        g.rest_points = Some(self.rest_points.clone());
        g.pinned = Some(self.pinned.clone());
        if self.compensation.iter().any(|&c| c < 1.0) {
            g.primvars
                .insert(COMPENSATION_PRIMVAR.to_string(), self.compensation.clone());
        } else {
            g.primvars.remove(COMPENSATION_PRIMVAR);
        }
        g
    }

    /// Whether any strand failed even with the fail-safe (the CLI exits 1).
    pub fn any_failed(&self) -> bool {
        self.report.totals.failed > 0
    }
}

/// A progress event, sent from worker threads (keep the callback cheap).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// The method that runs.
    pub method: Method,
    /// Paper: the outer ramp step `i` in progress (1-based), counted over all strands
    /// (`⌊completed strand-steps / strands⌋ + 1`: strands run their steps independently). Fast:
    /// always 1 (strands run their own adaptive ramps, so there is one pass).
    pub step: usize,
    /// Paper: the ramp steps `n`. Fast: 1.
    pub steps: usize,
    /// Strands that have finished the current step (paper, in the strand-step count above) or
    /// their whole ramp (fast).
    pub strands_done: usize,
    /// Strands in the groom.
    pub strands: usize,
    /// Settles so far, over all strands: it moves while a long strand (pins, many vertices)
    /// keeps the strand counts still.
    pub settles: u64,
    /// Whether this event reports a strand (fast) or strand-step (paper) that just finished;
    /// false for the events in between, sent every few settles.
    pub finished: bool,
}

impl Progress {
    /// Overall fraction done, 0 to 1.
    pub fn fraction(&self) -> f64 {
        if self.steps == 0 || self.strands == 0 {
            return 1.0;
        }
        ((self.step.saturating_sub(1)) as f64 + self.strands_done as f64 / self.strands as f64)
            / self.steps as f64
    }
}

/// One strand's verification.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StrandVerify {
    /// Strand index in the groom.
    pub strand: usize,
    /// Largest vertex distance between the settled shape and the goal (`points`), over `length`;
    /// pinned vertices are included (a backend that honours the pins gives them 0).
    pub residual: f64,
    /// Strand length (polyline length of `points`), groom units.
    pub length: f64,
    /// Pinned vertices of the strand.
    pub pinned: usize,
    /// The settle's status.
    pub status: SettleStatus,
    /// The artist map left vertices of this strand partly compensated: `residual` is their sag
    /// (the artist's, not judged), `free_residual` what is judged.
    pub partial: bool,
    /// A partial strand: the largest residual over strand length of its fully compensated part
    /// (root to the last fully compensated vertex), settled in the configuration the optimizer
    /// converged in (see [`crate::VerifySettings::hold_map`]). `None` for other strands.
    pub free_residual: Option<f64>,
    /// Every settle of the strand converged, its judged residual (`free_residual` for a
    /// partial strand, else `residual`) is within the tolerance, the box answered the same
    /// from a second start (`consistency`), and some vertex after the root is free.
    pub passed: bool,
    /// Why the strand did not pass (`None` when it passed).
    #[serde(default)]
    pub failure: Option<VerifyFailure>,
    /// The largest distance over `length` between the settle from the verify's start and a
    /// settle of the same rest shape and pins from the second start of [`crate::certificate`]:
    /// what an inexact box shows. `None` where no second settle ran (every vertex pinned).
    #[serde(default)]
    pub consistency: Option<f64>,
    /// The status of the settle from the second start (`None` where it did not run).
    #[serde(default)]
    pub certificate_status: Option<SettleStatus>,
    /// The force residual the box reported for the settle, over the strand's weight (what the
    /// box says of its own answer; the verdict rests on positions).
    #[serde(default)]
    pub box_residual: f64,
}

/// Why a strand did not pass [`crate::verify`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VerifyFailure {
    /// A settle did not converge (its status says how).
    NotConverged,
    /// The settled shape is farther from the groom than the tolerance.
    Residual,
    /// The box answered differently from a second start: it settles inexactly (a fixed
    /// iteration count, a loose force tolerance), so its answer from the groom proves nothing.
    Inconsistent,
    /// Every vertex after the root is pinned: the strand was not preloaded.
    FullyPinned,
}

impl VerifyFailure {
    /// A short snake_case label for tables.
    pub fn label(self) -> &'static str {
        match self {
            VerifyFailure::NotConverged => "not_converged",
            VerifyFailure::Residual => "residual",
            VerifyFailure::Inconsistent => "inconsistent",
            VerifyFailure::FullyPinned => "fully_pinned",
        }
    }
}

/// The report of [`crate::verify`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VerifyReport {
    /// The settle backend's name.
    pub backend: String,
    /// Where the verify settle started.
    pub start: crate::VerifyStart,
    /// The load settled under.
    pub load: Load,
    /// Tolerance on the residual over strand length.
    pub tolerance: f64,
    /// Whether the groom had `rest_points` (else the goal itself was settled as rest shape).
    pub rest_points_present: bool,
    /// Per strand, in groom order.
    pub strands: Vec<StrandVerify>,
    /// Every strand passed.
    pub passed: bool,
    /// Strands that did not pass.
    pub failed_strands: usize,
    /// Strands with pinned vertices.
    pub pinned_strands: usize,
    /// Pinned vertices, all strands.
    pub pinned_vertices: usize,
    /// Strands with released map vertices, reported by their sag instead of judged.
    pub partial_strands: usize,
    /// Largest sag over strand length of the partial strands (0 without any).
    pub max_partial_sag: f64,
    /// Whether map vertices were held at the goal ([`crate::VerifySettings::hold_map`] on a
    /// groom with a compensation primvar).
    pub hold_map: bool,
    /// Strands the box answered differently for from a second start.
    #[serde(default)]
    pub inconsistent_strands: usize,
    /// Strands pinned at every vertex after the root.
    #[serde(default)]
    pub fully_pinned_strands: usize,
    /// Largest consistency difference over strand length (see [`StrandVerify::consistency`]).
    #[serde(default)]
    pub max_consistency: f64,
    /// Largest force residual the box reported, over strand weight.
    #[serde(default)]
    pub max_box_residual: f64,
    /// Whole-groom settles the verify ran: the main one, the second start's, and the one in
    /// the optimizer's configuration where the artist map held vertices.
    #[serde(default)]
    pub settles: u64,
    /// Largest judged residual over strand length (a partial strand's `free_residual`).
    pub max_residual: f64,
    /// The strand with the largest judged residual (`None` without strands).
    pub worst_strand: Option<usize>,
    /// Solver iterations of the verify settle, all strands.
    pub solver_iterations: u64,
    /// Wall time in seconds (not deterministic; summaries omit it).
    pub wall_seconds: f64,
}
