//! The sequential-QP settle of one strand, with colliders and pins as constraints.
//!
//! # Problem
//!
//! The strand problem every backend shares (`preload_sim::strand`): minimise the total energy
//! `E(q) = E_int(q) − Σ_i m_i a·x_i` in SI units with the origin on the clamp root, the model's
//! clamped DOFs held at their rest values and the pinned vertices on their pins — now subject to
//! `φ_c(x_i) ≥ 0` for every collider `c` and every vertex `i` that is not held. Held vertices
//! (the root, pins) get no collider constraint: a boundary condition inside a collider is the
//! caller's business.
//!
//! # Step
//!
//! Each step is the QP
//!
//! ```text
//! min ½ Δqᵀ H Δq + gᵀ Δq   s.t.  Δq_j = 0                      (clamped and pinned DOFs)
//!                               φ_c(x_i) + ∇φ_c(x_i)·Δx_i ≥ 0   (pairs with φ_c(x_i) ≤ margin)
//! ```
//!
//! `H` is the exact Hessian when it is positive definite on the free DOFs (a banded Cholesky
//! decides, as the Newton backend's LDLᵀ does), else the model's PSD projection with a diagonal
//! shift grown until it is. Near a concave mesh crease the signed distance is the minimum of
//! several planes' distances; there the planes of the triangles the vertex lies over join as
//! extra rows ([`crate::Collider::supporting_planes`]).
//!
//! The QP is solved in three tiers:
//! 1. no collider row: the Newton step, exactly (the Cholesky factor above);
//! 2. an exact equality-constrained solve on the last step's active set, corrected by a few
//!    active-set rounds (a null-space banded solve): if it reaches a KKT point, that is the QP's
//!    solution;
//! 3. otherwise **clarabel**, on data scaled to `O(1)` — coordinates in strand lengths `L`, the
//!    objective in `W L` (`W` the strand's weight), rows in `L` — so that its tolerances mean
//!    the same on every strand, followed by the exact solve on clarabel's active set (an
//!    interior-point solution is accurate to its tolerance only, which on a stiff rod leaves
//!    force residuals far above the Newton backend's); clarabel's own solution when that fails.
//!    The solver is kept and updated in place (`update_P/q/A/b`, presolve off, zeros kept) while
//!    the set of rows is unchanged, and rebuilt when it changes.
//!
//! The exact solves use the Hessian of the Lagrangian, `H − Σ λ ∇²φ` with the last step's
//! multipliers: the colliders' curvature is what makes SQP converge quadratically on a curved
//! surface (without it a strand on a sphere converges linearly, or not at all where `λ/R`
//! exceeds its tangential stiffness).
//!
//! The step is then shortened so that no vertex moves farther than `max_step · L`, nor farther
//! than its signed distance to a collider it has no row for (a signed distance is 1-Lipschitz,
//! so such a vertex cannot reach that collider: no tunnelling, no unseen contact), and
//! backtracked (Armijo) on the exact-penalty merit `E/(W L) + ρ Σ max(0, −φ)/L`, with `ρ` kept
//! above twice the largest multiplier over `W` so that the step is a descent direction of the
//! merit. Trial points follow the Newton backend's arc-length preserving curve when only the
//! root, or the root and a prefix of pinned vertices (the preload fail-safe's pins), are held.
//!
//! # Convergence
//!
//! The KKT conditions are checked at each iterate with the multipliers `λ` of the QP solved
//! there: the residual is the inf-norm over the free DOFs of the net force `−∇E + Σ λ_k n_k`
//! over the strand's weight (internal DOFs over `W L`) — the Newton backend's measure — and must
//! be below `residual_tolerance`, or at its rounding floor with a step below `step_tolerance`;
//! no free vertex may be inside a collider by more than `penetration_tolerance · L`; every row
//! carrying more than `contact_force_floor · W` must be within that distance of the surface
//! (complementarity); and the Lagrangian's Hessian must be positive definite on the free motions
//! tangent to the active contacts, else the status is `Unstable` (no saddle escape is
//! attempted). Without active contacts the test is the Newton backend's own verdict on all
//! free DOFs ([`preload_sim::newton::stability_verdict`]: no direction whose curvature is
//! negative beyond its own rounding level), so that the two backends agree whatever the units
//! and the strand's slenderness. Multipliers are non-negative up to
//! `contact_force_floor · W` by construction; [`StrandReport::min_contact_force`] reports the
//! smallest active one.
//!
//! # clarabel statuses
//!
//! | clarabel | what the settle does |
//! |---|---|
//! | `Solved`, `AlmostSolved` | the solution (its active set) is used; the outer KKT test judges it |
//! | `PrimalInfeasible`, `AlmostPrimalInfeasible` | the linearised rows contradict each other (a vertex pinched between colliders): retried once with every row relaxed to "no deeper than now" (`Δq = 0` is then feasible); failing again ⇒ `FactorizationFailed` |
//! | `DualInfeasible`, `AlmostDualInfeasible` | unbounded along a zero-curvature direction: retried with a diagonal shift growing 100× (`regularizations`); exhausted ⇒ `FactorizationFailed` |
//! | `MaxIterations`, `MaxTime`, `NumericalError`, `InsufficientProgress` | retried with a diagonal shift as above; exhausted ⇒ `FactorizationFailed` |
//! | `Unsolved`, `CallbackTerminated`, a setup error | cannot happen without a callback or time limit; treated as a failed solve (⇒ `FactorizationFailed`) |
//!
//! `factorizations` counts clarabel's interior-point iterations (one KKT factorisation each)
//! plus the banded Cholesky factorisations.

