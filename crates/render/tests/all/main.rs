//! Every integration test of the crate in one test binary: one link for all of them.

mod errors;
mod render;
