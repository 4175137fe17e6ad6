//! The groom data model of `preload`: a [`Groom`] mirrors a linear USD `BasisCurves`
//! (per-curve vertex counts, flat `f64` points, optional per-vertex widths, named per-vertex
//! float primvars, and the preload result, `rest_points` and `pinned`; the first point of every
//! curve is its root), with its validation ([`Groom::validate`]), summaries and the synthetic
//! generator ([`generate()`]). No file formats: those are `preload-groom`'s, which re-exports
//! everything here, so that the closed box (`preload-settle`) compiles without them.

pub mod error;
pub mod generate;
pub mod model;
pub mod summary;
pub mod validate;

pub use error::{GroomError, Result};
pub use generate::{GenerateParams, Style, generate};
pub use model::{CurveGroup, Groom, UpAxis, polyline_length};
pub use summary::{GroomSummary, Stats};
pub use validate::{Degeneracy, DegenerateStrand};
