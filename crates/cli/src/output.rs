//! Terminal output: verbosity, progress, outcomes and atomic report files.

use anyhow::{Context, Result};
use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Set once stdout is found closed (the reader of a pipe went away) or failing.
static STDOUT_CLOSED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Write to stdout. A closed stdout (`preload info f | head -3`) is not an error: the command
/// stops printing and finishes its work (output files are still completed), as Unix tools do;
/// `println!` would panic there instead.
pub fn print_out(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    use std::sync::atomic::Ordering;
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = stdout.write_fmt(args).and_then(|()| stdout.flush()) {
        STDOUT_CLOSED.store(true, Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            STDOUT_FAILED.store(true, Ordering::Relaxed);
            print_err(format_args!(
                "error: cannot write to standard output: {e}\n"
            ));
        }
    }
}

/// Set when standard output failed for another reason than a closed pipe (a full disk, a
/// closed descriptor): the command must not exit 0 with its output lost.
static STDOUT_FAILED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether standard output failed for another reason than a closed reader (see
/// [`print_out`]): `main` then exits 2 instead of 0.
pub fn stdout_failed() -> bool {
    STDOUT_FAILED.load(std::sync::atomic::Ordering::Relaxed)
}

/// Write to stderr, ignoring errors: a closed or full stderr (`2>&1 | head -1`, `2>/dev/full`)
/// must not stop the command before its files are written, as `eprintln!` would by panicking.
pub fn print_err(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut stderr = std::io::stderr().lock();
    let _ = stderr.write_fmt(args).and_then(|()| stderr.flush());
}

/// `eprintln!` through [`print_err`].
macro_rules! errln {
    () => { $crate::output::print_err(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::output::print_err(format_args!("{}\n", format_args!($($arg)*))) };
}

/// `print!` through [`print_out`].
macro_rules! out {
    ($($arg:tt)*) => { $crate::output::print_out(format_args!($($arg)*)) };
}

/// `println!` through [`print_out`].
macro_rules! outln {
    () => { $crate::output::print_out(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::output::print_out(format_args!("{}\n", format_args!($($arg)*))) };
}

pub(crate) use {errln, out, outln};

/// How much the tool prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verbosity {
    /// Errors only (`-q`).
    Quiet,
    /// Summaries and progress (default).
    Normal,
    /// Also per-strand detail (`-v`).
    Verbose,
}

impl Verbosity {
    /// From the `-q` and `-v` flags.
    pub fn from_flags(quiet: bool, verbose: bool) -> Verbosity {
        if quiet {
            Verbosity::Quiet
        } else if verbose {
            Verbosity::Verbose
        } else {
            Verbosity::Normal
        }
    }

    /// Whether summaries are printed.
    pub fn normal(self) -> bool {
        self >= Verbosity::Normal
    }

    /// Whether detail is printed.
    pub fn verbose(self) -> bool {
        self >= Verbosity::Verbose
    }
}

/// What a successful command run says about its numerical outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything converged / within tolerance.
    Success,
    /// Some strand did not converge, or a residual is above tolerance (exit 1).
    NumericalFailure,
}

impl Outcome {
    /// The process exit code.
    pub fn exit_code(self) -> ExitCode {
        match self {
            Outcome::Success => ExitCode::SUCCESS,
            Outcome::NumericalFailure => ExitCode::from(1),
        }
    }

    /// Failure when `ok` is false.
    pub fn from_ok(ok: bool) -> Outcome {
        if ok {
            Outcome::Success
        } else {
            Outcome::NumericalFailure
        }
    }
}

/// Write `value` as pretty JSON to `path` atomically (temporary file, then rename).
pub fn write_json_atomic<T: serde::Serialize>(value: &T, path: &Path) -> Result<()> {
    let text = serde_json::to_string_pretty(value).context("cannot serialise report")?;
    write_bytes_atomic(text.as_bytes(), path)
}

/// Write an output's `bytes` to `path` and, when given, a JSON report beside it, together: both
/// temporary files are complete before either is renamed into place, so a full disk leaves
/// neither rather than an output without its report.
pub fn write_with_report<T: serde::Serialize>(
    bytes: &[u8],
    path: &Path,
    report: Option<(&Path, &T)>,
) -> Result<()> {
    let report = report
        .map(|(p, r)| {
            serde_json::to_string_pretty(r)
                .context("cannot serialise report")
                .map(|text| (p, text))
        })
        .transpose()?;
    let mut files: Vec<(&Path, &[u8])> = vec![(path, bytes)];
    if let Some((p, text)) = &report {
        files.push((p, text.as_bytes()));
    }
    Ok(preload_groom::write_all_atomically(&files)?)
}

/// Write bytes to `path` atomically (temporary file in the same directory, then rename).
pub fn write_bytes_atomic(bytes: &[u8], path: &Path) -> Result<()> {
    Ok(preload_groom::write_atomically(path, bytes)?)
}

/// Progress of a long run: an indicatif bar on a terminal, plain throttled lines otherwise,
/// nothing when quiet.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    plain: bool,
    last_line: Mutex<Option<Instant>>,
    label: String,
}

impl Progress {
    /// A progress display of `total` steps.
    pub fn new(label: &str, total: u64, verbosity: Verbosity) -> Progress {
        let terminal = std::io::stderr().is_terminal();
        let bar = (verbosity.normal() && terminal).then(|| {
            let bar = indicatif::ProgressBar::new(total);
            let style = indicatif::ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} {msg} ({elapsed})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> ");
            bar.set_style(style);
            bar.set_prefix(label.to_string());
            bar
        });
        Progress {
            bar,
            plain: verbosity.normal() && !terminal,
            last_line: Mutex::new(None),
            label: label.into(),
        }
    }

    /// Report position `pos` with a message; plain lines at most every 2 s (and at the end).
    pub fn update(&self, pos: u64, total: u64, message: &str) {
        if let Some(bar) = &self.bar {
            bar.set_length(total);
            bar.set_position(pos);
            bar.set_message(message.to_string());
        } else if self.plain {
            let mut last = self.last_line.lock().unwrap_or_else(|e| e.into_inner());
            let due = last.is_none_or(|t| t.elapsed() >= Duration::from_secs(2)) || pos == total;
            if due {
                errln!("{} {pos}/{total} {message}", self.label);
                *last = Some(Instant::now());
            }
        }
    }

    /// Remove the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Format a number for summary tables (the pipeline's captions use the same function).
pub use preload_pipeline::fmt_num;
