//! Short, rounded, platform-stable text summaries of reports (CLI tables and snapshot tests).
//!
//! Floats are printed with two significant digits (`-0` and exact zeros as `0`); wall times are
//! left out. Tables longer than `max_rows` show the most notable strands (failed, then pinned,
//! then the largest residual).

use crate::Method;
use crate::report::{
    PreloadReport, SettleFailureCounts, StrandFailure, StrandOutcome, VerifyFailure, VerifyReport,
};
use preload_settle::SettleStatus;
use std::fmt::Write;

/// `x` with two significant digits, `0` for zero, `nan`/`inf` spelled out.
pub fn round_sci(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.1e}")
    }
}

/// Vertex lists as ranges: `[1, 2, 3, 7]` → `1-3,7`; empty → `-`.
pub fn vertex_ranges(vertices: &[usize]) -> String {
    if vertices.is_empty() {
        return "-".into();
    }
    let mut parts = Vec::new();
    let mut start = vertices[0];
    let mut end = start;
    for &v in &vertices[1..] {
        if v == end + 1 {
            end = v;
        } else {
            parts.push(range_label(start, end));
            start = v;
            end = v;
        }
    }
    parts.push(range_label(start, end));
    parts.join(",")
}

fn range_label(a: usize, b: usize) -> String {
    if a == b {
        a.to_string()
    } else {
        format!("{a}-{b}")
    }
}

/// Which rows a table shows: all in order when they fit, else the `max_rows` largest by `key`
/// (ties by index), most notable first, after a line `"{which} k of n strands:"` in `out`
/// saying that rows were left out.
fn pick_rows<K: PartialOrd>(
    out: &mut String,
    which: &str,
    count: usize,
    max_rows: usize,
    key: impl Fn(usize) -> K,
) -> Vec<usize> {
    let mut rows: Vec<usize> = (0..count).collect();
    if count <= max_rows {
        return rows;
    }
    rows.sort_by(|&a, &b| {
        key(b)
            .partial_cmp(&key(a))
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(a.cmp(&b))
    });
    rows.truncate(max_rows);
    let _ = writeln!(out, "{which} {} of {count} strands:", rows.len());
    rows
}

fn severity(outcome: StrandOutcome) -> u8 {
    match outcome {
        StrandOutcome::Failed => 2,
        StrandOutcome::ConvergedWithPins => 1,
        StrandOutcome::Converged => 0,
    }
}

/// A NaN residual sorts as the largest.
fn residual_key(r: f64) -> f64 {
    if r.is_nan() { f64::INFINITY } else { r }
}

/// The share of a run's settles above which failing settles are called out in its summary.
pub const FAILING_SHARE: f64 = 0.5;

/// `n what` for each non-zero count, comma separated.
fn counted(parts: &[(usize, &str)]) -> String {
    parts
        .iter()
        .filter(|(n, _)| *n > 0)
        .map(|(n, what)| format!("{n} {what}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// What an inconsistent box showed and what to do about it (indented lines), from the
/// inconsistent strands' (difference, status of the second settle).
fn inconsistency_advice(
    strands: &[(Option<f64>, Option<SettleStatus>)],
    tolerance: f64,
    tolerance_key: &str,
) -> String {
    let mut out = String::new();
    let unsettled: Vec<SettleStatus> = strands
        .iter()
        .filter_map(|(_, status)| status.filter(|s| !s.is_converged()))
        .collect();
    let apart = strands
        .iter()
        .filter(|(_, status)| status.is_none_or(|s| s.is_converged()))
        .filter_map(|(d, _)| *d)
        .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.max(d))));
    if let Some(difference) = apart {
        let _ = writeln!(
            out,
            "  inconsistent: the box answered differently from a second start (the groom turned \
             a quarter of the way back to its rest shape): up to {} L apart, tolerance {}. It \
             settles inexactly (it stops on an iteration count or a loose force tolerance), so \
             its answer from the groom proves nothing. Give the box more iterations or a \
             tighter force tolerance (settle.tolerance, or the server's own), or loosen \
             {tolerance_key} above {}.",
            round_sci(difference),
            round_sci(tolerance),
            round_sci(difference),
        );
    }
    if !unsettled.is_empty() {
        let mut counts = SettleFailureCounts::default();
        for status in &unsettled {
            counts.record(*status);
        }
        let _ = writeln!(
            out,
            "  inconsistent: the box did not settle {} strand(s) from a second start (the groom \
             turned a quarter of the way back to its rest shape; {}): what it answered from the \
             groom is not shown to be an equilibrium. Give the box more iterations or check its \
             tolerance and material.",
            unsettled.len(),
            counts.describe()
        );
    }
    out
}

