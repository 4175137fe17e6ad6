//! One strand of a goal groom in the units the rod models work in (SI, root at the origin), the
//! same conversion the Newton settle makes (`preload_sim::newton`).

use preload_groom::Groom;
use preload_settle::{Clamp, Load};
use preload_sim::{ClampSi, Material};

use crate::BaselineError;

/// A goal strand in SI units with its root at the origin.
#[derive(Debug, Clone)]
pub(crate) struct GoalStrand {
    /// Strand index in the groom.
    pub strand: usize,
    /// Goal positions, groom units.
    pub goal: Vec<[f64; 3]>,
    /// Goal positions, m, relative to the root.
    pub goal_si: Vec<[f64; 3]>,
    /// Per-vertex radii, m (from the groom's widths), if any.
    pub radii_si: Option<Vec<f64>>,
    /// Per-vertex radii in groom units (what a `StrandProblem` takes).
    pub radii: Option<Vec<f64>>,
    /// The clamp in groom units (the goal's root and first segment direction).
    pub clamp: Clamp,
    /// The clamp in SI (root at the origin).
    pub clamp_si: ClampSi,
    /// Length units per metre.
    pub units_per_meter: f64,
    /// Polyline length of the goal, groom units.
    pub length: f64,
    /// Effective gravity of the load, m/s².
    pub acceleration: [f64; 3],
}

impl GoalStrand {
    /// Groom-unit positions of SI positions relative to the root.
    pub fn to_groom_units(&self, si: &[[f64; 3]]) -> Vec<[f64; 3]> {
        let r = self.clamp.root;
        let u = self.units_per_meter;
        si.iter()
            .map(|p| [p[0] * u + r[0], p[1] * u + r[1], p[2] * u + r[2]])
            .collect()
    }

    /// SI positions relative to the root of groom-unit positions.
    pub fn to_si(&self, points: &[[f64; 3]]) -> Vec<[f64; 3]> {
        let r = self.clamp.root;
        let u = self.units_per_meter;
        points
            .iter()
            .map(|p| [(p[0] - r[0]) / u, (p[1] - r[1]) / u, (p[2] - r[2]) / u])
            .collect()
    }
}

/// Check the material, the goal and the load, and split the goal into strands.
pub(crate) fn goal_strands(
    goal: &Groom,
    load: &Load,
    material: &Material,
) -> Result<Vec<GoalStrand>, BaselineError> {
    material
        .validate()
        .map_err(|e| BaselineError::InvalidSettings(e.to_string()))?;
    goal.validate()?;
    if !(load.gravity.iter().all(|g| g.is_finite()) && load.factor.is_finite()) {
        return Err(BaselineError::InvalidLoad(format!(
            "gravity {:?} and factor {} must be finite",
            load.gravity, load.factor
        )));
    }
    let upm = goal.units_per_meter;
    let acceleration = load.acceleration();
    let mut out = Vec::with_capacity(goal.strand_count());
    for (s, range) in goal.strand_ranges().into_iter().enumerate() {
        let points = goal.points[range.clone()].to_vec();
        let clamp = Clamp::of_polyline(&points).ok_or_else(|| BaselineError::InvalidInput {
            strand: s,
            vertex: Some(0),
            message: "first segment has zero length".into(),
        })?;
        let radii: Option<Vec<f64>> = goal
            .widths
            .as_ref()
            .map(|w| w[range.clone()].iter().map(|d| 0.5 * d).collect());
        if let Some(r) = &radii
            && let Some(v) = r.iter().position(|x| x.is_nan() || *x <= 0.0)
        {
            return Err(BaselineError::InvalidInput {
                strand: s,
                vertex: Some(v),
                message: "width must be positive".into(),
            });
        }
        let root = points[0];
        let goal_si = points
            .iter()
            .map(|p| {
                [
                    (p[0] - root[0]) / upm,
                    (p[1] - root[1]) / upm,
                    (p[2] - root[2]) / upm,
                ]
            })
            .collect();
        let length = preload_groom::polyline_length(&points);
        out.push(GoalStrand {
            strand: s,
            goal: points,
            goal_si,
            radii_si: radii.as_ref().map(|r| r.iter().map(|v| v / upm).collect()),
            radii,
            clamp,
            clamp_si: ClampSi {
                root: [0.0; 3],
                tangent: clamp.tangent,
            },
            units_per_meter: upm,
            length,
            acceleration,
        });
    }
    Ok(out)
}

/// Largest vertex distance between two polylines.
pub(crate) fn max_distance(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| preload_math::vec3::distance(*p, *q))
        .fold(0.0, |m: f64, d| {
            if d.is_nan() || m.is_nan() {
                f64::NAN
            } else {
                m.max(d)
            }
        })
}
