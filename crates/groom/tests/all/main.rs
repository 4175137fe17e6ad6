//! Every integration test of the crate in one test binary: one link for all of them.

mod common;

mod alembic;
mod animation;
mod binary_formats;
mod generate;
mod io;
mod malformed;
mod real_grooms;
mod summary;
mod text_formats;
mod usd_core;
mod usd_names;
mod usda;
mod usda_nesting;
mod validation;
