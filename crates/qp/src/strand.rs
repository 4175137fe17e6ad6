//! One strand's fixed data during a settle: SI conversion, held DOFs, loads, scales, the
//! energy, and the colliders' signed distances at its vertices.

use preload_settle::{SettleError, StrandProblem, StrandState};
use preload_sim::newton::{STANDARD_GRAVITY, prepare_strand_rest};
use preload_sim::{Band, RodModel};

use crate::scene::Scene;
use crate::settings::QpSettings;

pub(crate) fn invalid(
    strand: usize,
    vertex: Option<usize>,
    message: impl Into<String>,
) -> SettleError {
    SettleError::InvalidInput {
        strand,
        vertex,
        message: message.into(),
    }
}

fn finite3(p: &[f64; 3]) -> bool {
    p.iter().all(|v| v.is_finite())
}

pub(crate) fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Signed distance of one vertex to one collider, SI.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Gap {
    /// φ, metres (+∞ for held vertices, which have no constraint).
    pub phi: f64,
    /// Unit gradient of φ.
    pub grad: [f64; 3],
    /// Hessian of φ, 1/m.
    pub hess: [[f64; 3]; 3],
    /// Whether the closest point is on a mesh crease (edge or vertex).
    pub crease: bool,
}

/// The last exact signed distance of every pair (groom units) and where it was evaluated.
pub(crate) struct GapCache {
    exact: Vec<Option<([f64; 3], f64)>>,
}

impl GapCache {
    pub(crate) fn new(pairs: usize) -> GapCache {
        GapCache {
            exact: vec![None; pairs],
        }
    }
}

// Warm starts are re-chained exactly as the Newton backend does it.
use preload_sim::newton::{held_prefix, rebuild_with_rest_lengths};

/// Everything fixed during one strand's iteration.
pub(crate) struct Strand<'a, M: RodModel> {
    pub model: &'a M,
    pub rest: M::Rest,
    pub settings: &'a QpSettings,
    pub scene: &'a Scene,
    /// External force on every DOF (zero on internal DOFs), N.
    pub force: Vec<f64>,
    /// Whether each DOF is a vertex coordinate.
    pub is_position: Vec<bool>,
    /// Whether each DOF is held (clamp or pin).
    pub fixed: Vec<bool>,
    /// The held DOFs, sorted.
    pub fixed_list: Vec<usize>,
    /// The free DOFs, sorted.
    pub free: Vec<usize>,
    /// Whether every coordinate of a vertex is held (no collider constraint for it).
    pub vertex_held: Vec<bool>,
    /// Residual scale of each DOF: W for coordinates, W L for internal DOFs.
    pub scale: Vec<f64>,
    /// QP variable scale of each DOF: L for coordinates, 1 for internal DOFs.
    pub var_scale: Vec<f64>,
    /// The strand's weight W (under standard gravity when unloaded), N.
    pub weight: f64,
    /// Rest length L, m.
    pub length: f64,
    pub n_vertices: usize,
    pub upm: f64,
    /// The clamp root, groom units: the SI origin.
    pub root: [f64; 3],
    /// Whether trial points follow the arc-length preserving curve (only the root, or the root
    /// and a prefix of pinned vertices, are held).
    pub retract: bool,
}

