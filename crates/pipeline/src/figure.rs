//! The Figure 1 triptych (the groom; settled from the preloaded rest shape; settled from the
//! groom as rest), the per-vertex residual every figure and study measures, and the collider
//! scene as drawable shapes.

use crate::backend::SimContext;
use crate::error::PipelineError;
use preload_groom::Groom;
use preload_optimizer::PreloadResult;
use preload_render::{ColliderShape, Panel};
use preload_settle::{Pins, Settled};

/// Per-vertex distance of `groom.points` to `reference.points`, over each strand's reference
/// length: the residual `verify` judges, per vertex instead of per strand (one function,
/// [`preload_optimizer::strand_residuals`], computes both).
pub fn residuals(groom: &Groom, reference: &Groom) -> Result<Vec<f64>, PipelineError> {
    if groom.curve_vertex_counts != reference.curve_vertex_counts {
        return Err(PipelineError::ReferenceMismatch);
    }
    Ok(reference
        .strand_ranges()
        .into_iter()
        .flat_map(|range| {
            preload_optimizer::strand_residuals(
                &reference.points[range.clone()],
                &groom.points[range],
            )
        })
        .collect())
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
    scene
        .colliders
        .iter()
        .map(|c| c.shape_data().grown(c.offset()))
        .collect()
}

/// A groom settled under full gravity, and how far each vertex ended from the goal.
#[derive(Debug, Clone)]
pub struct SettledView {
    /// The goal with the settled positions as `points` (and the pins the settle held).
    pub groom: Groom,
    /// Per-vertex residual against the goal, over strand length (see [`residuals`]).
    pub residuals: Vec<f64>,
}

impl SettledView {
    /// `goal` with the positions of `settled` and the `pinned` flags, measured against `goal`.
    fn new(
        goal: &Groom,
        settled: &Settled,
        pinned: Option<Vec<bool>>,
    ) -> Result<SettledView, PipelineError> {
        let mut groom = goal.clone();
        groom.points = settled.positions();
        groom.pinned = pinned;
        let residuals = residuals(&groom, goal)?;
        Ok(SettledView { groom, residuals })
    }

    /// The largest residual, over strand length.
    pub fn max_residual(&self) -> f64 {
        max_residual(&self.residuals)
    }
}

/// The three grooms of the Figure 1 triptych and what their captions say.
#[derive(Debug, Clone)]
pub struct Triptych {
    /// The groom (the goal shape).
    pub goal: Groom,
    /// The preload of the goal (see [`SimContext::preload`]).
    pub preload: PreloadResult,
    /// Settled from the preloaded rest shape, with its pins.
    pub with_preload: SettledView,
    /// Settled from the groom as rest shape, without pins.
    pub without_preload: SettledView,
    /// Strands of the settle without preload that did not converge.
    pub unconverged_without: usize,
}

impl SimContext {
    /// Settle both rest shapes of the triptych under full gravity: the one `preload` found for
    /// `goal` (with its pins), and the groom itself.
    pub fn triptych(
        &self,
        goal: &Groom,
        preload: PreloadResult,
    ) -> Result<Triptych, PipelineError> {
        let preloaded = preload.to_groom(goal);
        let pins = Pins::from_groom_flags(&preloaded);
        let with = self
            .backend
            .settle(&self.physical_view(&preloaded), &self.load, &pins, None)?;
        let mut plain = self.physical_view(goal);
        plain.rest_points = None;
        plain.pinned = None;
        let pins = Pins::none(goal.strand_count());
        let without = self.backend.settle(&plain, &self.load, &pins, None)?;
        Ok(Triptych {
            with_preload: SettledView::new(goal, &with, preloaded.pinned)?,
            without_preload: SettledView::new(goal, &without, goal.pinned.clone())?,
            unconverged_without: unconverged(&without),
            goal: goal.clone(),
            preload,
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
    /// The three panels, titled after the groom's `name`, with `credit` as an extra caption
    /// line under each.
    pub fn panels(&self, name: &str, credit: Option<&str>) -> Vec<Panel<'_>> {
        let totals = &self.preload.report.totals;
        let caption =
            |view: &SettledView| format!("max residual {} L", fmt_num(view.max_residual()));
        let mut with_preload = Panel::new("settled, preloaded rest", &self.with_preload.groom)
            .with_caption(caption(&self.with_preload))
            .with_caption(format!(
                "{} fail-safe pins, {} settles",
                totals.failsafe_pins, totals.settle_calls
            ));
        if totals.map_held > 0 {
            // The map's vertices are released here: the sag shown is the artist's.
            with_preload =
                with_preload.with_caption(format!("map: {} vertices released", totals.map_held));
        }
        let panels = vec![
            Panel::new(format!("{name}: groom"), &self.goal).with_caption("the goal shape"),
            with_preload,
            Panel::new("settled, groom as rest", &self.without_preload.groom)
                .with_caption(caption(&self.without_preload))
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
