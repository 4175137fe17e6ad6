//! The Newton settle: static equilibrium of one strand of any [`RodModel`] under a body force.
//!
//! # Problem
//!
//! Minimise the total energy `E(q) = E_int(q) − Σ_i m_i a·x_i` over the DOF vector `q` (vertex
//! positions and the model's internal DOFs) with the model's clamped DOFs and the pinned vertices
//! held (Dirichlet DOFs, eliminated from the linear systems). Work is in SI units with the origin
//! on the clamp root (positions `(x − root) / units_per_meter`), which keeps the rounding error
//! of the coordinates relative to the strand, not to the groom's origin; the rest shape is placed
//! with its root on the clamp root (the internal energy is translation invariant).
//!
//! # Iteration
//!
//! Each iteration assembles the exact Hessian of the free DOFs and factors it with faer's sparse
//! LDLᵀ (the symbolic analysis is cached per sparsity pattern, see [`NewtonSettle`]); the
//! signs of the pivots are its inertia (Sylvester).
//!
//! * Positive definite: the exact Newton step (quadratic convergence near a stable
//!   equilibrium), capped at [`NewtonSettings::max_step`] strand lengths of vertex motion and
//!   backtracked (Armijo) on the total energy.
//! * Otherwise the factorisation is *modified*: negative pivots are flipped (the "saddle-free"
//!   step, which leaves a saddle along its negative curvature at the natural rate) and
//!   numerically zero ones are set stiff (a symmetry, e.g. the spin of a buckled column about
//!   its clamp axis, carries only rounding-noise forces; they are softened if the residual
//!   stalls). That step is line searched if it moves no vertex by more than 10 step caps and
//!   needs at most 4 reductions ([`NewtonSettings::cautious_modified_steps`]); else
//!   Levenberg–Marquardt steps on the exact
//!   Hessian (Marquardt scaling, adaptive damping, ratio test); else the per-element projected
//!   (PSD) Hessian, shifted until positive definite.
//!
//! Trial points follow an arc-length preserving curve ([`NewtonSettings::arc_length_steps`]),
//! so that rotating stiff edges does not stretch them; when the predicted energy decrease is
//! below the energy's rounding level (which counts the rounding of every edge length times its
//! axial force, see [`StrandSystem::energy_noise_with`]: a taut span's tension dwarfs its
//! energy), a step is accepted if it does not increase the force residual (on a span held at
//! both ends, each force measured against its tolerance or rounding floor, see
//! [`StrandSystem::forces_do_not_grow`]). Pins far from the start are met by a rigid turn of each span between held vertices
//! (bowed if it must shorten) before the first iteration.
//!
//! # Convergence
//!
//! The residual is the inf-norm of the net force on the free DOFs over the strand's weight
//! `W = m_total |a|` (or its weight under standard gravity when the load is zero); internal
//! DOFs carry torques and are measured against `W L`, `L` the strand length. A strand has
//! converged when, at every free DOF, the force is below `tolerance · W` — or below the rounding
//! level of the force evaluation there, `16 ε Σ_j |H_ij| |q_j|`, below which no f64 iteration can
//! go (for stiff hair this floor is typically 1e-8 to 1e-7 of `W`; the force error it leaves is a
//! self-equilibrated pair along a stiff spring, which moves the vertices by about `ε L`) — **and**
//! the exact Hessian there has no direction of negative curvature: none whose `vᵀHv` is below
//! `−100 ε |v|ᵀ|H||v|`, a rounding level of the direction's own entries, not of the whole
//! matrix (candidates: the LDLᵀ pivot direction `L⁻ᵀ e_k` of the most negative pivot, and the
//! dense lowest eigenvector; see `stability.rs` for why this makes the verdict independent of
//! units and of the stretch/bend ratio). At a stationary point with such a direction (a
//! saddle, e.g. an upright column above Greenhill's load started exactly straight), the settle
//! steps along a direction of negative curvature (the eigenvector of the smallest eigenvalue
//! for systems up to [`NewtonSettings::dense_eigen_limit`] DOFs when its curvature is certified
//! too, else the certified pivot direction, refined by inverse iteration) with a line search on
//! the energy, counts a saddle escape and goes on to the stable equilibrium.
//!
//! # State
//!
//! A [`StrandState`] stores the vertex positions (groom units) and, in
//! [`StrandState::internal`], the model's DOF vector with the position DOFs removed, in DOF
//! order (for DER: one twist angle per edge). A warm start must come from the same model and
//! strand length; an empty `internal` starts the internal DOFs from the rest values, first
//! settled at the held warm positions where they are far out of balance there and the Hessian
//! is indefinite (`relax.rs`: a curled strand started from its groom). Model
//! frames (DER reference frames) are rebuilt from the warm positions with
//! [`RodModel::initial_frames`].

