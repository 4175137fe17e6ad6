//! The steps behind the exact Newton step: its line search, Levenberg–Marquardt on the exact
//! Hessian, and the regularised factorisation of the projected one.

use preload_settle::StrandReport;

use super::NewtonSettle;
use super::iterate::Strand;
use crate::band::Band;
use crate::linsolve::{FactorError, LdltWorkspace, ReducedPattern};
use crate::model::RodModel;
use crate::strand::{Iterate, StrandSystem};

/// What convergence asks of each free DOF's net force at the iterate a step starts from
/// ([`StrandSystem::residual_bounds`]), computed the first time a trial point needs it: only a
/// step whose energy change is below the energy's rounding is judged by its forces, and most
/// iterations take none (the bounds cost about 6 % of a time step when computed at every
/// iteration).
pub(super) struct StepBounds<'a> {
    hess: &'a Band,
    tolerance: f64,
    values: std::cell::OnceCell<Vec<f64>>,
}

impl<'a> StepBounds<'a> {
    /// The bounds of the exact Hessian `hess` at the start of the step, to `tolerance`.
    pub(super) fn new(hess: &'a Band, tolerance: f64) -> StepBounds<'a> {
        StepBounds {
            hess,
            tolerance,
            values: std::cell::OnceCell::new(),
        }
    }

    /// The bounds at `q`, the iterate the step starts from (the same `q` at every call: trial
    /// points are judged before the iterate moves).
    fn at<M: RodModel>(&self, st: &StrandSystem<'_, M>, q: &[f64]) -> &[f64] {
        self.values
            .get_or_init(|| st.residual_bounds(self.hess, q, self.tolerance))
    }
}

impl<M: RodModel> NewtonSettle<M> {
    /// Levenberg–Marquardt steps on the exact Hessian in `band` (not positive definite):
    /// solve `(H + σ D) p = -g` with the Marquardt scaling `D = diag |H|` (a positive definite
    /// shift, grown 10× until it is), and accept `p` (along the arc-length curve) when the
    /// energy decrease is at least 1e-4 of the quadratic model's; `σ` shrinks 3× after a step
    /// the model predicted well (ratio > 0.75), grows 2× after a poor one (< 0.25) and 4× after
    /// a rejected one. A negative curvature direction is taken at the rate `1 / (σ D - |λ|)`,
    /// so `σ` settles just above it and the step leaves a saddle quickly. Returns whether a step
    /// was taken (within `max_regularizations` tries).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn levenberg_marquardt(
        &self,
        st: &Strand<'_, M>,
        ws: &mut LdltWorkspace,
        band: &Band,
        it: &mut Iterate<M::Frames>,
        sigma: &mut f64,
        rhs: &mut [f64],
        step: &mut [f64],
        bounds: &StepBounds<'_>,
        report: &mut StrandReport,
    ) -> bool {
        let set = &self.settings;
        let pattern = &*st.pattern;
        let n = it.q.len();
        let noise = st.energy_noise_with(&it.frames, &it.q, &it.grad);
        let mut hp = vec![0.0; n];
        let mut trial = vec![0.0; n];
        let mut trial_grad = vec![0.0; n];
        for _ in 0..set.max_regularizations {
            ws.load_damped(pattern, band, *sigma);
            report.factorizations += 1;
            report.regularizations += 1;
            let pd = matches!(ws.factor(pattern, set.pivot_tolerance), Ok(i) if i.is_positive_definite());
            if !pd || !self.solve_step(pattern, ws, &it.grad, rhs, step) {
                *sigma = (*sigma * 10.0).clamp(1e-12, 1e12);
                continue;
            }
            band.mul_vec(step, &mut hp);
            let gp: f64 = step.iter().zip(&it.grad).map(|(a, b)| a * b).sum();
            let php: f64 = step.iter().zip(&hp).map(|(a, b)| a * b).sum();
            let predicted = -(gp + 0.5 * php);
            let (frames, e) = st.trial(it, step, 1.0, &mut trial);
            let actual = it.energy - e;
            let accept = if !e.is_finite() {
                false
            } else if predicted <= noise && actual.abs() <= noise {
                // Below the energy's rounding: accept if the forces do not grow.
                let _ = st.gradient(&frames, &trial, &mut trial_grad);
                st.forces_do_not_grow(&trial_grad, &it.grad, bounds.at(st, &it.q))
            } else {
                actual >= 1e-4 * predicted
            };
            if accept {
                let ratio = actual / predicted.max(f64::MIN_POSITIVE);
                if ratio > 0.75 {
                    *sigma = (*sigma / 3.0).max(1e-12);
                } else if ratio < 0.25 {
                    *sigma = (*sigma * 2.0).min(1e12);
                }
                st.accept(it, &mut trial, &mut trial_grad, frames);
                return true;
            }
            report.line_search_steps += 1;
            *sigma = (*sigma * 4.0).min(1e12);
        }
        false
    }

