//! Settings of the Newton settle, every field documented with its default.

use crate::settings_error::SettingsError;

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
    /// only to first order) instead of the straight line `q + α d`; used when the held vertices
    /// are the root and a prefix of pins (the curve starts after them; other pins keep the
    /// straight line, since rebuilding the chain would move them). Default true: it cuts the iterations of a large-deflection settle from the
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
    /// Check every field's range; the error names the field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        crate::check_positive_fields!("newton", self;
            tolerance, step_tolerance, max_step, initial_regularization, pivot_tolerance,
            pivot_floor, initial_damping, escape_step)?;
        SettingsError::check_open("newton.armijo", self.armijo, 0.0, 1.0)?;
        SettingsError::check_open("newton.backtrack", self.backtrack, 0.0, 1.0)?;
        SettingsError::check_count("newton.max_iterations", self.max_iterations)?;
        SettingsError::check_count("newton.max_line_search_steps", self.max_line_search_steps)?;
        Ok(())
    }
}
