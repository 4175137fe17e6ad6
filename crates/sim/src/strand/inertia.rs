//! The inertia term of one implicit time step, added on top of the strand problem's energy.
//!
//! Backward Euler with Rayleigh damping `C = α M + β K` solves, per step of length `h`,
//! `M (q − q_n − h v_n) / h² + C (q − q_n) / h + ∇E(q) = 0`, the stationarity condition of the
//! incremental potential
//!
//! `Φ(q) = E(q) + ½ Σ_d w_d (q_d − y_d)² + ½ (q − q_n)ᵀ S (q − q_n)`
//!
//! with `w_d = m (1 + α h) / h²` on each coordinate of a vertex of mass `m`,
//! `y = q_n + h v_n / (1 + α h)` (the mass term and the mass-proportional damping fold into one
//! diagonal), and `S = (β / h) K_n`, `K_n` the per-element projected (positive semi-definite)
//! stiffness at the step's start. [`Inertia`] holds `w`, `y` and `S`; the strand problem adds
//! it to [`super::StrandSystem::energy`], [`super::StrandSystem::gradient`] and
//! [`super::StrandSystem::hessian`] when set, so every line search and every convergence test
//! of a backend works on `Φ` unchanged.

use crate::band::Band;

/// The inertia (and damping) term of one backward-Euler step (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct Inertia {
    /// Diagonal weight of every DOF, `m (1 + α h) / h²` on vertex coordinates (kg/s²), 0 on
    /// internal DOFs (they carry no inertia: DER twists are solved quasi-statically).
    pub weight: Vec<f64>,
    /// Target of every DOF, `q_n + h v_n / (1 + α h)`, SI (m on coordinates).
    pub target: Vec<f64>,
    /// Stiffness-proportional damping: `(β / h) K_n` and the step's start `q_n` (None when
    /// `β = 0`).
    pub stiffness: Option<(Band, Vec<f64>)>,
}

impl Inertia {
    /// The term's value at `q`, J.
    pub fn energy(&self, q: &[f64]) -> f64 {
        let mut e = 0.0;
        for ((w, y), qi) in self.weight.iter().zip(&self.target).zip(q) {
            let d = qi - y;
            e += 0.5 * w * d * d;
        }
        if let Some((s, start)) = &self.stiffness {
            let d: Vec<f64> = q.iter().zip(start).map(|(a, b)| a - b).collect();
            e += 0.5 * s.quadratic_form(&d).0;
        }
        e
    }

    /// Add the term's gradient at `q` into `grad`.
    pub fn add_gradient(&self, q: &[f64], grad: &mut [f64]) {
        for (((g, w), y), qi) in grad.iter_mut().zip(&self.weight).zip(&self.target).zip(q) {
            *g += w * (qi - y);
        }
        if let Some((s, start)) = &self.stiffness {
            let d: Vec<f64> = q.iter().zip(start).map(|(a, b)| a - b).collect();
            let mut sd = vec![0.0; d.len()];
            s.mul_vec(&d, &mut sd);
            grad.iter_mut().zip(&sd).for_each(|(g, v)| *g += v);
        }
    }

    /// Add the term's Hessian (constant) into `hess`.
    pub fn add_hessian(&self, hess: &mut Band) {
        for (d, w) in self.weight.iter().enumerate() {
            if *w != 0.0 {
                hess.add(d, d, *w);
            }
        }
        if let Some((s, _)) = &self.stiffness {
            let bw = s.bandwidth().min(hess.bandwidth());
            for j in 0..s.dim() {
                for i in j.saturating_sub(bw)..=j {
                    let v = s.get(i, j);
                    if v != 0.0 {
                        hess.add(i, j, v);
                    }
                }
            }
        }
    }
}
