//! The start of a settle from positions alone: the model's internal DOFs relaxed first.
//!
//! A warm start that brings positions but no internal DOFs (the groom itself, as `verify` and
//! the optimizer's settles at full load start, or another start made of positions only) starts
//! those DOFs from their rest values. For DER that is the rest twist measured in the reference
//! frames of the *start* positions: on a curled strand whose rest shape differs from the start
//! (a preloaded rest under its groom) it is far from the twist the start's centreline wants, so
//! the first iterate carries large twist torques and, through the bend–twist coupling, position
//! forces of several strand weights on an indefinite Hessian. Newton would then spend a dozen
//! modified steps before its quadratic phase, although the equilibrium it finds lies within
//! 1e-5 strand lengths of the start. (DER itself treats the twist as quasi-static: for a given
//! centreline the material frame is the one in twist equilibrium.)
//!
//! So where such a start's internal DOFs are far out of balance ([`INTERNAL_OUT_OF_BALANCE`])
//! and its exact Hessian is indefinite, the internal DOFs are first settled with every position
//! held at the start: a small problem (one twist angle per edge) solved by the same Newton loop,
//! whose iterations and factorisations the settle's report counts. The full settle then starts
//! from the start positions with their own equilibrium twist. Elsewhere Newton's own steps do as
//! well, and a relaxation would only add iterations (relaxing every such start costs Ratboy
//! 25 % more Newton iterations).

use preload_settle::{SettleError, SettleStatus, StrandProblem, StrandReport};

use super::NewtonSettle;
use super::iterate::Strand;
use crate::band::Band;
use crate::linsolve::LdltWorkspace;
use crate::model::RodModel;
use crate::strand::{Iterate, StrandSystem};

/// The residual of an internal DOF (a torque over the strand's weight times its length) above
/// which a start of positions only has its internal DOFs relaxed first, when its Hessian is
/// also indefinite. Measured per settle against the settle without the relaxation, binned by
/// this residual (upright curly groom, Ratboy): from 0.1 up the relaxation saves several
/// times its own iterations (curly: 101,606 Newton iterations without it, 82,690 with it,
/// its own included); below, where the torques are a small part of the forces, it saves
/// nothing and only adds its own.
pub(crate) const INTERNAL_OUT_OF_BALANCE: f64 = 0.1;

impl<M: RodModel> NewtonSettle<M> {
    /// Whether some free internal DOF of the iterate `it` carries a residual above
    /// [`INTERNAL_OUT_OF_BALANCE`] (none for a model without internal DOFs, e.g. mass-spring).
    pub(crate) fn internal_out_of_balance(
        &self,
        st: &Strand<'_, M>,
        it: &Iterate<M::Frames>,
    ) -> bool {
        st.free
            .iter()
            .filter(|&&d| !st.is_position[d])
            .any(|&d| it.grad[d].abs() > INTERNAL_OUT_OF_BALANCE * st.scale[d])
    }

    /// Whether the exact Hessian at the iterate `it` factors with every pivot clearly positive.
    pub(crate) fn positive_definite_at(&self, st: &Strand<'_, M>, it: &Iterate<M::Frames>) -> bool {
        let mut band = Band::zeros(it.q.len(), self.model.bandwidth());
        st.hessian(&it.frames, &it.q, false, &mut band);
        if !band.raw().iter().all(|v| v.is_finite()) {
            return false;
        }
        let mut ws = LdltWorkspace::new(&st.pattern);
        ws.load(&st.pattern, &band, 0.0);
        matches!(ws.factor(&st.pattern, self.settings.pivot_tolerance), Ok(i) if i.is_positive_definite())
    }

    /// The DOFs of the iterate `start` with its free internal DOFs settled for its positions
    /// held (see the module documentation), and the report of that settle; `start`'s DOFs
    /// unchanged and an empty report when the model has no free internal DOF, or when the
    /// relaxation did not reach a finite state.
    pub(crate) fn relax_internal(
        &self,
        problem: &StrandProblem<'_>,
        start: &Iterate<M::Frames>,
    ) -> Result<(Vec<f64>, StrandReport), SettleError> {
        let q = &start.q;
        let mut held = StrandSystem::new(&self.model, problem, false)?;
        for (fixed, &position) in held.fixed.iter_mut().zip(&held.is_position) {
            *fixed |= position;
        }
        held.fixed_list = (0..q.len()).filter(|&d| held.fixed[d]).collect();
        held.free = (0..q.len()).filter(|&d| !held.fixed[d]).collect();
        if held.free.is_empty() {
            return Ok((q.clone(), StrandReport::default()));
        }
        let pattern = self
            .patterns
            .get(q.len(), self.model.bandwidth(), held.fixed_list.clone())
            .ok_or_else(|| SettleError::Unsupported("sparse symbolic analysis failed".into()))?;
        let strand = Strand {
            sys: held,
            settings: &self.settings,
            pattern,
        };
        let (relaxed, report) = self.iterate_from(&strand, start.clone());
        let usable =
            report.status != SettleStatus::NonFinite && relaxed.q.iter().all(|v| v.is_finite());
        Ok((if usable { relaxed.q } else { q.clone() }, report))
    }
}

/// `total` with the counts of the relaxation `first` added (the settle's report counts every
/// Newton iteration and factorisation it made, the relaxation's included).
pub(crate) fn add_counts(total: &mut StrandReport, first: &StrandReport) {
    total.solver_iterations += first.solver_iterations;
    total.factorizations += first.factorizations;
    total.line_search_steps += first.line_search_steps;
    total.regularizations += first.regularizations;
    total.saddle_escapes += first.saddle_escapes;
}
