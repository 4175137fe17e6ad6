//! Backward-Euler time stepping with colliders: [`QpSettle`] as a
//! [`preload_sim::dynamics::Dynamics`] backend.
//!
//! Each step minimises the strand problem's incremental potential (its energy plus the inertia
//! term the stepper sets, see `preload_sim::dynamics::stepper`) with the SQP loop of
//! [`QpSettle`], so the colliders are inequality constraints in every step (the hair cannot
//! pass through the body within a step, whatever its speed). The colliders are given in the
//! groom's rest pose and move rigidly with the scalp: the stepper solves in the scalp's frame,
//! where they are fixed.

use preload_settle::{SettleError, StrandReport};
use preload_sim::dynamics::{Dynamics, StepSolver, StepStart, StrandDynamics, StrandStepper};
use preload_sim::strand::{Iterate, StrandSystem};
use preload_sim::{Der, MassSpring, Material, ModelKind, RodModel};

use crate::scene::Scene;
use crate::settings::QpSettings;
use crate::sqp::QpSettle;
use crate::strand::Strand;

/// The SQP loop of [`QpSettle`] as a step solver.
struct QpStep<'a, M: RodModel> {
    qp: &'a QpSettle<M>,
    strand: Strand<'a, M>,
}

impl<'a, M: RodModel> StepSolver<'a, M> for QpStep<'a, M> {
    fn system(&self) -> &StrandSystem<'a, M> {
        &self.strand.sys
    }
    fn system_mut(&mut self) -> &mut StrandSystem<'a, M> {
        &mut self.strand.sys
    }
    fn solve(&mut self, it: Iterate<M::Frames>) -> (Iterate<M::Frames>, StrandReport) {
        // The SQP loop starts from the model's initial frames of its start (as every QP
        // settle does) and returns the DOFs; the iterate is rebuilt there.
        let (q, report) = self.qp.iterate(&self.strand, it.q);
        (self.strand.sys.iterate_at(q), report)
    }
}

impl<M: RodModel> Dynamics for QpSettle<M> {
    fn name(&self) -> String {
        format!("qp/{}", self.model().name())
    }

    fn strand<'s>(
        &'s self,
        at: &StepStart<'_>,
    ) -> Result<Box<dyn StrandDynamics + 's>, SettleError> {
        let scene = self.scene();
        let (strand, _) = Strand::new(self.model(), self.settings(), scene, at.problem, None)?;
        Ok(Box::new(StrandStepper::new(
            QpStep { qp: self, strand },
            at,
        )?))
    }
}

/// A time-stepping backend of the given model kind: backward Euler whose steps are the
/// sequential QP with the colliders of `scene` (groom units, rest pose; they move with the
/// scalp).
pub fn qp_dynamics(
    kind: ModelKind,
    material: Material,
    settings: QpSettings,
    scene: Scene,
) -> Box<dyn Dynamics> {
    match kind {
        ModelKind::Der => Box::new(QpSettle::new(Der::new(material), settings, scene)),
        ModelKind::MassSpring => {
            Box::new(QpSettle::new(MassSpring::new(material), settings, scene))
        }
    }
}
