//! The fast method's fail-safe: the smallest pin count that converges at a stop, searched once
//! there by bisection, each test a continuation from the last count that converged.

use super::anderson::{AttemptKind, Resume};
use super::{Attempt, Context, Evaluation, StrandRun};
use crate::PreloadError;
use crate::deformation::BodyLoad;
use crate::report::StrandFailure;
use preload_settle::{SettleStatus, StrandReport, StrandSettled, StrandState};

/// What a pin-search test starts from: rest shape, warm start, residual, last settle status.
pub(super) type SearchState = (Vec<[f64; 3]>, Option<StrandState>, f64, SettleStatus);

/// A pin-search test's start: the state, and the pin count of the converged test that left it
/// (`None`: the state the search began with).
#[derive(Clone, Copy)]
struct TestStart<'s> {
    state: &'s SearchState,
    pins: Option<usize>,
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

impl StrandRun<'_> {
    /// The fast method's fail-safe: the smallest fail-safe pin count (at least the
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
    /// preload extended onto them, [`crate::deformation::extend_preload`]): a continuation in the pin count,
    /// which needs no load ramp. The count found is then polished to `tolerance` from its
    /// rest shape; where that fails, counts above it are tried in turn (each a full-limit
    /// attempt at `tolerance`). Returns with `failsafe`, rest shape, warm start, residual and
    /// status of the accepted attempt, or `failed` when even the whole strand pinned does not
    /// converge.
    ///
    /// With `below`, only counts below it are searched (a ramp check's own search, which only
    /// matters where it pins fewer than the first search did), and `failed` means that none of
    /// them converged.
    pub(super) async fn search_pins_at_stop(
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
    /// held, their edges first get the preload of the free part extended onto them (unless a
    /// study turned [`crate::StudySwitches::extend_preload`] off).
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
        if s.study.extend_preload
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
        // history.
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
            memory: self.test_memory.take(),
        });
        match self.anderson_attempt(ctx, stop, tol, kind, resume).await? {
            Attempt::Converged => Ok(true),
            Attempt::Failed(reason) => {
                self.inner_failures.record(reason);
                Ok(false)
            }
        }
    }
}

/// The smallest difference, over the strand's length, between the certificate's two answers
/// that counts as a second equilibrium of the rest shape rather than an imprecise box: the
/// inexact boxes of the test suite (a fixed iteration count, a loose force tolerance) land
/// 1.6e-7 to 5e-2 L from their first answer; the bistable curls of the curly scale groom land
/// 0.45 L away, in a shape of their own.
const SECOND_EQUILIBRIUM: f64 = 0.1;

/// At most this many fail-safe pins are added to a bistable strand (one was enough for every
/// bistable curl seen); beyond, the strand fails as inconsistent, as it would have without.
const MAX_BISTABLE_PINS: usize = 3;

impl StrandRun<'_> {
    /// The fast method's answer to a certificate that found the rest shape bistable: the box,
    /// started from the second start, converged to another equilibrium at least
    /// [`SECOND_EQUILIBRIUM`] away. The fail-safe pins one more vertex at a time (at most
    /// [`MAX_BISTABLE_PINS`]), each count polished to the tolerance from the last converged
    /// state and certified again, until the certificate passes. Otherwise the strand keeps its
    /// first failure, rest shape and certificate, as it would have without this: an imprecise
    /// box is never answered with pins.
    ///
    /// Measured on the curly 100k-vertex scale groom (`cargo xtask scale --styles curly`): two
    /// of its 4,000 strands had a second equilibrium 0.45 L away at 5 pins; 6 pins certify.
    pub(super) async fn pin_until_consistent(
        &mut self,
        ctx: &Context<'_>,
    ) -> Result<(), PreloadError> {
        let bistable = self.failure == Some(StrandFailure::Inconsistent)
            && self.error.is_none()
            && self.certificate_status.is_some_and(|s| s.is_converged())
            && self.consistency.is_some_and(|d| d >= SECOND_EQUILIBRIUM);
        if !bistable {
            return Ok(());
        }
        let first = (
            self.solve_state(),
            self.failsafe,
            self.consistency,
            self.certificate_status,
        );
        let stop = ctx.steps();
        let tolerance = ctx.settings.tolerance;
        let mut from = first.0.clone();
        // Up to every vertex but the tip pinned (one free segment, which the certificate still
        // judges; all pinned is a failure of its own).
        let most = (first.1 + MAX_BISTABLE_PINS).min(self.vertex_count().saturating_sub(2));
        for pins in first.1 + 1..=most {
            self.failure = None;
            let converged = self
                .pin_test(
                    ctx,
                    stop,
                    tolerance,
                    pins,
                    PinTest::Polish,
                    TestStart {
                        state: &from,
                        pins: None,
                    },
                )
                .await?;
            if !converged {
                continue;
            }
            self.certify(ctx).await;
            if self.error.is_some() || self.failure != Some(StrandFailure::Inconsistent) {
                return Ok(());
            }
            from = self.solve_state();
        }
        self.restore_state(&first.0);
        self.failsafe = first.1;
        self.consistency = first.2;
        self.certificate_status = first.3;
        self.failure = Some(StrandFailure::Inconsistent);
        Ok(())
    }
}