impl<'a, M: RodModel> Strand<'a, M> {
    /// The strand of `problem` and its starting DOF vector: the rest shape or `warm` (the
    /// Newton backend's state layout: positions in groom units, then the non-position DOFs in
    /// DOF order; re-chained with the rest edge lengths when that helps, see
    /// [`rebuild_with_rest_lengths`]), with the clamp at its rest values and pinned vertices on
    /// their pins.
    pub(crate) fn new(
        model: &'a M,
        settings: &'a QpSettings,
        scene: &'a Scene,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<(Strand<'a, M>, Vec<f64>), SettleError> {
        let s = problem.strand;
        let load = problem.load;
        if !(load.gravity.iter().all(|v| v.is_finite()) && load.factor.is_finite()) {
            return Err(invalid(s, None, "non-finite load"));
        }
        let (rest, length) = prepare_strand_rest(model, problem)?;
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

        let rest_q = model.rest_dofs(&rest);
        let mut q = rest_q.clone();
        if let Some(w) = warm {
            preload_sim::newton::load_warm_start(model, s, w, &to_si, &is_position, &mut q)?;
        }

        // Held DOFs: the clamp (at its rest values) and the pins (on their pins).
        let clamped = model.clamped_dofs(&rest);
        let mut fixed = vec![false; n_dofs];
        for &d in &clamped {
            if d >= n_dofs {
                return Err(SettleError::Unsupported(format!(
                    "model clamps DOF {d} of {n_dofs}"
                )));
            }
            q[d] = rest_q[d];
            fixed[d] = true;
        }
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
            let k = model.vertex_dof(v);
            let p = to_si(&pin.position);
            for c in 0..3 {
                // A clamped DOF stays at the clamp.
                if !clamped.contains(&(k + c)) {
                    q[k + c] = p[c];
                    fixed[k + c] = true;
                }
            }
        }
        let fixed_list: Vec<usize> = (0..n_dofs).filter(|&d| fixed[d]).collect();
        let free: Vec<usize> = (0..n_dofs).filter(|&d| !fixed[d]).collect();
        let vertex_held: Vec<bool> = (0..n_vertices)
            .map(|i| {
                let k = model.vertex_dof(i);
                fixed[k] && fixed[k + 1] && fixed[k + 2]
            })
            .collect();

