//! Strand ranges run apart (farm shards) and joined: the preload and verify of a groom's
//! strands `a..b` are the same, strand for strand, as those strands' part of a whole run
//! (strands are independent), so joining the parts in strand order gives the whole result.

use crate::report::{self, PreloadTotals, VerifyFailure};
use crate::{PreloadError, PreloadResult, VerifyReport};

impl VerifyReport {
    /// Recompute the fields derived from `strands` (pass counts, pinned counts, partial
    /// strands, failure counts, worst residuals); `solver_iterations`, `settles` and
    /// `wall_seconds` are left as they are.
    pub fn recount(&mut self) {
        let strands = &self.strands;
        self.failed_strands = strands.iter().filter(|s| !s.passed).count();
        self.passed = self.failed_strands == 0;
        self.pinned_strands = strands.iter().filter(|s| s.pinned > 0).count();
        self.pinned_vertices = strands.iter().map(|s| s.pinned).sum();
        // The pass metric is the judged residual (a partial strand's fully compensated part);
        // the partial strands' sag is reported apart.
        self.max_residual = 0.0;
        self.worst_strand = None;
        self.max_partial_sag = 0.0;
        self.partial_strands = 0;
        let failed_for = |why| strands.iter().filter(|s| s.failure == Some(why)).count();
        self.inconsistent_strands = failed_for(VerifyFailure::Inconsistent);
        self.fully_pinned_strands = failed_for(VerifyFailure::FullyPinned);
        self.max_consistency = 0.0;
        self.max_box_residual = 0.0;
        for s in strands {
            if let Some(c) = s.consistency
                && report::worse(c, self.max_consistency)
            {
                self.max_consistency = c;
            }
            if report::worse(s.box_residual, self.max_box_residual) {
                self.max_box_residual = s.box_residual;
            }
            if s.partial {
                self.partial_strands += 1;
                if report::worse(s.residual, self.max_partial_sag) {
                    self.max_partial_sag = s.residual;
                }
            }
            let judged = s.free_residual.unwrap_or(s.residual);
            if self.worst_strand.is_none() || report::worse(judged, self.max_residual) {
                self.max_residual = judged;
                self.worst_strand = Some(s.strand);
            }
        }
    }

    /// Number the strands from `first` (a run of the strands `first..` of a groom numbers
    /// them from 0).
    pub fn offset_strands(&mut self, first: usize) {
        for s in &mut self.strands {
            s.strand += first;
        }
        self.worst_strand = self.worst_strand.map(|s| s + first);
    }
}

impl PreloadResult {
    /// Number the strands from `first` (a run of the strands `first..` of a groom numbers
    /// them from 0).
    pub fn offset_strands(&mut self, first: usize) {
        for s in &mut self.report.strands {
            s.strand += first;
        }
        self.report.totals.worst_strand = self.report.totals.worst_strand.map(|s| s + first);
    }
}

fn incompatible(message: String) -> PreloadError {
    PreloadError::Incompatible(message)
}

/// Join preload results of consecutive strand ranges, in strand order (each numbered in the
/// whole groom, see [`PreloadResult::offset_strands`]) into the result of the whole range: the
/// per-vertex arrays and strand reports are concatenated and the totals recounted; the wall
/// time is the sum. Parts must come from the same method, backend, settings and load, and
/// their strands must follow each other; otherwise the error names the part that differs
/// (each part comes with its name for messages, e.g. its file).
pub fn join_preload_results(
    parts: Vec<(String, PreloadResult)>,
) -> Result<PreloadResult, PreloadError> {
    let mut parts = parts.into_iter();
    let Some((first, mut whole)) = parts.next() else {
        return Err(incompatible("no parts to join".into()));
    };
    for (name, part) in parts {
        let (a, b) = (&whole.report, &part.report);
        if a.method != b.method || a.backend != b.backend {
            return Err(incompatible(format!(
                "{name} ran {:?} on {}, {first} {:?} on {}",
                b.method, b.backend, a.method, a.backend
            )));
        }
        if a.settings != b.settings || a.load != b.load {
            return Err(incompatible(format!(
                "{name} ran with other settings or another load than {first}"
            )));
        }
        let next = a.strands.last().map_or(0, |s| s.strand + 1);
        if b.strands.first().map(|s| s.strand) != Some(next) {
            return Err(incompatible(format!(
                "{name} does not start at strand {next}, where the parts before it end"
            )));
        }
        whole.rest_points.extend(part.rest_points);
        whole.pinned.extend(part.pinned);
        whole.pin_kinds.extend(part.pin_kinds);
        whole.compensation.extend(part.compensation);
        whole.report.strands.extend(part.report.strands);
        whole.report.wall_seconds += part.report.wall_seconds;
        whole.report.rounds += part.report.rounds;
        whole.report.largest_round = whole.report.largest_round.max(part.report.largest_round);
    }
    whole.report.totals = PreloadTotals::of(&whole.report.strands);
    Ok(whole)
}

/// Join verify reports of consecutive strand ranges, in strand order (each numbered in the
/// whole groom, see [`VerifyReport::offset_strands`]), into the report of the whole range:
/// strands concatenated, counts recounted, solver iterations and wall time summed. Parts must
/// share backend, start, load, tolerance and map handling, and follow each other (each part
/// comes with its name for messages).
pub fn join_verify_reports(
    parts: Vec<(String, VerifyReport)>,
) -> Result<VerifyReport, PreloadError> {
    let mut parts = parts.into_iter();
    let Some((first, mut whole)) = parts.next() else {
        return Err(incompatible("no parts to join".into()));
    };
    for (name, part) in parts {
        let same = whole.backend == part.backend
            && whole.start == part.start
            && whole.load == part.load
            && whole.tolerance == part.tolerance
            && whole.hold_map == part.hold_map
            && whole.rest_points_present == part.rest_points_present;
        if !same {
            return Err(incompatible(format!(
                "{name} was verified differently (backend, start, load, tolerance or map \
                 handling) than {first}"
            )));
        }
        let next = whole.strands.last().map_or(0, |s| s.strand + 1);
        if part.strands.first().map(|s| s.strand) != Some(next) {
            return Err(incompatible(format!(
                "{name} does not start at strand {next}, where the parts before it end"
            )));
        }
        whole.solver_iterations += part.solver_iterations;
        // Every part ran the same whole-range settles.
        whole.settles = whole.settles.max(part.settles);
        whole.wall_seconds += part.wall_seconds;
        whole.strands.extend(part.strands);
    }
    whole.recount();
    Ok(whole)
}