/// The summary of a preload report: settings line, totals, and a per-strand table of at most
/// `max_rows` rows.
pub fn format_summary(report: &PreloadReport, max_rows: usize) -> String {
    let s = &report.settings;
    let t = &report.totals;
    let mut out = String::new();
    let _ = write!(
        out,
        "preload: method {}, backend {}, steps {}, tolerance {}",
        report.method,
        report.backend,
        s.steps,
        round_sci(s.tolerance)
    );
    match report.method {
        Method::Paper => {
            let _ = writeln!(out, ", step size {:?}", s.step_size);
        }
        Method::Fast => {
            let _ = writeln!(
                out,
                ", memory {}, initial step {}, intermediate tolerance {}",
                s.fast.memory,
                s.fast.initial_step,
                round_sci(s.fast.intermediate_tolerance)
            );
        }
    }
    let _ = writeln!(
        out,
        "strands {}: converged {}, converged with fail-safe pins {}, failed {}",
        t.strands, t.converged, t.converged_with_pins, t.failed
    );
    if t.failed > 0 {
        let unsettled = t.failed - t.fully_pinned - t.inconsistent;
        let _ = writeln!(
            out,
            "FAILED strands {}: {}",
            t.failed,
            counted(&[
                (
                    unsettled,
                    "unsettled (a settle failed with every free vertex pinned)"
                ),
                (t.fully_pinned, "pinned at every vertex"),
                (t.inconsistent, "inconsistent"),
            ])
        );
        if t.fully_pinned > 0 {
            let _ = writeln!(
                out,
                "  pinned at every vertex: the box did not converge even with one free segment, so \
                 nothing of these strands was preloaded; see the non-converged settles below"
            );
        }
        if t.inconsistent > 0 {
            let strands: Vec<_> = report
                .strands
                .iter()
                .filter(|r| r.failure == Some(StrandFailure::Inconsistent))
                .map(|r| (r.consistency, r.certificate_status))
                .collect();
            out.push_str(&inconsistency_advice(
                &strands,
                s.tolerance,
                "preload.tolerance",
            ));
        }
    }
    let _ = writeln!(
        out,
        "pinned vertices: fail-safe {}, map-held {}",
        t.failsafe_pins, t.map_held
    );
    let _ = writeln!(
        out,
        "certificate: settled again from a second start, largest difference/L {}",
        round_sci(t.max_consistency)
    );
    let _ = writeln!(
        out,
        "settles {}, solver iterations {}, factorizations {}, non-converged settles {}",
        t.settle_calls,
        t.solver_iterations,
        t.factorizations,
        t.settle_failures.describe()
    );
    let failed_settles = t.settle_failures.total();
    if t.settle_calls > 0 && failed_settles as f64 > FAILING_SHARE * t.settle_calls as f64 {
        let _ = writeln!(
            out,
            "WARNING: {failed_settles} of {} settles ({:.0} %) did not converge ({}): the settle \
             box fails on most of what it is asked, and the fail-safe pins what it cannot \
             settle; check the box's iteration cap, tolerance and material",
            t.settle_calls,
            100.0 * failed_settles as f64 / t.settle_calls as f64,
            t.settle_failures.describe()
        );
    }
    let worst = t
        .worst_strand
        .map(|w| format!(" (strand {w})"))
        .unwrap_or_default();
    let _ = writeln!(out, "max residual/L {}{worst}", round_sci(t.max_residual));
    let rows = pick_rows(
        &mut out,
        "most notable",
        report.strands.len(),
        max_rows,
        |i| {
            let r = &report.strands[i];
            (severity(r.outcome), residual_key(r.residual))
        },
    );
    let _ = writeln!(
        out,
        "{:>6}  {:<12}  {:>10}  {:>8}  {:>8}  {:>5}  {:>15}  {:<14}  {:<9}  non-converged settles",
        "strand",
        "outcome",
        "residual/L",
        "settles",
        "newton",
        "ramp",
        "failed attempts",
        "fail-safe pins",
        "map-held",
    );
    for i in rows {
        let r = &report.strands[i];
        let _ = writeln!(
            out,
            "{:>6}  {:<12}  {:>10}  {:>8}  {:>8}  {:>5}  {:>15}  {:<14}  {:<9}  {}",
            r.strand,
            r.failure.map_or(r.outcome.label(), |f| f.label()),
            round_sci(r.residual),
            r.settle_calls,
            r.solver_iterations,
            r.ramp_steps,
            r.inner_failures.total(),
            vertex_ranges(&r.failsafe_pins),
            vertex_ranges(&r.map_held),
            r.settle_failures.describe()
        );
    }
    out
}

