//! The QP subproblem of one SQP step: its constraint rows, clarabel, and the exact polish.

use std::sync::atomic::{AtomicU64, Ordering};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use preload_settle::{SettleStatus, StrandReport};
use preload_sim::{Band, RodModel};

use crate::band_cholesky::BandFactor;
use crate::strand::{Gap, Strand};
use crate::tangent::{ActiveRow, TangentSpace};

/// Relative pivot tolerance of the definiteness tests (the Newton backend's default).
pub(crate) const PIVOT_TOLERANCE: f64 = 1e-11;
/// Active-set corrections of a polish before it gives up.
const POLISH_ROUNDS: usize = 8;
/// First diagonal shift of a regularised retry, relative to the largest diagonal entry.
pub(crate) const INITIAL_SHIFT: f64 = 1e-10;
/// The `plane` of a row that linearises the collider's signed distance itself.
pub(crate) const SDF_ROW: u32 = u32::MAX;

/// Which constraint a row is: vertex, collider, and linearisation (the signed distance, or a
/// mesh triangle's plane, see [`crate::Collider::supporting_planes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub(crate) struct RowKey {
    pub vertex: u32,
    pub collider: u32,
    pub plane: u32,
}

/// The constraint rows of a QP subproblem, `phi + normal · Δx_vertex ≥ 0`, sorted by key.
#[derive(Debug, Clone, Default)]
pub(crate) struct Rows {
    pub keys: Vec<RowKey>,
    /// Signed distance, m.
    pub phi: Vec<f64>,
    /// Unit outward normal.
    pub normal: Vec<[f64; 3]>,
}

impl Rows {
    pub(crate) fn len(&self) -> usize {
        self.keys.len()
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// The rows at `q`: the signed distance of every pair within `margin` (m), and for mesh
    /// colliders the planes of the triangles the vertex lies over at a distance between its
    /// signed distance and a quarter margin more (the extra linearisations of concave creases).
    pub(crate) fn build<M: RodModel>(
        st: &Strand<'_, M>,
        q: &[f64],
        gaps: &[Gap],
        margin: f64,
    ) -> Rows {
        let nc = st.colliders();
        let mut rows = Rows::default();
        let rounding = 1e-9 * st.length;
        for i in 0..st.n_vertices {
            for (c, collider) in st.scene.colliders.iter().enumerate() {
                let gap = gaps[i * nc + c];
                if !(gap.phi <= margin) {
                    continue;
                }
                if collider.mesh_info().is_some() {
                    // Planes nearly as near as the closest feature: those of the faces of a
                    // valley the vertex sits in (farther ones would only cost rows).
                    let x = st.groom_position(q, i);
                    let lower = (gap.phi - rounding) * st.frame.units_per_meter;
                    let upper = (gap.phi + 0.25 * margin).min(margin) * st.frame.units_per_meter;
                    for plane in collider.supporting_planes(x, lower, upper) {
                        let phi = plane.distance / st.frame.units_per_meter;
                        let n = plane.normal;
                        let alignment =
                            n[0] * gap.grad[0] + n[1] * gap.grad[1] + n[2] * gap.grad[2];
                        if (phi - gap.phi).abs() <= rounding && alignment >= 1.0 - 1e-9 {
                            // The closest face itself: the signed-distance row below.
                            continue;
                        }
                        rows.keys.push(RowKey {
                            vertex: i as u32,
                            collider: c as u32,
                            plane: plane.triangle,
                        });
                        rows.phi.push(phi);
                        rows.normal.push(n);
                    }
                }
                rows.keys.push(RowKey {
                    vertex: i as u32,
                    collider: c as u32,
                    plane: SDF_ROW,
                });
                rows.phi.push(gap.phi);
                rows.normal.push(gap.grad);
            }
        }
        rows
    }
}

/// A solved QP subproblem.
pub(crate) struct Step {
    /// Δq, SI.
    pub dq: Vec<f64>,
    pub rows: Rows,
    /// Multiplier of every row, N (zero off the active set).
    pub forces: Vec<f64>,
    /// Whether each row is in the step's active set (held as an equality).
    pub active: Vec<bool>,
    /// `gᵀΔq / (W L)`.
    pub slope: f64,
    /// Largest multiplier over W.
    pub max_multiplier: f64,
}

impl Step {
    pub(crate) fn new<M: RodModel>(
        st: &Strand<'_, M>,
        grad: &[f64],
        dq: Vec<f64>,
        rows: Rows,
        forces: Vec<f64>,
        active: Vec<bool>,
    ) -> Step {
        let wl = st.weight * st.length;
        let slope = grad.iter().zip(&dq).map(|(g, d)| g * d).sum::<f64>() / wl;
        let max_multiplier = forces.iter().copied().fold(0.0, f64::max) / st.weight;
        Step {
            dq,
            rows,
            forces,
            active,
            slope,
            max_multiplier,
        }
    }