use preload_settle::{
    Settle, SettleError, SettleStatus, StrandProblem, StrandReport, StrandSettled, StrandState,
};
use preload_sim::der::Der;
use preload_sim::mass_spring::MassSpring;
use preload_sim::newton::{self, NewtonSettings, Stability};
use preload_sim::strand;
use preload_sim::{Band, Material, ModelKind, RodModel};

use crate::band_cholesky::BandFactor;
use crate::scene::Scene;
use crate::settings::QpSettings;
use crate::strand::{Gap, GapCache, Strand, norm3};
use crate::subproblem::{
    Counters, INITIAL_SHIFT, PIVOT_TOLERANCE, QpCache, RowKey, Rows, SDF_ROW, Step, Subproblem,
    unconstrained_step,
};
use crate::tangent::TangentSpace;

use std::sync::atomic::Ordering;

/// The sequential-QP settle backend over a rod model `M` and a collider [`Scene`] in the
/// groom's units; implements [`Settle`] (see the module documentation for the method and the
/// mapping of clarabel's statuses).
pub struct QpSettle<M: RodModel> {
    model: M,
    settings: QpSettings,
    scene: Scene,
    counters: Counters,
}

/// A settle backend of the given model kind: sequential QP over DER or mass-spring, with the
/// colliders of `scene` (in the groom's units). The settings are checked when a strand is
/// settled ([`SettleError::Unsupported`] if invalid).
pub fn qp_backend(
    kind: ModelKind,
    material: Material,
    settings: QpSettings,
    scene: Scene,
) -> Box<dyn Settle + Send + Sync> {
    match kind {
        ModelKind::Der => Box::new(QpSettle::new(Der::new(material), settings, scene)),
        ModelKind::MassSpring => {
            Box::new(QpSettle::new(MassSpring::new(material), settings, scene))
        }
    }
}

/// Mutable iteration state of one strand: the shared iterate and the colliders' gaps there.
struct Iterate<F> {
    at: strand::Iterate<F>,
    /// `gaps[i · colliders + c]`.
    gaps: Vec<Gap>,
    gap_cache: GapCache,
}

impl<M: RodModel> QpSettle<M> {
    /// A sequential-QP settle over `model` with the colliders of `scene`. The settings are
    /// checked when a strand is settled ([`SettleError::Unsupported`] if invalid).
    pub fn new(model: M, settings: QpSettings, scene: Scene) -> QpSettle<M> {
        QpSettle {
            model,
            settings,
            scene,
            counters: Counters::default(),
        }
    }

    /// The rod model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The settings.
    pub fn settings(&self) -> &QpSettings {
        &self.settings
    }

    /// The collider scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// How many clarabel setups (a new solver: equilibration, KKT assembly, symbolic
    /// factorisation) this settle has made so far.
    pub fn qp_setups(&self) -> u64 {
        self.counters.setups.load(Ordering::Relaxed)
    }

    /// How many clarabel solves reused a solver through `update_P/q/A/b` instead of a setup.
    pub fn qp_updates(&self) -> u64 {
        self.counters.updates.load(Ordering::Relaxed)
    }

    /// How many subproblems with collider rows the warm active-set solve settled alone,
    /// without clarabel.
    pub fn qp_warm_solves(&self) -> u64 {
        self.counters.warm.load(Ordering::Relaxed)
    }