        let masses = model.vertex_masses(&rest);
        let a = load.acceleration();
        let a_norm = norm3(a);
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
        if !(weight > 0.0 && weight.is_finite() && length > 0.0) {
            return Err(invalid(
                s,
                None,
                format!("strand weight {weight} N and length {length} m must be positive"),
            ));
        }
        let scale = is_position
            .iter()
            .map(|&p| if p { weight } else { weight * length })
            .collect();
        let var_scale = is_position
            .iter()
            .map(|&p| if p { length } else { 1.0 })
            .collect();
        let strand = Strand {
            model,
            rest,
            settings,
            scene,
            force,
            is_position,
            fixed,
            fixed_list,
            free,
            vertex_held,
            scale,
            var_scale,
            weight,
            length,
            n_vertices,
            upm,
            root,
            // Rebuilding the chain from the root keeps a held prefix in place (its edges do not
            // move), but would move a pin further out.
            retract: held_prefix(problem.pins).is_some(),
        };
        if warm.is_some()
            && let Some(prefix) = held_prefix(problem.pins)
        {
            let rest_q = model.rest_dofs(&strand.rest);
            let mut rebuilt = q.clone();
            rebuild_with_rest_lengths(model, &rest_q, &mut rebuilt, n_vertices, prefix);
            // Kept when it lowers the energy without going deeper into a collider: a real
            // equilibrium of the same rest shape stays untouched.
            let total = |q: &[f64]| strand.energy(&model.initial_frames(&strand.rest, q), q);
            let mut gaps = Vec::new();
            let mut penetration = |q: &[f64]| {
                strand.gaps(q, &mut gaps, None);
                Strand::<M>::violation(&gaps).0
            };
            if total(&rebuilt) < total(&q) && penetration(&rebuilt) <= penetration(&q) {
                q = rebuilt;
            }
        }
        Ok((strand, q))
    }

    /// The state of `q` (groom units for positions).
    pub(crate) fn state(&self, q: &[f64]) -> StrandState {
        StrandState {
            positions: (0..self.n_vertices)
                .map(|i| self.groom_position(q, i))
                .collect(),
            internal: (0..q.len())
                .filter(|&d| !self.is_position[d])
                .map(|d| q[d])
                .collect(),
        }
    }

    pub(crate) fn colliders(&self) -> usize {
        self.scene.colliders.len()
    }

    fn external_energy(&self, q: &[f64]) -> (f64, f64) {
        let mut e = 0.0;
        let mut magnitude = 0.0;
        for (qi, fi) in q.iter().zip(&self.force) {
            e -= fi * qi;
            magnitude += (fi * qi).abs();
        }
        (e, magnitude)
    }

    /// Total energy `E_int − f·q`, J.
    pub(crate) fn energy(&self, frames: &M::Frames, q: &[f64]) -> f64 {
        self.model.energy(&self.rest, frames, q) + self.external_energy(q).0
    }

    /// Total energy and its gradient `∇E_int − f`.
    pub(crate) fn gradient(&self, frames: &M::Frames, q: &[f64], grad: &mut [f64]) -> f64 {
        grad.iter_mut().for_each(|g| *g = 0.0);
        let e = self.model.gradient(&self.rest, frames, q, grad);
        for (g, f) in grad.iter_mut().zip(&self.force) {
            *g -= f;
        }
        e + self.external_energy(q).0
    }

    /// The rounding level of the total energy at `q` (the Newton backend's estimate).
    pub(crate) fn energy_noise(&self, frames: &M::Frames, q: &[f64]) -> f64 {
        let internal = self.model.energy(&self.rest, frames, q).abs();
        64.0 * f64::EPSILON * (internal + self.external_energy(q).1)
    }

    /// Vertex `i` of `q` in the groom's units.
    pub(crate) fn groom_position(&self, q: &[f64], i: usize) -> [f64; 3] {
        let k = self.model.vertex_dof(i);
        [
            q[k] * self.upm + self.root[0],
            q[k + 1] * self.upm + self.root[1],
            q[k + 2] * self.upm + self.root[2],
        ]
    }

    /// Signed distances of every vertex to every collider at `q`, `gaps[i · colliders + c]`.
    ///
    /// With a `cache`, a pair whose last exact distance, less the vertex's motion since, is
    /// still beyond the contact margin is not queried again: a signed distance is 1-Lipschitz,
    /// so that lower bound is returned instead (enough for everything a pair beyond the margin
    /// is used for: it gets no row, and the step cap only needs a lower bound).
    pub(crate) fn gaps(&self, q: &[f64], gaps: &mut Vec<Gap>, mut cache: Option<&mut GapCache>) {
        let nc = self.colliders();
        let margin = self.settings.contact_margin * self.length * self.upm;
        gaps.clear();
        for i in 0..self.n_vertices {
            if self.vertex_held[i] {
                gaps.extend((0..nc).map(|_| Gap {
                    phi: f64::INFINITY,
                    grad: [0.0; 3],
                    hess: [[0.0; 3]; 3],
                    crease: false,
                }));
                continue;
            }
            let x = self.groom_position(q, i);
            for (c, collider) in self.scene.colliders.iter().enumerate() {
                let slot = i * nc + c;
                if let Some(cache) = cache.as_deref()
                    && let Some((reference, phi)) = cache.exact[slot]
                {
                    let bound = phi
                        - norm3([
                            x[0] - reference[0],
                            x[1] - reference[1],
                            x[2] - reference[2],
                        ]);
                    if bound > margin {
                        gaps.push(Gap {
                            phi: bound / self.upm,
                            grad: [0.0; 3],
                            hess: [[0.0; 3]; 3],
                            crease: false,
                        });
                        continue;
                    }
                }
                let d = collider.signed_distance(x);
                if let Some(cache) = cache.as_deref_mut() {
                    cache.exact[slot] = Some((x, d.distance));
                }
                // φ_SI(x) = φ(x upm + root) / upm, so ∇²φ_SI = upm ∇²φ.
                gaps.push(Gap {
                    phi: d.distance / self.upm,
                    grad: d.gradient,
                    hess: d.hessian.map(|row| row.map(|h| h * self.upm)),
                    crease: d.crease,
                });
            }
        }
    }

    /// Total penetration `Σ max(0, −φ)` (m) and the deepest one (m, ≥ 0).
    pub(crate) fn violation(gaps: &[Gap]) -> (f64, f64) {
        let mut sum = 0.0;
        let mut deepest: f64 = 0.0;
        for g in gaps {
            if g.phi < 0.0 {
                sum -= g.phi;
                deepest = deepest.max(-g.phi);
            }
        }
        (sum, deepest)
    }

    /// Largest vertex displacement of the DOF step `d`, m.
    pub(crate) fn max_displacement(&self, d: &[f64]) -> f64 {
        (0..self.n_vertices)
            .map(|i| {
                let k = self.model.vertex_dof(i);
                norm3([d[k], d[k + 1], d[k + 2]])
            })
            .fold(0.0, f64::max)
    }

    /// The trial point `q + α d`, along the Newton backend's arc-length preserving curve when
    /// `retract` is set: each edge `e + α Δe` is rescaled to the length `|e| + α ê·Δe` (its
    /// first-order change) and the chain is rebuilt from the root. Same tangent `d` at `α = 0`,
    /// but no second-order stretch of stiff edges on large rotations.
    pub(crate) fn trial_point(&self, q: &[f64], d: &[f64], alpha: f64, out: &mut [f64]) {
        for ((t, qi), di) in out.iter_mut().zip(q).zip(d) {
            *t = qi + alpha * di;
        }
        if !self.retract {
            return;
        }
        let model = self.model;
        let k0 = model.vertex_dof(0);
        let mut prev_new = [out[k0], out[k0 + 1], out[k0 + 2]];
        for i in 0..self.n_vertices - 1 {
            let (ka, kb) = (model.vertex_dof(i), model.vertex_dof(i + 1));
            let e = [q[kb] - q[ka], q[kb + 1] - q[ka + 1], q[kb + 2] - q[ka + 2]];
            let de = [d[kb] - d[ka], d[kb + 1] - d[ka + 1], d[kb + 2] - d[ka + 2]];
            let len = norm3(e);
            let moved = [
                e[0] + alpha * de[0],
                e[1] + alpha * de[1],
                e[2] + alpha * de[2],
            ];
            let moved_len = norm3(moved);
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
            for (p, m) in prev_new.iter_mut().zip(moved) {
                *p += f * m;
            }
            out[kb..kb + 3].copy_from_slice(&prev_new);
        }
    }

    /// `base − Σ λ ∇²φ` over the pairs with a positive multiplier `lambda[i · colliders + c]`
    /// (the Hessian of the Lagrangian), leaving out crease contacts when `skip_creases`.
    pub(crate) fn lagrangian(
        &self,
        base: &Band,
        gaps: &[Gap],
        lambda: &[f64],
        skip_creases: bool,
    ) -> Band {
        let mut band = base.clone();
        let nc = self.colliders().max(1);
        for (pair, (&l, gap)) in lambda.iter().zip(gaps).enumerate() {
            if !(l > 0.0) || (skip_creases && gap.crease) {
                continue;
            }
            let k = self.model.vertex_dof(pair / nc);
            for a in 0..3 {
                for b in a..3 {
                    if !(self.fixed[k + a] || self.fixed[k + b]) {
                        band.add(k + a, k + b, -l * gap.hess[a][b]);
                    }
                }
            }
        }
        band
    }

    /// Inf-norm of the net force over the free DOFs, relative to their scales.
    pub(crate) fn residual_norm(&self, net: &[f64]) -> f64 {
        self.free
            .iter()
            .map(|&d| net[d].abs() / self.scale[d])
            .fold(0.0, f64::max)
    }

    /// Whether every free DOF's net force is within tolerance, and whether every one is within
    /// tolerance or its rounding floor `16 ε (|f_j| + Σ_i |H_ji| |q_i| + |contact forces|)` (the
    /// Newton backend's test).
    pub(crate) fn residual_check(
        &self,
        net: &[f64],
        hess: &Band,
        q: &[f64],
        contact_magnitude: &[f64],
    ) -> (bool, bool) {
        let bw = hess.bandwidth();
        let n = q.len();
        let mut within_tolerance = true;
        let mut within_floor = true;
        for &d in &self.free {
            let r = net[d].abs() / self.scale[d];
            if r > self.settings.residual_tolerance {
                within_tolerance = false;
                let lo = d.saturating_sub(bw);
                let hi = (d + bw).min(n - 1);
                let mut row = self.force[d].abs() + contact_magnitude[d];
                for (j, qj) in q.iter().enumerate().take(hi + 1).skip(lo) {
                    row += hess.get(d, j).abs() * qj.abs();
                }
                if net[d].abs() > 16.0 * f64::EPSILON * row {
                    within_floor = false;
                }
            }
        }
        (within_tolerance, within_floor)
    }
}
