//! Every integration test of the crate in one test binary: one link for all of them.

mod common;

mod deformation;
mod optimizer;
mod pin_search;
mod summaries;
