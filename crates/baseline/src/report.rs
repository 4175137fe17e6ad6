//! Reports of the baselines: the same measures as the closed-box optimizer's (settles, linear
//! solves, residuals, wall time), per strand and in total.

use preload_sim::ModelKind;

/// Which baseline ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaselineMethod {
    /// Inverse statics: rest strains from the force and moment balance at the goal.
    InverseStatics,
    /// Adjoint: Gauss–Newton on `½|S(X) - x_goal|²` with `dS/dX = -H⁻¹ ∂²E/∂q∂X`.
    Adjoint,
}

impl BaselineMethod {
    /// Short label for tables (`inverse`, `adjoint`).
    pub fn label(self) -> &'static str {
        match self {
            BaselineMethod::InverseStatics => "inverse",
            BaselineMethod::Adjoint => "adjoint",
        }
    }
}

/// How a strand ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaselineOutcome {
    /// Inverse statics: the goal is an equilibrium of the computed rest strains (every force
    /// below [`crate::InverseSettings::equilibrium_tolerance`] of the weight, or at its rounding
    /// floor). Adjoint: the residual reached the tolerance.
    #[default]
    Converged,
    /// Inverse statics: the balance left a residual force above the tolerance (mass-spring: the
    /// Newton solve in the rest positions stopped short). Adjoint: the iteration cap was
    /// reached, or no step decreased the residual any more (a goal no rest shape reaches).
    Inexact,
    /// Inverse statics: the balance has no solution of the model's form (a singular hinge
    /// balance, a spring that would need a non-positive rest length); the goal's own rest
    /// strains are returned. Adjoint: a step could not be computed (a settle did not converge,
    /// the Hessian is not positive definite at the settled state, the Jacobian is singular).
    /// See the message.
    Failed,
}

impl BaselineOutcome {
    /// A snake_case label.
    pub fn label(self) -> &'static str {
        match self {
            BaselineOutcome::Converged => "converged",
            BaselineOutcome::Inexact => "inexact",
            BaselineOutcome::Failed => "failed",
        }
    }
}

/// One strand's report.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct StrandBaselineReport {
    /// Strand index in the groom.
    pub strand: usize,
    /// How it ended.
    pub outcome: BaselineOutcome,
    /// Inverse statics: the force residual of the goal under the computed rest strains, the
    /// inf-norm of the net force on the free DOFs over the strand weight (torques over weight ×
    /// length). Adjoint: the largest vertex distance to the goal over the strand length after
    /// the last accepted settle.
    pub residual: f64,
    /// Iterations: adjoint Gauss–Newton steps; inverse statics fixed-point passes over the
    /// masses (mass-spring) or 1 (DER, one tip-to-root pass).
    pub iterations: u32,
    /// Settle calls (inverse statics: 0).
    pub settle_calls: u64,
    /// Solver (Newton or SQP) iterations of those settles.
    pub solver_iterations: u64,
    /// Linear solves: numeric factorisations, those of the settles and the method's own (the
    /// adjoint's Hessian, twist re-balance and Jacobian factorisations; inverse statics'
    /// per-strand block-triangular solve (DER) or the Newton solve's factorisations
    /// (mass-spring)).
    pub factorizations: u64,
    /// Right-hand sides solved with the method's own factorisations.
    pub back_substitutions: u64,
    /// Inverse statics: how far the rest strains the model derives from the reconstructed rest
    /// positions are from the computed ones. DER: the largest relative rest-length or absolute
    /// rest-curvature mismatch (the twist is in [`StrandBaselineReport::rest_twist`]).
    /// Mass-spring: the largest relative mismatch of a spring's rest length. 0 for the adjoint.
    pub positions_strain_error: f64,
    /// Inverse statics: the force residual of the goal (over the strand weight, as
    /// [`StrandBaselineReport::residual`]) when the model derives every rest quantity from the
    /// reconstructed rest positions alone (DER: with the twist angles re-balanced). 0 for the
    /// adjoint.
    pub positions_residual: f64,
    /// Inverse statics on DER: the largest rest twist |m̄| (rad), which rest positions cannot
    /// carry (their Bishop frames have none). 0 otherwise.
    pub rest_twist: f64,
    /// Why the strand is not converged, if it is not.
    pub message: Option<String>,
}

/// Totals over the strands.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct BaselineTotals {
    /// Strands.
    pub strands: usize,
    /// Strands converged.
    pub converged: usize,
    /// Settle calls.
    pub settle_calls: u64,
    /// Solver (Newton or SQP) iterations of the settles.
    pub solver_iterations: u64,
    /// Numeric factorisations (linear solves).
    pub factorizations: u64,
    /// Right-hand sides solved with the method's own factorisations.
    pub back_substitutions: u64,
    /// Largest strand residual (see [`StrandBaselineReport::residual`]).
    pub max_residual: f64,
}

impl BaselineTotals {
    pub(crate) fn of(strands: &[StrandBaselineReport]) -> BaselineTotals {
        let mut t = BaselineTotals {
            strands: strands.len(),
            ..Default::default()
        };
        for s in strands {
            t.converged += usize::from(s.outcome == BaselineOutcome::Converged);
            t.settle_calls += s.settle_calls;
            t.solver_iterations += s.solver_iterations;
            t.factorizations += s.factorizations;
            t.back_substitutions += s.back_substitutions;
            t.max_residual = if s.residual.is_nan() || t.max_residual.is_nan() {
                f64::NAN
            } else {
                t.max_residual.max(s.residual)
            };
        }
        t
    }
}

/// The report of a baseline run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BaselineReport {
    /// The method.
    pub method: BaselineMethod,
    /// The rod model.
    pub model: ModelKind,
    /// Per strand, in groom order.
    pub strands: Vec<StrandBaselineReport>,
    /// Totals.
    pub totals: BaselineTotals,
    /// Wall time, s.
    pub wall_seconds: f64,
}
