//! Every integration test of the crate in one test binary: one link for all of them.

// The fuzz targets' checks, the entry points the replay goes through.
#[allow(dead_code, missing_docs)]
#[path = "../../../../fuzz/src/checks.rs"]
mod checks;

mod fuzz_replay;
mod pipeline;
