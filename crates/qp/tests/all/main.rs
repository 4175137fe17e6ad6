//! Every integration test of the crate in one test binary: one link for all of them.

mod common;

mod agreement;
mod colliders;
mod contact;
mod dynamics;
mod greenhill;
mod scene;
