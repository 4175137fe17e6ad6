//! The Figure 1 triptych (the groom; settled from the preloaded rest shape; settled from the
//! groom as rest), the per-vertex residual every figure and study measures, and the collider
//! scene as drawable shapes.

use crate::backend::SimContext;
use crate::error::PipelineError;
use preload_groom::Groom;
use preload_optimizer::{PreloadResult, PreloadSettings, Progress};
use preload_render::{ColliderShape, Panel};
use preload_settle::{Pins, Settled};

/// Per-vertex distance of `groom.points` to `reference.points`, over each strand's reference
/// length (the residual `verify` judges, per vertex instead of per strand).
pub fn residuals(groom: &Groom, reference: &Groom) -> Result<Vec<f64>, PipelineError> {
    if groom.curve_vertex_counts != reference.curve_vertex_counts {
        return Err(PipelineError::ReferenceMismatch);
    }
    let mut out = vec![0.0; groom.vertex_count()];
    for (s, range) in reference.strand_ranges().into_iter().enumerate() {
        let length = reference.strand_length(s);
        for i in range {
            let d: f64 = (0..3)
                .map(|k| (groom.points[i][k] - reference.points[i][k]).powi(2))
                .sum::<f64>()
                .sqrt();
            out[i] = d / length;
        }
    }
    Ok(out)
}

/// The largest of `values` (0 when empty): the figure's "max residual".
pub fn max_residual(values: &[f64]) -> f64 {
    values.iter().copied().fold(0.0, f64::max)
}

/// Format a number for summaries and captions: fixed for moderate values, scientific otherwise.
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if !v.is_finite() {
        format!("{v}")
    } else if (1e-3..1e6).contains(&v.abs()) {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.3e}")
    }
}

/// The colliders of a scene as the renderer draws them (groom units, offset included: the
/// surface the hair rests on).
pub fn collider_shapes(scene: &preload_qp::Scene) -> Vec<ColliderShape> {
    use preload_qp::ColliderShapeData as Data;
    scene
        .colliders
        .iter()
        .map(|c| match c.shape_data() {
            Data::Sphere { center, radius } => ColliderShape::Sphere {
                center,
                radius: radius + c.offset(),
            },
            Data::Capsule { a, b, radius } => ColliderShape::Capsule {
                a,
                b,
                radius: radius + c.offset(),
            },
            Data::Plane { point, normal } => ColliderShape::Plane { point, normal },
            Data::Mesh {
                vertices,
                triangles,
            } => ColliderShape::Mesh {
                vertices,
                triangles,
            },
        })
        .collect()
}

/// The three grooms of the Figure 1 triptych and what their captions say.
#[derive(Debug, Clone)]
pub struct Triptych {
    /// The groom (the goal shape).
    pub goal: Groom,
    /// The preload of the goal.
    pub preload: PreloadResult,
    /// Settled under full gravity from the preloaded rest shape, with its pins.
    pub with_preload: Groom,
    /// Settled under full gravity from the groom as rest shape, without pins.
    pub without_preload: Groom,
    /// Per-vertex residual of `with_preload` against the goal (see [`residuals`]).
    pub residuals_with: Vec<f64>,
    /// Per-vertex residual of `without_preload` against the goal.
    pub residuals_without: Vec<f64>,
    /// Strands of the settle without preload that did not converge.
    pub unconverged_without: usize,
}

impl SimContext {
    /// Preload `goal` and settle both rest shapes (preloaded, and the groom itself) under full
    /// gravity: the triptych's content.
    pub fn triptych(
        &self,
        goal: &Groom,
        settings: &PreloadSettings,
        map: Option<&str>,
        progress: &(dyn Fn(&Progress) + Sync),
    ) -> Result<Triptych, PipelineError> {
        let preload = self.preload(goal, settings, map, progress)?;
        let preloaded = preload.to_groom(goal);
        let with = self.backend.settle(
            &self.physical_view(&preloaded),
            &self.load,
            &Pins::from_groom_flags(&preloaded),
            None,
        )?;
        let mut plain = self.physical_view(goal);
        plain.rest_points = None;
        plain.pinned = None;
        let without =
            self.backend
                .settle(&plain, &self.load, &Pins::none(goal.strand_count()), None)?;
        let mut with_preload = goal.clone();
        with_preload.points = with.positions();
        with_preload.pinned = preloaded.pinned.clone();
        let mut without_preload = goal.clone();
        without_preload.points = without.positions();
        Ok(Triptych {
            residuals_with: residuals(&with_preload, goal)?,
            residuals_without: residuals(&without_preload, goal)?,
            unconverged_without: unconverged(&without),
            goal: goal.clone(),
            preload,
            with_preload,
            without_preload,
        })
    }
}

fn unconverged(settled: &Settled) -> usize {
    settled
        .strands
        .iter()
        .filter(|s| !s.report.status.is_converged())
        .count()
}

impl Triptych {
    /// Largest residual with preload, over strand length.
    pub fn max_with(&self) -> f64 {
        max_residual(&self.residuals_with)
    }

    /// Largest residual without preload, over strand length.
    pub fn max_without(&self) -> f64 {
        max_residual(&self.residuals_without)
    }

    /// The three panels, titled after the groom's `name`, with `credit` as an extra caption
    /// line under each.
    pub fn panels(&self, name: &str, credit: Option<&str>) -> Vec<Panel<'_>> {
        let totals = &self.preload.report.totals;
        let panels = vec![
            Panel::new(format!("{name}: groom"), &self.goal).with_caption("the goal shape"),
            Panel::new("settled, preloaded rest", &self.with_preload)
                .with_caption(format!("max residual {} L", fmt_num(self.max_with())))
                .with_caption(format!(
                    "{} fail-safe/map pins, {} settles",
                    totals.failsafe_pins + totals.map_held,
                    totals.settle_calls
                )),
            Panel::new("settled, groom as rest", &self.without_preload)
                .with_caption(format!("max residual {} L", fmt_num(self.max_without())))
                .with_caption(format!(
                    "{} strands not converged",
                    self.unconverged_without
                )),
        ];
        match credit {
            Some(credit) => panels.into_iter().map(|p| p.with_caption(credit)).collect(),
            None => panels,
        }
    }
}
