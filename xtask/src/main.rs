//! `cargo xtask`: workspace tasks.
//!
//! - `cargo xtask compare [--quick] [--sample K] [--json] [--markdown FILE]`: method × model
//!   comparison table.
//! - `cargo xtask snapshots`: the insta snapshot suite (with `cargo insta test` when installed).
//! - `cargo xtask scale [--quick] [--styles wavy,curly] [--sizes 10k,100k,1m] [--points 25,100]
//!   [--threads 1,2] [--paper] [--timeout S] [--json] [--out FILE]`: settle and preload cost
//!   per vertex and peak memory as grooms grow, every phase in its own child process.
//! - `cargo xtask fuzz --seconds N [--target NAME]`: build the cargo-fuzz targets and run each
//!   for N seconds in turn (see `fuzz/README.md`).

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;
use xtask::scale::{self, Phase, ScaleStyle};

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
    /// Settle and fast-preload cost per vertex and peak memory on synthetic wavy and curly
    /// grooms of growing size (each phase in its own process; build with --release).
    Scale {
        /// Only the 10k-vertex size (seconds for wavy, a minute for curly).
        #[arg(long)]
        quick: bool,
        /// Groom styles (`wavy`, `curly`; separate by commas; default both).
        #[arg(long, value_delimiter = ',', value_name = "STYLE")]
        styles: Vec<String>,
        /// Vertex counts (`10k`, `100k`, `1m`, or a plain count; separate by commas; default
        /// 10k,100k,1m).
        #[arg(long, value_delimiter = ',', value_name = "N")]
        sizes: Vec<String>,
        /// Points per strand (default 25,100).
        #[arg(long, value_delimiter = ',', value_name = "P")]
        points: Vec<usize>,
        /// `RAYON_NUM_THREADS` values (default 1,2).
        #[arg(long, value_delimiter = ',', value_name = "T")]
        threads: Vec<usize>,
        /// Also run the paper method, at the 10k size only (it costs ~10× the fast method).
        #[arg(long)]
        paper: bool,
        /// End a phase that runs longer than this many seconds (its row is left out, and
        /// said so).
        #[arg(long, value_name = "S")]
        timeout: Option<f64>,
        /// Print the rows as JSON instead of the markdown table.
        #[arg(long)]
        json: bool,
        /// Also write the markdown table to this file.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// One phase of one scale case, measured in this process; prints its JSON (what `scale`
    /// runs in a child process per phase).
    #[command(hide = true)]
    ScaleCase {
        /// `wavy` or `curly`.
        #[arg(long)]
        style: String,
        /// Vertices of the groom.
        #[arg(long)]
        vertices: usize,
        /// Points per strand.
        #[arg(long)]
        points: usize,
        /// `settle`, `fast` or `paper`.
        #[arg(long)]
        phase: String,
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
        Task::Scale {
            quick,
            styles,
            sizes,
            points,
            threads,
            paper,
            timeout,
            json,
            out,
        } => {
            let sizes = if quick {
                vec![scale::SIZES[0]]
            } else if sizes.is_empty() {
                scale::SIZES.to_vec()
            } else {
                sizes
                    .iter()
                    .map(|s| scale::parse_size(s))
                    .collect::<Result<_>>()?
            };
            let styles = if styles.is_empty() {
                scale::STYLES.to_vec()
            } else {
                styles
                    .iter()
                    .map(|s| ScaleStyle::parse(s))
                    .collect::<Result<_>>()?
            };
            let points = if points.is_empty() {
                scale::POINTS.to_vec()
            } else {
                points
            };
            let threads = if threads.is_empty() {
                scale::THREADS.to_vec()
            } else {
                threads
            };
            if points.iter().any(|&p| p < 3) || threads.contains(&0) {
                bail!("--points must be at least 3 and --threads at least 1");
            }
            let timeout = timeout.map(Duration::from_secs_f64);
            let exe = std::env::current_exe()?;
            let mut rows = Vec::new();
            let mut skipped = Vec::new();
            for &style in &styles {
                for &vertices in &sizes {
                    for &p in &points {
                        let mut methods = vec![Phase::Fast];
                        if paper && vertices <= scale::SIZES[0] {
                            methods.push(Phase::Paper);
                        }
                        for &t in &threads {
                            let settle = match scale::run_case(
                                &exe,
                                style,
                                vertices,
                                p,
                                t,
                                Phase::Settle,
                                timeout,
                            ) {
                                Ok(m) => m,
                                Err(e) => {
                                    eprintln!("  {e:#}");
                                    skipped.push(format!("{e:#}"));
                                    continue;
                                }
                            };
                            for &method in &methods {
                                match scale::run_case(&exe, style, vertices, p, t, method, timeout)
                                {
                                    Ok(preload) => {
                                        if !json {
                                            eprintln!(
                                                "  {} {vertices} vertices / {p} points / {t} threads: settle {:.2} s, {} {:.2} s",
                                                style.label(),
                                                settle.wall_seconds,
                                                method.label(),
                                                preload.wall_seconds
                                            );
                                        }
                                        rows.push(scale::Row {
                                            settle: settle.clone(),
                                            preload,
                                            parallel_efficiency: None,
                                        });
                                    }
                                    Err(e) => {
                                        eprintln!("  {e:#}");
                                        skipped.push(format!("{e:#}"));
                                    }
                                }
                            }
                        }
                    }
                }
            }
            scale::fill_efficiency(&mut rows);
            let mut table = scale::format_markdown(&rows);
            for s in &skipped {
                table.push_str(&format!("\nnot measured: {s}\n"));
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{table}");
            }
            if let Some(path) = out {
                std::fs::write(&path, &table)
                    .with_context(|| format!("{}: cannot write", path.display()))?;
            }
            Ok(())
        }
        Task::ScaleCase {
            style,
            vertices,
            points,
            phase,
        } => {
            let m = scale::measure(
                ScaleStyle::parse(&style)?,
                vertices,
                points,
                Phase::parse(&phase)?,
            )?;
            println!("{}", serde_json::to_string(&m)?);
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