    /// The SQP loop from `q`; returns the last iterate and the report.
    pub(crate) fn iterate(&self, st: &Strand<'_, M>, q: Vec<f64>) -> (Vec<f64>, StrandReport) {
        let model = st.model;
        let set = st.settings;
        let n_dofs = q.len();
        let nc = st.colliders();
        let mut report = StrandReport::default();
        let mut exact_band = Band::zeros(n_dofs, model.bandwidth());
        let mut projected_band = Band::zeros(n_dofs, model.bandwidth());
        let mut gaps = Vec::with_capacity(st.n_vertices * nc);
        let mut gap_cache = GapCache::new(st.n_vertices * nc);
        st.gaps(&q, &mut gaps, Some(&mut gap_cache));
        let mut it = Iterate {
            at: st.iterate_at(q),
            gaps,
            gap_cache,
        };
        let mut cache: Option<QpCache> = None;
        // The last step's multipliers of the signed-distance rows (N, per pair): the weights of
        // the colliders' curvature in the Lagrangian. And its active rows: the next guess.
        let mut estimate = vec![0.0; st.n_vertices * nc];
        let mut warm_active: Vec<RowKey> = Vec::new();
        let mut rho: f64 = 1.0;
        let mut iterations = 0u32;
        let mut net = vec![0.0; n_dofs];
        let mut contact_magnitude = vec![0.0; n_dofs];
        let margin = set.contact_margin * st.length;
        let floor = st.weight * set.contact_force_floor;
        let gap_tolerance = set.penetration_tolerance * st.length;
        let status = loop {
            if !it.at.energy.is_finite() || !it.at.grad.iter().all(|g| g.is_finite()) {
                break SettleStatus::NonFinite;
            }
            exact_band.clear();
            st.hessian(&it.at.frames, &it.at.q, false, &mut exact_band);
            if !exact_band.raw().iter().all(|v| v.is_finite()) {
                break SettleStatus::NonFinite;
            }

            // The QP's Hessian: exact when positive definite on the free DOFs, else the PSD
            // projection shifted until it is.
            report.factorizations += 1;
            let exact_factor =
                BandFactor::of_band(&exact_band, &st.free, |_, _| 0.0, PIVOT_TOLERANCE);
            let exact_pd = exact_factor.is_some();
            let (hessian, free_factor) = match exact_factor {
                Some(f) if set.exact_hessian_first => (exact_band.clone(), f),
                _ => {
                    projected_band.clear();
                    st.hessian(&it.at.frames, &it.at.q, true, &mut projected_band);
                    if !projected_band.raw().iter().all(|v| v.is_finite()) {
                        break SettleStatus::NonFinite;
                    }
                    match regularized(st, &projected_band, &mut report) {
                        Some(pair) => pair,
                        None => break SettleStatus::FactorizationFailed,
                    }
                }
            };

            let rows = Rows::build(st, &it.at.q, &it.gaps, margin);
            let step = if rows.is_empty() {
                match unconstrained_step(st, &it.at.grad, &hessian, &free_factor) {
                    Some(step) => step,
                    None => break SettleStatus::NonFinite,
                }
            } else {
                // The exact solves try the exact Lagrangian's Hessian first, then the QP's with
                // the colliders' curvature.
                let mut polish_hessians =
                    vec![st.lagrangian(&exact_band, &it.gaps, &estimate, false)];
                if !(exact_pd && set.exact_hessian_first) {
                    polish_hessians.push(st.lagrangian(&hessian, &it.gaps, &estimate, false));
                }
                let subproblem = Subproblem {
                    st,
                    grad: &it.at.grad,
                    hessian: &hessian,
                    polish_hessians: &polish_hessians,
                    rho,
                    violation: Strand::<M>::violation(&it.gaps).0,
                };
                match subproblem.solve(rows, &warm_active, &mut cache, &self.counters, &mut report)
                {
                    Ok(step) => step,
                    Err(status) => break status,
                }
            };
            estimate.iter_mut().for_each(|l| *l = 0.0);
            warm_active.clear();
            for r in 0..step.rows.len() {
                if step.active[r] {
                    let key = step.rows.keys[r];
                    warm_active.push(key);
                    if key.plane == SDF_ROW {
                        estimate[key.vertex as usize * nc + key.collider as usize] =
                            step.forces[r].max(0.0);
                    }
                }
            }

            // KKT test at the current iterate with the QP's multipliers.
            step.net_force(st, &it.at.grad, &mut net);
            contact_magnitude.iter_mut().for_each(|v| *v = 0.0);
            for (k, force) in step.row_forces(model) {
                for a in 0..3 {
                    contact_magnitude[k + a] += force[a].abs();
                }
            }
            report.residual = st.residual_norm(&net);
            fill_contacts(&mut report, &step, floor);
            let check = st.residual_check(
                &net,
                &exact_band,
                &it.at.q,
                set.residual_tolerance,
                Some(&contact_magnitude),
            );
            let (within_tolerance, within_floor) = (check.within_tolerance, check.within_floor);
            let max_move = st.max_displacement(&step.dq);
            let (violation, deepest) = Strand::<M>::violation(&it.gaps);
            let complementary = (0..step.rows.len()).all(|r| {
                !(step.active[r] && step.forces[r] > floor) || step.rows.phi[r] <= gap_tolerance
            });
            let stationary = (within_tolerance
                || (within_floor && max_move <= set.step_tolerance * st.length))
                && deepest <= gap_tolerance
                && complementary;
            if std::env::var_os("PRELOAD_TRACE").is_some() {
                eprintln!(
                    "qp it {iterations} res {:.3e} E {:.9e} move {:.3e} deepest {:.3e} rows {} \
                     contacts {} exact {exact_pd}",
                    report.residual,
                    it.at.energy,
                    max_move / st.length,
                    deepest / st.length,
                    step.rows.len(),
                    report.contacts,
                );
            }
            if stationary {
                let contacts = step.contacts(floor);
                if !set.check_stability || (contacts.is_empty() && exact_pd) {
                    break SettleStatus::Converged;
                }
                // Second-order condition: the Lagrangian's Hessian positive definite on the
                // free motions tangent to the active contacts (creases, whose curvature is that
                // of a sharp edge, count as flat).
                let lagrangian = st.lagrangian(&exact_band, &it.gaps, &estimate, true);
                let stable = if contacts.is_empty() {
                    // No active contact: the Newton backend's verdict on the free DOFs (the
                    // Cholesky test above asks every pivot to exceed 1e-11 |A_kk|, a stretch
                    // scale on a strand off the axes, so it called a stable, slender strand
                    // unstable; the verdict judges each direction against its own rounding).
                    let settings = NewtonSettings {
                        pivot_tolerance: PIVOT_TOLERANCE,
                        ..NewtonSettings::default()
                    };
                    matches!(
                        newton::stability_verdict(
                            &lagrangian,
                            &st.fixed_list,
                            &settings,
                            &mut report.factorizations,
                        ),
                        Some(Stability::Stable)
                    )
                } else {
                    report.factorizations += 1;
                    TangentSpace::new(n_dofs, &st.free, &contacts, |i| model.vertex_dof(i))
                        .and_then(|s| s.factor(&lagrangian, PIVOT_TOLERANCE))
                        .is_some()
                };
                break if stable {
                    SettleStatus::Converged
                } else {
                    SettleStatus::Unstable
                };
            }
            if iterations >= set.max_iterations {
                break SettleStatus::IterationCap;
            }

            // Step length: the move cap, and no vertex farther than its distance to a collider
            // it has no row for.
            let mut alpha_max: f64 = 1.0;
            if max_move > set.max_step * st.length {
                alpha_max = set.max_step * st.length / max_move;
            }
            for i in 0..st.n_vertices {
                let k = model.vertex_dof(i);
                let moved = norm3([step.dq[k], step.dq[k + 1], step.dq[k + 2]]);
                if moved == 0.0 {
                    continue;
                }
                for c in 0..nc {
                    let phi = it.gaps[i * nc + c].phi;
                    if phi > margin {
                        alpha_max = alpha_max.min(0.999 * phi / moved);
                    }
                }
            }
            rho = rho.max(2.0 * step.max_multiplier + 1e-6);
            let slope = step.slope - rho * violation / st.length;
            if !(slope < 0.0) {
                break SettleStatus::LineSearchStalled;
            }
            if !self.line_search(st, &mut it, &step, alpha_max, slope, rho, &mut report) {
                break SettleStatus::LineSearchStalled;
            }
            iterations += 1;
        };
        report.status = status;
        report.solver_iterations = iterations;
        (it.at.q, report)
    }

