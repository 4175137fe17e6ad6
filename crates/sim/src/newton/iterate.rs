//! The Newton loop of one strand.

use std::ops::Deref;
use std::sync::Arc;

use preload_settle::{SettleStatus, StrandReport};

use super::fallback::StepBounds;
use super::stability::{Escape, Stability};
use super::{NewtonSettings, NewtonSettle};
use crate::band::Band;
use crate::linsolve::{LdltWorkspace, ReducedPattern};
use crate::model::RodModel;
use crate::strand::{Iterate, StrandSystem};

/// Consecutive iterations at the rounding floor after which the forces count as converged even
/// if the Newton step still moves (a real residual would have been removed by the first of
/// them; what is left is rounding noise pushed through a nearly singular Hessian).
const FLOOR_STREAK: u32 = 3;

/// A modified (not exact positive definite) Newton step longer than this many times the step
/// cap is not followed at all (Levenberg–Marquardt instead).
const ABSURD_STEP: f64 = 10.0;

/// Step reductions allowed to a step that is not the exact Newton step at a positive definite
/// Hessian before the next fallback is tried.
const TRUSTED_REDUCTIONS: u32 = 4;

/// One strand's problem as the Newton loop sees it: the shared strand problem, the settings
/// and the sparsity pattern of its free DOFs.
pub(crate) struct Strand<'a, M: RodModel> {
    pub sys: StrandSystem<'a, M>,
    pub settings: &'a NewtonSettings,
    pub pattern: Arc<ReducedPattern>,
}

// Everything but the settings and the pattern is the shared problem's.
impl<'a, M: RodModel> Deref for Strand<'a, M> {
    type Target = StrandSystem<'a, M>;
    fn deref(&self) -> &StrandSystem<'a, M> {
        &self.sys
    }
}

