//! `preload convert`: a groom from one format to another.

use crate::files::{Files, Output};
use crate::output::{Outcome, Verbosity, errln};
use anyhow::Result;
use std::path::PathBuf;

use super::*;

/// Arguments of `preload convert`.
#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    /// Input groom.
    pub input: PathBuf,
    /// Output groom (.usdc, .usda, .usd, .usdz, .hair, .obj, .json).
    pub output: PathBuf,
    #[command(flatten)]
    pub read: ReadArgs,
}

/// `preload convert`.
pub fn convert(args: &ConvertArgs, verbosity: Verbosity) -> Result<Outcome> {
    let (input, output, read) = (args.input.as_path(), args.output.as_path(), args.read);
    Files::new()
        .read("input", Some(input))
        .write(
            "output",
            Some(output),
            Output::Groom {
                holds_preload: false,
            },
        )
        .check()?;
    let groom = load_groom(input, read, verbosity)?;
    warn_unstorable(&groom, output, verbosity);
    preload_groom::write(&groom, output)?;
    if verbosity.normal() {
        errln!(
            "wrote {} ({} strands, {} vertices)",
            output.display(),
            groom.strand_count(),
            groom.vertex_count()
        );
    }
    Ok(Outcome::Success)
}
