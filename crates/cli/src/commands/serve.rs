//! `preload serve`: this project's own backends behind the settle protocol, on stdin and stdout
//! (`docs/settle-protocol.md`). What `--backend external --settle-cmd "preload serve ..."`
//! starts; it proves the protocol carries everything the in-process backend gets, bit for bit.

use crate::output::{Outcome, Verbosity, errln};
use anyhow::{Result, bail};
use clap::Args;
use preload_pipeline::{BackendKind, BackendSpec, Config};
use preload_settle::Settle;
use std::path::PathBuf;

/// Options of `preload serve`.
#[derive(Debug, Args, Clone)]
pub struct ServeArgs {
    /// TOML configuration file (see `preload config`): the material, model and settle settings
    /// of the backend served.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one configuration key, e.g. `--set material.model=mass-spring` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Settle backend served: `newton` or `qp` (overrides `settle.backend`).
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
    /// Collider scene (TOML, in the units of the grooms the client sends); selects `qp`.
    #[arg(long, value_name = "FILE")]
    pub colliders: Option<PathBuf>,
}

/// Serve until the client says `bye` or closes stdin. Stdout carries the protocol only; logs go
/// to stderr.
pub fn serve(args: &ServeArgs, verbosity: Verbosity) -> Result<Outcome> {
    let mut config = Config::load(args.config.as_deref(), &args.overrides)?;
    if let Some(backend) = args.backend {
        config.settle.backend = backend;
    } else if args.colliders.is_some() {
        config.settle.backend = BackendKind::Qp;
    }
    if config.settle.backend == BackendKind::External {
        bail!(
            "preload serve serves the newton or qp backend, not `external` (a server that \
             starts itself would never end)"
        );
    }
    config.validate()?;
    let scene = preload_pipeline::collider_scene(config.settle.backend, args.colliders.as_deref())?;
    let inner = BackendSpec::from_config(&config, scene.clone()).build()?;
    // Each strand is checked as the in-process commands check a groom before any work.
    let backend = preload_pipeline::served(inner, config, scene);
    let name = backend.name();
    if verbosity.verbose() {
        errln!(
            "preload serve: {name}, protocol {}",
            preload_external::PROTOCOL
        );
    }
    let mut counts = preload_external::SessionCounts::default();
    let stdin = std::io::stdin().lock();
    let stdout = std::io::BufWriter::new(std::io::stdout().lock());
    let end = preload_external::serve(&backend, &name, stdin, stdout, &mut counts);
    if verbosity.verbose() {
        errln!(
            "preload serve: {} requests, {} strands settled",
            counts.requests,
            counts.strands
        );
    }
    match end {
        Ok(_) => Ok(Outcome::Success),
        Err(e) => bail!("preload serve: {e}"),
    }
}