/// The summary of a verify report: totals, verdict, and a per-strand table of at most `max_rows`
/// rows.
pub fn format_verify_summary(report: &VerifyReport, max_rows: usize) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "verify: backend {}, load factor {}, tolerance {}, {}",
        report.backend,
        report.load.factor,
        round_sci(report.tolerance),
        if report.rest_points_present {
            "rest points present"
        } else {
            "no rest points (the goal settled as its own rest shape)"
        }
    );
    let partial_passed = report
        .strands
        .iter()
        .filter(|s| s.partial && s.passed)
        .count();
    let _ = writeln!(
        out,
        "strands {}: passed {}{}, failed {}; pinned strands {} ({} vertices)",
        report.strands.len(),
        report.strands.len() - report.failed_strands,
        if partial_passed > 0 {
            format!(" ({partial_passed} of them partial)")
        } else {
            String::new()
        },
        report.failed_strands,
        report.pinned_strands,
        report.pinned_vertices
    );
    if !report.passed {
        let not_converged = report
            .strands
            .iter()
            .filter(|s| s.failure == Some(VerifyFailure::NotConverged))
            .count();
        let residual = report.failed_strands
            - not_converged
            - report.inconsistent_strands
            - report.fully_pinned_strands;
        let _ = writeln!(
            out,
            "FAILED strands {}: {}",
            report.failed_strands,
            counted(&[
                (not_converged, "did not converge"),
                (report.fully_pinned_strands, "pinned at every vertex"),
                (report.inconsistent_strands, "inconsistent"),
                (residual, "beyond the tolerance"),
            ])
        );
        if report.fully_pinned_strands > 0 {
            let _ = writeln!(
                out,
                "  pinned at every vertex: nothing of these strands was preloaded (the box did not \
                 converge for them even with one free segment)"
            );
        }
        if report.inconsistent_strands > 0 {
            let strands: Vec<_> = report
                .strands
                .iter()
                .filter(|r| r.failure == Some(VerifyFailure::Inconsistent))
                .map(|r| (r.consistency, r.certificate_status))
                .collect();
            out.push_str(&inconsistency_advice(
                &strands,
                report.tolerance,
                "the tolerance (--tolerance, preload.tolerance)",
            ));
        }
    }
    let _ = writeln!(
        out,
        "second start: largest difference/L {}; largest force residual the box reported {} of \
         the strand weight; {} settles",
        round_sci(report.max_consistency),
        round_sci(report.max_box_residual),
        report.settles
    );
    if report.partial_strands > 0 {
        let _ = writeln!(
            out,
            "partial strands {} (artist map: sag reported, fully compensated part judged): max \
             sag/L {}",
            report.partial_strands,
            round_sci(report.max_partial_sag)
        );
    } else if report.hold_map {
        let _ = writeln!(out, "map-held vertices held at the goal (--hold-map)");
    }
    let worst = report
        .worst_strand
        .map(|w| format!(" (strand {w})"))
        .unwrap_or_default();
    let _ = writeln!(
        out,
        "max residual/L {}{worst}: {}",
        round_sci(report.max_residual),
        if report.passed { "PASS" } else { "FAIL" }
    );
    // Failures first, then judged strands by residual, then partial ones by sag.
    let rows = pick_rows(&mut out, "worst", report.strands.len(), max_rows, |i| {
        let r = &report.strands[i];
        (
            u8::from(!r.passed),
            u8::from(!r.partial),
            residual_key(r.residual),
        )
    });
    let _ = writeln!(
        out,
        "{:>6}  {:<20}  {:>10}  {:>6}  passed",
        "strand", "settle", "residual/L", "pinned",
    );
    for i in rows {
        let r = &report.strands[i];
        let _ = writeln!(
            out,
            "{:>6}  {:<20}  {:>10}  {:>6}  {}",
            r.strand,
            r.status.label(),
            round_sci(r.residual),
            r.pinned,
            match (r.failure, r.free_residual) {
                (None, Some(judged)) => format!("partial, judged {}", round_sci(judged)),
                (None, None) => "yes".to_string(),
                (Some(VerifyFailure::Inconsistent), _) => match r.certificate_status {
                    Some(status) if !status.is_converged() =>
                        format!("NO (inconsistent: {} from a second start)", status.label()),
                    _ => format!(
                        "NO (inconsistent: {} from a second start)",
                        r.consistency.map_or_else(|| "-".into(), round_sci)
                    ),
                },
                (Some(why), Some(judged)) => {
                    format!(
                        "NO ({}, partial, judged {})",
                        why.label(),
                        round_sci(judged)
                    )
                }
                (Some(why), None) => format!("NO ({})", why.label()),
            }
        );
    }
    out
}
