//! Time stepping: backward (implicit) Euler on the shared strand problem, with the scalp in
//! rigid motion.
//!
//! Each step minimises the incremental potential (the strand problem's energy plus the inertia
//! term [`crate::strand::Inertia`], lumped masses from the material, optional Rayleigh damping)
//! with a settle backend's own loop: the Newton loop here ([`NewtonStep`]), the constrained SQP
//! in `preload-qp` (colliders act in every step). The clamp and the pins are fixed in the
//! scalp's frame and move with it ([`Motion`], [`RigidTransform`]); see [`stepper`] for the
//! frame, energy and momentum behaviour.
//!
//! [`Dynamics`] is the object-safe face a pipeline holds (`Box<dyn Dynamics>`), like
//! [`preload_settle::Settle`] for the static settle.

pub mod motion;
pub mod stepper;

pub use motion::{Keyframe, Motion, MotionError, PRESETS, RigidTransform};
pub use stepper::{
    Energies, MAX_STEP_STRETCH, NewtonStep, StepReport, StepSettings, StepSolver, StrandStepper,
};

use preload_settle::{SettleError, StrandProblem, StrandState};

use crate::der::Der;
use crate::mass_spring::MassSpring;
use crate::material::{Material, ModelKind};
use crate::model::RodModel;
use crate::newton::{NewtonSettings, NewtonSettle};

/// One strand in time, behind a pointer (see [`StrandStepper`]).
pub trait StrandDynamics: Send {
    /// One step of `h` seconds from `t0` under `motion` (see [`StrandStepper::advance`]).
    fn advance(&mut self, motion: &Motion, t0: f64, h: f64) -> StepReport;
    /// World positions, groom units.
    fn positions(&self) -> &[[f64; 3]];
    /// Positions in the scalp's frame, groom units.
    fn local_positions(&self) -> Vec<[f64; 3]>;
    /// The energies of the current state, J.
    fn energies(&self) -> Energies;
    /// The rest length of the strand, groom units.
    fn length(&self) -> f64;
}

impl<'a, M: RodModel, S: StepSolver<'a, M>> StrandDynamics for StrandStepper<'a, M, S> {
    fn advance(&mut self, motion: &Motion, t0: f64, h: f64) -> StepReport {
        StrandStepper::advance(self, motion, t0, h)
    }
    fn positions(&self) -> &[[f64; 3]] {
        StrandStepper::positions(self)
    }
    fn local_positions(&self) -> Vec<[f64; 3]> {
        StrandStepper::local_positions(self)
    }
    fn energies(&self) -> Energies {
        StrandStepper::energies(self)
    }
    fn length(&self) -> f64 {
        let sys = self.system();
        sys.length * sys.frame.units_per_meter
    }
}

/// Where a strand's time stepping starts.
#[derive(Debug, Clone, Copy)]
pub struct StepStart<'a> {
    /// The strand's problem (rest shape, clamp, pins, load).
    pub problem: &'a StrandProblem<'a>,
    /// Its state at rest: positions in groom units, in the scalp's frame; internal DOFs empty
    /// for their rest values.
    pub start: &'a StrandState,
    /// The scalp's pose.
    pub pose: &'a RigidTransform,
    /// The step settings.
    pub settings: StepSettings,
}

/// A time-stepping backend: makes the stepper of each strand.
pub trait Dynamics: Send + Sync {
    /// A short name, e.g. `newton/der`.
    fn name(&self) -> String;

    /// The stepper of a strand from `at` (see [`StepStart`]). Bad input (problem, start,
    /// settings) is an error.
    fn strand<'s>(
        &'s self,
        at: &StepStart<'_>,
    ) -> Result<Box<dyn StrandDynamics + 's>, SettleError>;
}

impl<M: RodModel> Dynamics for NewtonSettle<M> {
    fn name(&self) -> String {
        format!("newton/{}", self.model().name())
    }

    fn strand<'s>(
        &'s self,
        at: &StepStart<'_>,
    ) -> Result<Box<dyn StrandDynamics + 's>, SettleError> {
        Ok(Box::new(StrandStepper::new(
            NewtonStep::new(self, at.problem)?,
            at,
        )?))
    }
}

/// A Newton time-stepping backend of the given model kind.
pub fn newton_dynamics(
    kind: ModelKind,
    material: Material,
    settings: NewtonSettings,
) -> Box<dyn Dynamics> {
    match kind {
        ModelKind::Der => Box::new(NewtonSettle::new(Der::new(material), settings)),
        ModelKind::MassSpring => Box::new(NewtonSettle::new(MassSpring::new(material), settings)),
    }
}
