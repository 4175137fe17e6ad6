//! Shared code of the `preload` fuzz targets: the checks in `checks.rs` (also replayed by
//! `crates/pipeline/tests/fuzz_replay.rs` without libFuzzer).

mod checks;

pub use checks::*;
