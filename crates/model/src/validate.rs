//! Validation of a groom, and the degenerate-strand policy of the readers.

use crate::error::{GroomError, Result};
use crate::model::Groom;

/// Two points closer than this many machine epsilons of their magnitude are coincident: the
/// segment between them has no direction that survives rounding. Distinct f32 values are always
/// much further apart, so for f32 file data this only catches exactly repeated points.
const COINCIDENT_EPSILONS: f64 = 8.0;

/// Minimum number of points of a strand: the clamped root segment plus one more, so that the
/// strand has at least one bending vertex.
pub const MIN_STRAND_POINTS: usize = 3;

/// Why a strand is degenerate (see [`Groom::degenerate_strands`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Degeneracy {
    /// Fewer than 3 points.
    TooFewPoints {
        /// The strand's point count.
        points: usize,
    },
    /// The segment ending at `vertex` (0-based within the strand) has zero length.
    ZeroLengthSegment {
        /// The vertex at the end of the zero-length segment.
        vertex: usize,
    },
    /// The strand's polyline length is below the threshold.
    TooShort {
        /// The strand's polyline length, in the groom's units.
        length: f64,
    },
}

/// A degenerate strand: its index (0-based, in the groom it was found in) and why.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DegenerateStrand {
    /// Index of the strand (0-based).
    pub strand: usize,
    /// What makes it degenerate.
    pub reason: Degeneracy,
}

impl std::fmt::Display for Degeneracy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Degeneracy::TooFewPoints { points } => write!(
                f,
                "only {points} points, a strand needs at least {MIN_STRAND_POINTS}"
            ),
            Degeneracy::ZeroLengthSegment { vertex } => write!(
                f,
                "zero-length segment between vertices {} and {vertex}",
                vertex - 1
            ),
            Degeneracy::TooShort { length } => write!(f, "length {length:.6e}"),
        }
    }
}

/// `Ok` when a checked sum `total` (`None`: it overflowed) is `expected`, else the structural
/// error `message(total as text)`.
fn check_total(
    total: Option<usize>,
    expected: usize,
    message: impl FnOnce(&str) -> String,
) -> Result<()> {
    if total == Some(expected) {
        return Ok(());
    }
    let text = total.map_or("more than usize::MAX".to_string(), |t| t.to_string());
    Err(GroomError::invalid(None, None, message(&text)))
}

/// Whether the segment from `a` to `b` has zero length up to rounding of the coordinates.
pub fn is_zero_length(a: &[f64; 3], b: &[f64; 3]) -> bool {
    let scale = a
        .iter()
        .chain(b.iter())
        .fold(0.0_f64, |m, x| m.max(x.abs()));
    // Non-finite points are not "coincident": validation reports them as non-finite.
    scale.is_finite()
        && preload_math::vec3::distance(*b, *a) <= COINCIDENT_EPSILONS * f64::EPSILON * scale
}

fn is_finite3(p: &[f64; 3]) -> bool {
    p.iter().all(|x| x.is_finite())
}

impl Groom {
    /// Check that the groom is well formed; the first problem found is returned as
    /// [`GroomError::Invalid`] naming the strand and vertex where it applies.
    ///
    /// Checked, in this order:
    /// 1. `units_per_meter` is finite and positive;
    /// 2. `curve_vertex_counts` sum to the number of points;
    /// 3. every per-vertex array (`widths`, each primvar, `rest_points`, `pinned`) has one entry
    ///    per point;
    /// 4. `groups` (when present) sum to the number of curves;
    /// 5. strand by strand, vertex by vertex: at least 3 points per strand, finite coordinates
    ///    (points and rest points), finite non-negative widths, finite primvars, and no
    ///    zero-length segment in `points` or `rest_points`.
    ///
    /// Strand lengths are not checked here: a short strand is valid data. The readers apply the
    /// degenerate-strand policy of `preload_groom::ReadOptions` before validating.
    pub fn validate(&self) -> Result<()> {
        self.validate_structure()?;
        for (strand, range) in self.strand_ranges().into_iter().enumerate() {
            let n = range.len();
            if n < MIN_STRAND_POINTS {
                return Err(GroomError::invalid(
                    Some(strand),
                    None,
                    format!("has {n} points; a strand needs at least {MIN_STRAND_POINTS}"),
                ));
            }
            for (vertex, i) in range.clone().enumerate() {
                let at = |message: String| GroomError::invalid(Some(strand), Some(vertex), message);
                let p = &self.points[i];
                if !is_finite3(p) {
                    return Err(at(format!("non-finite point {p:?}")));
                }
                if let Some(rest) = &self.rest_points
                    && !is_finite3(&rest[i])
                {
                    return Err(at(format!("non-finite rest point {:?}", rest[i])));
                }
                if let Some(widths) = &self.widths {
                    let w = widths[i];
                    if !w.is_finite() {
                        return Err(at(format!("non-finite width {w}")));
                    }
                    if w < 0.0 {
                        return Err(at(format!("negative width {w}")));
                    }
                }
                for (name, values) in &self.primvars {
                    if !values[i].is_finite() {
                        return Err(at(format!("non-finite primvar '{name}' {}", values[i])));
                    }
                }
                if vertex > 0 {
                    if is_zero_length(&self.points[i - 1], p) {
                        return Err(at(format!(
                            "zero-length segment between vertices {} and {vertex}",
                            vertex - 1
                        )));
                    }
                    if let Some(rest) = &self.rest_points
                        && is_zero_length(&rest[i - 1], &rest[i])
                    {
                        return Err(at(format!(
                            "zero-length rest segment between vertices {} and {vertex}",
                            vertex - 1
                        )));
                    }
                }
            }
        }
        Ok(())
    }