    /// The net force `−g + Σ λ_k n_k` on the free DOFs (zero on held DOFs).
    pub(crate) fn net_force<M: RodModel>(&self, st: &Strand<'_, M>, grad: &[f64], net: &mut [f64]) {
        for (j, r) in net.iter_mut().enumerate() {
            *r = if st.fixed[j] { 0.0 } else { -grad[j] };
        }
        for (k, force) in self.row_forces(st.model) {
            for a in 0..3 {
                if !st.fixed[k + a] {
                    net[k + a] += force[a];
                }
            }
        }
    }

    /// Every row's force `λ_k n_k` (N), with the DOF of its vertex's x coordinate.
    pub(crate) fn row_forces<'s, M: RodModel>(
        &'s self,
        model: &'s M,
    ) -> impl Iterator<Item = (usize, [f64; 3])> + 's {
        let rows = &self.rows;
        rows.keys
            .iter()
            .zip(&rows.normal)
            .zip(&self.forces)
            .map(move |((key, n), &lambda)| {
                let k = model.vertex_dof(key.vertex as usize);
                (k, [lambda * n[0], lambda * n[1], lambda * n[2]])
            })
    }

    /// The active rows with a multiplier above `floor`, as equalities.
    pub(crate) fn contacts(&self, floor: f64) -> Vec<ActiveRow> {
        (0..self.rows.len())
            .filter(|&r| self.active[r] && self.forces[r] > floor)
            .map(|r| active_row(&self.rows, r, false))
            .collect()
    }
}

fn active_row(rows: &Rows, r: usize, relaxed: bool) -> ActiveRow {
    let phi = if relaxed {
        rows.phi[r].max(0.0)
    } else {
        rows.phi[r]
    };
    ActiveRow {
        vertex: rows.keys[r].vertex as usize,
        normal: rows.normal[r],
        target: -phi,
    }
}

/// clarabel's solver for one strand, kept while the constraint rows do not change.
pub(crate) struct QpCache {
    solver: DefaultSolver<f64>,
    keys: Vec<RowKey>,
}

/// Counts of how subproblems were solved, for measurements.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    pub setups: AtomicU64,
    pub updates: AtomicU64,
    pub warm: AtomicU64,
}

/// One QP subproblem at an iterate.
pub(crate) struct Subproblem<'s, 'a, M: RodModel> {
    pub st: &'s Strand<'a, M>,
    pub grad: &'s [f64],
    /// The QP's Hessian (positive definite on the free DOFs): clarabel's.
    pub hessian: &'s Band,
    /// The matrices the exact solves try, in order, before `hessian`: the first positive
    /// definite on the tangent space of the active set is used (the Lagrangian's Hessians,
    /// with the colliders' curvature, from the exact Hessian first).
    pub polish_hessians: &'s [Band],
    /// The merit's current penalty weight (over W).
    pub rho: f64,
    /// The current total penetration `Σ max(0, −φ)`, m.
    pub violation: f64,
}

impl<M: RodModel> Subproblem<'_, '_, M> {
    /// Solve with the rows `rows`: first an exact active-set solve from `warm` (the last
    /// step's active rows), then clarabel and a polish on its active set, then clarabel's own
    /// solution. clarabel's statuses map as the crate documentation describes.
    pub(crate) fn solve(
        &self,
        rows: Rows,
        warm: &[RowKey],
        cache: &mut Option<QpCache>,
        counters: &Counters,
        report: &mut StrandReport,
    ) -> Result<Step, SettleStatus> {
        if self.st.settings.warm_active_set {
            let guess: Vec<usize> = (0..rows.len())
                .filter(|&r| warm.binary_search(&rows.keys[r]).is_ok())
                .collect();
            report.factorizations += 1;
            if let Some(step) = self.polish(&rows, &guess, false) {
                counters.warm.fetch_add(1, Ordering::Relaxed);
                return Ok(step);
            }
        }
        self.clarabel(rows, cache, counters, report)
    }

