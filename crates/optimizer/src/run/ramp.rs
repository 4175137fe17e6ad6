//! The fast method's adaptive ramp: load steps that double when accepted and halve when
//! rejected, mandatory stops at the artist map's fractions and full load, the pin search at a
//! stop that fails, and the ramp check after a search that added few pins.

use super::anderson::AttemptKind;
use super::pin_search::SearchState;
use super::{Attempt, Context, StrandRun};
use crate::PreloadError;
use crate::report::FailureReason;
use preload_math::vec3::{add, scale, sub};

/// A ramp check under way (`fast.ramp_check_fraction`): the stop it ramps to and the pin
/// search's result there, which its own search must beat.
struct RampCheck {
    stop: f64,
    failsafe: usize,
    state: SearchState,
}

impl StrandRun<'_> {
    /// Fast method: the whole adaptive ramp of this strand.
    pub async fn fast(&mut self, ctx: &Context<'_>) {
        if let Err(e) = self.fast_ramp(ctx).await {
            self.error = Some(e);
        }
    }

    /// Fast method, after the certificate: more fail-safe pins where it found the rest shape
    /// bistable (see [`StrandRun::pin_until_consistent`]).
    pub async fn repin_if_bistable(&mut self, ctx: &Context<'_>) {
        if let Err(e) = self.pin_until_consistent(ctx).await {
            self.error = Some(e);
        }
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
            self.predict_rest(previous.as_ref(), t, target, &saved_rest);
            match self
                .anderson_attempt(
                    ctx,
                    target,
                    tolerance,
                    if check.is_some() {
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
                    // A strand that the load turned over (see `fast.topple_limit` and
                    // `fast.topple_abandon_limit`) needs pins, not a smaller load step.
                    let fell = reason == FailureReason::Fell || self.toppled;
                    let search_now = if check.is_some() {
                        failed_in_a_row >= s.fast.ramp_check_failures
                    } else if s.fast.search_after_rejections == 0 || fell {
                        target == next_stop
                    } else {
                        failed_in_a_row > s.fast.search_after_rejections
                    };
                    if search_now || tried / 2.0 < 1.0 {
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
                                && s.fast
                                    .ramp_check_fraction
                                    .is_some_and(|fraction| added as f64 <= fraction * last)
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
                    } else {
                        self.rejected_steps += 1;
                        dt = tried / 2.0;
                    }
                }
            }
        }
        Ok(())
    }
}
