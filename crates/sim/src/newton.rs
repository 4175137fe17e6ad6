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
//! below the energy's rounding level, a step is accepted if it does not increase the force
//! residual. Pins far from the start are met by a rigid turn of each span between held vertices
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
//! the exact Hessian there has no negative pivot. At a stationary point with a negative pivot
//! (a saddle, e.g. an upright column above Greenhill's load started exactly straight), the
//! settle steps along a direction of negative curvature (the eigenvector of the smallest
//! eigenvalue for systems up to [`NewtonSettings::dense_eigen_limit`] DOFs, else `L⁻ᵀ e_k` from
//! the negative pivot `k`) with a line search on the energy, counts a saddle escape and goes on
//! to the stable equilibrium.
//!
//! # State
//!
//! A [`StrandState`] stores the vertex positions (groom units) and, in
//! [`StrandState::internal`], the model's DOF vector with the position DOFs removed, in DOF
//! order (for DER: one twist angle per edge). A warm start must come from the same model and
//! strand length; an empty `internal` starts the internal DOFs from the rest values. Model
//! frames (DER reference frames) are rebuilt from the warm positions with
//! [`RodModel::initial_frames`].

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use preload_settle::{
    Settle, SettleError, SettleStatus, StrandProblem, StrandReport, StrandSettled, StrandState,
};

use crate::band::Band;
use crate::der::Der;
use crate::linsolve::{FactorError, Inertia, LdltWorkspace, ReducedPattern};
use crate::mass_spring::MassSpring;
use crate::material::{Material, ModelKind};
use crate::model::{ClampSi, RodModel};

/// Consecutive iterations at the rounding floor after which the forces count as converged even
/// if the Newton step still moves (a real residual would have been removed by the first of
/// them; what is left is rounding noise pushed through a nearly singular Hessian).
const FLOOR_STREAK: u32 = 3;

/// A modified (not exact positive definite) Newton step longer than this many times the step
/// cap is not followed at all (Levenberg–Marquardt instead).
const ABSURD_STEP: f64 = 10.0;

/// Inverse iterations refining the LDLᵀ pivot direction of a saddle escape.
const INVERSE_ITERATIONS: usize = 8;

/// Step reductions allowed to a step that is not the exact Newton step at a positive definite
/// Hessian before the next fallback is tried.
const TRUSTED_REDUCTIONS: u32 = 4;

/// Standard gravity, m/s²: the force scale of an unloaded strand's residual.
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// Settings of the Newton settle. Plain data; [`NewtonSettings::validate`] checks them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NewtonSettings {
    /// Force residual tolerance, relative to the strand's weight (see the module docs).
    /// Default 1e-9. Why: a residual `r` leaves a position error of at most about
    /// `N r (qL³/EI) / 3` strand lengths (a force `r W` at each of `N` vertices on a cantilever
    /// of compliance `L³/3EI`), about 2e-6 L for 100 vertices at qL³/EI = 50: well below the
    /// 1e-5 L residual targets of preload, so a settle's own error cannot decide a preload
    /// result. Tighter values are met only down to the rounding floor, which always counts as
    /// converged.
    pub tolerance: f64,
    /// Newton step that counts as "no longer moving", in strand lengths of vertex displacement:
    /// with the forces at their rounding floor (but above `tolerance`), the strand has converged
    /// once the Newton step is below this. Default 1e-10.
    pub step_tolerance: f64,
    /// Newton iteration cap (saddle escapes count as iterations). Default 200.
    pub max_iterations: u32,
    /// Armijo sufficient-decrease constant `c₁` in (0, 1). Default 1e-4.
    pub armijo: f64,
    /// Step reduction factor of the backtracking line search, in (0, 1). Default 0.5.
    pub backtrack: f64,
    /// Step reductions before the line search gives up (status `LineSearchStalled`). Default 50.
    pub max_line_search_steps: u32,
    /// Largest vertex displacement of one Newton step, in strand lengths (longer steps are
    /// scaled down before the line search). Default 0.5.
    pub max_step: f64,
    /// Regularised retries of a factorisation (status `FactorizationFailed` after them).
    /// Default 10.
    pub max_regularizations: u32,
    /// First diagonal shift of a regularised retry, relative to the largest diagonal entry;
    /// every further retry multiplies it by 100. Default 1e-10.
    pub initial_regularization: f64,
    /// Relative pivot tolerance: an LDLᵀ pivot `D_k` counts as positive when
    /// `D_k > pivot_tolerance · |A_kk|`, negative when below `-pivot_tolerance · |A_kk|`.
    /// Default 1e-11.
    pub pivot_tolerance: f64,
    /// Value given to a numerically zero pivot in the modified factorisation used when the
    /// exact Hessian is not positive definite, relative to the largest diagonal entry (see
    /// [`crate::linsolve::LdltWorkspace::modify_pivots`]): stiff, so that the step barely moves
    /// along a symmetry (e.g. the spin of a buckled column about its clamp axis), where the
    /// force is rounding noise. While the residual stalls at a point whose exact Hessian has no
    /// negative pivot, only singular ones (less than halved per iteration, twice in a row), the
    /// floor is divided by 1000 each iteration, down to 1e-16, so that a real but very soft
    /// mode can move. Default 1e-4.
    pub pivot_floor: f64,
    /// First Levenberg–Marquardt damping `σ` (relative to each DOF's diagonal entry) used when
    /// the exact Hessian is not positive definite and its modified factorisation gives no
    /// trustworthy step; divided by 4 after every full step, multiplied by 10 after every
    /// failure. Default 1e-3.
    pub initial_damping: f64,
    /// Trust the modified step (used where the exact Hessian is not positive definite) only if
    /// it moves no vertex by more than 10 step caps and needs at most 4 step reductions, else
    /// go to Levenberg–Marquardt; when false, line search it like the exact step and use
    /// Levenberg–Marquardt only when that fails. Default true: on nearly singular strands far
    /// fewer hit a 200-iteration cap (measured with the former, magnitude-only mass-spring
    /// bending, whose real grooms had free bend azimuths and swivels at straight runs: Sintel
    /// 97 of 228 converged instead of 2, Ratboy 365 of 2,219 instead of 57, Curly-Cue 94 of 98
    /// instead of 10); DER strands rarely get here.
    pub cautious_modified_steps: bool,
    /// Saddle escapes allowed before the status `Unstable`. Default 10.
    pub max_saddle_escapes: u32,
    /// First trial length of a saddle escape: the largest vertex displacement, in strand
    /// lengths. Default 0.1.
    pub escape_step: f64,
    /// Largest free-DOF count for which the escape direction is the dense eigenvector of the
    /// smallest eigenvalue (nalgebra); larger systems use the LDLᵀ pivot direction. Default 1500.
    pub dense_eigen_limit: usize,
    /// Use the exact Hessian for the Newton step whenever it is positive definite (else always
    /// the projected one, which converges linearly where springs are compressed). Default true.
    pub exact_hessian_first: bool,
    /// Take line-search trial points along an arc-length preserving curve (edge lengths change
    /// only to first order) instead of the straight line `q + α d`; used when no vertex but the
    /// root is held (pins keep the straight line, since rebuilding the chain from the root would
    /// move them). Default true: it cuts the iterations of a large-deflection settle from the
    /// rest shape several-fold, because a straight step that rotates stiff edges stretches them.
    pub arc_length_steps: bool,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        NewtonSettings {
            tolerance: 1e-9,
            step_tolerance: 1e-10,
            max_iterations: 200,
            armijo: 1e-4,
            backtrack: 0.5,
            max_line_search_steps: 50,
            max_step: 0.5,
            max_regularizations: 10,
            initial_regularization: 1e-10,
            pivot_tolerance: 1e-11,
            pivot_floor: 1e-4,
            initial_damping: 1e-3,
            cautious_modified_steps: true,
            max_saddle_escapes: 10,
            escape_step: 0.1,
            dense_eigen_limit: 1500,
            exact_hessian_first: true,
            arc_length_steps: true,
        }
    }
}

