//! A short description of a groom: counts, sizes, what data it carries (`preload info`).

use std::fmt;

use crate::model::{Groom, UpAxis};

/// Minimum, median and maximum of a set of values (all 0 for an empty set). The median of an
/// even count is the mean of the two middle values.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Smallest value.
    pub min: f64,
    /// Median value.
    pub median: f64,
    /// Largest value.
    pub max: f64,
}

impl Stats {
    /// The statistics of `values` (need not be sorted; NaNs sort last).
    pub fn of(mut values: Vec<f64>) -> Stats {
        if values.is_empty() {
            return Stats {
                min: 0.0,
                median: 0.0,
                max: 0.0,
            };
        }
        values.sort_by(f64::total_cmp);
        let n = values.len();
        let median = if n % 2 == 1 {
            values[n / 2]
        } else {
            0.5 * (values[n / 2 - 1] + values[n / 2])
        };
        Stats {
            min: values[0],
            median,
            max: values[n - 1],
        }
    }
}

/// What `preload info` shows about a groom. Serialises to JSON with the field names below.
/// Lengths are in the groom's units.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GroomSummary {
    /// Number of strands.
    pub strands: usize,
    /// Number of vertices.
    pub vertices: usize,
    /// Points per strand.
    pub points_per_strand: Stats,
    /// Strand polyline length.
    pub strand_length: Stats,
    /// Smallest coordinate of every axis over all points (0 for an empty groom).
    pub bbox_min: [f64; 3],
    /// Largest coordinate of every axis over all points (0 for an empty groom).
    pub bbox_max: [f64; 3],
    /// The up axis.
    pub up_axis: UpAxis,
    /// Length units per metre.
    pub units_per_meter: f64,
    /// Whether the groom has widths.
    pub has_widths: bool,
    /// Whether the groom has rest points.
    pub has_rest_points: bool,
    /// Whether the groom has pinned flags.
    pub has_pinned: bool,
    /// How many vertices are pinned (0 without pinned flags).
    pub pinned_vertices: usize,
    /// Names of the primvars, sorted.
    pub primvars: Vec<String>,
    /// Number of curve groups (0: one unnamed group).
    pub groups: usize,
}

impl Groom {
    /// Summarise the groom. Assumes the counts agree with the data ([`Groom::validate`]).
    pub fn summary(&self) -> GroomSummary {
        let ranges = self.strand_ranges();
        let (bbox_min, bbox_max) = if self.points.is_empty() {
            ([0.0; 3], [0.0; 3])
        } else {
            self.points.iter().fold(
                ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
                |(lo, hi), p| {
                    (
                        [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                        [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
                    )
                },
            )
        };
        GroomSummary {
            strands: self.strand_count(),
            vertices: self.vertex_count(),
            points_per_strand: Stats::of(ranges.iter().map(|r| r.len() as f64).collect()),
            strand_length: Stats::of(
                ranges
                    .iter()
                    .map(|r| {
                        // Scaled norms: the length of a strand at 1e300 is finite.
                        self.points[r.clone()]
                            .windows(2)
                            .map(|w| {
                                preload_math::vec3::norm_scaled(preload_math::vec3::sub(w[1], w[0]))
                            })
                            .sum()
                    })
                    .collect(),
            ),
            bbox_min,
            bbox_max,
            up_axis: self.up_axis,
            units_per_meter: self.units_per_meter,
            has_widths: self.widths.is_some(),
            has_rest_points: self.rest_points.is_some(),
            has_pinned: self.pinned.is_some(),
            pinned_vertices: self
                .pinned
                .as_ref()
                .map_or(0, |p| p.iter().filter(|&&b| b).count()),
            primvars: self.primvars.keys().cloned().collect(),
            groups: self.groups.len(),
        }
    }
}

/// `x` with 6 significant digits, like C's `%g`: fixed notation for magnitudes from 1e-4 to
/// below 1e6, scientific otherwise; trailing zeros dropped; `-0` printed as `0`.
pub fn sig6(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    // Round to 6 significant digits first, so that the exponent is that of the rounded value.
    let sci = format!("{x:.5e}");
    let (mantissa, exponent) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exponent: i32 = exponent.parse().unwrap_or(0);
    if (-4..6).contains(&exponent) {
        let decimals = (5 - exponent).max(0) as usize;
        trim_zeros(&format!("{x:.decimals$}"))
    } else {
        format!("{}e{exponent:+03}", trim_zeros(mantissa))
    }
}

fn trim_zeros(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

fn triple(p: &[f64; 3]) -> String {
    format!("({}, {}, {})", sig6(p[0]), sig6(p[1]), sig6(p[2]))
}

impl fmt::Display for GroomSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let yes_no = |b: bool| if b { "yes" } else { "no" };
        let stats = |s: &Stats| {
            format!(
                "min {}  median {}  max {}",
                sig6(s.min),
                sig6(s.median),
                sig6(s.max)
            )
        };
        let rows: Vec<(&str, String)> = vec![
            ("strands", self.strands.to_string()),
            ("vertices", self.vertices.to_string()),
            ("points per strand", stats(&self.points_per_strand)),
            ("strand length", stats(&self.strand_length)),
            ("bbox min", triple(&self.bbox_min)),
            ("bbox max", triple(&self.bbox_max)),
            ("up axis", format!("{:?}", self.up_axis)),
            ("units per meter", sig6(self.units_per_meter)),
            ("widths", yes_no(self.has_widths).to_string()),
            ("rest points", yes_no(self.has_rest_points).to_string()),
            (
                "pinned",
                if self.has_pinned {
                    format!("yes ({} vertices)", self.pinned_vertices)
                } else {
                    "no".to_string()
                },
            ),
            (
                "primvars",
                if self.primvars.is_empty() {
                    "none".to_string()
                } else {
                    self.primvars.join(", ")
                },
            ),
            (
                "groups",
                if self.groups == 0 {
                    "none".to_string()
                } else {
                    self.groups.to_string()
                },
            ),
        ];
        let width = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
        for (key, value) in rows {
            writeln!(f, "{key:<width$}  {value}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::sig6;

    #[test]
    fn six_significant_digits() {
        assert_eq!(sig6(0.0), "0");
        assert_eq!(sig6(-0.0), "0");
        assert_eq!(sig6(-1e-12), "-1e-12");
        assert_eq!(sig6(1.0), "1");
        assert_eq!(sig6(100.0), "100");
        assert_eq!(sig6(0.079831433765), "0.0798314");
        assert_eq!(sig6(7.492531097505159e-06), "7.49253e-06");
        assert_eq!(sig6(123456.7), "123457");
        assert_eq!(sig6(999999.7), "1e+06");
        assert_eq!(sig6(-2.5), "-2.5");
        assert_eq!(sig6(0.0001), "0.0001");
        assert_eq!(sig6(1234567.0), "1.23457e+06");
    }
}
