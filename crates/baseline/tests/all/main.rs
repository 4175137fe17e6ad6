//! Every integration test of the crate in one test binary: one link for all of them.

mod support;

mod adjoint;
mod inverse_statics;
mod mixed_fd;
mod overrides;
