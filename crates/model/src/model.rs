//! The groom data model.

use std::collections::BTreeMap;
use std::ops::Range;

/// The axis that points up in the groom's coordinates (USD `upAxis`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum UpAxis {
    /// +Y is up (USD default; all bundled real grooms).
    #[default]
    Y,
    /// +Z is up.
    Z,
}

impl UpAxis {
    /// The unit up vector.
    pub fn vector(self) -> [f64; 3] {
        match self {
            UpAxis::Y => [0.0, 1.0, 0.0],
            UpAxis::Z => [0.0, 0.0, 1.0],
        }
    }
}

/// A named run of consecutive curves, e.g. one USD `BasisCurves` prim of a multi-prim file, so
/// that a rewrite keeps the file's structure. A groom without groups is one unnamed group.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CurveGroup {
    /// The group's name (USD: the prim path, e.g. `/Groom/Hair`).
    pub name: String,
    /// How many consecutive curves belong to the group.
    pub curves: usize,
}

/// A hair groom: linear curves, root first.
///
/// All per-vertex arrays have one entry per point (`points.len()` entries).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Groom {
    /// Number of vertices of each curve (strand), in order.
    pub curve_vertex_counts: Vec<usize>,
    /// All vertex positions, curve after curve, in the groom's units.
    pub points: Vec<[f64; 3]>,
    /// Optional per-vertex widths (diameters), in the groom's units.
    pub widths: Option<Vec<f64>>,
    /// Named per-vertex float primvars (e.g. artist maps), without the `primvars:` prefix.
    pub primvars: BTreeMap<String, Vec<f64>>,
    /// Optional rest positions (the preload result), per vertex.
    pub rest_points: Option<Vec<[f64; 3]>>,
    /// Optional per-vertex pinned flags (fail-safe output, or Dirichlet pins for a settle).
    pub pinned: Option<Vec<bool>>,
    /// Which axis is up (gravity defaults to -up).
    pub up_axis: UpAxis,
    /// Length units per metre (1 for metres, 100 for centimetres).
    pub units_per_meter: f64,
    /// Curve groups (e.g. USD prims) in file order; empty means one unnamed group.
    pub groups: Vec<CurveGroup>,
}

impl Groom {
    /// A groom of the given curves with no optional data, Y up, metres.
    pub fn from_curves(curve_vertex_counts: Vec<usize>, points: Vec<[f64; 3]>) -> Self {
        Groom {
            curve_vertex_counts,
            points,
            widths: None,
            primvars: BTreeMap::new(),
            rest_points: None,
            pinned: None,
            up_axis: UpAxis::Y,
            units_per_meter: 1.0,
            groups: Vec::new(),
        }
    }

    /// Number of strands (curves).
    pub fn strand_count(&self) -> usize {
        self.curve_vertex_counts.len()
    }

    /// Number of vertices in all strands.
    pub fn vertex_count(&self) -> usize {
        self.points.len()
    }

    /// The index range into the per-vertex arrays of every strand, in order.
    ///
    /// Assumes the counts agree with the data (see [`Groom::validate`]).
    pub fn strand_ranges(&self) -> Vec<Range<usize>> {
        let mut start = 0;
        self.curve_vertex_counts
            .iter()
            .map(|&n| {
                let r = start..start + n;
                start += n;
                r
            })
            .collect()
    }

    /// The strands `strands` (a range of strand indices, within the groom) as a groom of their
    /// own: every per-vertex array sliced to them, groups cut to the part inside the range,
    /// everything else kept. A farm shard preloads such a part.
    ///
    /// Assumes the counts agree with the data (see [`Groom::validate`]); panics if the range
    /// reaches past the last strand (check it against [`Groom::strand_count`] first).
    pub fn strand_subset(&self, strands: Range<usize>) -> Groom {
        let ranges = self.strand_ranges();
        let vertices = match (ranges.get(strands.start), strands.end.checked_sub(1)) {
            (Some(first), Some(last)) if strands.start < strands.end => {
                first.start..ranges[last].end
            }
            _ => 0..0,
        };
        let slice3 = |v: &Vec<[f64; 3]>| v[vertices.clone()].to_vec();
        let mut groups = Vec::new();
        let mut start = 0;
        for g in &self.groups {
            let (lo, hi) = (
                start.max(strands.start),
                (start + g.curves).min(strands.end),
            );
            if lo < hi {
                groups.push(CurveGroup {
                    name: g.name.clone(),
                    curves: hi - lo,
                });
            }
            start += g.curves;
        }
        Groom {
            curve_vertex_counts: self.curve_vertex_counts[strands].to_vec(),
            points: slice3(&self.points),
            widths: self.widths.as_ref().map(|w| w[vertices.clone()].to_vec()),
            primvars: self
                .primvars
                .iter()
                .map(|(k, v)| (k.clone(), v[vertices.clone()].to_vec()))
                .collect(),
            rest_points: self.rest_points.as_ref().map(slice3),
            pinned: self.pinned.as_ref().map(|p| p[vertices.clone()].to_vec()),
            up_axis: self.up_axis,
            units_per_meter: self.units_per_meter,
            groups,
        }
    }

    /// The index range of strand `strand` into the per-vertex arrays.
    pub fn strand_range(&self, strand: usize) -> Range<usize> {
        let start: usize = self.curve_vertex_counts[..strand].iter().sum();
        start..start + self.curve_vertex_counts[strand]
    }

    /// The points of strand `strand`.
    pub fn strand_points(&self, strand: usize) -> &[[f64; 3]] {
        &self.points[self.strand_range(strand)]
    }

    /// The rest positions of every vertex: `rest_points` when present, else `points`.
    pub fn rest_or_points(&self) -> &[[f64; 3]] {
        self.rest_points.as_deref().unwrap_or(&self.points)
    }

    /// Polyline length of strand `strand` (from `points`).
    pub fn strand_length(&self, strand: usize) -> f64 {
        polyline_length(self.strand_points(strand))
    }
}

/// Length of a polyline: the sum of its segment lengths.
pub fn polyline_length(points: &[[f64; 3]]) -> f64 {
    points
        .windows(2)
        .map(|w| preload_math::vec3::distance(w[1], w[0]))
        .sum()
}
