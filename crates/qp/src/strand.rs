//! One strand's fixed data during a settle: the shared strand problem
//! ([`preload_sim::strand`]) and the colliders' signed distances at its vertices.

use std::ops::Deref;

use preload_settle::{SettleError, StrandProblem, StrandState};
use preload_sim::strand::StrandSystem;
use preload_sim::{Band, RodModel};

use crate::scene::Scene;
use crate::settings::QpSettings;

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

/// One strand's problem as the SQP sees it: the strand problem every backend shares, and what
/// the colliders add to it.
pub(crate) struct Strand<'a, M: RodModel> {
    pub sys: StrandSystem<'a, M>,
    pub settings: &'a QpSettings,
    pub scene: &'a Scene,
    /// Whether every coordinate of a vertex is held (no collider constraint for it).
    pub vertex_held: Vec<bool>,
    /// QP variable scale of each DOF: L for coordinates, 1 for internal DOFs (clarabel's data
    /// in strand lengths).
    pub var_scale: Vec<f64>,
}

// Everything but the colliders' part is the shared strand problem's.
impl<'a, M: RodModel> Deref for Strand<'a, M> {
    type Target = StrandSystem<'a, M>;
    fn deref(&self) -> &StrandSystem<'a, M> {
        &self.sys
    }
}

impl<'a, M: RodModel> Strand<'a, M> {
    /// The strand of `problem` (settings checked first) and its starting DOF vector
    /// ([`StrandSystem::start`]: the rest shape or `warm`, re-chained with the rest edge
    /// lengths when that lowers the energy without going deeper into a collider, clamped, and
    /// placed on the pins).
    pub(crate) fn new(
        model: &'a M,
        settings: &'a QpSettings,
        scene: &'a Scene,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<(Strand<'a, M>, Vec<f64>), SettleError> {
        settings.validate()?;
        let sys = StrandSystem::new(model, problem, true)?;
        let vertex_held: Vec<bool> = (0..sys.n_vertices)
            .map(|i| {
                let k = model.vertex_dof(i);
                sys.fixed[k] && sys.fixed[k + 1] && sys.fixed[k + 2]
            })
            .collect();
        let var_scale = sys
            .is_position
            .iter()
            .map(|&p| if p { sys.length } else { 1.0 })
            .collect();
        let strand = Strand {
            sys,
            settings,
            scene,
            vertex_held,
            var_scale,
        };
        let penetration = |q: &[f64]| {
            let mut gaps = Vec::new();
            strand.gaps(q, &mut gaps, None);
            Strand::<M>::violation(&gaps).0
        };
        let q = strand.sys.start(warm, |rebuilt, warm| {
            penetration(rebuilt) <= penetration(warm)
        })?;
        Ok((strand, q))
    }

    pub(crate) fn colliders(&self) -> usize {
        self.scene.colliders.len()
    }

    /// Signed distances of every vertex to every collider at `q`, `gaps[i · colliders + c]`.
    ///
    /// With a `cache`, a pair whose last exact distance, less the vertex's motion since, is
    /// still beyond the contact margin is not queried again: a signed distance is 1-Lipschitz,
    /// so that lower bound is returned instead (enough for everything a pair beyond the margin
    /// is used for: it gets no row, and the step cap only needs a lower bound).
    pub(crate) fn gaps(&self, q: &[f64], gaps: &mut Vec<Gap>, mut cache: Option<&mut GapCache>) {
        let nc = self.colliders();
        let margin = self.settings.contact_margin * self.length * self.frame.units_per_meter;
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
                            phi: bound / self.frame.units_per_meter,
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
                    phi: d.distance / self.frame.units_per_meter,
                    grad: d.gradient,
                    hess: d
                        .hessian
                        .map(|row| row.map(|h| h * self.frame.units_per_meter)),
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
}