    /// Backtracking (Armijo) line search on the merit along `step.dq` from `alpha_max`;
    /// updates `it` and returns true on success. When the merit cannot resolve the step (its
    /// predicted change is below the energy's rounding level), a step that does not increase
    /// the penetration nor the force residual is accepted (the Newton backend's rule).
    #[allow(clippy::too_many_arguments)]
    fn line_search(
        &self,
        st: &Strand<'_, M>,
        it: &mut Iterate<M::Frames>,
        step: &Step,
        alpha_max: f64,
        slope: f64,
        rho: f64,
        report: &mut StrandReport,
    ) -> bool {
        let set = st.settings;
        let wl = st.weight * st.length;
        let merit = |energy: f64, violation: f64| energy / wl + rho * violation / st.length;
        let violation0 = Strand::<M>::violation(&it.gaps).0;
        let merit0 = merit(it.at.energy, violation0);
        let noise = st.energy_noise(&it.at.frames, &it.at.q) / wl;
        let mut net = vec![0.0; it.at.q.len()];
        step.net_force(st, &it.at.grad, &mut net);
        let residual0 = st.residual_norm(&net);
        let mut alpha = alpha_max;
        let mut trial = vec![0.0; it.at.q.len()];
        let mut trial_grad = vec![0.0; it.at.q.len()];
        let mut trial_gaps = Vec::with_capacity(it.gaps.len());
        for _ in 0..=set.max_line_search_steps {
            let (frames, e) = st.trial(&it.at, &step.dq, alpha, &mut trial);
            st.gaps(&trial, &mut trial_gaps, Some(&mut it.gap_cache));
            let violation = Strand::<M>::violation(&trial_gaps).0;
            let m = merit(e, violation);
            let accepted = if !m.is_finite() {
                false
            } else if m <= merit0 + set.armijo * alpha * slope {
                true
            } else if (alpha * slope).abs() <= noise
                && m - merit0 <= noise
                && violation <= violation0
            {
                let _ = st.gradient(&frames, &trial, &mut trial_grad);
                step.net_force(st, &trial_grad, &mut net);
                st.residual_norm(&net) <= residual0
            } else {
                false
            };
            if accepted {
                st.accept(&mut it.at, &mut trial, &mut trial_grad, frames);
                std::mem::swap(&mut it.gaps, &mut trial_gaps);
                return true;
            }
            alpha *= set.backtrack;
            report.line_search_steps += 1;
        }
        false
    }
}