    /// Solve for the Newton step `-A⁻¹ g` on the free DOFs with the factorisation in `ws` and
    /// scatter it into `step`; false if it is not finite.
    pub(super) fn solve_step(
        &self,
        pattern: &ReducedPattern,
        ws: &mut LdltWorkspace,
        grad: &[f64],
        rhs: &mut [f64],
        step: &mut [f64],
    ) -> bool {
        let free = pattern.free_dofs();
        for (r, &d) in rhs.iter_mut().zip(free) {
            *r = -grad[d];
        }
        if !ws.solve_in_place(pattern, rhs) {
            return false;
        }
        step.iter_mut().for_each(|v| *v = 0.0);
        for (&d, v) in free.iter().zip(rhs.iter()) {
            step[d] = *v;
        }
        step.iter().all(|v| v.is_finite())
    }

    /// Cap `step` (largest vertex motion `max_move`) at `max_step` strand lengths and line
    /// search along it; false if it is no descent direction or the search fails.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn search_along(
        &self,
        st: &Strand<'_, M>,
        it: &mut Iterate<M::Frames>,
        step: &mut [f64],
        max_move: f64,
        max_reductions: u32,
        bounds: &StepBounds<'_>,
        report: &mut StrandReport,
    ) -> bool {
        let cap = self.settings.max_step * st.length;
        if max_move > cap {
            let f = cap / max_move;
            step.iter_mut().for_each(|v| *v *= f);
        }
        let slope: f64 = step.iter().zip(&it.grad).map(|(a, b)| a * b).sum();
        // A positive definite system's step is a descent direction unless the gradient
        // vanished in rounding.
        slope < 0.0 && self.line_search(st, it, step, slope, max_reductions, bounds, report)
    }

    /// Factor the projected Hessian in `band`, shifting the diagonal until every pivot is
    /// positive. Returns false when even the largest shift fails.
    pub(super) fn factor_regularized(
        &self,
        pattern: &ReducedPattern,
        ws: &mut LdltWorkspace,
        band: &Band,
        report: &mut StrandReport,
    ) -> bool {
        let set = &self.settings;
        let mut shift = 0.0;
        let mut attempt = 0;
        loop {
            ws.load(pattern, band, shift);
            report.factorizations += 1;
            match ws.factor(pattern, set.pivot_tolerance) {
                Ok(i) if i.is_positive_definite() => return true,
                Err(FactorError::NonFinite) => return false,
                _ => {}
            }
            if attempt >= set.max_regularizations {
                return false;
            }
            attempt += 1;
            report.regularizations += 1;
            shift = if shift == 0.0 {
                let max_diag = ws.max_abs_diagonal(pattern);
                let base = if max_diag > 0.0 { max_diag } else { 1.0 };
                set.initial_regularization * base
            } else {
                shift * 100.0
            };
        }
    }

    /// Backtracking (Armijo) line search along `step`; updates `it` and returns true on success.
    /// A step the energy cannot rank is taken if the forces do not grow
    /// ([`crate::strand::StrandSystem::forces_do_not_grow`], with `bounds` from
    /// [`crate::strand::StrandSystem::residual_bounds`] at `it`).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn line_search(
        &self,
        st: &Strand<'_, M>,
        it: &mut Iterate<M::Frames>,
        step: &[f64],
        slope: f64,
        max_reductions: u32,
        bounds: &StepBounds<'_>,
        report: &mut StrandReport,
    ) -> bool {
        let set = &self.settings;
        let noise = st.energy_noise_with(&it.frames, &it.q, &it.grad);
        let mut alpha = 1.0;
        let mut trial = vec![0.0; it.q.len()];
        let mut trial_grad = vec![0.0; it.q.len()];
        for _ in 0..=max_reductions {
            let (frames, e) = st.trial(it, step, alpha, &mut trial);
            let accepted = if !e.is_finite() {
                false
            } else if e <= it.energy + set.armijo * alpha * slope {
                true
            } else if (alpha * slope).abs() <= noise && e - it.energy <= noise {
                // The energy cannot resolve this step: accept it if the forces do not grow.
                let _ = st.gradient(&frames, &trial, &mut trial_grad);
                st.forces_do_not_grow(&trial_grad, &it.grad, bounds.at(st, &it.q))
            } else {
                false
            };
            if accepted {
                st.accept(it, &mut trial, &mut trial_grad, frames);
                return true;
            }
            alpha *= set.backtrack;
            report.line_search_steps += 1;
        }
        false
    }
}
