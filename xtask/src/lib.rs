//! Workspace tasks behind `cargo xtask`: the method comparison (closed-box methods beside the
//! material-aware baselines, on the same grooms, judged by the same forward settle) and the
//! snapshot suite, the cost per vertex as grooms grow (`scale`), and the fuzz runner.

pub mod compare;
pub mod fuzz;
pub mod scale;
