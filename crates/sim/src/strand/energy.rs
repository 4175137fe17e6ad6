//! The total energy `E_int(q) − f·q`, its gradient, and the force residual measured on it.
//!
//! A time step's inertia term `½ (q − q̂)ᵀ M (q − q̂) / h²` ([`super::Inertia`], set in
//! [`StrandSystem::inertia`]) is added by these functions; a time stepper does not copy them.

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

    /// The inertia term's value at `q` (0 without one), J.
    fn inertia_energy(&self, q: &[f64]) -> f64 {
        self.inertia.as_ref().map_or(0.0, |i| i.energy(q))
    }

    /// Total energy `E_int − f·q` (plus the [`super::Inertia`] term when set), J.
    pub fn energy(&self, frames: &M::Frames, q: &[f64]) -> f64 {
        self.model.energy(&self.rest, frames, q)
            + self.external_energy(q).0
            + self.inertia_energy(q)
    }

    /// Total energy, with its gradient `∇E_int − f` (plus the inertia term's) written into
    /// `grad`.
    pub fn gradient(&self, frames: &M::Frames, q: &[f64], grad: &mut [f64]) -> f64 {
        grad.iter_mut().for_each(|g| *g = 0.0);
        let e = self.model.gradient(&self.rest, frames, q, grad);
        for (g, f) in grad.iter_mut().zip(&self.force) {
            *g -= f;
        }
        if let Some(inertia) = &self.inertia {
            inertia.add_gradient(q, grad);
        }
        e + self.external_energy(q).0 + self.inertia_energy(q)
    }

    /// The Hessian of the total energy at `q` added into `hess`: the model's (per-element
    /// projected with `project`, see [`RodModel::hessian`]) plus the inertia term's when set.
    pub fn hessian(&self, frames: &M::Frames, q: &[f64], project: bool, hess: &mut Band) {
        self.model.hessian(&self.rest, frames, q, project, hess);
        if let Some(inertia) = &self.inertia {
            inertia.add_hessian(hess);
        }
    }

    /// The rounding level of the total energy at `q`: below it, energies cannot rank points.
    /// Evaluates the gradient; [`StrandSystem::energy_noise_with`] takes the one at hand.
    pub fn energy_noise(&self, frames: &M::Frames, q: &[f64]) -> f64 {
        let mut grad = vec![0.0; q.len()];
        let _ = self.gradient(frames, q, &mut grad);
        self.energy_noise_with(frames, q, &grad)
    }

    /// The rounding level of the total energy at `q`, given its gradient `grad` (`∇E_int − f`
    /// at `q`, every DOF): `64 ε (|E_int| + Σ_i |f_i q_i| + Σ_e |∂E_int/∂e_e · e_e|)`.
    ///
    /// The first two terms are the rounding of the sums themselves. The last is the rounding
    /// of the edge lengths the internal energy is computed from: a length `|e|` carries a
    /// relative error of a few ε, and the energy's sensitivity to it is the edge's axial
    /// force `∂E_int/∂e · t`, so each edge adds `|∂E_int/∂e · e|`. That term is what dominates
    /// a taut strand (a span clamped at the root and pinned at its rest length away, which
    /// can only sag by stretching): its tension is many times its weight while its energy is
    /// tiny, and energy differences of ~1e3 times `ε |E|` are pure rounding there (measured:
    /// the exact Newton step that cut the residual 20-fold was rejected 30 times over).
    ///
    /// `∂E_int/∂e` comes from the vertex gradients: the internal energy is translation
    /// invariant and the root is clamped, so it is a function of the edge vectors, and the
    /// derivative along edge `e = x_{j+1} − x_j` is `Σ_{i > j} ∂E_int/∂x_i` (the internal
    /// force carried across that edge, pin reactions included).
    pub fn energy_noise_with(&self, frames: &M::Frames, q: &[f64], grad: &[f64]) -> f64 {
        let model = self.model;
        let internal = model.energy(&self.rest, frames, q).abs() + self.inertia_energy(q).abs();
        // The carried forces are the internal energy's: take the inertia term's gradient out.
        let inertia_grad = self.inertia.as_ref().map(|i| {
            let mut g = vec![0.0; q.len()];
            i.add_gradient(q, &mut g);
            g
        });
        let mut carried = [0.0; 3];
        let mut lengths = 0.0;
        for i in (1..self.n_vertices).rev() {
            let (a, b) = (model.vertex_dof(i - 1), model.vertex_dof(i));
            let mut axial = 0.0;
            for c in 0..3 {
                let inertial = inertia_grad.as_ref().map_or(0.0, |g| g[b + c]);
                carried[c] += grad[b + c] + self.force[b + c] - inertial;
                axial += carried[c] * (q[b + c] - q[a + c]);
            }
            lengths += axial.abs();
        }
        64.0 * f64::EPSILON * (internal + self.external_energy(q).1 + lengths)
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
                // One force above its floor settles `within_floor`; the other rows' sums
                // would not change it (they cost a band row each: most of the check).
                if !check.within_floor {
                    continue;
                }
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

    /// What convergence asks of each free DOF's net force, N (N m for internal DOFs): the
    /// larger of `tolerance` times its scale and its rounding floor
    /// `16 ε (|f_i| + Σ_j |H_ij| |q_j|)` (`hess` the exact Hessian at `q`); zero on held DOFs.
    /// [`StrandSystem::bounded_residual`] measures a net force against it: at most 1 is what
    /// [`ResidualCheck::within_floor`] means.
    pub fn residual_bounds(&self, hess: &Band, q: &[f64], tolerance: f64) -> Vec<f64> {
        let bw = hess.bandwidth();
        let n = q.len();
        let mut bounds = vec![0.0; n];
        for &d in &self.free {
            let lo = d.saturating_sub(bw);
            let hi = (d + bw).min(n - 1);
            let mut row = self.force[d].abs();
            for (j, qj) in q.iter().enumerate().take(hi + 1).skip(lo) {
                row += hess.get(d, j).abs() * qj.abs();
            }
            bounds[d] = (tolerance * self.scale[d]).max(16.0 * f64::EPSILON * row);
        }
        bounds
    }

    /// The largest ratio of a free DOF's net force `net` to its bound in `bounds` (from
    /// [`StrandSystem::residual_bounds`]).
    ///
    /// Why not [`StrandSystem::residual_norm`] where energies cannot rank two points: on a
    /// taut span the axial forces sit at their rounding floor, far above the tolerance and
    /// jittering by an ulp from step to step, while the transverse forces are still a few
    /// times the tolerance above theirs; the plain inf-norm is the axial jitter, so a Newton
    /// step that removes the transverse forces looks like no progress and is cut to nothing
    /// (measured: 200 iterations, 4,230 step reductions at a residual of 2.9e-8, the
    /// transverse forces held at 3e-9 of the weight).
    pub fn bounded_residual(&self, net: &[f64], bounds: &[f64]) -> f64 {
        self.free
            .iter()
            .map(|&d| net[d].abs() / bounds[d])
            .fold(0.0, f64::max)
    }

    /// Whether the free DOF with the largest relative net force (the one
    /// [`StrandSystem::residual_norm`] reports) is within its bound in `bounds`: where that
    /// force is above the tolerance, it is then at its rounding floor, and that norm measures
    /// rounding, not progress.
    pub fn worst_at_floor(&self, net: &[f64], bounds: &[f64]) -> bool {
        let mut worst: Option<(usize, f64)> = None;
        for &d in &self.free {
            let r = net[d].abs() / self.scale[d];
            if worst.is_none_or(|(_, w)| r > w) {
                worst = Some((d, r));
            }
        }
        worst.is_some_and(|(d, _)| net[d].abs() <= bounds[d])
    }

    /// The test of a step that energies cannot rank: the net force `trial` there is no larger
    /// than `current` here. Measured with [`StrandSystem::residual_norm`], except on a span
    /// held at both ends (pins after a free vertex, no [`StrandSystem::held_prefix`]) whose
    /// largest force is at its rounding floor ([`StrandSystem::worst_at_floor`]): there the
    /// forces are measured each against its tolerance or floor
    /// ([`StrandSystem::bounded_residual`]).
    ///
    /// Why only there: the bounded measure is the better one wherever the largest force is
    /// rounding, but on strands with a free tip it changes which near-converged steps are
    /// taken (the quick comparison table's settle counts moved by up to 1.3 %, results
    /// unchanged), and those are left as they were; a taut span cannot do without it.
    pub fn forces_do_not_grow(&self, trial: &[f64], current: &[f64], bounds: &[f64]) -> bool {
        if self.held_prefix.is_none() && self.worst_at_floor(current, bounds) {
            self.bounded_residual(trial, bounds) <= self.bounded_residual(current, bounds)
        } else {
            self.residual_norm(trial) <= self.residual_norm(current)
        }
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
