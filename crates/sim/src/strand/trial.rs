//! Iterates and trial points: the arc-length preserving curve every line search follows.

use super::StrandSystem;
use crate::model::RodModel;

/// One iterate of a settle: DOFs, the model's frames there, the total energy and its gradient.
#[derive(Debug, Clone)]
pub struct Iterate<F> {
    /// DOF vector, SI.
    pub q: Vec<f64>,
    /// The model's frames at `q`.
    pub frames: F,
    /// Total energy at `q`, J.
    pub energy: f64,
    /// Gradient of the total energy at `q`.
    pub grad: Vec<f64>,
}

impl<M: RodModel> StrandSystem<'_, M> {
    /// The iterate at `q`, with the model's initial frames there.
    pub fn iterate_at(&self, q: Vec<f64>) -> Iterate<M::Frames> {
        let frames = self.model.initial_frames(&self.rest, &q);
        let mut grad = vec![0.0; q.len()];
        let energy = self.gradient(&frames, &q, &mut grad);
        Iterate {
            q,
            frames,
            energy,
            grad,
        }
    }

    /// The trial point at `alpha` along `d` from `it` (see [`StrandSystem::trial_point`]) in
    /// `out`, with its transported frames and total energy.
    pub fn trial(
        &self,
        it: &Iterate<M::Frames>,
        d: &[f64],
        alpha: f64,
        out: &mut [f64],
    ) -> (M::Frames, f64) {
        self.trial_point(&it.q, d, alpha, out);
        let frames = self
            .model
            .transport_frames(&self.rest, &it.frames, &it.q, out);
        let e = self.energy(&frames, out);
        (frames, e)
    }

    /// Move `it` to the accepted trial point `trial` (frames `frames`): its gradient is
    /// evaluated into `trial_grad`, and the buffers are swapped with the iterate's.
    pub fn accept(
        &self,
        it: &mut Iterate<M::Frames>,
        trial: &mut Vec<f64>,
        trial_grad: &mut Vec<f64>,
        frames: M::Frames,
    ) {
        let e = self.gradient(&frames, trial, trial_grad);
        std::mem::swap(&mut it.q, trial);
        std::mem::swap(&mut it.grad, trial_grad);
        it.frames = frames;
        it.energy = e;
    }

    /// The trial point `q + α d`, along an arc-length preserving curve when
    /// [`StrandSystem::arc_length`] is set: each edge vector `e + α Δe` is rescaled to the
    /// length `|e| + α ê·Δe` (its first-order length change), and the vertices are rebuilt
    /// from the end of the held prefix. The curve has the same tangent `d` at `α = 0` (so the
    /// Armijo slope `gᵀd` holds) but does not stretch the edges to second order in the
    /// rotation, which a straight line does: with stiff stretching, that stretch energy would
    /// cut every large rotation step down to a sliver.
    ///
    /// Why from the end of the held prefix and not the root (decided once for every backend):
    /// rebuilding the held edges from the root would add rounding to held vertices, which must
    /// stay bitwise on their pins.
    pub fn trial_point(&self, q: &[f64], d: &[f64], alpha: f64, out: &mut [f64]) {
        for ((t, qi), di) in out.iter_mut().zip(q).zip(d) {
            *t = qi + alpha * di;
        }
        let Some(start) = self.held_prefix.filter(|_| self.arc_length) else {
            return;
        };
        let model = self.model;
        let mut prev_new = {
            let k = model.vertex_dof(start);
            [out[k], out[k + 1], out[k + 2]]
        };
        for i in start..self.n_vertices - 1 {
            let (ka, kb) = (model.vertex_dof(i), model.vertex_dof(i + 1));
            let e = [q[kb] - q[ka], q[kb + 1] - q[ka + 1], q[kb + 2] - q[ka + 2]];
            let de = [d[kb] - d[ka], d[kb + 1] - d[ka + 1], d[kb + 2] - d[ka + 2]];
            let len = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
            let moved = [
                e[0] + alpha * de[0],
                e[1] + alpha * de[1],
                e[2] + alpha * de[2],
            ];
            let moved_len =
                (moved[0] * moved[0] + moved[1] * moved[1] + moved[2] * moved[2]).sqrt();
            let target = if len > 0.0 {
                let rate = (e[0] * de[0] + e[1] * de[1] + e[2] * de[2]) / len;
                (len + alpha * rate).clamp(0.5 * len, 2.0 * len)
            } else {
                moved_len
            };
            let f = if moved_len > 0.0 {
                target / moved_len
            } else {
                1.0
            };
            for c in 0..3 {
                prev_new[c] += f * moved[c];
            }
            out[kb..kb + 3].copy_from_slice(&prev_new);
        }
    }
}
