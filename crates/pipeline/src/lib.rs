//! From a configuration and a groom to the objects that compute: the backend (closed box), the
//! full load, the preload settings, the figure.
//!
//! The `preload` CLI, `cargo xtask compare` and the benches share this crate, so that one place
//! maps (rod model, backend, material, colliders) to a [`Backend`], and one function measures
//! the per-vertex residual ([`residuals`]).
//!
//! - [`Config`]: the TOML configuration (`[material]`, `[scene]`, `[settle]`, `[preload]`), its
//!   `key=value` overrides and validation; errors are [`ConfigError`]s naming file and key.
//! - [`BackendSpec`]: model + material + [`Solver`] → [`Backend`]; [`SimContext`]: config +
//!   groom → backend and full load, with `preload`, `verify` and the [`Triptych`] of a figure
//!   (its settled panels are [`SettledView`]s).
//! - [`PreloadOverrides`]: per-run changes to `[preload]` ([`Config::preload_settings`]).

mod backend;
mod config;
mod dynamics;
mod error;
mod figure;
mod served;
mod settings;
pub mod shard;

pub use backend::{
    Backend, BackendSpec, ROOT_DEPTH_TOLERANCE, SimContext, Solver, check_roots_outside,
    collider_scene, primvar,
};
pub use config::{
    BackendKind, Config, EXPERT_KEYS, MaterialConfig, PHYSICAL_RANGE, SceneConfig, SettleConfig,
};
pub use dynamics::{
    DynamicsContext, FrameReport, Run, Simulation, StrandSummary, load_motion, parse_motion,
};
pub use error::{ConfigError, PipelineError, error_text};
pub use figure::{SettledView, Triptych, collider_shapes, fmt_num, max_residual, residuals};
/// The scalp motion of `preload simulate` (see [`load_motion`]).
pub use preload_sim::dynamics::{MAX_STEP_STRETCH, Motion, PRESETS as MOTION_PRESETS};
pub use served::{Served, ServedChecks, served};
pub use settings::{Choices, PreloadOverrides};
