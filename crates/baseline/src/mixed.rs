//! Mixed derivatives of the rod models, `∂(∇_q E)/∂X` and `∂m/∂X`, and the settle's Jacobian
//! `dS/dX = -H⁻¹ (∂²E/∂q∂X - ∂f/∂X)` built from them.
//!
//! - DER: analytic, from the model ([`Der::rest_position_jacobian`],
//!   [`Der::vertex_mass_jacobian`]), including the running rotation of the rest Bishop frames.
//! - Mass-spring: central finite differences of the model's analytic gradient and masses with
//!   respect to the rest positions (the model re-prepared at `X ± h e_k`). Its rest data are
//!   smooth in `X` (rest lengths and directions) except for the torsion springs' lever rules
//!   (a C¹ fade-in at the lever floor, the larger of two levers), which a difference quotient
//!   follows without a second implementation of those rules; where the two levers cross, the
//!   derivative has a kink and the quotient is what the adjoint and the inverse statics get.

use nalgebra::DMatrix;
use preload_sim::{Band, ClampSi, Der, MassSpring, ModelError, RodModel};

use crate::cholesky::factor_free;

/// A rod model with the mixed derivatives the adjoint needs.
pub trait MixedDerivatives: RodModel {
    /// `(∂(∇_q E)/∂X, ∂m/∂X)` at the DOF vector `q` with `frames`, for the rest `rest` prepared
    /// from `rest_positions` (SI) with `clamp` and `radii`: a `dofs × 3n` and an `n × 3n` matrix,
    /// column `3k + c` for coordinate `c` of rest vertex `k`. `fd_step` is the relative step of
    /// models that difference (times the mean rest segment length); analytic models ignore it.
    #[allow(clippy::too_many_arguments)]
    fn mixed_derivatives(
        &self,
        rest_positions: &[[f64; 3]],
        clamp: &ClampSi,
        radii: Option<&[f64]>,
        rest: &Self::Rest,
        frames: &Self::Frames,
        q: &[f64],
        fd_step: f64,
    ) -> Result<(DMatrix<f64>, DMatrix<f64>), ModelError>;
}

impl MixedDerivatives for Der {
    fn mixed_derivatives(
        &self,
        _rest_positions: &[[f64; 3]],
        _clamp: &ClampSi,
        _radii: Option<&[f64]>,
        rest: &Self::Rest,
        frames: &Self::Frames,
        q: &[f64],
        _fd_step: f64,
    ) -> Result<(DMatrix<f64>, DMatrix<f64>), ModelError> {
        let m = self
            .rest_position_jacobian(rest, frames, q)
            .ok_or_else(|| ModelError {
                vertex: 0,
                message: "a hinge folds back onto itself".into(),
            })?;
        Ok((m, self.vertex_mass_jacobian(rest)))
    }
}

impl MixedDerivatives for MassSpring {
    fn mixed_derivatives(
        &self,
        rest_positions: &[[f64; 3]],
        clamp: &ClampSi,
        radii: Option<&[f64]>,
        _rest: &Self::Rest,
        _frames: &Self::Frames,
        q: &[f64],
        fd_step: f64,
    ) -> Result<(DMatrix<f64>, DMatrix<f64>), ModelError> {
        let n = rest_positions.len();
        let dofs = q.len();
        let total = preload_groom::polyline_length(rest_positions);
        let h = fd_step * total / (n - 1) as f64;
        let mut m = DMatrix::<f64>::zeros(dofs, 3 * n);
        let mut mass = DMatrix::<f64>::zeros(n, 3 * n);
        let mut xs = rest_positions.to_vec();
        let mut gp = vec![0.0; dofs];
        let mut gm = vec![0.0; dofs];
        // The root column stays zero: the root is held at the clamp and never varies.
        for k in 1..n {
            for c in 0..3 {
                let x0 = xs[k][c];
                xs[k][c] = x0 + h;
                let rp = self.prepare(&xs, clamp, radii)?;
                xs[k][c] = x0 - h;
                let rm = self.prepare(&xs, clamp, radii)?;
                xs[k][c] = x0;
                gp.iter_mut().for_each(|v| *v = 0.0);
                gm.iter_mut().for_each(|v| *v = 0.0);
                self.gradient(&rp, &(), q, &mut gp);
                self.gradient(&rm, &(), q, &mut gm);
                let col = 3 * k + c;
                for d in 0..dofs {
                    m[(d, col)] = (gp[d] - gm[d]) / (2.0 * h);
                }
                let (mp, mm) = (self.vertex_masses(&rp), self.vertex_masses(&rm));
                for i in 0..n {
                    mass[(i, col)] = (mp[i] - mm[i]) / (2.0 * h);
                }
            }
        }
        Ok((m, mass))
    }
}

