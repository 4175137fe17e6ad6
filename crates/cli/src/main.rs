//! The `preload` command-line tool: inspect, convert and generate grooms, settle them under
//! gravity, compute preloaded rest shapes, verify them, and render figures.
//!
//! Exit codes: 0 success; 1 a numerical outcome failed (a strand did not converge, a residual is
//! above tolerance); 2 bad input or usage (message on stderr). Outputs are written to a temporary
//! file and renamed, so a failure never leaves a partial output. Ctrl-C (SIGINT), SIGTERM and
//! SIGHUP (the terminal closed) print one line, remove the temporary files of writes in
//! progress, end any settle server and exit 130, 143 and 129. A settle server that fails during a job (`--backend external`) exits 1.

mod commands;
mod files;
mod output;

use commands::{merge as shard, serve, simulate};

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
    /// Print more detail (per-strand lines, settings); repeating it (`-vv`) prints the same.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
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
    /// The settle server's command line for the `external` backend, which it selects by
    /// default (overrides `settle.command`), e.g. `--settle-cmd "python3 server.py"`.
    #[arg(long, value_name = "CMD")]
    pub settle_cmd: Option<String>,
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
    Info(commands::InfoArgs),
    /// Convert a groom between formats (chosen by extension).
    Convert(commands::ConvertArgs),
    /// Generate a synthetic groom.
    Generate(commands::GenerateArgs),
    /// Print the effective configuration (defaults, file, overrides) as TOML.
    Config(commands::ConfigArgs),
    /// Settle a groom under gravity from its rest shape (rest points, else points).
    Settle(commands::SettleArgs),
    /// Compute the preloaded rest shape of a groom.
    Run(commands::RunArgs),
    /// Settle the rest shape of a preloaded groom under full gravity and measure the residual.
    Verify(commands::VerifyArgs),
    /// Draw grooms to a PNG, one panel per input, same framing.
    Render(commands::RenderArgs),
    /// The Figure 1 triptych: groom, settled with preload, settled without.
    Figure(commands::FigureArgs),
    /// Join the shards of `run --strands` (or `verify --strands`) into the whole result.
    Merge(shard::MergeArgs),
    /// Serve this project's settle backends over the settle protocol on stdin/stdout (what
    /// `--backend external --settle-cmd "preload serve"` starts; see docs/settle-protocol.md).
    Serve(serve::ServeArgs),
    /// Step the groom in time (backward Euler) under a rigid scalp motion; write an animation.
    Simulate(simulate::SimulateArgs),
}

impl Command {
    /// The command and its first file, for the line an interruption prints.
    fn describe(&self) -> String {
        let (name, file) = match self {
            Command::Info(args) => ("info", Some(&args.file)),
            Command::Convert(args) => ("convert", Some(&args.input)),
            Command::Generate(args) => ("generate", Some(&args.output)),
            Command::Config(_) => ("config", None),
            Command::Settle(args) => ("settle", Some(&args.input)),
            Command::Run(args) => ("run", Some(&args.input)),
            Command::Verify(args) => ("verify", Some(&args.file)),
            Command::Render(args) => ("render", args.files.first()),
            Command::Figure(args) => ("figure", Some(&args.input)),
            Command::Merge(args) => ("merge", Some(&args.output)),
            Command::Serve(_) => ("serve", None),
            Command::Simulate(args) => ("simulate", Some(&args.input)),
        };
        match file {
            Some(f) => format!("{name} {}", f.display()),
            None => name.to_string(),
        }
    }
}

/// On SIGINT, SIGTERM or SIGHUP: say what was interrupted, delete the temporary files of the writes in
/// progress (the process ends without running destructors, which would otherwise leave them),
/// and exit 128 + the signal number, as shells report it. Outputs already renamed into place
/// are complete; no partial file is left.
#[cfg(unix)]
fn end_cleanly_on_interrupt(what: String) {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        // Without the handler the default action (end at once) still applies; the next write
        // of the same output removes what it left (see `preload_groom::write_atomically`).
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            // Settle servers run in their own process groups: end them with us.
            preload_external::end_all_servers();
            let removed = preload_groom::remove_temporary_files();
            let name = match signal {
                SIGINT => "SIGINT",
                SIGHUP => "SIGHUP",
                _ => "SIGTERM",
            };
            let cleaned = match removed {
                0 => String::new(),
                n => format!(" ({n} temporary file(s) of unfinished writes removed)"),
            };
            // End a progress bar's line first, so that the message is a line of its own.
            let newline = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
                "\n"
            } else {
                ""
            };
            output::errln!(
                "{newline}preload {what}: interrupted by {name}; outputs already written are \
                 complete, no partial file is left{cleaned}"
            );
            std::process::exit(128 + signal);
        }
    });
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let verbosity = output::Verbosity::from_flags(cli.quiet, cli.verbose > 0);
    #[cfg(unix)]
    end_cleanly_on_interrupt(cli.command.describe());
    let result = match cli.command {
        Command::Info(args) => commands::info(&args),
        Command::Convert(args) => commands::convert(&args, verbosity),
        Command::Generate(args) => commands::generate(&args, verbosity),
        Command::Config(args) => commands::print_config(&args),
        Command::Settle(args) => commands::settle(&args, verbosity),
        Command::Run(args) => commands::run(&args, verbosity),
        Command::Verify(args) => commands::verify(&args, verbosity),
        Command::Render(args) => commands::render(&args, verbosity),
        Command::Figure(args) => commands::figure(&args, verbosity),
        Command::Merge(args) => shard::merge(&args, verbosity),
        Command::Serve(args) => serve::serve(&args, verbosity),
        Command::Simulate(args) => simulate::simulate(&args, verbosity),
    };
    match result {
        // What the command printed is lost (a full disk under `> file`): not a success.
        Ok(_) if output::stdout_failed() => ExitCode::from(2),
        Ok(outcome) => outcome.exit_code(),
        Err(err) => {
            output::errln!("error: {}", preload_pipeline::error_text(err.as_ref()));
            // A settle server that failed during the job: the input was fine, the run failed.
            let fault = err
                .downcast_ref::<preload_pipeline::PipelineError>()
                .is_some_and(preload_pipeline::PipelineError::is_backend_fault)
                || matches!(
                    err.downcast_ref::<preload_settle::SettleError>(),
                    Some(preload_settle::SettleError::Backend(_))
                );
            ExitCode::from(if fault { 1 } else { 2 })
        }
    }
}