impl NewtonSettings {
    /// Check every field's range; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("newton.tolerance", self.tolerance),
            ("newton.step_tolerance", self.step_tolerance),
            ("newton.max_step", self.max_step),
            ("newton.initial_regularization", self.initial_regularization),
            ("newton.pivot_tolerance", self.pivot_tolerance),
            ("newton.pivot_floor", self.pivot_floor),
            ("newton.initial_damping", self.initial_damping),
            ("newton.escape_step", self.escape_step),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be finite and positive, got {v}"));
            }
        }
        for (name, v) in [
            ("newton.armijo", self.armijo),
            ("newton.backtrack", self.backtrack),
        ] {
            if !(v > 0.0 && v < 1.0) {
                return Err(format!("{name} must lie in (0, 1), got {v}"));
            }
        }
        if self.max_iterations == 0 {
            return Err("newton.max_iterations must be at least 1".into());
        }
        if self.max_line_search_steps == 0 {
            return Err("newton.max_line_search_steps must be at least 1".into());
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct PatternKey {
    dofs: usize,
    bandwidth: usize,
    fixed: Vec<usize>,
}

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
    patterns: Mutex<HashMap<PatternKey, Arc<ReducedPattern>>>,
    symbolic_analyses: AtomicU64,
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

fn invalid(strand: usize, vertex: Option<usize>, message: impl Into<String>) -> SettleError {
    SettleError::InvalidInput {
        strand,
        vertex,
        message: message.into(),
    }
}

fn finite3(p: &[f64; 3]) -> bool {
    p.iter().all(|v| v.is_finite())
}

/// The rest data of a strand (SI, root on the origin) and its length in metres, with the
/// problem's rest positions, radii, units and clamp validated (errors name the strand and
/// vertex). Shared by every backend that settles through a [`RodModel`].
pub fn prepare_strand_rest<M: RodModel>(
    model: &M,
    problem: &StrandProblem<'_>,
) -> Result<(M::Rest, f64), SettleError> {
    let s = problem.strand;
    let n = problem.rest.len();
    if n < 2 {
        return Err(invalid(
            s,
            None,
            format!("a strand needs at least 2 vertices, got {n}"),
        ));
    }
    let upm = problem.units_per_meter;
    if !(upm.is_finite() && upm > 0.0) {
        return Err(invalid(
            s,
            None,
            format!("units_per_meter must be finite and positive, got {upm}"),
        ));
    }
    if !finite3(&problem.clamp.root) || !finite3(&problem.clamp.tangent) {
        return Err(invalid(s, Some(0), "non-finite clamp"));
    }
    let t = problem.clamp.tangent;
    let tn = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
    if tn.is_nan() || tn <= 0.0 {
        return Err(invalid(s, Some(0), "zero clamp tangent"));
    }
    for (i, p) in problem.rest.iter().enumerate() {
        if !finite3(p) {
            return Err(invalid(s, Some(i), "non-finite rest position"));
        }
    }
    let x0 = problem.rest[0];
    let rest_si: Vec<[f64; 3]> = problem
        .rest
        .iter()
        .map(|p| {
            [
                (p[0] - x0[0]) / upm,
                (p[1] - x0[1]) / upm,
                (p[2] - x0[2]) / upm,
            ]
        })
        .collect();
    let radii_si: Option<Vec<f64>> = match problem.radii {
        Some(r) => {
            if r.len() != n {
                return Err(invalid(
                    s,
                    None,
                    format!("{} radii for {n} vertices", r.len()),
                ));
            }
            Some(r.iter().map(|v| v / upm).collect())
        }
        None => None,
    };
    let clamp = ClampSi {
        root: [0.0; 3],
        tangent: [t[0] / tn, t[1] / tn, t[2] / tn],
    };
    let rest = model
        .prepare(&rest_si, &clamp, radii_si.as_deref())
        .map_err(|e| invalid(s, Some(e.vertex), e.message))?;
    let length: f64 = rest_si
        .windows(2)
        .map(|w| {
            let d = [w[1][0] - w[0][0], w[1][1] - w[0][1], w[1][2] - w[0][2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        })
        .sum();
    Ok((rest, length))
}

/// A starting shape that meets the pins: every span between two held vertices (the root, the
/// pins) is turned rigidly about its first vertex so that its chord points at its end's pin;
/// a span that must get shorter is bowed by a half sine (towards the load, else sideways) of
/// the amplitude that keeps its arc length, one that must get longer is stretched uniformly
/// along the chord; the part after the last pin is turned with the last span.
fn place_pinned(start: &[[f64; 3]], pin_of: &[Option<[f64; 3]>], accel: [f64; 3]) -> Vec<[f64; 3]> {
    use nalgebra::{Rotation3, Vector3};
    let v = |p: [f64; 3]| Vector3::new(p[0], p[1], p[2]);
    let n = start.len();
    let mut out: Vec<Vector3<f64>> = start.iter().map(|p| v(*p)).collect();
    let arc: Vec<f64> = std::iter::once(0.0)
        .chain(start.windows(2).scan(0.0, |acc, w| {
            *acc += (v(w[1]) - v(w[0])).norm();
            Some(*acc)
        }))
        .collect();
    let rotation = |from: Vector3<f64>, to: Vector3<f64>| {
        Rotation3::rotation_between(&from, &to).unwrap_or_else(|| {
            // Opposite directions: a half turn about any perpendicular axis.
            let axis = from
                .cross(&Vector3::x())
                .try_normalize(1e-12)
                .unwrap_or_else(Vector3::y);
            Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), std::f64::consts::PI)
        })
    };
    let mut a = 0;
    let mut turn = Rotation3::identity();
    for p in 1..n {
        let Some(target) = pin_of[p] else { continue };
        let a0 = v(start[a]);
        let c0 = v(start[p]) - a0;
        let c = v(target) - out[a];
        let (l0, l) = (c0.norm(), c.norm());
        if l0 > 0.0 && l > 0.0 {
            turn = rotation(c0, c);
            let dir = c / l;
            let g = v(accel);
            let side = (g - dir * g.dot(&dir))
                .try_normalize(1e-12)
                .or_else(|| dir.cross(&Vector3::x()).try_normalize(1e-12))
                .unwrap_or_else(|| dir.cross(&Vector3::y()).normalize());
            let span = (arc[p] - arc[a]).max(f64::MIN_POSITIVE);
            let amplitude = if l < l0 {
                2.0 / std::f64::consts::PI * (span * (l0 - l)).sqrt()
            } else {
                0.0
            };
            for u in a + 1..p {
                let w = (arc[u] - arc[a]) / span;
                out[u] = out[a]
                    + turn * (v(start[u]) - a0)
                    + dir * (w * (l - l0))
                    + side * (amplitude * (std::f64::consts::PI * w).sin());
            }
        }
        out[p] = v(target);
        a = p;
    }
    if a > 0 {
        let a0 = v(start[a]);
        for u in a + 1..n {
            out[u] = out[a] + turn * (v(start[u]) - a0);
        }
    }
    out.iter().map(|p| [p.x, p.y, p.z]).collect()
}

/// How the exact Hessian at a stationary point looks.
enum Stability {
    /// No negative pivot (positive definite or semi-definite within the pivot tolerance).
    Stable,
    /// A negative pivot: the point is a saddle (or a maximum).
    Indefinite,
}

/// Everything fixed during one strand's iteration.
struct Strand<'a, M: RodModel> {
    model: &'a M,
    rest: &'a M::Rest,
    settings: &'a NewtonSettings,
    pattern: &'a ReducedPattern,
    /// External force on every DOF (zero on internal DOFs), N.
    force: Vec<f64>,
    /// Whether each DOF is a vertex coordinate.
    is_position: Vec<bool>,
    /// Residual scale of each DOF: W for coordinates, W L for internal DOFs.
    scale: Vec<f64>,
    length: f64,
    n_vertices: usize,
    /// Whether trial points follow the arc-length preserving curve (the held vertices are a
    /// prefix from the root).
    retract: bool,
    /// The last vertex of the held prefix (0: only the root); the curve starts there.
    held_prefix: usize,
}