/// The settle's Jacobian at an equilibrium, and what it cost.
#[derive(Debug, Clone)]
pub struct SettleJacobian {
    /// `dx/dX` over the free vertices (1..n): `3(n - 1) × 3(n - 1)`, dimensionless; row
    /// `3(i - 1) + c` is coordinate `c` of settled vertex `i`, column `3(k - 1) + d` coordinate
    /// `d` of rest vertex `k`.
    pub jacobian: DMatrix<f64>,
    /// The equilibrium DOF vector it was taken at (SI): the given positions with the internal
    /// DOFs re-balanced in the frames [`RodModel::initial_frames`] gives them.
    pub q: Vec<f64>,
    /// Numeric factorisations made.
    pub factorizations: u64,
    /// Right-hand sides solved.
    pub back_substitutions: u64,
}

/// Why a Jacobian could not be formed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JacobianError {
    /// Bad rest data.
    #[error("{0}")]
    Model(#[from] ModelError),
    /// The Hessian of the free DOFs is not positive definite at the state (not a stable
    /// equilibrium).
    #[error("the Hessian is not positive definite at the settled state")]
    Indefinite,
}

/// Bring the internal DOFs of `q` (all but the vertex coordinates) to equilibrium with the
/// positions held, in `frames`: a damped Newton iteration on the internal DOFs alone. A settle
/// reports internal DOFs against its own (time-transported) frames; the Jacobian is taken in the
/// frames rebuilt from positions, in which the same material frames have other angles.
pub(crate) fn balance_internal<M: RodModel>(
    model: &M,
    rest: &M::Rest,
    frames: &M::Frames,
    q: &mut [f64],
    torque_scale: f64,
    factorizations: &mut u64,
) {
    let n = model.vertex_count(rest);
    let mut is_position = vec![false; q.len()];
    for i in 0..n {
        let k = model.vertex_dof(i);
        is_position[k..k + 3].iter_mut().for_each(|p| *p = true);
    }
    let internal: Vec<usize> = (0..q.len()).filter(|&d| !is_position[d]).collect();
    if internal.is_empty() {
        return;
    }
    let mut grad = vec![0.0; q.len()];
    let mut band = Band::zeros(q.len(), model.bandwidth());
    for _ in 0..30 {
        grad.iter_mut().for_each(|v| *v = 0.0);
        let e = model.gradient(rest, frames, q, &mut grad);
        let worst = internal.iter().map(|&d| grad[d].abs()).fold(0.0, f64::max);
        if worst <= 1e-14 * torque_scale || worst.is_nan() {
            return;
        }
        band.clear();
        model.hessian(rest, frames, q, false, &mut band);
        *factorizations += 1;
        let chol = match factor_free(&band, &internal) {
            Some(c) => c,
            None => {
                band.clear();
                model.hessian(rest, frames, q, true, &mut band);
                *factorizations += 1;
                match factor_free(&band, &internal) {
                    Some(c) => c,
                    None => return,
                }
            }
        };
        let mut step: Vec<f64> = internal.iter().map(|&d| -grad[d]).collect();
        chol.solve_in_place(&mut step);
        let slope: f64 = internal.iter().zip(&step).map(|(&d, s)| grad[d] * s).sum();
        let mut alpha = 1.0;
        let mut trial = q.to_vec();
        let mut moved = false;
        for _ in 0..30 {
            for (&d, s) in internal.iter().zip(&step) {
                trial[d] = q[d] + alpha * s;
            }
            let et = model.energy(rest, frames, &trial);
            if et <= e + 1e-4 * alpha * slope || (et - e).abs() <= 1e-15 * e.abs() {
                moved = true;
                break;
            }
            alpha *= 0.5;
        }
        if !moved {
            return;
        }
        q.copy_from_slice(&trial);
    }
}

