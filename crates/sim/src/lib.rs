//! Rod material models (DER, mass-spring), the strand problem every backend shares
//! ([`strand`]), and the Newton settle on faer's sparse LDLT.

pub mod band;
pub mod model;

pub use band::Band;
pub use model::{ClampSi, ModelError, RodModel};
pub mod material;
pub use material::{Material, ModelKind, Section};
pub mod der;
pub mod dynamics;
pub use der::Der;
pub mod linsolve;
pub mod mass_spring;
pub mod newton;
pub mod settings_error;
pub mod strand;
pub use mass_spring::MassSpring;
pub use newton::{NewtonSettings, NewtonSettle, settle_backend};
pub use settings_error::{Requirement, SettingsError};
pub use strand::StrandSystem;
