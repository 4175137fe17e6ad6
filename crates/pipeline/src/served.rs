//! The backend `preload serve` puts behind the settle protocol: the in-process backend with
//! the checks the in-process commands make before any work, made per strand on what a client
//! sends (a strand of another groom, in its own units, under its own gravity), so that a job
//! refused in-process is refused through a server too, each bad strand answered `error`.

use crate::config::{BackendKind, Config};
use crate::error::{ConfigError, PipelineError};
use preload_groom::Groom;
use preload_qp::Scene;
use preload_settle::{Checked, ProblemCheck, SettleError, StrandProblem};

/// An in-process backend that refuses, strand by strand, what the commands refuse up front
/// (see [`ServedChecks`]).
pub type Served = Checked<crate::Backend, ServedChecks>;

/// The checks of [`Served`]: a load factor outside [0, 1], a physical quantity outside
/// [`crate::PHYSICAL_RANGE`] (see [`Config::check_physical`]), a root inside a collider (see
/// [`crate::check_roots_outside`]).
pub struct ServedChecks {
    config: Config,
    scene: Scene,
}

/// `inner` (built from `config` and `scene`), checked as in-process commands check.
pub fn served(inner: crate::Backend, config: Config, scene: Scene) -> Served {
    Checked {
        inner,
        check: ServedChecks { config, scene },
    }
}

impl ProblemCheck for ServedChecks {
    /// The in-process checks of one strand's problem.
    fn check(&self, problem: &StrandProblem<'_>) -> Result<(), SettleError> {
        let invalid = |message: String| SettleError::InvalidInput {
            strand: problem.strand,
            vertex: None,
            message,
        };
        let factor = problem.load.factor;
        if !(0.0..=1.0).contains(&factor) {
            return Err(invalid(format!(
                "the load factor {factor} is outside [0, 1] (the share of gravity applied)"
            )));
        }
        let n = problem.rest.len();
        if n < 2 {
            return Err(invalid(format!("{n} rest points: a strand has at least 2")));
        }
        if let Some(radii) = problem.radii
            && radii.len() != n
        {
            return Err(invalid(format!(
                "{} radii for {n} rest points (one per vertex)",
                radii.len()
            )));
        }
        // The strand as a one-strand groom of the client's units, under the client's gravity,
        // its root where the clamp holds it.
        let mut points = problem.rest.to_vec();
        points[0] = problem.clamp.root;
        let mut groom = Groom::from_curves(vec![n], points);
        groom.units_per_meter = problem.units_per_meter;
        groom.widths = problem
            .radii
            .map(|radii| radii.iter().map(|r| 2.0 * r).collect());
        let mut config = self.config.clone();
        config.scene.gravity = Some(problem.load.gravity);
        config.scene.units_per_meter = Some(problem.units_per_meter);
        config.material.use_widths = problem.radii.is_some();
        if config.settle.backend == BackendKind::External {
            config.settle.backend = BackendKind::Newton;
        }
        match config.check_physical(&groom) {
            Ok(_) => {}
            Err(ConfigError::Physical { message, .. }) => return Err(invalid(message)),
            Err(e) => return Err(invalid(e.to_string())),
        }
        match crate::check_roots_outside(&self.scene, &groom) {
            Ok(()) => Ok(()),
            Err(PipelineError::RootInsideCollider {
                depth,
                length,
                collider,
                kind,
                ..
            }) => Err(invalid(crate::error::root_inside(
                depth, length, collider, kind,
            ))),
            Err(e) => Err(invalid(e.to_string())),
        }
    }
}