    /// The checks of [`Groom::validate`] that do not look at values: units, counts, array
    /// lengths and groups. After it passes, [`Groom::strand_ranges`] indexes every array safely.
    pub fn validate_structure(&self) -> Result<()> {
        if !(self.units_per_meter.is_finite() && self.units_per_meter > 0.0) {
            return Err(GroomError::invalid(
                None,
                None,
                format!(
                    "units_per_meter must be finite and positive, got {}",
                    self.units_per_meter
                ),
            ));
        }
        let total = self
            .curve_vertex_counts
            .iter()
            .try_fold(0_usize, |s, &n| s.checked_add(n));
        check_total(total, self.points.len(), |t| {
            format!(
                "curve_vertex_counts of {} strands sum to {t} but there are {} points",
                self.curve_vertex_counts.len(),
                self.points.len()
            )
        })?;
        let n = self.points.len();
        let check_len = |what: &str, len: usize| {
            if len == n {
                Ok(())
            } else {
                Err(GroomError::invalid(
                    None,
                    None,
                    format!("{what} has {len} values but there are {n} points (one per vertex)"),
                ))
            }
        };
        if let Some(w) = &self.widths {
            check_len("widths", w.len())?;
        }
        for (name, values) in &self.primvars {
            check_len(&format!("primvar '{name}'"), values.len())?;
        }
        if let Some(r) = &self.rest_points {
            check_len("rest_points", r.len())?;
        }
        if let Some(p) = &self.pinned {
            check_len("pinned", p.len())?;
        }
        if !self.groups.is_empty() {
            let grouped = self
                .groups
                .iter()
                .try_fold(0_usize, |s, g| s.checked_add(g.curves));
            check_total(grouped, self.curve_vertex_counts.len(), |t| {
                format!(
                    "the {} groups hold {t} curves but there are {} strands",
                    self.groups.len(),
                    self.curve_vertex_counts.len()
                )
            })?;
        }
        Ok(())
    }

    /// The strands that are degenerate: fewer than 3 points, a zero-length segment (coincident
    /// points), or a polyline length below `min_strand_length` (in the groom's units; 0 disables
    /// the length test). Non-finite strands are not reported here ([`Groom::validate`] rejects
    /// them). Assumes the counts agree with the data.
    pub fn degenerate_strands(&self, min_strand_length: f64) -> Vec<DegenerateStrand> {
        let mut found = Vec::new();
        for (strand, range) in self.strand_ranges().into_iter().enumerate() {
            let pts = &self.points[range];
            let reason = if pts.len() < MIN_STRAND_POINTS {
                Some(Degeneracy::TooFewPoints { points: pts.len() })
            } else if let Some(v) = (1..pts.len()).find(|&v| is_zero_length(&pts[v - 1], &pts[v])) {
                Some(Degeneracy::ZeroLengthSegment { vertex: v })
            } else {
                let length = crate::polyline_length(pts);
                (length < min_strand_length).then_some(Degeneracy::TooShort { length })
            };
            if let Some(reason) = reason {
                found.push(DegenerateStrand { strand, reason });
            }
        }
        found
    }

    /// Remove the given strands (0-based indices, any order, duplicates ignored) with all their
    /// per-vertex data; groups shrink accordingly (a group may become empty and is kept, so that
    /// a rewrite keeps the file's structure). Assumes the counts agree with the data.
    pub fn remove_strands(&mut self, strands: &[usize]) {
        let mut drop = vec![false; self.strand_count()];
        for &s in strands {
            if let Some(d) = drop.get_mut(s) {
                *d = true;
            }
        }
        let ranges = self.strand_ranges();
        let mut keep_vertex = vec![true; self.points.len()];
        for (s, r) in ranges.iter().enumerate() {
            if drop[s] {
                keep_vertex[r.clone()].iter_mut().for_each(|k| *k = false);
            }
        }
        fn retain<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut it = keep.iter();
            v.retain(|_| *it.next().unwrap_or(&true));
        }
        retain(&mut self.points, &keep_vertex);
        if let Some(w) = &mut self.widths {
            retain(w, &keep_vertex);
        }
        for values in self.primvars.values_mut() {
            retain(values, &keep_vertex);
        }
        if let Some(r) = &mut self.rest_points {
            retain(r, &keep_vertex);
        }
        if let Some(p) = &mut self.pinned {
            retain(p, &keep_vertex);
        }
        let mut first = 0;
        for g in &mut self.groups {
            let end = (first + g.curves).min(drop.len());
            let dropped = drop[first.min(end)..end].iter().filter(|&&d| d).count();
            first += g.curves;
            g.curves -= dropped;
        }
        retain(
            &mut self.curve_vertex_counts,
            &drop.iter().map(|d| !d).collect::<Vec<_>>(),
        );
    }
}

/// Check an animation's frames against its groom: one finite position per point in every frame.
pub fn check_frames(groom: &Groom, frames: &[Vec<[f64; 3]>]) -> Result<()> {
    for (f, frame) in frames.iter().enumerate() {
        if frame.len() != groom.points.len() {
            return Err(GroomError::invalid(
                None,
                None,
                format!(
                    "frame {f} has {} positions, the groom {} points",
                    frame.len(),
                    groom.points.len()
                ),
            ));
        }
        if let Some(v) = frame.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(GroomError::invalid(
                None,
                None,
                format!("frame {f}: vertex {v} is not finite"),
            ));
        }
    }
    Ok(())
}
