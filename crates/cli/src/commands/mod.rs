//! The subcommands, one file each with its arguments, and what they share: reading the
//! groom, the effective configuration and simulation context, shards, progress.

mod config;
mod convert;
mod figure;
mod generate;
mod info;
pub(crate) mod merge;
mod render;
mod run;
pub(crate) mod serve;
mod settle;
pub(crate) mod simulate;
mod verify;

pub use config::*;
pub use convert::*;
pub use figure::*;
pub use generate::*;
pub use info::*;
pub use render::*;
pub use run::*;
pub use settle::*;
pub use verify::*;

use crate::SimArgs;
use crate::files::Files;
use crate::output::{Progress, Verbosity, errln};
use anyhow::{Context, Result};
use preload_groom::Groom;
use preload_pipeline::{Config, PreloadOverrides, SimContext};
use std::path::Path;

/// How every command reads its grooms.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct ReadArgs {
    /// Drop degenerate strands (shorter than the reader's threshold) instead of failing.
    #[arg(long)]
    pub drop_degenerate: bool,
}

/// Read a groom, applying the degenerate-strand policy (and saying what it dropped).
pub(crate) fn load_groom(path: &Path, read: ReadArgs, verbosity: Verbosity) -> Result<Groom> {
    let options = preload_groom::ReadOptions {
        drop_degenerate: read.drop_degenerate,
        ..Default::default()
    };
    let (groom, read) = preload_groom::read_with(path, &options)?;
    let dropped = read.dropped_strands();
    if !dropped.is_empty() && verbosity.normal() {
        errln!(
            "{}: dropped {} degenerate strand(s): {:?}",
            path.display(),
            dropped.len(),
            dropped
        );
    }
    if !read.not_read.is_empty() && verbosity.normal() {
        const SHOWN: usize = 8;
        let more = read.not_read.len().saturating_sub(SHOWN);
        errln!(
            "warning: {}: not read, so not in any output: {}{}",
            path.display(),
            read.not_read[..read.not_read.len().min(SHOWN)].join("; "),
            if more > 0 {
                format!("; and {more} more")
            } else {
                String::new()
            }
        );
    }
    Ok(groom)
}

/// Warn about what the output format cannot store.
pub(crate) fn warn_unstorable(groom: &Groom, output: &Path, verbosity: Verbosity) {
    if let Ok(format) = preload_groom::Format::from_path(output)
        && verbosity.normal()
    {
        for lost in preload_groom::unstorable_data(format, groom) {
            errln!("warning: {} cannot store {lost}", output.display());
        }
    }
}

/// The effective configuration of a simulating command: file, `--set`, then `--settle-cmd`
/// (the external backend's server, selecting it), `--backend`, and colliders (selecting `qp`);
/// see [`preload_pipeline::Choices`].
pub(crate) fn sim_config(sim: &SimArgs) -> Result<Config> {
    Ok(preload_pipeline::Choices {
        config_file: sim.config.as_deref(),
        overrides: &sim.overrides,
        backend: sim.backend,
        settle_command: sim.settle_cmd.as_deref(),
        colliders: sim.colliders.is_some(),
    }
    .config()?)
}

/// The effective config (file, `--set`, then `--backend`; colliders select `qp` by default)
/// and the simulation context for `groom` (whose units the config may override). The meshes the
/// collider scene read join the command's `files` and are checked with them before any work.
pub fn sim_context(sim: &SimArgs, groom: &mut Groom, files: &mut Files) -> Result<SimContext> {
    let config = sim_config(sim)?;
    let ctx = SimContext::new(config, sim.colliders.as_deref(), groom)
        .with_context(|| files.input_name())?;
    files.add_collider_meshes(&ctx.collider_meshes)?;
    for warning in &ctx.warnings {
        errln!("warning: {warning}");
    }
    Ok(ctx)
}

/// A shard of `kind` for strands `range` of `groom` (read from `input` with `sim`'s policy),
/// computed in `ctx`; the caller sets its result.
pub(crate) fn new_shard(
    kind: crate::commands::merge::ShardKind,
    input: &Path,
    sim: &SimArgs,
    ctx: &SimContext,
    range: crate::commands::merge::StrandRange,
    groom: &Groom,
) -> Result<crate::commands::merge::Shard> {
    let source = preload_pipeline::shard::ShardSource {
        input,
        drop_degenerate: sim.read.drop_degenerate,
        colliders: sim.colliders.as_deref(),
        meshes: &ctx.collider_meshes,
    };
    Ok(crate::commands::merge::Shard::new(
        kind,
        &source,
        &ctx.config,
        range,
        groom.strand_count(),
    )?)
}

/// Run `preload` with a progress display of a preload of `strands` strands with `settings`.
pub(crate) fn with_progress<T>(
    settings: &preload_optimizer::PreloadSettings,
    strands: usize,
    verbosity: Verbosity,
    preload: impl FnOnce(&(dyn Fn(&preload_optimizer::Progress) + Sync)) -> T,
) -> T {
    let steps = match settings.method {
        preload_optimizer::Method::Paper => settings.steps as u64,
        preload_optimizer::Method::Fast => 1,
    };
    let progress = Progress::new(settings.method.label(), steps * strands as u64, verbosity);
    let out = preload(&|p: &preload_optimizer::Progress| {
        let pos = (p.step.saturating_sub(1) * p.strands + p.strands_done) as u64;
        let message = format!(
            "step {}/{} strands {}/{} ({} settles)",
            p.step, p.steps, p.strands_done, p.strands, p.settles
        );
        progress.update(pos, (p.steps * p.strands) as u64, &message);
    });
    progress.finish();
    out
}

/// The preload settings: config, then `--method` and (for `run`) `--steps`, `--step-size`,
/// `--tolerance`.
pub(crate) fn preload_settings(
    config: &Config,
    method: Option<&str>,
    args: Option<&RunArgs>,
) -> Result<preload_optimizer::PreloadSettings> {
    let overrides = PreloadOverrides {
        // clap accepts only `paper` and `fast`, which `Method` parses.
        method: method.map(str::parse).transpose()?,
        steps: args.and_then(|a| a.steps),
        step_size: args.and_then(|a| a.step_size),
        tolerance: args.and_then(|a| a.tolerance),
    };
    Ok(config.preload_settings(&overrides)?)
}
