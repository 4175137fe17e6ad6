//! The strand's certificate at the end of its run (see [`crate::certificate`]).

use super::{Context, Phase, StrandRun};
use crate::report::StrandFailure;
use preload_settle::StrandState;

impl StrandRun<'_> {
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
        self.phase = Phase::Certificate;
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
}
