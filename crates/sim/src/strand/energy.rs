//! The total energy `E_int(q) − f·q`, its gradient, and the force residual measured on it.
//!
//! A time stepper adds its inertia term `½ (q − q̂)ᵀ M (q − q̂) / h²` (with
//! [`StrandSystem::masses`]) on top of these, it does not copy them.

use super::StrandSystem;
use crate::band::Band;
use crate::model::RodModel;

/// The outcome of a residual check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResidualCheck {
    /// Largest relative residual over the free DOFs.
    pub worst: f64,
    /// Every free DOF below the tolerance.
    pub within_tolerance: bool,
    /// Every free DOF below the tolerance or its rounding floor.
    pub within_floor: bool,
}

impl<M: RodModel> StrandSystem<'_, M> {
    /// The external energy `−f·q` and the magnitude `Σ |f_i q_i|` its rounding scales with.
    fn external_energy(&self, q: &[f64]) -> (f64, f64) {
        let mut e = 0.0;
        let mut magnitude = 0.0;
        for (qi, fi) in q.iter().zip(&self.force) {
            e -= fi * qi;
            magnitude += (fi * qi).abs();
        }
        (e, magnitude)
    }

    /// Total energy `E_int − f·q`, J.
    pub fn energy(&self, frames: &M::Frames, q: &[f64]) -> f64 {
        self.model.energy(&self.rest, frames, q) + self.external_energy(q).0
    }

    /// Total energy, with its gradient `∇E_int − f` written into `grad`.
    pub fn gradient(&self, frames: &M::Frames, q: &[f64], grad: &mut [f64]) -> f64 {
        grad.iter_mut().for_each(|g| *g = 0.0);
        let e = self.model.gradient(&self.rest, frames, q, grad);
        for (g, f) in grad.iter_mut().zip(&self.force) {
            *g -= f;
        }
        e + self.external_energy(q).0
    }

    /// The rounding level of the total energy at `q`: below it, energies cannot rank points.
    pub fn energy_noise(&self, frames: &M::Frames, q: &[f64]) -> f64 {
        let internal = self.model.energy(&self.rest, frames, q).abs();
        64.0 * f64::EPSILON * (internal + self.external_energy(q).1)
    }

    /// Inf-norm of the net force `net` over the free DOFs, relative to their scales.
    pub fn residual_norm(&self, net: &[f64]) -> f64 {
        self.free
            .iter()
            .map(|&d| net[d].abs() / self.scale[d])
            .fold(0.0, f64::max)
    }

    /// The relative residual of the net force `net`, and whether every free DOF is within
    /// `tolerance` or within its rounding floor `16 ε (|f_i| + extra_i + Σ_j |H_ij| |q_j|)`
    /// (`hess` the exact Hessian at `q`; `extra` other forces summed into `net`, e.g. contact
    /// forces): below that floor no f64 iteration can go.
    pub fn residual_check(
        &self,
        net: &[f64],
        hess: &Band,
        q: &[f64],
        tolerance: f64,
        extra: Option<&[f64]>,
    ) -> ResidualCheck {
        let bw = hess.bandwidth();
        let n = q.len();
        let mut check = ResidualCheck {
            worst: 0.0,
            within_tolerance: true,
            within_floor: true,
        };
        for &d in &self.free {
            let r = net[d].abs() / self.scale[d];
            check.worst = check.worst.max(r);
            if r > tolerance {
                check.within_tolerance = false;
                let lo = d.saturating_sub(bw);
                let hi = (d + bw).min(n - 1);
                let mut row = self.force[d].abs();
                if let Some(extra) = extra {
                    row += extra[d];
                }
                for (j, qj) in q.iter().enumerate().take(hi + 1).skip(lo) {
                    row += hess.get(d, j).abs() * qj.abs();
                }
                if net[d].abs() > 16.0 * f64::EPSILON * row {
                    check.within_floor = false;
                }
            }
        }
        check
    }

    /// Largest vertex displacement of the DOF step `d`, m.
    pub fn max_displacement(&self, d: &[f64]) -> f64 {
        (0..self.n_vertices)
            .map(|i| {
                let k = self.model.vertex_dof(i);
                (d[k] * d[k] + d[k + 1] * d[k + 1] + d[k + 2] * d[k + 2]).sqrt()
            })
            .fold(0.0, f64::max)
    }
}
