//! Rest-strain overrides: rod models whose rest strains are given as data instead of being
//! derived from rest positions, and a [`Settle`] backend that settles with them.
//!
//! - **DER** ([`DerOverride`]): the model prepares the rest from the problem's rest positions
//!   as usual, then replaces every rest strain with [`DerRest::with_strains`] (rest lengths with
//!   their Voronoi lengths and lumped masses, both frames' rest curvatures, rest twists). The
//!   rest positions are only the settle's starting point.
//! - **Mass-spring**: nothing to override. The model is positions-only and derives every rest
//!   quantity (rest lengths, rest edge directions, torsion levers, masses) from the rest
//!   positions, so its rest strains *are* rest positions ([`MassSpringStrains`]), and the
//!   settle is the plain model's, with those positions as the rest shape.
//!
//! Both are exact: the settle then sees precisely the rest strains that were computed.

use preload_settle::{Settle, SettleError, StrandProblem, StrandSettled, StrandState};
use preload_sim::der::{DerFrames, DerRest, DerStrains};
use preload_sim::{
    Band, ClampSi, Der, MassSpring, Material, ModelError, ModelKind, NewtonSettings, NewtonSettle,
    RodModel,
};

/// The rest strains of one mass-spring strand: its rest positions, from which the model derives
/// every rest quantity.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MassSpringStrains {
    /// Rest positions, m, root at the origin (the clamp root).
    pub rest_positions: Vec<[f64; 3]>,
}

/// The rest strains of one strand, for either model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StrandStrains {
    /// DER rest lengths, curvatures and twists.
    Der(DerStrains),
    /// Mass-spring rest positions.
    MassSpring(MassSpringStrains),
}

/// A DER whose rest strains are replaced after `prepare` (see the module documentation).
#[derive(Debug, Clone, Copy)]
pub struct DerOverride<'a> {
    /// The underlying model.
    pub der: Der,
    /// The rest strains every prepared rest gets.
    pub strains: &'a DerStrains,
}

impl RodModel for DerOverride<'_> {
    type Rest = DerRest;
    type Frames = DerFrames;

    fn name(&self) -> &'static str {
        "der+override"
    }

    fn prepare(
        &self,
        rest: &[[f64; 3]],
        clamp: &ClampSi,
        radii: Option<&[f64]>,
    ) -> Result<DerRest, ModelError> {
        self.der
            .prepare(rest, clamp, radii)?
            .with_strains(self.strains)
    }

    fn vertex_count(&self, rest: &DerRest) -> usize {
        self.der.vertex_count(rest)
    }

    fn dof_count(&self, rest: &DerRest) -> usize {
        self.der.dof_count(rest)
    }

    fn vertex_dof(&self, i: usize) -> usize {
        self.der.vertex_dof(i)
    }

    fn bandwidth(&self) -> usize {
        self.der.bandwidth()
    }

    fn clamped_dofs(&self, rest: &DerRest) -> Vec<usize> {
        self.der.clamped_dofs(rest)
    }

    fn rest_dofs(&self, rest: &DerRest) -> Vec<f64> {
        self.der.rest_dofs(rest)
    }

    fn vertex_masses(&self, rest: &DerRest) -> Vec<f64> {
        self.der.vertex_masses(rest)
    }

    fn initial_frames(&self, rest: &DerRest, q: &[f64]) -> DerFrames {
        self.der.initial_frames(rest, q)
    }

    fn transport_frames(
        &self,
        rest: &DerRest,
        frames: &DerFrames,
        q_old: &[f64],
        q_new: &[f64],
    ) -> DerFrames {
        self.der.transport_frames(rest, frames, q_old, q_new)
    }

    fn energy(&self, rest: &DerRest, frames: &DerFrames, q: &[f64]) -> f64 {
        self.der.energy(rest, frames, q)
    }

    fn gradient(&self, rest: &DerRest, frames: &DerFrames, q: &[f64], grad: &mut [f64]) -> f64 {
        self.der.gradient(rest, frames, q, grad)
    }

    fn hessian(
        &self,
        rest: &DerRest,
        frames: &DerFrames,
        q: &[f64],
        project: bool,
        hess: &mut Band,
    ) {
        self.der.hessian(rest, frames, q, project, hess)
    }
}

