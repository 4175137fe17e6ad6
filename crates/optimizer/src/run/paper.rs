//! The paper's method: the damped inner loop `X += α F⁻¹ dx` and the step-by-step fail-safe.

use super::{Attempt, Context, Phase, StrandRun};
use crate::PreloadError;
use crate::report::{FailureReason, StrandFailure};
use preload_math::vec3::{add, is_finite, scale};

impl StrandRun<'_> {
    /// The paper's damped inner loop at ramp position `t`: settle, stop when the residual is at
    /// most `tolerance`, else `X += α F⁻¹ dx` at the free vertices.
    async fn damped_attempt(
        &mut self,
        ctx: &Context<'_>,
        t: f64,
        tolerance: f64,
    ) -> Result<Attempt, PreloadError> {
        let s = ctx.settings;
        self.phase = Phase::Paper;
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
                if s.stall_iterations.is_some_and(|limit| since_best >= limit) {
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

    /// Solve ramp position `t`, pinning free vertices one at a time from the root while the damped
    /// loop fails (each retry starts again from the rest shape and warm start the step began
    /// with).
    async fn solve_with_failsafe(
        &mut self,
        ctx: &Context<'_>,
        t: f64,
        tolerance: f64,
    ) -> Result<(), PreloadError> {
        let saved_rest = self.rest.clone();
        let saved_warm = self.warm.clone();
        loop {
            match self.damped_attempt(ctx, t, tolerance).await? {
                Attempt::Converged => return Ok(()),
                Attempt::Failed(reason) => self.inner_failures.record(reason),
            }
            let Some(next_pin) = self.next_failsafe_pin(t) else {
                // Every vertex is held and the settle still fails.
                self.fail(StrandFailure::Unsettled);
                return Ok(());
            };
            self.failsafe = next_pin;
            self.rest.clone_from(&saved_rest);
            self.warm.clone_from(&saved_warm);
        }
    }

    /// Paper method, outer step `i` (1-based).
    pub async fn paper_step(&mut self, ctx: &Context<'_>, i: usize) {
        if !self.active() {
            return;
        }
        match self
            .solve_with_failsafe(ctx, i as f64, ctx.settings.tolerance)
            .await
        {
            Ok(()) => self.ramp_steps += u64::from(!self.failed()),
            Err(e) => self.error = Some(e),
        }
    }
}
