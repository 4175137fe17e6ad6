//! `preload generate`: a synthetic groom.

use crate::files::{Files, Output};
use crate::output::{Outcome, Verbosity, errln};
use anyhow::{Result, bail};
use std::path::PathBuf;

/// Arguments of `preload generate`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// Style: straight, wavy, curly (on a scalp sphere), draped (long hair lying on the scalp
    /// sphere and hanging down), cantilever (+X), column (+Y).
    #[arg(long)]
    pub style: preload_groom::Style,
    /// Number of strands (default 100; cantilever and column always have one).
    #[arg(long)]
    pub strands: Option<usize>,
    /// Points per strand.
    #[arg(long)]
    pub points: usize,
    /// Strand length, in the groom's units (metres unless --units-per-meter says otherwise).
    #[arg(long)]
    pub length: f64,
    /// Units of the written groom per metre (100: centimetres, 1000: millimetres). The length
    /// is read in these units, positions and widths are written in them, and the file records
    /// them (where its format can: `.usda` `metersPerUnit`, `.json` `units_per_meter`).
    #[arg(long, default_value_t = 1.0, value_name = "U")]
    pub units_per_meter: f64,
    /// Random seed (deterministic output).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output file.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// `preload generate`.
pub fn generate(args: &GenerateArgs, verbosity: Verbosity) -> Result<Outcome> {
    let units = args.units_per_meter;
    if !(units.is_finite() && units > 0.0) {
        bail!("--units-per-meter must be finite and positive, got {units}");
    }
    Files::new()
        .write(
            "output",
            Some(&args.output),
            Output::Groom {
                holds_preload: false,
            },
        )
        .check()?;
    let defaults = preload_groom::GenerateParams::for_style(args.style);
    let params = preload_groom::GenerateParams {
        strands: args.strands.unwrap_or(defaults.strands),
        points: args.points,
        // The generator works in metres (its scalp, waves and widths are physical sizes).
        length: args.length / units,
        seed: args.seed,
        ..defaults
    };
    let mut groom = preload_groom::generate(&params)?;
    if units != 1.0 {
        let scale = |x: &mut f64| *x *= units;
        groom.points.iter_mut().flatten().for_each(scale);
        groom.widths.iter_mut().flatten().for_each(scale);
        groom.units_per_meter = units;
        // The generator works in metres: units far from 1 can push its metres out of f64.
        if let Err(e) = groom.validate() {
            bail!(
                "--length {} with --units-per-meter {units:e} is {:e} m, which the generator cannot \
                 build in f64 ({e})",
                args.length,
                args.length / units
            );
        }
    }
    preload_groom::write(&groom, &args.output)?;
    if verbosity.normal() {
        errln!(
            "wrote {} ({} strands, {} vertices)",
            args.output.display(),
            groom.strand_count(),
            groom.vertex_count()
        );
    }
    Ok(Outcome::Success)
}
