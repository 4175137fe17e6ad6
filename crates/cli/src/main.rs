//! The `preload` command-line tool: inspect, convert and generate grooms, settle them under
//! gravity, compute preloaded rest shapes, verify them, and render figures.
//!
//! Exit codes: 0 success; 1 a numerical outcome failed (a strand did not converge, a residual is
//! above tolerance); 2 bad input or usage (message on stderr). Outputs are written to a temporary
//! file and renamed, so a failure never leaves a partial output.

mod commands;
mod output;

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Rest shapes for hair grooms, so that a simulation under gravity settles back onto the groom.
#[derive(Debug, Parser)]
#[command(name = "preload", version, about, propagate_version = true)]
struct Cli {
    /// Print only errors.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Print more detail (per-strand lines, settings).
    #[arg(short, long, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

/// Options shared by every command that simulates.
#[derive(Debug, Args, Clone)]
pub struct SimArgs {
    /// TOML configuration file (see `preload config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one configuration key, e.g. `--set material.model=mass-spring` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Settle backend (overrides `settle.backend`).
    #[arg(long, value_enum)]
    pub backend: Option<preload_pipeline::BackendKind>,
    /// Collider scene (TOML, groom units); requires the `qp` backend, which it selects by default.
    #[arg(long, value_name = "FILE")]
    pub colliders: Option<PathBuf>,
    /// Write a JSON report here.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// How the input groom is read.
    #[command(flatten)]
    pub read: commands::ReadArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Summarise a groom: strands, vertices, points per strand, lengths, bounding box, units.
    Info {
        /// Groom file (.usda, .hair, .tfx, .obj, .json).
        file: PathBuf,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        read: commands::ReadArgs,
    },
    /// Convert a groom between formats (chosen by extension).
    Convert {
        /// Input groom.
        input: PathBuf,
        /// Output groom (.usda, .hair, .obj, .json).
        output: PathBuf,
        #[command(flatten)]
        read: commands::ReadArgs,
    },
    /// Generate a synthetic groom.
    Generate(commands::GenerateArgs),
    /// Print the effective configuration (defaults, file, overrides) as TOML.
    Config {
        /// TOML configuration file.
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Override one key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
    },
    /// Settle a groom under gravity from its rest shape (rest points, else points).
    Settle {
        /// Input groom.
        input: PathBuf,
        /// Output groom: settled positions as points, rest points and pins kept.
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        sim: SimArgs,
    },
    /// Compute the preloaded rest shape of a groom.
    Run(commands::RunArgs),
    /// Settle the rest shape of a preloaded groom under full gravity and measure the residual.
    Verify(commands::VerifyArgs),
    /// Draw grooms to a PNG, one panel per input, same framing.
    Render(commands::RenderArgs),
    /// The Figure 1 triptych: groom, settled with preload, settled without.
    Figure(commands::FigureArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let verbosity = output::Verbosity::from_flags(cli.quiet, cli.verbose);
    let result = match cli.command {
        Command::Info { file, json, read } => commands::info(&file, json, read),
        Command::Convert {
            input,
            output,
            read,
        } => commands::convert(&input, &output, read, verbosity),
        Command::Generate(args) => commands::generate(&args, verbosity),
        Command::Config { config, overrides } => {
            commands::print_config(config.as_deref(), &overrides)
        }
        Command::Settle { input, output, sim } => {
            commands::settle(&input, &output, &sim, verbosity)
        }
        Command::Run(args) => commands::run(&args, verbosity),
        Command::Verify(args) => commands::verify(&args, verbosity),
        Command::Render(args) => commands::render(&args, verbosity),
        Command::Figure(args) => commands::figure(&args, verbosity),
    };
    match result {
        Ok(outcome) => outcome.exit_code(),
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(2)
        }
    }
}
