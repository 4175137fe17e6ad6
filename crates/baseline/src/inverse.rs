//! Inverse statics: the rest strains that make the goal an equilibrium, directly.
//!
//! # DER (exact, one tip-to-root pass)
//!
//! The DER energy depends on positions only through the edge vectors, so the net force on the
//! vertices distal to edge `j` is `∂E/∂e_j`, and equilibrium is `∂E/∂e_j = F_j` (the load on the
//! vertices beyond edge `j`) and `∂E/∂θ_j = 0`, for every edge. The goal is taken with its
//! Bishop frames (started from the clamp frame) as material frames, `θ = 0`.
//!
//! - **Rest lengths.** Bending and twisting gradients are perpendicular to the edge (they depend
//!   on `e_j` through its direction only), so the tangential balance is the stretch alone:
//!   `EA (l_j/l̄_j - 1) = t_j·a (½ μ_j l̄_j + Σ_{k>j} μ_k l̄_k)`, `a` the gravity, `μ` the mass per
//!   length (the masses follow the rest lengths). Tip to root, each is a quadratic in `l̄_j`
//!   with the distal rest lengths known, solved in closed form.
//! - **Rest curvatures and twists.** A hinge's gradient is linear in its moments
//!   `c_{j,k} = B_k (κ_{j,k} - κ̄_{j,k}) / 2l̄` and `τ = GJ (m - m̄) / l̄`
//!   ([`preload_sim::der::HingeMomentMap`]). Edge `j`'s transverse balance (2 equations) and
//!   twist balance (1) involve hinge `j` (whose second edge is `j`) and hinge `j + 1` (whose
//!   first edge is `j`). With the rest curvature taken equal in both frames of a hinge, as it is
//!   for every rest shape made of positions (Bishop frames turn about the curvature binormal),
//!   hinge `j` has 3 unknown moments: tip to root, each edge gives a 3 × 3 system for its hinge,
//!   with the distal hinge known. Then `κ̄ = κ - 2 l̄ c / B` and `m̄ = m - l̄ τ / GJ`.
//!
//! This is the exact discrete balance of the model: the goal's residual force under the
//! computed strains is rounding (checked and reported per strand).
//!
//! # Mass-spring (Newton on the force balance in the rest positions)
//!
//! The mass-spring model is positions-only: every rest quantity (edge rest lengths, rest edge
//! directions of its direction springs, torsion rest lengths, masses) follows from the rest
//! positions `X`, so its rest strains are carried as positions, exactly. The inverse statics
//! solves the free vertices' force balance at the goal,
//! `R(X) = ∇_q E(x_goal; X) - m(X) a = 0` (`3(n - 1)` equations in the `3(n - 1)` free rest
//! coordinates), by Newton's method from `X = x_goal` with `dR/dX` from the model's mixed
//! derivatives ([`crate::mixed`]), damped (Levenberg–Marquardt) when a full step does not
//! reduce `|R|`.
//!
//! The system is square and, at the goal, regular: each edge spring carries the tension along
//! its edge (its rest length), and each hinge's direction spring a transverse force of either
//! sign in both directions (its rest outgoing direction); the root's direction spring holds the
//! moment of the weight about the clamp even though the goal's first edge lies on the clamp
//! line. (The former model's bending elements, length springs across a hinge and altitude
//! springs, exerted forces along fixed goal directions or none at all where the goal is
//! straight, so no rest shape held a loaded goal.) Newton converges in a few iterations for
//! hair; the residual force of the goal under the result is reported per strand.
//!
//! # Carrying the strains
//!
//! The strains are returned as data ([`StrandStrains`]) for the override models of
//! [`crate::overrides`], which carry them into the model exactly; that is the honest verify
//! ([`crate::OverrideSettle`]). Rest positions are reconstructed too, for writing files and for
//! the plain verify:
//!
//! - DER: the polyline with the rest lengths and whose Bishop-frame turning vectors are the rest
//!   curvatures (`|κb| = 2 tan(φ/2)`), started from the clamp. It reproduces rest lengths and
//!   curvatures to rounding ([`crate::StrandBaselineReport::positions_strain_error`]), but not
//!   the rest twist: the Bishop frames of positions have none. Where the goal needs a twisting
//!   moment (any non-planar goal, or a planar one whose plane does not contain gravity), the
//!   plain verify of the positions misses by that twist; where it does not (a planar goal in a
//!   vertical plane, e.g. the cantilever), positions are exact.
//! - Mass-spring: the rest positions are the result itself (above), so the plain verify and the
//!   strains verify settle the same rest shape.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use preload_groom::Groom;
use preload_settle::Load;
use preload_sim::der::{DerRest, DerStrains, HingeMomentMap};
use preload_sim::newton::STANDARD_GRAVITY;
use preload_sim::{Der, MassSpring, Material, ModelKind, NewtonSettings, RodModel};
use rayon::prelude::*;
use std::time::Instant;

