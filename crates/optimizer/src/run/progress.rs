//! How far a preload is, told to the caller's callback.

use crate::{Method, Progress};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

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
    pub(super) fn settled(&self) {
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