/// A Newton settle that replaces every strand's rest strains by given ones: the honest verify
/// of an inverse-statics result, whose DER rest twist rest positions alone cannot carry.
///
/// Strand `s` of a settle uses `strains[s]`. DER: the problem's rest positions are the starting
/// point. Mass-spring: the strains are the rest positions, which replace the problem's (in its
/// units, on its clamp root) as the rest shape and the starting point. Each strand builds its own [`NewtonSettle`] over the override model, so the symbolic
/// analysis of the sparse factorisation is not shared across strands (a cost of the verify
/// only).
#[derive(Debug, Clone)]
pub struct OverrideSettle {
    material: Material,
    settings: NewtonSettings,
    strains: Vec<StrandStrains>,
}

impl OverrideSettle {
    /// A settle with `strains[s]` for strand `s`.
    pub fn new(
        material: Material,
        settings: NewtonSettings,
        strains: Vec<StrandStrains>,
    ) -> OverrideSettle {
        OverrideSettle {
            material,
            settings,
            strains,
        }
    }

    /// The strains of every strand.
    pub fn strains(&self) -> &[StrandStrains] {
        &self.strains
    }

    fn strand_strains(&self, strand: usize) -> Result<&StrandStrains, SettleError> {
        self.strains.get(strand).ok_or_else(|| {
            SettleError::Unsupported(format!(
                "no rest strains for strand {strand} ({} given)",
                self.strains.len()
            ))
        })
    }

    /// The model kind of the strains (of strand 0; DER when there are none).
    pub fn model_kind(&self) -> ModelKind {
        match self.strains.first() {
            Some(StrandStrains::MassSpring(_)) => ModelKind::MassSpring,
            _ => ModelKind::Der,
        }
    }
}

impl Settle for OverrideSettle {
    fn name(&self) -> String {
        format!("newton/{}+override", self.model_kind().label())
    }

    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        match self.strand_strains(problem.strand)? {
            StrandStrains::Der(strains) => {
                let model = DerOverride {
                    der: Der::new(self.material),
                    strains,
                };
                NewtonSettle::new(model, self.settings).settle_strand(problem, warm)
            }
            StrandStrains::MassSpring(strains) => {
                let rest = mass_spring_rest(problem, strains)?;
                let problem = StrandProblem {
                    rest: &rest,
                    ..*problem
                };
                NewtonSettle::new(MassSpring::new(self.material), self.settings)
                    .settle_strand(&problem, warm)
            }
        }
    }

    fn vertex_masses(&self, problem: &StrandProblem<'_>) -> Option<Vec<f64>> {
        match self.strand_strains(problem.strand).ok()? {
            StrandStrains::Der(strains) => {
                let model = DerOverride {
                    der: Der::new(self.material),
                    strains,
                };
                NewtonSettle::new(model, self.settings).vertex_masses(problem)
            }
            StrandStrains::MassSpring(strains) => {
                let rest = mass_spring_rest(problem, strains).ok()?;
                let problem = StrandProblem {
                    rest: &rest,
                    ..*problem
                };
                NewtonSettle::new(MassSpring::new(self.material), self.settings)
                    .vertex_masses(&problem)
            }
        }
    }
}

/// The mass-spring rest positions of `strains` in the units of `problem`, on its clamp root.
fn mass_spring_rest(
    problem: &StrandProblem<'_>,
    strains: &MassSpringStrains,
) -> Result<Vec<[f64; 3]>, SettleError> {
    if strains.rest_positions.len() != problem.rest.len() {
        return Err(SettleError::Unsupported(format!(
            "strand {}: {} rest positions given for {} vertices",
            problem.strand,
            strains.rest_positions.len(),
            problem.rest.len()
        )));
    }
    let (r, u) = (problem.clamp.root, problem.units_per_meter);
    Ok(strains
        .rest_positions
        .iter()
        .map(|p| [p[0] * u + r[0], p[1] * u + r[1], p[2] * u + r[2]])
        .collect())
}