/// `band` with a diagonal shift on the free DOFs grown until it is positive definite there
/// (each retry a regularisation), and its factor; `None` when the shifts are exhausted.
fn regularized<M: RodModel>(
    st: &Strand<'_, M>,
    band: &Band,
    report: &mut StrandReport,
) -> Option<(Band, BandFactor)> {
    let max_diag = st
        .free
        .iter()
        .map(|&d| band.get(d, d).abs())
        .fold(0.0, f64::max);
    let base = if max_diag > 0.0 { max_diag } else { 1.0 };
    let mut shift = 0.0;
    let mut attempt = 0;
    loop {
        report.factorizations += 1;
        let extra = |i: usize, j: usize| if i == j { shift } else { 0.0 };
        if let Some(f) = BandFactor::of_band(band, &st.free, extra, PIVOT_TOLERANCE) {
            let mut shifted = band.clone();
            for &d in &st.free {
                shifted.add(d, d, shift);
            }
            return Some((shifted, f));
        }
        if attempt >= st.settings.max_regularizations {
            return None;
        }
        attempt += 1;
        report.regularizations += 1;
        shift = if shift == 0.0 {
            INITIAL_SHIFT * base
        } else {
            shift * 100.0
        };
    }
}

/// Contact counts and forces of a step into the report: vertices with an active row above the
/// floor, and the largest and smallest multiplier of the active rows.
fn fill_contacts(report: &mut StrandReport, step: &Step, floor: f64) {
    let mut vertices: Vec<u32> = Vec::new();
    let mut max: f64 = 0.0;
    let mut min = f64::INFINITY;
    for r in 0..step.rows.len() {
        if !step.active[r] {
            continue;
        }
        let (v, f) = (step.rows.keys[r].vertex, step.forces[r]);
        if f > floor && vertices.last() != Some(&v) {
            vertices.push(v);
        }
        max = max.max(f);
        min = min.min(f);
    }
    report.contacts = vertices.len() as u32;
    report.max_contact_force = max;
    report.min_contact_force = if min.is_finite() { min } else { 0.0 };
}

impl<M: RodModel> Settle for QpSettle<M> {
    fn name(&self) -> String {
        format!("qp/{}", self.model.name())
    }

    fn vertex_masses(&self, problem: &StrandProblem<'_>) -> Option<Vec<f64>> {
        strand::vertex_masses(&self.model, problem)
    }

    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        let (strand, q) = Strand::new(&self.model, &self.settings, &self.scene, problem, warm)?;
        let (q, report) = self.iterate(&strand, q);
        Ok(StrandSettled {
            state: strand.state(&q),
            report,
        })
    }
}
