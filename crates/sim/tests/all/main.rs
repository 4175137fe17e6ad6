//! Every integration test of the crate in one test binary: one link for all of them.

mod common;
mod der_util;

mod der_fd;
mod der_invariance;
mod der_rest;
mod dynamics;
mod greenhill;
mod mass_spring;
mod newton;
mod real_grooms;
mod statics;
mod strand;
mod taut;