impl<M: RodModel> Strand<'_, M> {
    fn external_energy(&self, q: &[f64]) -> (f64, f64) {
        let mut e = 0.0;
        let mut magnitude = 0.0;
        for (qi, fi) in q.iter().zip(&self.force) {
            e -= fi * qi;
            magnitude += (fi * qi).abs();
        }
        (e, magnitude)
    }

    fn energy(&self, frames: &M::Frames, q: &[f64]) -> f64 {
        self.model.energy(self.rest, frames, q) + self.external_energy(q).0
    }

    /// Total energy and its gradient (`∇E_int − f`).
    fn gradient(&self, frames: &M::Frames, q: &[f64], grad: &mut [f64]) -> f64 {
        grad.iter_mut().for_each(|g| *g = 0.0);
        let e = self.model.gradient(self.rest, frames, q, grad);
        for (g, f) in grad.iter_mut().zip(&self.force) {
            *g -= f;
        }
        e + self.external_energy(q).0
    }

    /// The rounding level of the total energy at `q`.
    fn energy_noise(&self, frames: &M::Frames, q: &[f64]) -> f64 {
        let internal = self.model.energy(self.rest, frames, q).abs();
        64.0 * f64::EPSILON * (internal + self.external_energy(q).1)
    }

    /// The relative residual, and whether every free DOF is within tolerance, or within its
    /// rounding floor `16 ε (|f_i| + Σ_j |H_ij| |q_j|)` (from the exact Hessian `hess` at `q`).
    fn residual(&self, grad: &[f64], hess: &Band, q: &[f64]) -> ResidualCheck {
        let bw = hess.bandwidth();
        let n = q.len();
        let mut check = ResidualCheck {
            worst: 0.0,
            within_tolerance: true,
            within_floor: true,
        };
        for &d in self.pattern.free_dofs() {
            let r = grad[d].abs() / self.scale[d];
            check.worst = check.worst.max(r);
            if r > self.settings.tolerance {
                check.within_tolerance = false;
                let lo = d.saturating_sub(bw);
                let hi = (d + bw).min(n - 1);
                let mut row = self.force[d].abs();
                for (j, qj) in q.iter().enumerate().take(hi + 1).skip(lo) {
                    row += hess.get(d, j).abs() * qj.abs();
                }
                if grad[d].abs() > 16.0 * f64::EPSILON * row {
                    check.within_floor = false;
                }
            }
        }
        check
    }

    fn residual_norm(&self, grad: &[f64]) -> f64 {
        self.pattern
            .free_dofs()
            .iter()
            .map(|&d| grad[d].abs() / self.scale[d])
            .fold(0.0, f64::max)
    }

    /// The trial point `q + α d`, along an arc-length preserving curve when `retract` is set:
    /// each edge vector `e + α Δe` is rescaled to the length `|e| + α ê·Δe` (its first-order
    /// length change), and the vertices are rebuilt from the root. The curve has the same
    /// tangent `d` at `α = 0` (so the Armijo slope `gᵀd` holds) but does not stretch the edges
    /// to second order in the rotation, which a straight line does: with stiff stretching, that
    /// stretch energy would cut every large rotation step down to a sliver.
    fn trial_point(&self, q: &[f64], d: &[f64], alpha: f64, out: &mut [f64]) {
        for ((t, qi), di) in out.iter_mut().zip(q).zip(d) {
            *t = qi + alpha * di;
        }
        if !self.retract {
            return;
        }
        let model = self.model;
        let start = self.held_prefix;
        let mut prev_new = {
            let k = model.vertex_dof(start);
            [out[k], out[k + 1], out[k + 2]]
        };
        for i in start..self.n_vertices - 1 {
            let (ka, kb) = (model.vertex_dof(i), model.vertex_dof(i + 1));
            let e = [q[kb] - q[ka], q[kb + 1] - q[ka + 1], q[kb + 2] - q[ka + 2]];
            let de = [d[kb] - d[ka], d[kb + 1] - d[ka + 1], d[kb + 2] - d[ka + 2]];
            let len = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
            let moved = [
                e[0] + alpha * de[0],
                e[1] + alpha * de[1],
                e[2] + alpha * de[2],
            ];
            let moved_len =
                (moved[0] * moved[0] + moved[1] * moved[1] + moved[2] * moved[2]).sqrt();
            let target = if len > 0.0 {
                let rate = (e[0] * de[0] + e[1] * de[1] + e[2] * de[2]) / len;
                (len + alpha * rate).clamp(0.5 * len, 2.0 * len)
            } else {
                moved_len
            };
            let f = if moved_len > 0.0 {
                target / moved_len
            } else {
                1.0
            };
            for c in 0..3 {
                prev_new[c] += f * moved[c];
            }
            out[kb..kb + 3].copy_from_slice(&prev_new);
        }
    }

    /// Largest vertex displacement of the DOF step `d`, m.
    fn max_displacement(&self, d: &[f64]) -> f64 {
        (0..self.n_vertices)
            .map(|i| {
                let k = self.model.vertex_dof(i);
                (d[k] * d[k] + d[k + 1] * d[k + 1] + d[k + 2] * d[k + 2]).sqrt()
            })
            .fold(0.0, f64::max)
    }
}