impl<M: RodModel> NewtonSettle<M> {
    /// The Newton loop from the iterate `it` (its frames kept: a time step carries the model's
    /// frames from step to step); returns the last iterate and the report.
    pub(crate) fn iterate_from(
        &self,
        st: &Strand<'_, M>,
        mut it: Iterate<M::Frames>,
    ) -> (Iterate<M::Frames>, StrandReport) {
        let model = st.model;
        let set = st.settings;
        let pattern = &*st.pattern;
        let free = pattern.free_dofs();
        let n_dofs = it.q.len();
        let mut report = StrandReport::default();
        let mut ws = LdltWorkspace::new(pattern);
        let mut exact_band = Band::zeros(n_dofs, model.bandwidth());
        let mut projected_band = Band::zeros(n_dofs, model.bandwidth());
        let mut iterations = 0u32;
        let mut floor_streak = 0u32;
        let mut pivot_floor = set.pivot_floor;
        let mut previous_residual = f64::INFINITY;
        let mut stalls = 0u32;
        let mut lm_sigma = set.initial_damping;
        let mut rhs = vec![0.0; free.len()];
        let mut step = vec![0.0; n_dofs];
        let status = loop {
            if !it.energy.is_finite() || !it.grad.iter().all(|g| g.is_finite()) {
                break SettleStatus::NonFinite;
            }
            exact_band.clear();
            st.hessian(&it.frames, &it.q, false, &mut exact_band);
            if !exact_band.raw().iter().all(|v| v.is_finite()) {
                break SettleStatus::NonFinite;
            }
            ws.load(pattern, &exact_band, 0.0);
            report.factorizations += 1;
            let exact = ws.factor(pattern, set.pivot_tolerance);
            let exact_pd = matches!(exact, Ok(i) if i.is_positive_definite());
            let check = st.residual_check(&it.grad, &exact_band, &it.q, set.tolerance, None);
            report.residual = check.worst;

            // The Newton step: exact when the exact Hessian is positive definite, else from
            // its modified factorisation (negative pivots flipped, singular ones floored).
            // A singular direction is usually a symmetry with rounding-noise forces (keep it
            // stiff); if the residual stalls, it is a real but very soft mode: soften it.
            let only_singular = matches!(exact, Ok(i) if i.negative == 0 && i.near_zero > 0);
            if only_singular && check.worst > 0.5 * previous_residual {
                stalls += 1;
                if stalls >= 2 {
                    pivot_floor = (pivot_floor * 1e-3).max(1e-16);
                }
            } else {
                stalls = 0;
            }
            previous_residual = check.worst;
            if exact.is_ok() && !exact_pd {
                ws.modify_pivots(pattern, set.pivot_tolerance, pivot_floor);
            }
            let have_step = exact.is_ok()
                && set.exact_hessian_first
                && self.solve_step(pattern, &mut ws, &it.grad, &mut rhs, &mut step);
            let max_move = if have_step {
                st.max_displacement(&step)
            } else {
                f64::INFINITY
            };

            // Stationary: forces below tolerance, or at their rounding floor with a Newton step
            // that no longer moves anything.
            floor_streak = if check.within_floor && !check.within_tolerance {
                floor_streak + 1
            } else {
                0
            };
            let stationary = check.within_tolerance
                || (check.within_floor
                    && (max_move <= set.step_tolerance * st.length
                        || floor_streak >= FLOOR_STREAK));
            if stationary {
                match self.stability(pattern, &mut ws, &exact_band, exact, &mut report) {
                    Stability::Stable => break SettleStatus::Converged,
                    Stability::Indefinite {
                        direction,
                        eigenvector,
                    } => {
                        if report.saddle_escapes >= set.max_saddle_escapes
                            || iterations >= set.max_iterations
                        {
                            break SettleStatus::Unstable;
                        }
                        let escaped = match self.escape_direction(
                            st,
                            &mut ws,
                            &exact_band,
                            direction,
                            eigenvector,
                            &mut report,
                        ) {
                            Ok(v) => self.escape_along(st, &exact_band, &mut it, &v, &mut report),
                            Err(outcome) => outcome,
                        };
                        match escaped {
                            Escape::Moved => {
                                report.saddle_escapes += 1;
                                iterations += 1;
                                continue;
                            }
                            Escape::Failed => break SettleStatus::Unstable,
                        }
                    }
                }
            }
            if iterations >= set.max_iterations {
                break SettleStatus::IterationCap;
            }

            // Line search along that step. When the exact Hessian is not positive definite the
            // modified step is trusted only if it is not absurdly long and needs few step
            // reductions (a nearly singular direction, e.g. the free azimuth of a mass-spring
            // bend, would send it far); otherwise Levenberg–Marquardt on the exact Hessian, then
            // the projected one.
            let cap = set.max_step * st.length;
            // Where energies cannot rank two points, a step is judged by its forces, each
            // against what convergence asks of it here (see `StrandSystem::bounded_residual`).
            let bounds = StepBounds::new(&exact_band, set.tolerance);
            let cautious = set.cautious_modified_steps && !exact_pd;
            // A modified step moving a vertex by many strand lengths comes from a nearly
            // singular direction, not from the physics: do not follow it, even scaled down.
            let absurd = !exact_pd && max_move > ABSURD_STEP * cap;
            let mut moved = have_step
                && !absurd
                && (!cautious || max_move <= ABSURD_STEP * cap)
                && self.search_along(
                    st,
                    &mut it,
                    &mut step,
                    max_move,
                    if cautious {
                        TRUSTED_REDUCTIONS
                    } else {
                        set.max_line_search_steps
                    },
                    &bounds,
                    &mut report,
                );
            if !moved && set.exact_hessian_first && exact.is_ok() && !exact_pd {
                moved = self.levenberg_marquardt(
                    st,
                    &mut ws,
                    &exact_band,
                    &mut it,
                    &mut lm_sigma,
                    &mut rhs,
                    &mut step,
                    &bounds,
                    &mut report,
                );
            }
            if !moved {
                projected_band.clear();
                st.hessian(&it.frames, &it.q, true, &mut projected_band);
                if !self.factor_regularized(pattern, &mut ws, &projected_band, &mut report) {
                    break SettleStatus::FactorizationFailed;
                }
                if !self.solve_step(pattern, &mut ws, &it.grad, &mut rhs, &mut step) {
                    break SettleStatus::NonFinite;
                }
                let max_move = st.max_displacement(&step);
                moved = self.search_along(
                    st,
                    &mut it,
                    &mut step,
                    max_move,
                    set.max_line_search_steps,
                    &bounds,
                    &mut report,
                );
            }
            if !moved {
                break SettleStatus::LineSearchStalled;
            }
            iterations += 1;
        };
        report.status = status;
        report.solver_iterations = iterations;
        report.residual = st.residual_norm(&it.grad);
        (it, report)
    }
}
