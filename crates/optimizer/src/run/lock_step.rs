//! The two ways the strands' runs are driven (see [`preload_settle::Drive`]).
//!
//! A strand's run (`run::StrandRun`) is written once, as `async` code that awaits each settle.
//! - Per strand: strands run in parallel, each calling `Settle::settle_strand` directly, so its
//!   future never waits and one poll runs it to the end ([`run_now`]).
//! - Lock-step: every strand's future is polled until it waits on a settle (its request is then
//!   in its slot, [`Slot`]); the round's requests go into one `Settle::settle_batch`
//!   call; the answers go back into the slots and the futures are polled again; a finished
//!   strand drops out. The per-strand code is the same, and so are the settles each strand asks
//!   for, so both drives give the same result, bit for bit, on a deterministic backend.

use super::Context;
use preload_settle::{BatchEntry, OwnedProblem, SettleError, StrandSettled};

use rayon::prelude::*;
use std::future::Future;
use std::pin::{Pin, pin};
use std::sync::Mutex;
use std::sync::PoisonError;
use std::task::{Context as TaskContext, Poll, Waker};

/// A strand's whole run as one task of the lock-step drive.
pub(crate) type Task<'r> = Pin<Box<dyn Future<Output = ()> + Send + 'r>>;

/// Run a future that never waits (the per-strand drive) to its end.
pub(crate) fn run_now<T>(future: impl Future<Output = T>) -> T {
    let mut future = pin!(future);
    match future
        .as_mut()
        .poll(&mut TaskContext::from_waker(Waker::noop()))
    {
        Poll::Ready(value) => value,
        // Only a lock-step settle waits, and the per-strand drive has none (`Context::rounds`
        // is `None`): reaching this is a bug of this crate, not of the input.
        Poll::Pending => unreachable!("a per-strand run waited on a lock-step settle"),
    }
}

/// What a lock-step drive did, for the report.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Rounds {
    /// Rounds driven (one `settle_batch` call each).
    pub count: u64,
    /// The largest batch, in strands.
    pub largest: usize,
}

/// Drive `tasks` (one per strand, each awaiting its settles through `ctx.rounds`) in lock-step
/// rounds until every task has finished.
pub(crate) fn lock_step(ctx: &Context<'_>, mut tasks: Vec<Option<Task<'_>>>) -> Rounds {
    let mut rounds = Rounds::default();
    let Some(slots) = ctx.rounds.as_ref() else {
        return rounds;
    };
    loop {
        // Each live task runs its strand's own work (deformation gradients, Anderson steps) up
        // to its next settle, the strands in parallel.
        tasks.par_iter_mut().for_each(|task| {
            if let Some(future) = task
                && future
                    .as_mut()
                    .poll(&mut TaskContext::from_waker(Waker::noop()))
                    .is_ready()
            {
                *task = None;
            }
        });
        let requests: Vec<(usize, OwnedProblem)> = slots
            .iter()
            .enumerate()
            .filter_map(|(i, slot)| {
                let mut slot = slot.lock().unwrap_or_else(PoisonError::into_inner);
                slot.request.take().map(|r| (i, r))
            })
            .collect();
        if requests.is_empty() {
            // A task waits only on a settle it has asked for, so none can be left waiting.
            debug_assert!(tasks.iter().all(Option::is_none));
            return rounds;
        }
        let entries: Vec<BatchEntry<'_>> = requests.iter().map(|(_, r)| r.entry()).collect();
        let answers =
            preload_settle::batch_results(ctx.settle.settle_batch(&entries), entries.len());
        rounds.count += 1;
        rounds.largest = rounds.largest.max(entries.len());
        for ((i, _), answer) in requests.iter().zip(answers) {
            slots[*i]
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .answer = Some(answer);
        }
    }
}

/// A strand's settle as it waits for its round's batch: the problem (owned, since the strand's
/// task is suspended while the batch runs) and, once the batch is back, the answer.
#[derive(Default)]
pub(crate) struct Slot {
    pub request: Option<OwnedProblem>,
    pub answer: Option<Result<StrandSettled, SettleError>>,
}

/// A settle of the lock-step drive: the first poll leaves the request in the strand's slot and
/// waits; the driver runs the round's batch and puts the answer there; the next poll takes it.
pub(super) struct LockStepSettle<'c> {
    pub slot: &'c Mutex<Slot>,
    pub request: Option<OwnedProblem>,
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
