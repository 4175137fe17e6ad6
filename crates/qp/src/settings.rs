//! Settings of the sequential-QP settle.

use preload_sim::{Requirement, SettingsError};

/// Settings of [`crate::QpSettle`]. Lengths are fractions of the strand's rest length `L`;
/// forces are fractions of the strand's weight `W` (see [`preload_settle::StrandReport::residual`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QpSettings {
    /// Cap on SQP iterations per strand. Default 200.
    pub max_iterations: u32,
    /// Convergence: the KKT force residual (inf-norm over free DOFs of the internal plus external
    /// plus contact forces, over the strand's weight) must fall below this. Default 1e-9.
    pub residual_tolerance: f64,
    /// Convergence: no free vertex may be inside a collider by more than this fraction of `L`,
    /// and every vertex carrying a contact force must be within it of the surface. Default 1e-7.
    pub penetration_tolerance: f64,
    /// A vertex gets a linearised constraint for a collider when its signed distance is below
    /// this fraction of `L`. A step is also shortened so that no vertex moves farther than its
    /// distance to a collider it has no constraint for, so vertices cannot tunnel. Default 0.1.
    pub contact_margin: f64,
    /// A constraint multiplier above this fraction of the strand's weight counts as an active
    /// contact (in `contacts` and the complementarity test). Default 1e-9.
    pub contact_force_floor: f64,
    /// Convergence when the forces are at their rounding floor (above `residual_tolerance` but
    /// not resolvable in f64, see the Newton backend): the QP step's largest vertex move must be
    /// below this fraction of `L`. Default 1e-10.
    pub step_tolerance: f64,
    /// Largest vertex displacement of one step, in strand lengths (longer steps are shortened
    /// before the line search). Default 0.5.
    pub max_step: f64,
    /// Use the exact Hessian in the QP whenever it is positive definite on the free DOFs (else
    /// the model's PSD projection, which converges only linearly where springs are compressed).
    /// Default true.
    pub exact_hessian_first: bool,
    /// Armijo constant of the backtracking line search on the merit function. Default 1e-4.
    pub armijo: f64,
    /// Step reduction factor of the line search, in (0, 1). Default 0.5.
    pub backtrack: f64,
    /// Most step reductions in one line search before it is declared stalled. Default 40.
    pub max_line_search_steps: u32,
    /// Most regularised retries of one QP subproblem (a diagonal shift growing 100× a retry,
    /// from 1e-10 of the largest diagonal entry). Default 8.
    pub max_regularizations: u32,
    /// Interior-point iteration cap of one QP subproblem (clarabel `max_iter`). Default 100.
    pub qp_max_iterations: u32,
    /// Tolerance of the QP subproblems (clarabel's duality-gap and feasibility tolerances, on
    /// the problem scaled to `L` and `W`). Default 1e-8 (clarabel's own): the step is polished
    /// to full accuracy on clarabel's active set, so clarabel need only find that set.
    pub qp_tolerance: f64,
    /// Keep one clarabel solver per strand and update its data (`update_P/q/A/b`) while the set of
    /// constrained vertex–collider pairs is unchanged, instead of a fresh setup every step.
    /// Default true.
    pub reuse_setup: bool,
    /// Try each QP subproblem first as an exact equality-constrained solve on the last step's
    /// active set (corrected by a few active-set rounds); clarabel is called only when that
    /// does not reach a KKT point of the QP. Off: clarabel solves every subproblem that has
    /// collider rows. Default true.
    pub warm_active_set: bool,
    /// Check, at a converged point, that the exact Hessian is positive definite on the free DOFs
    /// tangent to the active contacts (otherwise the status is `Unstable`). Default true.
    pub check_stability: bool,
}

impl Default for QpSettings {
    fn default() -> Self {
        QpSettings {
            max_iterations: 200,
            residual_tolerance: 1e-9,
            penetration_tolerance: 1e-7,
            contact_margin: 0.1,
            contact_force_floor: 1e-9,
            step_tolerance: 1e-10,
            max_step: 0.5,
            exact_hessian_first: true,
            armijo: 1e-4,
            backtrack: 0.5,
            max_line_search_steps: 40,
            max_regularizations: 8,
            qp_max_iterations: 100,
            qp_tolerance: 1e-8,
            reuse_setup: true,
            warm_active_set: true,
            check_stability: true,
        }
    }
}

impl QpSettings {
    /// Check every field is in range; the error names the field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        SettingsError::check_count("qp.max_iterations", self.max_iterations)?;
        SettingsError::check_count("qp.max_line_search_steps", self.max_line_search_steps)?;
        SettingsError::check_count("qp.qp_max_iterations", self.qp_max_iterations)?;
        preload_sim::check_positive_fields!("qp", self;
            residual_tolerance, penetration_tolerance, contact_margin, contact_force_floor,
            qp_tolerance, step_tolerance, max_step)?;
        // Below 1/2 so that a full Newton step near the solution passes the merit's test.
        SettingsError::check_open("qp.armijo", self.armijo, 0.0, 0.5)?;
        SettingsError::check_open("qp.backtrack", self.backtrack, 0.0, 1.0)?;
        if self.penetration_tolerance >= self.contact_margin {
            return Err(SettingsError::new(
                "qp.penetration_tolerance",
                self.penetration_tolerance,
                Requirement::Below {
                    setting: "qp.contact_margin",
                    value: self.contact_margin.to_string(),
                },
            ));
        }
        Ok(())
    }
}
