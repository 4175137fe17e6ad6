//! The groom data model of `preload`, its file formats, validation and a synthetic generator.
//!
//! A [`Groom`] mirrors a linear USD `BasisCurves`: per-curve vertex counts, flat `f64` points,
//! optional per-vertex widths, named per-vertex float primvars (artist maps), and the preload
//! result (`rest_points`, `pinned`). The first point of every curve is its root.
//!
//! # Reading and writing
//!
//! [`read`] / [`read_with`] pick the format from the file extension (case-insensitive, see
//! [`Format`]), parse, apply the degenerate-strand policy of [`ReadOptions`] and validate
//! ([`Groom::validate`]); every error names the file. [`write()`] validates, encodes in memory and
//! writes atomically (a temporary file in the target directory, renamed over the target), so a
//! failure never leaves a partial or a new file behind. The per-format modules ([`usda`],
//! [`usdc`], [`usdz`], [`alembic`], [`hair`], [`tfx`], [`obj`], [`json`]) read and write from memory; [`read_bytes`] and
//! [`write_bytes`] do the same for a [`Format`] value.
//!
//! | format | read | write | stores |
//! |---|---|---|---|
//! | `.usda` | yes | yes | everything (points and widths as f32, rest points as f64); [`usda::update_file`] keeps the rest of a file |
//! | `.usdc` | yes | yes | as `.usda` (binary crate file, [`usdc`]: guarded reader) |
//! | `.usd`  | yes | yes | as `.usda`; read as crate or text by its header, written as crate |
//! | `.usdz` | yes | yes | as `.usda` (the package's root layer, [`usdz`]) |
//! | `.abc`  | yes | no  | Alembic `ICurves` ([`alembic`]): points (f32), widths, `.arbGeomParams` float primvars |
//! | `.hair` | yes | yes | points (f32), widths (thickness), primvars `transparency`, `color_r/g/b` |
//! | `.tfx`  | yes | no  | points (f32), pinned (w = 0) |
//! | `.obj`  | yes | yes | points (shortest round-trip decimal f64) |
//! | `.json` | yes | yes | everything, f64 exact |

mod io;
mod scope;
// The model's modules under their old paths, for the format code.
pub(crate) use preload_model::{error, model, validate};

pub mod alembic;
mod binary;
pub use preload_model::generate;
pub mod hair;
pub mod json;
pub mod obj;
pub mod tfx;
mod usd;
pub use usd::{usda, usdc, usdz};

pub use binary::{check_f32_writable, f32_rounding};
pub use io::{
    Format, ReadOptions, ReadReport, check_output_path, encode_for_path, read, read_bytes,
    read_regular_file, read_regular_text, read_with, remove_stale_temporary_files,
    remove_temporary_files, temporary_file_prefix, unstorable_data, write, write_all_atomically,
    write_atomically, write_bytes, write_bytes_with_names, write_with_names,
};
pub use preload_model::{CurveGroup, Groom, UpAxis, polyline_length};
pub use preload_model::{Degeneracy, DegenerateStrand};
pub use preload_model::{GenerateParams, Style};
pub use preload_model::{GroomError, Result};
pub use preload_model::{GroomSummary, Stats};
pub use usda::UsdNames;
