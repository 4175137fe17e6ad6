//! `preload info`: a groom's summary.

use crate::output::{Outcome, out, outln};
use anyhow::Result;
use std::path::PathBuf;

use super::*;

/// Arguments of `preload info`.
#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// Groom file (.usdc, .usda, .usd, .usdz, .abc, .hair, .tfx, .obj, .json).
    pub file: PathBuf,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub read: ReadArgs,
}

/// `preload info`: as the diagnostic command it describes a file with degenerate strands too
/// (reading with the drop policy) and counts them, where every other command refuses the file
/// unless `--drop-degenerate` is given.
pub fn info(args: &InfoArgs) -> Result<Outcome> {
    let (file, json, read) = (args.file.as_path(), args.json, args.read);
    let options = preload_groom::ReadOptions {
        drop_degenerate: true,
        ..Default::default()
    };
    let (groom, report) = preload_groom::read_with(file, &options)?;
    let summary = groom.summary();
    let degenerate = report.dropped.len();
    if json {
        let mut value = serde_json::to_value(&summary)?;
        if let Some(object) = value.as_object_mut() {
            object.insert("degenerate_strands".into(), degenerate.into());
            object.insert("not_read".into(), report.not_read.clone().into());
        }
        outln!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        outln!("{}", file.display());
        out!("{summary}");
        for note in &report.not_read {
            outln!("not read           {note}");
        }
        if degenerate > 0 {
            let first = &report.dropped[0];
            outln!(
                "degenerate strands {degenerate} (not counted above; e.g. strand {}: {}){}",
                first.strand,
                first.reason,
                if read.drop_degenerate {
                    ""
                } else {
                    "; other commands need --drop-degenerate"
                }
            );
        }
    }
    Ok(Outcome::Success)
}