/// The outcome of a residual check.
struct ResidualCheck {
    /// Largest relative residual over the free DOFs.
    worst: f64,
    /// Every free DOF below the tolerance.
    within_tolerance: bool,
    /// Every free DOF below the tolerance or its rounding floor.
    within_floor: bool,
}

/// Mutable iteration state of one strand.
struct Iterate<F> {
    q: Vec<f64>,
    frames: F,
    energy: f64,
    grad: Vec<f64>,
}

impl<M: RodModel> NewtonSettle<M> {
    /// A Newton settle over `model`. The settings are checked when a strand is settled
    /// ([`SettleError::Unsupported`] if invalid).
    pub fn new(model: M, settings: NewtonSettings) -> NewtonSettle<M> {
        NewtonSettle {
            model,
            settings,
            patterns: Mutex::new(HashMap::new()),
            symbolic_analyses: AtomicU64::new(0),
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

    /// How many symbolic factorisations this settle has computed (one per distinct pattern).
    pub fn symbolic_analyses(&self) -> u64 {
        self.symbolic_analyses.load(Ordering::Relaxed)
    }

    /// The cached pattern for a DOF count, bandwidth and sorted fixed DOF list.
    fn pattern(
        &self,
        dofs: usize,
        bandwidth: usize,
        fixed: Vec<usize>,
    ) -> Option<Arc<ReducedPattern>> {
        let key = PatternKey {
            dofs,
            bandwidth,
            fixed,
        };
        if let Some(p) = self.patterns.lock().ok()?.get(&key) {
            return Some(Arc::clone(p));
        }
        // Analyse outside the lock; if two threads race on a new pattern, the first insert wins
        // and both count (an analysis did happen twice).
        let p = Arc::new(ReducedPattern::new(dofs, bandwidth, &key.fixed)?);
        self.symbolic_analyses.fetch_add(1, Ordering::Relaxed);
        let mut map = self.patterns.lock().ok()?;
        Some(Arc::clone(map.entry(key).or_insert(p)))
    }

    fn solve(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        self.settings.validate().map_err(SettleError::Unsupported)?;
        let s = problem.strand;
        let load = problem.load;
        if !(load.gravity.iter().all(|v| v.is_finite()) && load.factor.is_finite()) {
            return Err(invalid(s, None, "non-finite load"));
        }
        let (rest, length) = prepare_strand_rest(&self.model, problem)?;
        let model = &self.model;
        let n_vertices = model.vertex_count(&rest);
        let n_dofs = model.dof_count(&rest);
        let upm = problem.units_per_meter;
        let root = problem.clamp.root;
        let to_si = |p: &[f64; 3]| {
            [
                (p[0] - root[0]) / upm,
                (p[1] - root[1]) / upm,
                (p[2] - root[2]) / upm,
            ]
        };

        let mut is_position = vec![false; n_dofs];
        for i in 0..n_vertices {
            let k = model.vertex_dof(i);
            is_position[k..k + 3].iter_mut().for_each(|p| *p = true);
        }

        // Starting point: the rest configuration, or the warm state.
        let rest_q = model.rest_dofs(&rest);
        let mut q = rest_q.clone();
        if let Some(w) = warm {
            load_warm_start(model, s, w, &to_si, &is_position, &mut q)?;
            // Re-chained start (see `rebuild_with_rest_lengths`), kept when its total energy is
            // lower: a real equilibrium of the same rest shape stays untouched.
            if let Some(prefix) = held_prefix(problem.pins) {
                let mut rebuilt = q.clone();
                rebuild_with_rest_lengths(model, &rest_q, &mut rebuilt, n_vertices, prefix);
                let masses = model.vertex_masses(&rest);
                let a = problem.load.acceleration();
                let total = |q: &[f64]| {
                    let frames = model.initial_frames(&rest, q);
                    let external: f64 = (0..n_vertices)
                        .map(|i| {
                            let k = model.vertex_dof(i);
                            masses[i] * (a[0] * q[k] + a[1] * q[k + 1] + a[2] * q[k + 2])
                        })
                        .sum();
                    model.energy(&rest, &frames, q) - external
                };
                if total(&rebuilt) < total(&q) {
                    q = rebuilt;
                }
            }
        }

        // Dirichlet DOFs: the clamp (at its rest values) and the pins.
        let mut fixed = model.clamped_dofs(&rest);
        for &d in &fixed {
            if d >= n_dofs {
                return Err(SettleError::Unsupported(format!(
                    "model clamps DOF {d} of {n_dofs}"
                )));
            }
            q[d] = rest_q[d];
        }
        let clamped = fixed.clone();
        let mut pinned = vec![false; n_vertices];
        for pin in problem.pins {
            let v = pin.vertex;
            if v == 0 || v >= n_vertices {
                return Err(invalid(
                    s,
                    Some(v),
                    format!("pin vertex {v} out of range 1..{n_vertices}"),
                ));
            }
            if pinned[v] {
                return Err(invalid(s, Some(v), "vertex pinned twice"));
            }
            if !finite3(&pin.position) {
                return Err(invalid(s, Some(v), "non-finite pin position"));
            }
            pinned[v] = true;
        }
        // Move the pinned vertices to their pins, and the free ones with them (a pin far from
        // the start would otherwise begin the iteration with one wildly stretched segment).
        let mut pin_of = vec![None; n_vertices];
        for pin in problem.pins {
            pin_of[pin.vertex] = Some(to_si(&pin.position));
        }
        if problem.pins.iter().any(|p| p.vertex < n_vertices) {
            let start: Vec<[f64; 3]> = (0..n_vertices)
                .map(|i| {
                    let k = model.vertex_dof(i);
                    [q[k], q[k + 1], q[k + 2]]
                })
                .collect();
            let placed = place_pinned(&start, &pin_of, load.acceleration());
            for (i, p) in placed.iter().enumerate() {
                let k = model.vertex_dof(i);
                q[k..k + 3].copy_from_slice(p);
            }
        }
        for pin in problem.pins {
            let k = model.vertex_dof(pin.vertex);
            for c in 0..3 {
                // A clamped DOF stays at the clamp.
                if clamped.contains(&(k + c)) {
                    q[k + c] = rest_q[k + c];
                } else {
                    fixed.push(k + c);
                }
            }
        }
        fixed.sort_unstable();
        fixed.dedup();

        let masses = model.vertex_masses(&rest);
        let a = load.acceleration();
        let a_norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let mut force = vec![0.0; n_dofs];
        for (i, m) in masses.iter().enumerate() {
            let k = model.vertex_dof(i);
            for c in 0..3 {
                force[k + c] = m * a[c];
            }
        }
        let total_mass: f64 = masses.iter().sum();
        let weight = total_mass
            * if a_norm > 0.0 {
                a_norm
            } else {
                STANDARD_GRAVITY
            };
        let scale: Vec<f64> = is_position
            .iter()
            .map(|&p| if p { weight } else { weight * length })
            .collect();

        let pattern = self
            .pattern(n_dofs, model.bandwidth(), fixed)
            .ok_or_else(|| SettleError::Unsupported("sparse symbolic analysis failed".into()))?;
        let strand = Strand {
            model,
            rest: &rest,
            settings: &self.settings,
            pattern: &pattern,
            force,
            is_position,
            scale,
            length,
            n_vertices,
            retract: self.settings.arc_length_steps && held_prefix(problem.pins).is_some(),
            held_prefix: held_prefix(problem.pins).unwrap_or(0),
        };
        let (q, report) = self.iterate(&strand, q);

        let positions = (0..n_vertices)
            .map(|i| {
                let k = model.vertex_dof(i);
                [
                    q[k] * upm + root[0],
                    q[k + 1] * upm + root[1],
                    q[k + 2] * upm + root[2],
                ]
            })
            .collect();
        let internal = (0..n_dofs)
            .filter(|&d| !strand.is_position[d])
            .map(|d| q[d])
            .collect();
        Ok(StrandSettled {
            state: StrandState {
                positions,
                internal,
            },
            report,
        })
    }

    /// The Newton loop from `q`; returns the last iterate and the report.
    fn iterate(&self, st: &Strand<'_, M>, q: Vec<f64>) -> (Vec<f64>, StrandReport) {
        let model = st.model;
        let set = st.settings;
        let pattern = st.pattern;
        let free = pattern.free_dofs();
        let n_dofs = q.len();
        let mut report = StrandReport::default();
        let mut ws = LdltWorkspace::new(pattern);
        let mut exact_band = Band::zeros(n_dofs, model.bandwidth());
        let mut projected_band = Band::zeros(n_dofs, model.bandwidth());
        let frames = model.initial_frames(st.rest, &q);
        let mut grad = vec![0.0; n_dofs];
        let energy = st.gradient(&frames, &q, &mut grad);
        let mut it = Iterate {
            q,
            frames,
            energy,
            grad,
        };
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
            model.hessian(st.rest, &it.frames, &it.q, false, &mut exact_band);
            if !exact_band.raw().iter().all(|v| v.is_finite()) {
                break SettleStatus::NonFinite;
            }
            ws.load(pattern, &exact_band, 0.0);
            report.factorizations += 1;
            let exact = ws.factor(pattern, set.pivot_tolerance);
            let exact_pd = matches!(exact, Ok(i) if i.is_positive_definite());
            let check = st.residual(&it.grad, &exact_band, &it.q);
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
                    Stability::Indefinite => {
                        if report.saddle_escapes >= set.max_saddle_escapes
                            || iterations >= set.max_iterations
                        {
                            break SettleStatus::Unstable;
                        }
                        match self.escape(st, &mut ws, &exact_band, &mut it, &mut report) {
                            Escape::Moved => {
                                report.saddle_escapes += 1;
                                iterations += 1;
                                continue;
                            }
                            Escape::Stable => break SettleStatus::Converged,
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
                    &mut report,
                );
            }
            if !moved {
                projected_band.clear();
                model.hessian(st.rest, &it.frames, &it.q, true, &mut projected_band);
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
        (it.q, report)
    }

    /// Whether the exact Hessian (in `band`, with factorisation result `exact`) has a negative
    /// eigenvalue.
    fn stability(
        &self,
        pattern: &ReducedPattern,
        ws: &mut LdltWorkspace,
        band: &Band,
        exact: Result<Inertia, FactorError>,
        report: &mut StrandReport,
    ) -> Stability {
        let set = &self.settings;
        match exact {
            Ok(inertia) if inertia.negative == 0 => Stability::Stable,
            Ok(_) => {
                // Leave the exact factorisation in `ws` for the escape direction.
                ws.load(pattern, band, 0.0);
                report.factorizations += 1;
                let _ = ws.factor(pattern, set.pivot_tolerance);
                Stability::Indefinite
            }
            Err(_) => {
                // Singular: decide with a tiny shift whether a negative pivot hides behind the
                // zero one.
                ws.load(pattern, band, 0.0);
                let shift = set.pivot_tolerance * ws.max_abs_diagonal(pattern);
                ws.load(pattern, band, shift);
                report.factorizations += 1;
                match ws.factor(pattern, set.pivot_tolerance) {
                    Ok(i) if i.negative == 0 => Stability::Stable,
                    _ => Stability::Indefinite,
                }
            }
        }
    }

    /// Levenberg–Marquardt steps on the exact Hessian in `band` (not positive definite):
    /// solve `(H + σ D) p = -g` with the Marquardt scaling `D = diag |H|` (a positive definite
    /// shift, grown 10× until it is), and accept `p` (along the arc-length curve) when the
    /// energy decrease is at least 1e-4 of the quadratic model's; `σ` shrinks 3× after a step
    /// the model predicted well (ratio > 0.75), grows 2× after a poor one (< 0.25) and 4× after
    /// a rejected one. A negative curvature direction is taken at the rate `1 / (σ D - |λ|)`,
    /// so `σ` settles just above it and the step leaves a saddle quickly. Returns whether a step
    /// was taken (within `max_regularizations` tries).
    #[allow(clippy::too_many_arguments)]
    fn levenberg_marquardt(
        &self,
        st: &Strand<'_, M>,
        ws: &mut LdltWorkspace,
        band: &Band,
        it: &mut Iterate<M::Frames>,
        sigma: &mut f64,
        rhs: &mut [f64],
        step: &mut [f64],
        report: &mut StrandReport,
    ) -> bool {
        let set = &self.settings;
        let pattern = st.pattern;
        let model = st.model;
        let n = it.q.len();
        let noise = st.energy_noise(&it.frames, &it.q);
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
            st.trial_point(&it.q, step, 1.0, &mut trial);
            let frames = model.transport_frames(st.rest, &it.frames, &it.q, &trial);
            let e = st.energy(&frames, &trial);
            let actual = it.energy - e;
            let accept = if !e.is_finite() {
                false
            } else if predicted <= noise && actual.abs() <= noise {
                // Below the energy's rounding: accept if the forces do not grow.
                let _ = st.gradient(&frames, &trial, &mut trial_grad);
                st.residual_norm(&trial_grad) <= st.residual_norm(&it.grad)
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
                let e = st.gradient(&frames, &trial, &mut trial_grad);
                std::mem::swap(&mut it.q, &mut trial);
                std::mem::swap(&mut it.grad, &mut trial_grad);
                it.frames = frames;
                it.energy = e;
                return true;
            }
            report.line_search_steps += 1;
            *sigma = (*sigma * 4.0).min(1e12);
        }
        false
    }

    /// Solve for the Newton step `-A⁻¹ g` on the free DOFs with the factorisation in `ws` and
    /// scatter it into `step`; false if it is not finite.
    fn solve_step(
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
    fn search_along(
        &self,
        st: &Strand<'_, M>,
        it: &mut Iterate<M::Frames>,
        step: &mut [f64],
        max_move: f64,
        max_reductions: u32,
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
        slope < 0.0 && self.line_search(st, it, step, slope, max_reductions, report)
    }

    /// Factor the projected Hessian in `band`, shifting the diagonal until every pivot is
    /// positive. Returns false when even the largest shift fails.
    fn factor_regularized(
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
    fn line_search(
        &self,
        st: &Strand<'_, M>,
        it: &mut Iterate<M::Frames>,
        step: &[f64],
        slope: f64,
        max_reductions: u32,
        report: &mut StrandReport,
    ) -> bool {
        let set = &self.settings;
        let model = st.model;
        let noise = st.energy_noise(&it.frames, &it.q);
        let mut alpha = 1.0;
        let mut trial = vec![0.0; it.q.len()];
        let mut trial_grad = vec![0.0; it.q.len()];
        for _ in 0..=max_reductions {
            st.trial_point(&it.q, step, alpha, &mut trial);
            let frames = model.transport_frames(st.rest, &it.frames, &it.q, &trial);
            let e = st.energy(&frames, &trial);
            let accepted = if !e.is_finite() {
                false
            } else if e <= it.energy + set.armijo * alpha * slope {
                true
            } else if (alpha * slope).abs() <= noise && e - it.energy <= noise {
                // The energy cannot resolve this step: accept it if the forces do not grow.
                let _ = st.gradient(&frames, &trial, &mut trial_grad);
                st.residual_norm(&trial_grad) <= st.residual_norm(&it.grad)
            } else {
                false
            };
            if accepted {
                let e = st.gradient(&frames, &trial, &mut trial_grad);
                std::mem::swap(&mut it.q, &mut trial);
                std::mem::swap(&mut it.grad, &mut trial_grad);
                it.frames = frames;
                it.energy = e;
                return true;
            }
            alpha *= set.backtrack;
            report.line_search_steps += 1;
        }
        false
    }

    /// Leave a saddle along a direction of negative curvature of the exact Hessian in `band`
    /// (the LDLᵀ of `ws` holds a factorisation of it, possibly shifted, with a negative pivot).
    fn escape(
        &self,
        st: &Strand<'_, M>,
        ws: &mut LdltWorkspace,
        band: &Band,
        it: &mut Iterate<M::Frames>,
        report: &mut StrandReport,
    ) -> Escape {
        let set = &self.settings;
        let pattern = st.pattern;
        let free = pattern.free_dofs();
        let nf = free.len();
        let n_dofs = it.q.len();
        let direction: Vec<f64> = if nf <= set.dense_eigen_limit {
            let mut m = nalgebra::DMatrix::<f64>::zeros(nf, nf);
            for (a, &da) in free.iter().enumerate() {
                for (b, &db) in free.iter().enumerate() {
                    m[(a, b)] = band.get(da, db);
                }
            }
            let norm = m.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let eig = nalgebra::SymmetricEigen::new(m);
            let (k, lambda) = eig.eigenvalues.iter().copied().enumerate().fold(
                (0, f64::INFINITY),
                |b, (i, v)| if v < b.1 { (i, v) } else { b },
            );
            // Eigenvalues are accurate to about ε‖H‖: anything above that is not negative.
            if lambda.is_nan() || lambda >= -1e3 * f64::EPSILON * norm {
                return Escape::Stable;
            }
            eig.eigenvectors.column(k).iter().copied().collect()
        } else {
            // The factor in `ws` has a negative pivot (that is why we are here).
            let Ok(inertia) = ws.factor(pattern, set.pivot_tolerance) else {
                return Escape::Failed;
            };
            report.factorizations += 1;
            let Some(mut v) = ws.pivot_direction(pattern, inertia.min_index) else {
                return Escape::Failed;
            };
            // `L⁻ᵀ e_k` has negative curvature but may be far from the lowest mode; refine it
            // by inverse iteration with the shift 2 vᵀHv/vᵀv (below the curvature found, so the
            // iteration is drawn to the most negative eigenvalues).
            let rayleigh = |v: &[f64]| {
                let mut full = vec![0.0; n_dofs];
                for (&d, x) in free.iter().zip(v) {
                    full[d] = *x;
                }
                let mut hv = vec![0.0; n_dofs];
                band.mul_vec(&full, &mut hv);
                let vhv: f64 = full.iter().zip(&hv).map(|(a, b)| a * b).sum();
                vhv / v.iter().map(|x| x * x).sum::<f64>()
            };
            let shift = 2.0 * rayleigh(&v);
            if shift < 0.0 {
                ws.load(pattern, band, -shift);
                report.factorizations += 1;
                if ws.factor(pattern, set.pivot_tolerance).is_ok() {
                    for _ in 0..INVERSE_ITERATIONS {
                        let mut w = v.clone();
                        if !ws.solve_in_place(pattern, &mut w) {
                            break;
                        }
                        let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
                        if !(norm.is_finite() && norm > 0.0) {
                            break;
                        }
                        w.iter_mut().for_each(|x| *x /= norm);
                        if rayleigh(&w) >= 0.0 {
                            break;
                        }
                        v = w;
                    }
                }
            }
            v
        };
        let mut v = vec![0.0; n_dofs];
        for (&d, x) in free.iter().zip(&direction) {
            v[d] = *x;
        }
        let mut hv = vec![0.0; n_dofs];
        band.mul_vec(&v, &mut hv);
        let curvature: f64 = v.iter().zip(&hv).map(|(a, b)| a * b).sum();
        if curvature.is_nan() || curvature >= 0.0 {
            return Escape::Failed;
        }
        // Downhill sign; at an exact saddle the gradient is rounding noise, so break the tie by
        // making the largest component positive (deterministic).
        let slope: f64 = v.iter().zip(&it.grad).map(|(a, b)| a * b).sum();
        let largest = v
            .iter()
            .copied()
            .fold(0.0, |b: f64, x| if x.abs() > b.abs() { x } else { b });
        let flip = if slope.abs() > 0.0 && slope.abs() > 1e-12 * curvature.abs() {
            slope > 0.0
        } else {
            largest < 0.0
        };
        if flip {
            v.iter_mut().for_each(|x| *x = -*x);
        }
        let slope = -slope.abs();
        let moved = st.max_displacement(&v);
        if moved.is_nan() || moved <= 0.0 {
            return Escape::Failed;
        }
        let mut alpha = set.escape_step * st.length / moved;
        let model = st.model;
        let mut trial = vec![0.0; n_dofs];
        for _ in 0..=set.max_line_search_steps {
            for ((t, q), d) in trial.iter_mut().zip(&it.q).zip(&v) {
                *t = q + alpha * d;
            }
            let frames = model.transport_frames(st.rest, &it.frames, &it.q, &trial);
            let e = st.energy(&frames, &trial);
            let predicted = alpha * slope + 0.5 * alpha * alpha * curvature;
            if e.is_finite() && e < it.energy && e <= it.energy + set.armijo * predicted {
                let mut g = vec![0.0; n_dofs];
                let e = st.gradient(&frames, &trial, &mut g);
                it.q = trial;
                it.grad = g;
                it.frames = frames;
                it.energy = e;
                return Escape::Moved;
            }
            alpha *= set.backtrack;
            report.line_search_steps += 1;
        }
        Escape::Failed
    }
}

enum Escape {
    Moved,
    Stable,
    Failed,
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
        self.solve(problem, warm)
    }

    fn vertex_masses(&self, problem: &StrandProblem<'_>) -> Option<Vec<f64>> {
        let (rest, _) = prepare_strand_rest(&self.model, problem).ok()?;
        Some(self.model.vertex_masses(&rest))
    }
}

/// Re-chain a warm start from the root with the current rest edge lengths, keeping the warm
/// edge directions.
///
/// Why: a warm start is the equilibrium of the previous rest shape. When the caller changed the
/// rest lengths (a preload update stretches edges by `F⁻¹`), the old positions strain every edge
/// against the new rest lengths, and stretching is stiffer than bending by `EA L²/EI ~ 1e7`: the
/// Newton iteration then spends hundreds of iterations unwinding that strain through the
/// arc-length preserving line search (measured: 600 iterations against 4 from the rebuilt start,
/// on a wavy strand during the fast preload). Keeping directions and taking lengths from the rest
/// shape removes the stretch error and keeps the bending state. Only when the pins are a prefix
/// from the root (the chain starts after them): re-chaining moves every later vertex, and a
/// pinned vertex must stay where it is pinned.
pub fn rebuild_with_rest_lengths<M: RodModel>(
    model: &M,
    rest_q: &[f64],
    q: &mut [f64],
    n_vertices: usize,
    prefix: usize,
) {
    for i in prefix..n_vertices.saturating_sub(1) {
        let (a, b) = (model.vertex_dof(i), model.vertex_dof(i + 1));
        let rest_edge: f64 = (0..3)
            .map(|c| (rest_q[b + c] - rest_q[a + c]).powi(2))
            .sum::<f64>()
            .sqrt();
        let d = [q[b] - q[a], q[b + 1] - q[a + 1], q[b + 2] - q[a + 2]];
        let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            // A collapsed warm edge has no direction to keep: leave the rest of the chain as it was.
            return;
        }
        for c in 0..3 {
            q[b + c] = q[a + c] + d[c] / norm * rest_edge;
        }
    }
}

/// When the pins hold exactly the vertices `1..=k` (a prefix from the root, as the preload
/// fail-safe and the artist map produce), `Some(k)` (`Some(0)` without pins); else `None`.
pub fn held_prefix(pins: &[preload_settle::Pin]) -> Option<usize> {
    pins.iter()
        .enumerate()
        .all(|(i, p)| p.vertex == i + 1)
        .then_some(pins.len())
}

/// Copy a warm state into the DOF vector `q`: positions through `to_si`, then the internal DOFs
/// (all non-position DOFs, in DOF order; an empty `internal` keeps their rest values). Shared by
/// every backend that settles a [`RodModel`], so warm states mean the same thing to all of them.
pub fn load_warm_start<M: RodModel>(
    model: &M,
    strand: usize,
    warm: &StrandState,
    to_si: &dyn Fn(&[f64; 3]) -> [f64; 3],
    is_position: &[bool],
    q: &mut [f64],
) -> Result<(), SettleError> {
    let s = strand;
    let n_vertices = is_position.iter().filter(|&&p| p).count() / 3;
    if warm.positions.len() != n_vertices {
        return Err(invalid(
            s,
            None,
            format!(
                "warm start has {} positions for {n_vertices} vertices",
                warm.positions.len()
            ),
        ));
    }
    for (i, p) in warm.positions.iter().enumerate() {
        if !finite3(p) {
            return Err(invalid(s, Some(i), "non-finite warm-start position"));
        }
        let k = model.vertex_dof(i);
        q[k..k + 3].copy_from_slice(&to_si(p));
    }
    if !warm.internal.is_empty() {
        let internal: Vec<usize> = (0..q.len()).filter(|&d| !is_position[d]).collect();
        if warm.internal.len() != internal.len() {
            return Err(invalid(
                s,
                None,
                format!(
                    "warm start has {} internal DOFs, the model has {}",
                    warm.internal.len(),
                    internal.len()
                ),
            ));
        }
        for (&d, &v) in internal.iter().zip(&warm.internal) {
            if !v.is_finite() {
                return Err(invalid(s, None, "non-finite warm-start internal DOF"));
            }
            q[d] = v;
        }
    }
    Ok(())
}
