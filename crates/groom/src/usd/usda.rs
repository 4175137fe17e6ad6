//! USD text (`.usda`): linear `BasisCurves` prims, read and written with the `openusd` crate.
//!
//! # Reading
//! The file is parsed as one layer (`openusd::usda`); its prims are walked depth-first in file
//! order and every active `def BasisCurves` prim becomes one [`CurveGroup`] (name = prim path)
//! of the groom, in that order. Per prim:
//! - `type` must be `"linear"` (it must be authored: USD's fallback is `"cubic"`), `wrap`
//!   `"nonperiodic"` (the fallback) or `"pinned"`;
//! - `curveVertexCounts` and `points` (point3f[], or any 3-vector array) are required;
//! - `widths` (or `primvars:widths`, which USD gives precedence) → `widths`;
//! - `primvars:preload:restPoints` (any 3-vector array: point3d[], point3f[], float3[], ...)
//!   → `rest_points`; `primvars:preload:pinned` (bool[] or int[], nonzero = pinned) → `pinned`;
//! - every other `primvars:NAME` of a float type (float, double, half, scalar or array) → the
//!   primvar `NAME`. Other primvars (colours, `st`, normals, ...) are not read.
//!
//! Arrays are expanded to one value per vertex by their `interpolation` metadata: `constant`
//! (1 value), `uniform` (one per curve), `vertex`, `varying` or `faceVarying` (one per vertex:
//! identical for linear curves). Without the metadata the length decides among these (1, one
//! per curve, one per vertex). Indexed primvars (`primvars:NAME:indices`) are expanded;
//! `elementSize` other than 1 is an error. An attribute with only time samples gives its
//! earliest sample. Several prims must carry the same optional data (all or none of widths,
//! rest points, pinned, each primvar).
//!
//! Stage metadata: `upAxis` (`"Y"` or `"Z"`; absent: `"Y"`, USD's fallback) and
//! `metersPerUnit` (absent: 0.01, USD's fallback, i.e. centimetres, so `units_per_meter` 100;
//! a Houdini or Blender export authors it explicitly).
//!
//! # Writing
//! One `BasisCurves` prim per group, in order, at the group's path, with `def Xform` ancestors
//! (a groom without groups is written as `/Groom/Hair`, and a file with the single prim
//! `/Groom/Hair` reads back without groups, so both directions round-trip). Each prim gets
//! `type = "linear"`, `curveVertexCounts`, `points` (point3f[]), `widths` (float[], vertex),
//! every primvar as float[] (vertex), `primvars:preload:restPoints` as **point3d[]** (vertex: the
//! preload result keeps its full f64 precision) and `primvars:preload:pinned` as bool[]
//! (vertex), plus `extent`. Stage metadata `upAxis`, `metersPerUnit` (the reciprocal of
//! `units_per_meter`, chosen so that it reads back to the same value) and `defaultPrim`.
//!
//! To keep the rest of a production file (meshes, other primvars, metadata), write with
//! [`update_string`] / [`update_file`] instead: they re-author only what changed in the file the
//! groom was read from.
//!
//! # Limits, and what `openusd` 0.6.0 could not do
//! - The schema types `points` as point3f[] and `widths` as float[]: f64 points and widths are
//!   stored at f32 precision (a USD rule, not a crate limitation). USD round trips of f32 data
//!   are exact, except that the crate's text writer prints `-0.0` as `0.0`.
//! - The crate's text writer prints f32 values as the decimal of the widened f64
//!   (`0.10000000149011612`, not `0.1`): exact, but files are about twice as large as USD's
//!   own; and it does not keep comments or formatting of a file it rewrites.
//! - Composition is not followed: this reader works on the one layer through the crate's
//!   layer API (which parses from memory and needs no asset resolution), not on a composed
//!   `Stage`, so `subLayers` are an error, and so are references, payloads, inherits, specializes and variant sets on a
//!   `BasisCurves` prim (flatten with `usdcat --flatten` first). Prims' own transforms
//!   (`xformOp`s) are not applied: points are read and written in prim space.
//! - Binary `.usdc`/`.usd` ([`super::usdc`]) and `.usdz` ([`super::usdz`]) layers go through the
//!   same reader and writer.
//! - `nan` and `inf` parse; validation then rejects them, naming strand and vertex.
//! - Nesting deeper than [`MAX_NESTING`] (200) levels of `{`, `(` and `[` is an error naming the
//!   line, found by a scan before parsing: the crate's parser recurses per level and a deeper
//!   file would overflow the stack.

pub use super::names::{
    DEFAULT_PRIM_PATH, PINNED_PRIMVAR, REST_POINTS_PRIMVAR, ROLE_KEY, UsdNames, is_identifier,
    is_namespaced_identifier,
};
pub use super::text::{MAX_NESTING, MAX_PRIM_DEPTH, read_str, write_string, write_string_animated};
pub use super::update::{update_file, update_string};
pub use super::write::Animation;

pub(crate) use super::read::decode_data;
pub(crate) use super::text::{decode, encode};
pub(crate) use super::write::{check_animation, encode_data};