use crate::mixed::MixedDerivatives;
use crate::overrides::{MassSpringStrains, StrandStrains};
use crate::strand::{GoalStrand, goal_strands};
use crate::{
    BaselineError, BaselineMethod, BaselineOutcome, BaselineReport, BaselineTotals, OverrideSettle,
    StrandBaselineReport,
};

type V3 = Vector3<f64>;

/// Settings of inverse statics. Plain data; [`InverseSettings::validate`] checks them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InverseSettings {
    /// Residual force of the goal under the computed strains (over the strand weight) up to
    /// which a strand counts as exact ([`BaselineOutcome::Converged`]), DOF by DOF, or below the
    /// DOF's rounding floor as the Newton settle measures it. Default 1e-9, the Newton settle's
    /// own tolerance: below it the settle cannot tell the goal from an equilibrium.
    pub equilibrium_tolerance: f64,
    /// Mass-spring: iteration cap of the (damped) Newton solve of the force balance in the
    /// rest positions. Default 30; hair strands need 2 to 5.
    pub reconstruction_iterations: u32,
}

impl Default for InverseSettings {
    fn default() -> Self {
        InverseSettings {
            equilibrium_tolerance: 1e-9,
            reconstruction_iterations: 30,
        }
    }
}

impl InverseSettings {
    /// Check every field; the message names the field.
    pub fn validate(&self) -> Result<(), BaselineError> {
        let v = self.equilibrium_tolerance;
        if !(v.is_finite() && v > 0.0) {
            return Err(BaselineError::InvalidSettings(format!(
                "inverse.equilibrium_tolerance must be finite and positive, got {v}"
            )));
        }
        if self.reconstruction_iterations == 0 {
            return Err(BaselineError::InvalidSettings(
                "inverse.reconstruction_iterations must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// The result of inverse statics.
#[derive(Debug, Clone, PartialEq)]
pub struct InverseResult {
    /// Reconstructed rest positions, strand after strand, groom units (see the module
    /// documentation for what they carry).
    pub rest_points: Vec<[f64; 3]>,
    /// The rest strains of every strand: the exact result.
    pub strains: Vec<StrandStrains>,
    /// The report.
    pub report: BaselineReport,
}

impl InverseResult {
    /// `goal` with `rest_points` set to the reconstructed positions (and no pins).
    pub fn to_groom(&self, goal: &Groom) -> Groom {
        let mut g = goal.clone();
        g.rest_points = Some(self.rest_points.clone());
        g.pinned = None;
        g
    }

    /// A settle that carries the rest strains exactly (the honest verify of this result).
    pub fn override_settle(&self, material: Material, settings: NewtonSettings) -> OverrideSettle {
        OverrideSettle::new(material, settings, self.strains.clone())
    }
}

/// Inverse statics of every strand of `goal` (its `points`) under `load` for the model `kind` of
/// `material`. Strands run in parallel. Bad input is an error; a goal the model cannot hold
/// exactly is a per-strand outcome.
pub fn inverse_statics(
    goal: &Groom,
    kind: ModelKind,
    material: Material,
    load: Load,
    settings: &InverseSettings,
) -> Result<InverseResult, BaselineError> {
    let start = Instant::now();
    settings.validate()?;
    material
        .validate()
        .map_err(|e| BaselineError::InvalidSettings(e.to_string()))?;
    let strands = goal_strands(goal, &load)?;
    let results: Vec<StrandInverse> = strands
        .par_iter()
        .map(|g| match kind {
            ModelKind::Der => der_strand(&Der::new(material), g, settings),
            ModelKind::MassSpring => mass_spring_strand(&MassSpring::new(material), g, settings),
        })
        .collect::<Result<_, _>>()?;
    let mut rest_points = Vec::with_capacity(goal.vertex_count());
    let mut strains = Vec::with_capacity(results.len());
    let mut reports = Vec::with_capacity(results.len());
    for (g, r) in strands.iter().zip(results) {
        rest_points.extend(g.to_groom_units(&r.rest_si));
        strains.push(r.strains);
        reports.push(r.report);
    }
    let totals = BaselineTotals::of(&reports);
    Ok(InverseResult {
        rest_points,
        strains,
        report: BaselineReport {
            method: BaselineMethod::InverseStatics,
            model: kind,
            strands: reports,
            totals,
            wall_seconds: start.elapsed().as_secs_f64(),
        },
    })
}

/// One strand's inverse statics.
pub(crate) struct StrandInverse {
    pub strains: StrandStrains,
    pub rest_si: Vec<[f64; 3]>,
    pub report: StrandBaselineReport,
}

fn model_error(strand: usize, e: preload_sim::ModelError) -> BaselineError {
    BaselineError::InvalidInput {
        strand,
        vertex: Some(e.vertex),
        message: e.message,
    }
}

fn v3(p: [f64; 3]) -> V3 {
    V3::new(p[0], p[1], p[2])
}

/// The force scale of a strand's residual: its weight under the load (standard gravity when
/// unloaded), N.
fn weight(masses: &[f64], a: &V3) -> f64 {
    let total: f64 = masses.iter().sum();
    let g = a.norm();
    total * if g > 0.0 { g } else { STANDARD_GRAVITY }
}

/// The net force of `model` at `q` on the free DOFs (all but the clamped ones), relative to the
/// weight (position DOFs) or weight × length (internal DOFs), and whether every free DOF is
/// within `tolerance` or within its rounding floor, `16 ε (|f_d| + Σ_j |H_dj| |q_j|)` (the
/// Newton settle's own floor, below which no f64 evaluation can resolve a force: stiff
/// stretching makes it about 1e-10 to 1e-9 of the weight for hair).
fn equilibrium_residual<M: RodModel>(
    model: &M,
    rest: &M::Rest,
    frames: &M::Frames,
    q: &[f64],
    a: &V3,
    length: f64,
    tolerance: f64,
) -> (f64, bool) {
    let mut grad = vec![0.0; q.len()];
    model.gradient(rest, frames, q, &mut grad);
    let mut hess = preload_sim::Band::zeros(q.len(), model.bandwidth());
    model.hessian(rest, frames, q, false, &mut hess);
    let masses = model.vertex_masses(rest);
    let w = weight(&masses, a);
    let mut is_position = vec![false; q.len()];
    let mut force = vec![0.0; q.len()];
    for (i, m) in masses.iter().enumerate() {
        let k = model.vertex_dof(i);
        for c in 0..3 {
            force[k + c] = m * a[c];
            grad[k + c] -= force[k + c];
            is_position[k + c] = true;
        }
    }
    let clamped = model.clamped_dofs(rest);
    let bw = model.bandwidth();
    let mut worst: f64 = 0.0;
    let mut within = true;
    for d in (0..q.len()).filter(|d| !clamped.contains(d)) {
        let scale = if is_position[d] { w } else { w * length };
        let r = grad[d].abs() / scale;
        worst = if r.is_nan() || worst.is_nan() {
            f64::NAN
        } else {
            worst.max(r)
        };
        if r.is_nan() || r > tolerance {
            let lo = d.saturating_sub(bw);
            let hi = (d + bw).min(q.len() - 1);
            let row: f64 = (lo..=hi).map(|j| hess.get(d, j).abs() * q[j].abs()).sum();
            let floor = 16.0 * f64::EPSILON * (force[d].abs() + row);
            if r.is_nan() || grad[d].abs() > floor {
                within = false;
            }
        }
    }
    (worst, within)
}

/// The DER inverse statics of one strand (see the module documentation).
pub(crate) fn der_strand(
    der: &Der,
    g: &GoalStrand,
    settings: &InverseSettings,
) -> Result<StrandInverse, BaselineError> {
    let s = g.strand;
    let n = g.goal_si.len();
    let edges = n - 1;
    let rest0 = der
        .prepare(&g.goal_si, &g.clamp_si, g.radii_si.as_deref())
        .map_err(|e| model_error(s, e))?;
    let q = der.rest_dofs(&rest0);
    let frames = der.initial_frames(&rest0, &q);
    let a = v3(g.acceleration);
    let length_si = g.length / g.units_per_meter;
    let edge = |j: usize| v3(Der::edge_tangent(&q, j));
    let edge_length = |j: usize| {
        let d = V3::new(
            q[4 * j + 4] - q[4 * j],
            q[4 * j + 5] - q[4 * j + 1],
            q[4 * j + 6] - q[4 * j + 2],
        );
        d.norm()
    };

    // Rest lengths, tip to root.
    let mut lengths = vec![0.0; edges];
    let mut distal_mass = 0.0;
    for j in (0..edges).rev() {
        let (ea, mu, l) = (
            rest0.stretch_stiffness(j),
            rest0.mass_per_length(j),
            edge_length(j),
        );
        let alpha = edge(j).dot(&a);
        let b = ea + alpha * distal_mass;
        let disc = b * b + 2.0 * alpha * mu * ea * l;
        if !(b > 0.0 && disc >= 0.0) {
            return Ok(failed_strand(
                g,
                StrandStrains::Der(rest0.strains()),
                format!("edge {j}: the load compresses it beyond what stretching can hold"),
            ));
        }
        lengths[j] = 2.0 * ea * l / (b + disc.sqrt());
        distal_mass += mu * lengths[j];
    }
    let base = rest0.strains();
    let rest1 = rest0
        .with_strains(&DerStrains {
            lengths: lengths.clone(),
            ..base.clone()
        })
        .map_err(|e| model_error(s, e))?;
    let masses = der.vertex_masses(&rest1);

    // Moments, tip to root.
    let maps: Vec<HingeMomentMap> = (0..edges)
        .map(|h| der.hinge_moment_map(&rest1, &frames, &q, h))
        .collect::<Option<_>>()
        .ok_or_else(|| BaselineError::InvalidInput {
            strand: s,
            vertex: None,
            message: "the goal folds back onto itself (a hairpin hinge)".into(),
        })?;
    let mut moments = vec![[0.0f64; 5]; edges];
    let mut distal_load = V3::zeros();
    for j in (0..edges).rev() {
        distal_load += a * masses[j + 1];
        let t = edge(j);
        let stretch =
            t * (rest1.stretch_stiffness(j) * (edge_length(j) / rest1.rest_length(j) - 1.0));
        // The distal hinge's share of edge j's balance (its first edge is j).
        let (mut next_e, mut next_theta) = (V3::zeros(), 0.0);
        if j + 1 < edges {
            let m = &maps[j + 1];
            for (col, &w) in m.columns.iter().zip(&moments[j + 1]) {
                next_e += V3::new(col[0], col[1], col[2]) * w;
                next_theta += col[6] * w;
            }
        }
        let target_e = distal_load - stretch - next_e;
        let target_theta = -next_theta;
        // Hinge j's rows of edge j (its second edge) per unknown (c1, c2, τ), with the same
        // moment in both frames.
        let p = &maps[j].columns;
        let unknown = |m: usize| -> (V3, f64) {
            let col = |k: usize| (V3::new(p[k][3], p[k][4], p[k][5]), p[k][7]);
            if m < 2 {
                let (e0, t0) = col(m);
                let (e1, t1) = col(m + 2);
                (e0 + e1, t0 + t1)
            } else {
                col(4)
            }
        };
        let (b1, b2) = perpendicular_basis(&t);
        let mut mat = Matrix3::zeros();
        for m in 0..3 {
            let (e, th) = unknown(m);
            mat[(0, m)] = b1.dot(&e);
            mat[(1, m)] = b2.dot(&e);
            mat[(2, m)] = th;
        }
        let rhs = Vector3::new(b1.dot(&target_e), b2.dot(&target_e), target_theta);
        let Some(x) = mat.lu().solve(&rhs) else {
            return Ok(failed_strand(
                g,
                StrandStrains::Der(rest0.strains()),
                format!("hinge {j}: its moment balance is singular"),
            ));
        };
        moments[j] = [x[0], x[1], x[0], x[1], x[2]];
    }

    // Strains from the moments.
    let mut curvatures = Vec::with_capacity(edges);
    let mut twists = Vec::with_capacity(edges);
    for (h, (map, m)) in maps.iter().zip(&moments).enumerate() {
        let lv = rest1.voronoi_length(h);
        let bend = rest1.bend_stiffness(h);
        let mut c = [[0.0; 2]; 2];
        for (j, cj) in c.iter_mut().enumerate() {
            for (k, ck) in cj.iter_mut().enumerate() {
                *ck = map.curvature[j][k] - 2.0 * lv * m[2 * j + k] / bend[k];
            }
        }
        curvatures.push(c);
        twists.push(map.twist - lv * m[4] / rest1.twist_stiffness(h));
    }
    let strains = DerStrains {
        lengths,
        curvatures,
        twists,
    };
    let rest2 = rest0
        .with_strains(&strains)
        .map_err(|e| model_error(s, e))?;
    let (residual, converged) = equilibrium_residual(
        der,
        &rest2,
        &frames,
        &q,
        &a,
        length_si,
        settings.equilibrium_tolerance,
    );

    // Rest positions that carry the lengths and curvatures.
    let rest_si = der_positions(&rest0, &strains);
    let twist = strains.twists.iter().fold(0.0f64, |m, t| m.max(t.abs()));
    let (positions_strain_error, positions_residual) =
        match der.prepare(&rest_si, &g.clamp_si, g.radii_si.as_deref()) {
            Ok(r) => {
                let back = r.strains();
                let mut err: f64 = 0.0;
                for (x, y) in back.lengths.iter().zip(&strains.lengths) {
                    err = err.max((x - y).abs() / y);
                }
                for (x, y) in back.curvatures.iter().zip(&strains.curvatures) {
                    for (u, v) in x.iter().flatten().zip(y.iter().flatten()) {
                        err = err.max((u - v).abs());
                    }
                }
                let mut qp = q.clone();
                let weight_scale = weight(&der.vertex_masses(&r), &a) * length_si;
                let mut count = 0;
                crate::mixed::balance_internal(der, &r, &frames, &mut qp, weight_scale, &mut count);
                let (res, _) = equilibrium_residual(
                    der,
                    &r,
                    &frames,
                    &qp,
                    &a,
                    length_si,
                    settings.equilibrium_tolerance,
                );
                (err, res)
            }
            Err(_) => (f64::INFINITY, f64::INFINITY),
        };
    Ok(StrandInverse {
        strains: StrandStrains::Der(strains),
        rest_si,
        report: StrandBaselineReport {
            strand: s,
            outcome: if converged {
                BaselineOutcome::Converged
            } else {
                BaselineOutcome::Inexact
            },
            residual,
            iterations: 1,
            // One block-triangular (banded) solve of the strand's balance.
            factorizations: 1,
            back_substitutions: 1,
            positions_strain_error,
            positions_residual,
            rest_twist: twist,
            message: (!converged).then(|| format!("residual force {residual:.1e} of the weight")),
            ..Default::default()
        },
    })
}

/// A strand inverse statics could not solve: the goal's own rest strains and positions, with
/// outcome [`BaselineOutcome::Failed`] and the reason.
fn failed_strand(g: &GoalStrand, strains: StrandStrains, message: String) -> StrandInverse {
    StrandInverse {
        strains,
        rest_si: g.goal_si.clone(),
        report: StrandBaselineReport {
            strand: g.strand,
            outcome: BaselineOutcome::Failed,
            residual: f64::INFINITY,
            positions_residual: f64::INFINITY,
            message: Some(message),
            ..Default::default()
        },
    }
}

/// Two unit vectors completing the unit `t` to a right-handed orthonormal basis.
fn perpendicular_basis(t: &V3) -> (V3, V3) {
    let mut axis = 0;
    for k in 1..3 {
        if t[k].abs() < t[axis].abs() {
            axis = k;
        }
    }
    let mut e = V3::zeros();
    e[axis] = 1.0;
    let u = (e - t * t[axis]).normalize();
    (u, t.cross(&u))
}

/// The rest polyline (SI, root at the origin) with the rest lengths of `strains` and Bishop-frame
/// turning vectors equal to their rest curvatures (in the frame of each hinge's first edge),
/// started from the clamp frame of `rest`.
pub(crate) fn der_positions(rest: &DerRest, strains: &DerStrains) -> Vec<[f64; 3]> {
    let [t0, u0, _] = rest.clamp_frame();
    let (mut t, mut a1) = (v3(t0), v3(u0));
    let mut x = V3::zeros();
    let mut out = Vec::with_capacity(strains.lengths.len() + 1);
    out.push([0.0; 3]);
    for (l, c) in strains.lengths.iter().zip(&strains.curvatures) {
        let m1 = a1;
        let m2 = t.cross(&a1);
        let kb = m2 * c[0][0] - m1 * c[0][1];
        let size = kb.norm();
        let t_new = if size > 0.0 {
            let phi = 2.0 * (0.5 * size).atan();
            let axis = kb / size;
            t * phi.cos() + axis.cross(&t) * phi.sin()
        } else {
            t
        };
        let t_new = t_new.normalize();
        // Parallel transport of a1 from t to t_new, re-orthonormalised as the model does.
        let moved = a1 - (t + t_new) * (a1.dot(&t_new) / (1.0 + t.dot(&t_new)));
        a1 = (moved - t_new * moved.dot(&t_new)).normalize();
        t = t_new;
        x += t * *l;
        out.push([x.x, x.y, x.z]);
    }
    out
}

/// The mass-spring inverse statics of one strand (see the module documentation).
pub(crate) fn mass_spring_strand(
    model: &MassSpring,
    g: &GoalStrand,
    settings: &InverseSettings,
) -> Result<StrandInverse, BaselineError> {
    let (rest_si, residual, converged, iterations, factorizations) =
        mass_spring_positions(model, g, settings)?;
    Ok(StrandInverse {
        strains: StrandStrains::MassSpring(MassSpringStrains {
            rest_positions: rest_si.clone(),
        }),
        rest_si,
        report: StrandBaselineReport {
            strand: g.strand,
            outcome: if converged {
                BaselineOutcome::Converged
            } else {
                BaselineOutcome::Inexact
            },
            residual,
            iterations,
            factorizations,
            back_substitutions: factorizations,
            // The strains are the positions.
            positions_strain_error: 0.0,
            positions_residual: residual,
            rest_twist: 0.0,
            message: (!converged).then(|| {
                format!(
                    "the Newton solve of the force balance stopped at a residual force \
                     {residual:.1e} of the weight"
                )
            }),
            ..Default::default()
        },
    })
}

/// Rest positions (SI), their force residual, whether it is within tolerance, the Newton
/// iterations and the factorisations made.
type MassSpringPositions = (Vec<[f64; 3]>, f64, bool, u32, u64);

/// Rest positions (SI, root at the origin) that make the goal an equilibrium of the plain
/// model (which derives every rest quantity from them), by Newton's method on the free
/// vertices' force balance `R(X) = ∇_q E(x_goal; X) - m(X) a = 0` from `X = x_goal`, with
/// `dR/dX` from the model's mixed derivatives: the Newton step, halved up to 12 times until it
/// reduces `|R|`, else damped (Levenberg–Marquardt) steps; trial points along an arc-length
/// preserving curve. Returns the positions, the residual (as
/// [`equilibrium_residual`]) with whether it is within tolerance, the iterations and the
/// factorisations made.
fn mass_spring_positions(
    model: &MassSpring,
    g: &GoalStrand,
    settings: &InverseSettings,
) -> Result<MassSpringPositions, BaselineError> {
    let s = g.strand;
    let n = g.goal_si.len();
    let m = 3 * (n - 1);
    let a = v3(g.acceleration);
    let length_si = g.length / g.units_per_meter;
    let radii = g.radii_si.as_deref();
    let q: Vec<f64> = g.goal_si.iter().flatten().copied().collect();
    // R(X) on the free vertices, and the rest it was evaluated with.
    let balance =
        |x: &[[f64; 3]]| -> Option<(DVector<f64>, preload_sim::mass_spring::MassSpringRest)> {
            let rest = model.prepare(x, &g.clamp_si, radii).ok()?;
            let mut grad = vec![0.0; 3 * n];
            model.gradient(&rest, &(), &q, &mut grad);
            let masses = model.vertex_masses(&rest);
            let r = DVector::from_iterator(
                m,
                (1..n)
                    .flat_map(|i| (0..3).map(move |c| (i, c)))
                    .map(|(i, c)| grad[3 * i + c] - masses[i] * a[c]),
            );
            Some((r, rest))
        };
    let mut x = g.goal_si.clone();
    let (mut r, mut rest) = balance(&x).ok_or_else(|| BaselineError::InvalidInput {
        strand: s,
        vertex: None,
        message: "the goal is no valid rest shape".into(),
    })?;
    let mut factorizations = 0;
    let mut iterations = 0;
    let mut damping = 1e-6;
    // `X + step` along an arc-length preserving curve: each rest edge `e + Δe` is rescaled to
    // its first-order length `|e| + ê·Δe` and the polyline rebuilt from the root. The rest
    // shape of a loaded goal is the goal bent back (by a third of its length for a cantilever
    // at qL³/EI = 3): a straight step rotating the stiff edges would stretch them to second
    // order and the edge springs' forces would swamp |R| (the same reason the Newton settle
    // takes its trial points along such a curve). Same tangent at the start, so the Newton
    // and Levenberg–Marquardt steps keep their meaning.
    let moved_by = |x: &[[f64; 3]], step: &DVector<f64>| -> Vec<[f64; 3]> {
        let delta = |i: usize| {
            if i == 0 {
                V3::zeros()
            } else {
                let k = 3 * (i - 1);
                V3::new(step[k], step[k + 1], step[k + 2])
            }
        };
        let mut out = Vec::with_capacity(n);
        out.push(x[0]);
        let mut p = v3(x[0]);
        for j in 0..n - 1 {
            let e = v3(x[j + 1]) - v3(x[j]);
            let de = delta(j + 1) - delta(j);
            let l = e.norm();
            let length = l + e.dot(&de) / l;
            let moved = e + de;
            p += moved * (length / moved.norm());
            out.push([p.x, p.y, p.z]);
        }
        out
    };
    for _ in 0..settings.reconstruction_iterations {
        let (_, within) = equilibrium_residual(
            model,
            &rest,
            &(),
            &q,
            &a,
            length_si,
            settings.equilibrium_tolerance,
        );
        if within {
            break;
        }
        iterations += 1;
        let (mixed, mass) = model
            .mixed_derivatives(&x, &g.clamp_si, radii, &rest, &(), &q, 1e-6)
            .map_err(|e| model_error(s, e))?;
        let jac = DMatrix::from_fn(m, m, |row, col| {
            let (i, c) = (1 + row / 3, row % 3);
            mixed[(3 * i + c, col + 3)] - a[c] * mass[(i, col + 3)]
        });
        let squared = r.norm_squared();
        // The Newton step, backtracked until it reduces |R|.
        factorizations += 1;
        if let Some(step) = jac.clone().lu().solve(&(-&r)) {
            let mut alpha = 1.0;
            let mut taken = false;
            for _ in 0..12 {
                let trial = moved_by(&x, &(&step * alpha));
                if let Some((rt, restt)) = balance(&trial)
                    && rt.norm_squared() < squared
                {
                    x = trial;
                    r = rt;
                    rest = restt;
                    taken = true;
                    break;
                }
                alpha *= 0.5;
            }
            if taken {
                continue;
            }
        }
        // Else Levenberg–Marquardt on the normal equations, with the Marquardt scaling.
        let jt = jac.transpose();
        let normal = &jt * &jac;
        let gradient = &jt * &r;
        let mut moved = false;
        for _ in 0..30 {
            let mut damped = normal.clone();
            for i in 0..m {
                damped[(i, i)] += damping * normal[(i, i)].max(f64::MIN_POSITIVE);
            }
            factorizations += 1;
            let Some(chol) = damped.cholesky() else {
                damping *= 10.0;
                continue;
            };
            let step = chol.solve(&(-&gradient));
            let trial = moved_by(&x, &step);
            if let Some((rt, restt)) = balance(&trial)
                && rt.norm_squared() < squared
            {
                x = trial;
                r = rt;
                rest = restt;
                damping = (damping * 0.1).max(1e-12);
                moved = true;
                break;
            }
            damping *= 10.0;
        }
        if !moved {
            break;
        }
    }
    let (residual, within) = equilibrium_residual(
        model,
        &rest,
        &(),
        &q,
        &a,
        length_si,
        settings.equilibrium_tolerance,
    );
    Ok((x, residual, within, iterations, factorizations))
}