    fn clarabel(
        &self,
        rows: Rows,
        cache: &mut Option<QpCache>,
        counters: &Counters,
        report: &mut StrandReport,
    ) -> Result<Step, SettleStatus> {
        let st = self.st;
        let set = st.settings;
        let hessian = self.hessian;
        let n = self.grad.len();
        let bw = hessian.bandwidth();
        let wl = st.weight * st.length;
        let sv = &st.var_scale;

        // Scaled data: u = Δq / s (s = L on coordinates), objective over W L, rows over L.
        // P: the upper triangle of the band, column by column (clarabel reads only the upper
        // triangle; a lower one would silently be cut to its diagonal).
        let mut p_colptr = Vec::with_capacity(n + 1);
        let mut p_rowval = Vec::new();
        let mut p_base = Vec::new();
        let mut diagonal_slots = Vec::with_capacity(n);
        p_colptr.push(0);
        for j in 0..n {
            for i in j.saturating_sub(bw)..=j {
                p_rowval.push(i);
                p_base.push(hessian.get(i, j) * sv[i] * sv[j] / wl);
                if i == j {
                    diagonal_slots.push(p_base.len() - 1);
                }
            }
            p_colptr.push(p_rowval.len());
        }
        let max_diagonal = diagonal_slots
            .iter()
            .map(|&k| p_base[k].abs())
            .fold(0.0, f64::max);
        let c: Vec<f64> = (0..n).map(|j| self.grad[j] * sv[j] / wl).collect();

        // A: an equality row per held DOF (ZeroCone), then the collider rows (NonnegativeCone)
        // `−n·u_v ≤ φ / L`, i.e. `φ + n·Δx_v ≥ 0`.
        let n_eq = st.fixed_list.len();
        let m = n_eq + rows.len();
        let mut eq_row = vec![usize::MAX; n];
        for (r, &d) in st.fixed_list.iter().enumerate() {
            eq_row[d] = r;
        }
        let mut rows_of_vertex: Vec<Vec<usize>> = vec![Vec::new(); st.n_vertices];
        for (r, key) in rows.keys.iter().enumerate() {
            rows_of_vertex[key.vertex as usize].push(r);
        }
        let mut coordinate_of = vec![None; n];
        for i in 0..st.n_vertices {
            let k = st.model.vertex_dof(i);
            for a in 0..3 {
                coordinate_of[k + a] = Some((i, a));
            }
        }
        let mut a_colptr = Vec::with_capacity(n + 1);
        let mut a_rowval = Vec::new();
        let mut a_nzval = Vec::new();
        a_colptr.push(0);
        for j in 0..n {
            if eq_row[j] != usize::MAX {
                a_rowval.push(eq_row[j]);
                a_nzval.push(1.0);
            }
            if let Some((v, axis)) = coordinate_of[j] {
                for &r in &rows_of_vertex[v] {
                    a_rowval.push(n_eq + r);
                    a_nzval.push(-rows.normal[r][axis]);
                }
            }
            a_colptr.push(a_rowval.len());
        }
        let mut b = vec![0.0; m];
        for (r, phi) in rows.phi.iter().enumerate() {
            b[n_eq + r] = phi / st.length;
        }
        let mut cones = vec![SupportedConeT::ZeroConeT(n_eq)];
        if !rows.is_empty() {
            cones.push(SupportedConeT::NonnegativeConeT(rows.len()));
        }
        if !(p_base
            .iter()
            .chain(&c)
            .chain(&a_nzval)
            .chain(&b)
            .all(|v| v.is_finite()))
        {
            return Err(SettleStatus::NonFinite);
        }

        let mut shift = 0.0;
        let mut shifts = 0u32;
        let mut relaxed = false;
        loop {
            let mut p_nzval = p_base.clone();
            for &k in &diagonal_slots {
                p_nzval[k] += shift;
            }
            let b_used: Vec<f64> = if relaxed {
                b.iter()
                    .enumerate()
                    .map(|(r, &v)| if r >= n_eq { v.max(0.0) } else { v })
                    .collect()
            } else {
                b.clone()
            };
            // Reuse the setup (equilibration, KKT pattern, ordering) while the rows are the
            // same: presolve is off and zeros are kept, so the sparsity is fixed.
            let reusable = set.reuse_setup && cache.as_ref().is_some_and(|k| k.keys == rows.keys);
            let mut updated = false;
            if reusable && let Some(cached) = cache.as_mut() {
                let s = &mut cached.solver;
                updated = s.update_P(&p_nzval).is_ok()
                    && s.update_q(&c).is_ok()
                    && s.update_A(&a_nzval).is_ok()
                    && s.update_b(&b_used).is_ok();
            }
            if updated {
                counters.updates.fetch_add(1, Ordering::Relaxed);
            } else {
                let p = CscMatrix::new(n, n, p_colptr.clone(), p_rowval.clone(), p_nzval);
                let a = CscMatrix::new(m, n, a_colptr.clone(), a_rowval.clone(), a_nzval.clone());
                counters.setups.fetch_add(1, Ordering::Relaxed);
                match DefaultSolver::new(&p, &c, &a, &b_used, &cones, clarabel_settings(set)) {
                    Ok(solver) => {
                        *cache = Some(QpCache {
                            solver,
                            keys: rows.keys.clone(),
                        });
                    }
                    Err(_) => {
                        *cache = None;
                        return Err(SettleStatus::FactorizationFailed);
                    }
                }
            }
            let Some(cached) = cache.as_mut() else {
                return Err(SettleStatus::FactorizationFailed);
            };
            let solver = &mut cached.solver;
            solver.solve();
            let solution = &solver.solution;
            report.factorizations += solution.iterations;
            let finite = solution
                .x
                .iter()
                .chain(&solution.z)
                .chain(&solution.s)
                .all(|v| v.is_finite());
            // clarabel's (last) iterate's active set: multiplier above slack (one of them
            // vanishes at the solution). The polish solves the unshifted QP on it exactly and
            // checks its KKT conditions, so it may start from any iterate.
            let active: Vec<usize> = if finite {
                let (z, slack) = (&solution.z[n_eq..], &solution.s[n_eq..]);
                (0..rows.len()).filter(|&r| z[r] > slack[r]).collect()
            } else {
                Vec::new()
            };
            match solution.status {
                SolverStatus::Solved | SolverStatus::AlmostSolved => {
                    if !finite {
                        return Err(SettleStatus::NonFinite);
                    }
                    report.factorizations += 1;
                    if let Some(step) = self.polish(&rows, &active, relaxed) {
                        return Ok(step);
                    }
                    let (z, slack) = (&solution.z[n_eq..], &solution.s[n_eq..]);
                    let dq: Vec<f64> = (0..n)
                        .map(|j| {
                            if st.fixed[j] {
                                0.0
                            } else {
                                solution.x[j] * sv[j]
                            }
                        })
                        .collect();
                    let forces: Vec<f64> = z.iter().map(|zk| zk * st.weight).collect();
                    let in_set = (0..rows.len()).map(|r| z[r] > slack[r]).collect();
                    return Ok(Step::new(st, self.grad, dq, rows, forces, in_set));
                }
                SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                    if relaxed {
                        return Err(SettleStatus::FactorizationFailed);
                    }
                    relaxed = true;
                    report.regularizations += 1;
                }
                SolverStatus::DualInfeasible
                | SolverStatus::AlmostDualInfeasible
                | SolverStatus::MaxIterations
                | SolverStatus::MaxTime
                | SolverStatus::NumericalError
                | SolverStatus::InsufficientProgress
                | SolverStatus::Unsolved
                | SolverStatus::CallbackTerminated => {
                    // Stalled at its accuracy limit (a stiff rod's QP is badly conditioned):
                    // clarabel's iterate's active set, if it yields a KKT point, solves the
                    // QP. Otherwise (and for the other failures) a shifted retry.
                    let stalled = matches!(
                        solution.status,
                        SolverStatus::InsufficientProgress | SolverStatus::NumericalError
                    );
                    if stalled && finite {
                        report.factorizations += 1;
                        if let Some(step) = self.polish(&rows, &active, relaxed) {
                            return Ok(step);
                        }
                    }
                    if shifts >= set.max_regularizations {
                        return Err(SettleStatus::FactorizationFailed);
                    }
                    shifts += 1;
                    report.regularizations += 1;
                    let base = if max_diagonal > 0.0 {
                        max_diagonal
                    } else {
                        1.0
                    };
                    shift = if shift == 0.0 {
                        INITIAL_SHIFT * base
                    } else {
                        shift * 100.0
                    };
                }
            }
        }
    }

    /// The exact solution of the QP with an active set of rows held as equalities, from
    /// `active` (indices into `rows`) corrected by a few active-set rounds: rows whose
    /// linearisation the step would violate join, the row with the most negative multiplier
    /// leaves. The result satisfies the QP's KKT conditions (so it is the QP's solution when
    /// the Hessian is positive definite); `None` unless such a set is found.
    pub(crate) fn polish(&self, rows: &Rows, active: &[usize], relaxed: bool) -> Option<Step> {
        // The exact Lagrangian's Hessian gives SQP its quadratic convergence, and only its
        // restriction to the tangent space of the active set needs to be positive definite
        // (contacts stabilise a strand whose free Hessian is indefinite). Such a step is kept
        // only if it descends on the merit; else the QP's own Hessian, whose steps always do.
        for h in self
            .polish_hessians
            .iter()
            .chain(std::iter::once(self.hessian))
        {
            if let Some(step) = self.polish_with(h, rows, active, relaxed)
                && self.descends(&step)
            {
                return Some(step);
            }
        }
        None
    }

    /// Whether `step` is a descent direction of the merit (with the penalty raised as the line
    /// search will), or too small to matter.
    fn descends(&self, step: &Step) -> bool {
        let st = self.st;
        let rho = self.rho.max(2.0 * step.max_multiplier + 1e-6);
        let slope = step.slope - rho * self.violation / st.length;
        slope < 0.0 || st.max_displacement(&step.dq) <= st.settings.step_tolerance * st.length
    }

    fn polish_with(&self, h: &Band, rows: &Rows, active: &[usize], relaxed: bool) -> Option<Step> {
        let st = self.st;
        let model = st.model;
        let floor = st.weight * st.settings.contact_force_floor;
        // The linearised rows must hold to rounding: a violation the merit would see makes
        // the step useless to the line search.
        let slack_tolerance = 1e-6 * st.settings.penetration_tolerance * st.length;
        let mut active: Vec<usize> = active.to_vec();
        for _round in 0..POLISH_ROUNDS {
            let active_rows: Vec<ActiveRow> = active
                .iter()
                .map(|&r| active_row(rows, r, relaxed))
                .collect();
            let space = TangentSpace::new(self.grad.len(), &st.free, &active_rows, |i| {
                model.vertex_dof(i)
            })?;
            let factor = space.factor(h, PIVOT_TOLERANCE)?;
            let polished = space.solve(h, &factor, self.grad, &active_rows)?;
            let worst = polished
                .multipliers
                .iter()
                .enumerate()
                .filter(|&(_, &l)| l < -floor)
                .min_by(|a, b| a.1.total_cmp(b.1));
            if let Some((k, _)) = worst {
                active.remove(k);
                continue;
            }
            let mut joined = false;
            for r in 0..rows.len() {
                if active.contains(&r) {
                    continue;
                }
                let k = model.vertex_dof(rows.keys[r].vertex as usize);
                let n = rows.normal[r];
                let phi = if relaxed {
                    rows.phi[r].max(0.0)
                } else {
                    rows.phi[r]
                };
                let predicted = phi
                    + n[0] * polished.dq[k]
                    + n[1] * polished.dq[k + 1]
                    + n[2] * polished.dq[k + 2];
                if predicted < -slack_tolerance {
                    active.push(r);
                    joined = true;
                }
            }
            if joined {
                active.sort_unstable();
                continue;
            }
            let mut forces = vec![0.0; rows.len()];
            let mut in_set = vec![false; rows.len()];
            for (&r, &l) in active.iter().zip(&polished.multipliers) {
                forces[r] = l;
                in_set[r] = true;
            }
            return Some(Step::new(
                st,
                self.grad,
                polished.dq,
                rows.clone(),
                forces,
                in_set,
            ));
        }
        None
    }
}

