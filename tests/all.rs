//! Every cross-crate test in one test binary: one link for all of them.

mod artist_map;
mod cantilever_inverse;
mod curls;
mod greenhill_failsafe;
mod inexact_box;
mod lock_step;
