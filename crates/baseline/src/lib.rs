//! Material-aware preload baselines: the methods that look inside the rod model, beside the
//! closed-box optimizer (`preload-optimizer`) that does not.
//!
//! - [`inverse_statics`]: the rest strains that make the goal an equilibrium, directly, from the
//!   tip-to-root force and moment balance of a root-clamped strand (DER), or by Newton's method
//!   on the force balance in the rest positions (mass-spring, whose rest strains are its rest
//!   positions); see [`inverse`]. The strains are carried into the model exactly by the
//!   override model of [`overrides`], and [`OverrideSettle`] settles with them; rest positions
//!   are reconstructed too (exact for DER up to the rest twist, which positions cannot carry).
//! - [`adjoint()`]: Gauss–Newton on `½|S(X) - x_goal|²` over rest positions, with the settle's
//!   Jacobian `dS/dX = -H⁻¹ ∂²E/∂q∂X` from the model's mixed derivatives ([`mixed`]).
//!
//! Both report the closed-box methods' measures ([`BaselineReport`]): settle calls, linear
//! solves (numeric factorisations), residuals, wall time. Each result is judged, like the
//! closed-box ones, by an independent settle under full gravity (`preload_optimizer::verify`):
//! of the rest positions with the plain backend, or of the rest strains with [`OverrideSettle`].
//!
//! Everything here is per strand; strands run in parallel (rayon).

pub mod adjoint;
mod cholesky;
pub mod inverse;
pub mod mixed;
pub mod overrides;
mod report;
mod strand;

pub use adjoint::{AdjointResult, AdjointSettings, adjoint};
pub use inverse::{InverseResult, InverseSettings, inverse_statics};
pub use mixed::{JacobianError, MixedDerivatives, SettleJacobian, settle_jacobian};
pub use overrides::{DerOverride, MassSpringStrains, OverrideSettle, StrandStrains};
pub use report::{
    BaselineMethod, BaselineOutcome, BaselineReport, BaselineTotals, StrandBaselineReport,
};

/// Bad input or settings (numerical outcomes are per-strand [`BaselineOutcome`]s).
#[derive(Debug, thiserror::Error)]
pub enum BaselineError {
    /// The goal groom is malformed.
    #[error("invalid groom: {0}")]
    Groom(#[from] preload_groom::GroomError),
    /// A strand cannot be handled.
    #[error("strand {strand}{}: {message}", .vertex.map(|v| format!(", vertex {v}")).unwrap_or_default())]
    InvalidInput {
        /// The strand concerned.
        strand: usize,
        /// The vertex concerned, where it applies.
        vertex: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// The load is not finite.
    #[error("invalid load: {0}")]
    InvalidLoad(String),
    /// A setting or the material is out of range.
    #[error("invalid settings: {0}")]
    InvalidSettings(String),
    /// The settle rejected a problem.
    #[error("settle: {0}")]
    Settle(#[from] preload_settle::SettleError),
}