/// `dS/dX` of the settle at the equilibrium `positions` (SI, root at the origin) with internal
/// DOFs `internal` (as a settle reports them, or empty for the rest values), for rest positions
/// `rest_positions` (SI) under the acceleration `acceleration` (m/s²).
///
/// The equilibrium `∇_q E(q; X) = f(X)` (free DOFs, `f = m(X) a`) gives, by the implicit
/// function theorem, `H dq = -(∂²E/∂q∂X - a ∂m/∂X) dX` with `H` the exact Hessian of the free
/// DOFs; the Jacobian is the positions' rows of `dq/dX`, one banded back-substitution per rest
/// coordinate. Internal DOFs are first re-balanced in the frames rebuilt from positions (see
/// [`SettleJacobian::q`]).
#[allow(clippy::too_many_arguments)]
pub fn settle_jacobian<M: MixedDerivatives>(
    model: &M,
    rest_positions: &[[f64; 3]],
    clamp: &ClampSi,
    radii: Option<&[f64]>,
    positions: &[[f64; 3]],
    internal: &[f64],
    acceleration: [f64; 3],
    fd_step: f64,
) -> Result<SettleJacobian, JacobianError> {
    let rest = model.prepare(rest_positions, clamp, radii)?;
    let n = model.vertex_count(&rest);
    let mut q = model.rest_dofs(&rest);
    for (i, p) in positions.iter().enumerate().take(n) {
        let k = model.vertex_dof(i);
        q[k..k + 3].copy_from_slice(p);
    }
    let mut is_position = vec![false; q.len()];
    for i in 0..n {
        let k = model.vertex_dof(i);
        is_position[k..k + 3].iter_mut().for_each(|p| *p = true);
    }
    if !internal.is_empty() {
        for (d, v) in (0..q.len()).filter(|&d| !is_position[d]).zip(internal) {
            q[d] = *v;
        }
    }
    let frames = model.initial_frames(&rest, &q);
    let masses = model.vertex_masses(&rest);
    let g = acceleration;
    let g_norm = preload_math::vec3::norm(g);
    let length = preload_groom::polyline_length(rest_positions);
    let weight = masses.iter().sum::<f64>()
        * if g_norm > 0.0 {
            g_norm
        } else {
            preload_sim::newton::STANDARD_GRAVITY
        };
    let mut factorizations = 0;
    balance_internal(
        model,
        &rest,
        &frames,
        &mut q,
        weight * length,
        &mut factorizations,
    );

    let clamped = model.clamped_dofs(&rest);
    let free: Vec<usize> = (0..q.len()).filter(|d| !clamped.contains(d)).collect();
    let mut band = Band::zeros(q.len(), model.bandwidth());
    model.hessian(&rest, &frames, &q, false, &mut band);
    factorizations += 1;
    let chol = factor_free(&band, &free).ok_or(JacobianError::Indefinite)?;
    let (mut mixed, mass_jacobian) =
        model.mixed_derivatives(rest_positions, clamp, radii, &rest, &frames, &q, fd_step)?;
    // The load's part: f_i = m_i(X) a.
    for i in 0..n {
        let k = model.vertex_dof(i);
        for c in 0..3 {
            for col in 0..3 * n {
                mixed[(k + c, col)] -= g[c] * mass_jacobian[(i, col)];
            }
        }
    }
    let mut free_index = vec![usize::MAX; q.len()];
    for (r, &d) in free.iter().enumerate() {
        free_index[d] = r;
    }
    let m = 3 * (n - 1);
    let mut jacobian = DMatrix::<f64>::zeros(m, m);
    let mut rhs = vec![0.0; free.len()];
    for k in 1..n {
        for c in 0..3 {
            let col = 3 * k + c;
            for (r, &d) in free.iter().enumerate() {
                rhs[r] = -mixed[(d, col)];
            }
            chol.solve_in_place(&mut rhs);
            for i in 1..n {
                let base = model.vertex_dof(i);
                for e in 0..3 {
                    jacobian[(3 * (i - 1) + e, col - 3)] = rhs[free_index[base + e]];
                }
            }
        }
    }
    Ok(SettleJacobian {
        jacobian,
        q,
        factorizations,
        back_substitutions: m as u64,
    })
}
