//! `cargo xtask`: workspace tasks.
//!
//! - `cargo xtask compare [--quick] [--sample K] [--json] [--markdown FILE]`: method × model
//!   comparison table.
//! - `cargo xtask snapshots`: the insta snapshot suite (with `cargo insta test` when installed).
//! - `cargo xtask fuzz --seconds N [--target NAME]`: build the cargo-fuzz targets and run each
//!   for N seconds in turn (see `fuzz/README.md`).

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::Command;

#[derive(Debug, Parser)]
#[command(name = "cargo xtask", about = "preload workspace tasks")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Debug, Subcommand)]
enum Task {
    /// Compare every method × model on the fixtures and the real grooms.
    Compare {
        /// Only the small fixtures (seconds; what CI and the snapshot test run).
        #[arg(long)]
        quick: bool,
        /// Print the rows as JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Also write the table as markdown to this file.
        #[arg(long, value_name = "FILE")]
        markdown: Option<PathBuf>,
        /// Folder of the real grooms.
        #[arg(long, default_value = "fixtures/grooms")]
        grooms: PathBuf,
        /// Strands per real groom, evenly spaced through the file (0: every strand; the paper
        /// method then takes hours).
        #[arg(long, default_value_t = 16, value_name = "K")]
        sample: usize,
        /// Rod models to run (`der`, `mass-spring`; repeat or separate by commas; default both).
        #[arg(long = "model", value_name = "MODEL", value_delimiter = ',')]
        models: Vec<String>,
    },
    /// Build the cargo-fuzz targets of `fuzz/` and run each for `--seconds`, one at a time,
    /// seeded from `fuzz/corpus/<target>` and `fixtures/fuzz/<target>`; report executions and
    /// coverage per target. Needs cargo-fuzz; uses `cargo +nightly fuzz` when a nightly toolchain
    /// is installed, else `RUSTC_BOOTSTRAP=1 cargo fuzz`.
    Fuzz {
        /// Seconds per target.
        #[arg(long, default_value_t = 60)]
        seconds: u64,
        /// Run only this target (repeat or separate by commas; default all).
        #[arg(long = "target", value_name = "NAME", value_delimiter = ',')]
        targets: Vec<String>,
        /// libFuzzer's -max_len for every target (default: per target, see xtask::fuzz::TARGETS).
        #[arg(long, value_name = "BYTES")]
        max_len: Option<usize>,
        /// Only build the targets.
        #[arg(long)]
        build_only: bool,
        /// Keep fuzzing after a crash, timeout or oom (libFuzzer fork mode, one worker), saving
        /// every finding.
        #[arg(long)]
        keep_going: bool,
    },
    /// Run the insta snapshot suite (`cargo insta test` when installed, else `cargo test`).
    Snapshots {
        /// Review pending snapshots interactively (needs cargo-insta).
        #[arg(long)]
        review: bool,
    },
}

fn main() -> Result<()> {
    match Cli::parse().task {
        Task::Compare {
            quick,
            json,
            markdown,
            grooms,
            sample,
            models,
        } => {
            let models = if models.is_empty() {
                xtask::compare::MODELS.to_vec()
            } else {
                models
                    .iter()
                    .map(|m| {
                        xtask::compare::MODELS
                            .into_iter()
                            .find(|k| k.label() == m)
                            .with_context(|| {
                                format!("unknown model `{m}` (expected der or mass-spring)")
                            })
                    })
                    .collect::<Result<Vec<_>>>()?
            };
            let mut cases = xtask::compare::quick_cases()?;
            if !quick {
                cases.extend(xtask::compare::real_cases(
                    &grooms,
                    (sample > 0).then_some(sample),
                )?);
            }
            let rows = xtask::compare::run_all(&cases, &models, &|row| {
                if !json {
                    eprintln!(
                        "  {} / {} / {}: {:.1} s",
                        row.groom,
                        row.model,
                        row.method.label(),
                        row.wall_seconds
                    );
                }
            })?;
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}", xtask::compare::format_table(&rows, true));
            }
            if let Some(path) = markdown {
                std::fs::write(&path, xtask::compare::format_markdown(&rows))
                    .with_context(|| format!("{}: cannot write", path.display()))?;
            }
            Ok(())
        }
        Task::Fuzz {
            seconds,
            targets,
            max_len,
            build_only,
            keep_going,
        } => {
            let workspace = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .parent()
                .context("xtask has no parent folder")?
                .to_path_buf();
            let results = xtask::fuzz::run(
                &workspace,
                &xtask::fuzz::FuzzOptions {
                    seconds,
                    targets,
                    max_len,
                    build_only,
                    keep_going,
                },
            )?;
            if !results.is_empty() {
                print!("{}", xtask::fuzz::format_table(&results));
            }
            if results.iter().any(|(_, s)| s.finding.is_some()) {
                bail!(
                    "a fuzz target found a crash, timeout or out-of-memory input (see the table)"
                );
            }
            Ok(())
        }
        Task::Snapshots { review } => {
            let has_insta = Command::new("cargo")
                .args(["insta", "--version"])
                .output()
                .is_ok_and(|o| o.status.success());
            let status = if has_insta {
                let mut cmd = Command::new("cargo");
                cmd.args(["insta", "test", "--workspace"]);
                if review {
                    cmd.arg("--review");
                } else {
                    cmd.arg("--check");
                }
                cmd.status()?
            } else {
                if review {
                    eprintln!(
                        "cargo-insta is not installed (cargo install cargo-insta --locked); running the suite without review"
                    );
                }
                eprintln!(
                    "running the snapshot suite with cargo test (INSTA_UPDATE=no: a changed snapshot fails and writes a .snap.new beside it)"
                );
                Command::new("cargo")
                    .args(["test", "--workspace"])
                    .env("INSTA_UPDATE", "no")
                    .status()?
            };
            if !status.success() {
                bail!("snapshot suite failed");
            }
            Ok(())
        }
    }
}