mod fallback;
mod iterate;
mod pattern;
mod relax;
mod settings;
mod stability;

pub use settings::NewtonSettings;
pub use stability::{Stability, stability_verdict};
// The strand problem's helpers were first written here; their old paths keep working.
pub use crate::strand::{
    STANDARD_GRAVITY, held_prefix, load_warm_start, prepare_strand_rest, rebuild_with_rest_lengths,
};

use preload_settle::{
    Settle, SettleError, StrandProblem, StrandReport, StrandSettled, StrandState,
};

use crate::der::Der;
use crate::mass_spring::MassSpring;
use crate::material::{Material, ModelKind};
use crate::model::RodModel;
use crate::strand::StrandSystem;
pub(crate) use iterate::Strand;
use pattern::PatternCache;

/// The Newton settle backend over a rod model `M`; implements [`Settle`].
///
/// The symbolic factorisation of each sparsity pattern (DOF count, bandwidth, fixed DOFs) is
/// computed once and cached for the settle's lifetime, so it is shared by every iteration, every
/// strand of the same length and pins, and every later settle ([`NewtonSettle::symbolic_analyses`]
/// counts them). Everything inside one strand runs sequentially (faer `Par::Seq`); strands run
/// in parallel in [`Settle::settle`].
pub struct NewtonSettle<M: RodModel> {
    model: M,
    settings: NewtonSettings,
    patterns: PatternCache,
}

/// A settle backend of the given model kind: Newton over DER or mass-spring.
pub fn settle_backend(
    kind: ModelKind,
    material: Material,
    settings: NewtonSettings,
) -> Box<dyn Settle + Send + Sync> {
    match kind {
        ModelKind::Der => Box::new(NewtonSettle::new(Der::new(material), settings)),
        ModelKind::MassSpring => Box::new(NewtonSettle::new(MassSpring::new(material), settings)),
    }
}

impl<M: RodModel> NewtonSettle<M> {
    /// A Newton settle over `model`. The settings are checked when a strand is settled
    /// ([`SettleError::Unsupported`] if invalid).
    pub fn new(model: M, settings: NewtonSettings) -> NewtonSettle<M> {
        NewtonSettle {
            model,
            settings,
            patterns: PatternCache::default(),
        }
    }

    /// The rod model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The settings.
    pub fn settings(&self) -> &NewtonSettings {
        &self.settings
    }

    /// The cached symbolic factorisation of a DOF count and sorted held-DOF list (this model's
    /// bandwidth), for another loop on the same problem (a time step).
    pub(crate) fn pattern_for(
        &self,
        dofs: usize,
        fixed: Vec<usize>,
    ) -> Option<std::sync::Arc<crate::linsolve::ReducedPattern>> {
        self.patterns.get(dofs, self.model.bandwidth(), fixed)
    }

    /// How many symbolic factorisations this settle has computed (one per distinct pattern).
    pub fn symbolic_analyses(&self) -> u64 {
        self.patterns.analyses()
    }
}

impl<M: RodModel> Settle for NewtonSettle<M> {
    fn name(&self) -> String {
        format!("newton/{}", self.model.name())
    }

    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        self.settings.validate()?;
        let model = &self.model;
        let sys = StrandSystem::new(model, problem, self.settings.arc_length_steps)?;
        let q = sys.start(warm, |_, _| true)?;
        let pattern = self
            .patterns
            .get(q.len(), model.bandwidth(), sys.fixed_list.clone())
            .ok_or_else(|| SettleError::Unsupported("sparse symbolic analysis failed".into()))?;
        let strand = Strand {
            sys,
            settings: &self.settings,
            pattern,
        };
        // A start of positions only whose internal DOFs are far out of balance and whose
        // Hessian is indefinite: its internal DOFs first (see `relax.rs`); the probe's
        // factorisation is counted. The start's iterate serves the probes and the loop.
        let mut first = StrandReport::default();
        let mut start = strand.iterate_at(q);
        if warm.is_some_and(|w| w.internal.is_empty())
            && self.internal_out_of_balance(&strand, &start)
        {
            first.factorizations += 1;
            if !self.positive_definite_at(&strand, &start) {
                let (relaxed, report) = self.relax_internal(problem, &start)?;
                relax::add_counts(&mut first, &report);
                start = strand.iterate_at(relaxed);
            }
        }
        let (end, mut report) = self.iterate_from(&strand, start);
        let q = end.q;
        relax::add_counts(&mut report, &first);
        Ok(StrandSettled {
            state: strand.state(&q),
            report,
        })
    }

    fn vertex_masses(&self, problem: &StrandProblem<'_>) -> Option<Vec<f64>> {
        crate::strand::vertex_masses(&self.model, problem)
    }
}
