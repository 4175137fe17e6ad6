//! `preload config`: the effective configuration.

use crate::output::{Outcome, out};
use anyhow::Result;
use preload_pipeline::Config;
use std::path::PathBuf;

/// Arguments of `preload config`.
#[derive(Debug, clap::Args)]
pub struct ConfigArgs {
    /// TOML configuration file.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Print the expert settings too (by default only those the configuration changes).
    #[arg(long)]
    pub expert: bool,
}

/// `preload config`.
pub fn print_config(args: &ConfigArgs) -> Result<Outcome> {
    let config = Config::load(args.config.as_deref(), &args.overrides)?;
    if args.expert {
        out!("{}", config.to_toml());
    } else {
        out!("{}", config.to_toml_user_tier());
    }
    Ok(Outcome::Success)
}