/// The Newton step without inequality rows: the equality-constrained QP solved exactly with
/// the factor of `hessian` on the free DOFs.
pub(crate) fn unconstrained_step<M: RodModel>(
    st: &Strand<'_, M>,
    grad: &[f64],
    hessian: &Band,
    factor: &BandFactor,
) -> Option<Step> {
    let model = st.model;
    let space = TangentSpace::new(grad.len(), &st.free, &[], |i| model.vertex_dof(i))?;
    let p = space.solve(hessian, factor, grad, &[])?;
    Some(Step::new(
        st,
        grad,
        p.dq,
        Rows::default(),
        Vec::new(),
        Vec::new(),
    ))
}

fn clarabel_settings(set: &crate::settings::QpSettings) -> DefaultSettings<f64> {
    let mut settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(set.qp_max_iterations)
        .build()
        .unwrap_or_default();
    // Set after the builder too, so that its failure cannot bring back the defaults (verbose
    // on, presolve on, which forbids data updates).
    settings.verbose = false;
    settings.presolve_enable = false;
    settings.input_sparse_dropzeros = false;
    settings.tol_gap_abs = set.qp_tolerance;
    settings.tol_gap_rel = set.qp_tolerance;
    settings.tol_feas = set.qp_tolerance;
    settings.max_iter = set.qp_max_iterations;
    settings
}
