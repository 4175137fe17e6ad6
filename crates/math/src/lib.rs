//! Small shared numerics for every `preload` crate, with no dependency beyond std.
//!
//! - [`vec3`]: arithmetic on `[f64; 3]` (sums, products, norms, normalisation).
//! - [`rng`]: [`rng::SplitMix64`], a deterministic generator for test vectors.
//! - [`band_cholesky`]: [`band_cholesky::BandCholesky`], the Cholesky factorisation `A = L Lᵀ`
//!   of a symmetric positive definite band matrix and its exact solves.
//!
//! The crate holds no simulator or material code, so the closed-box optimizer may depend on it.
//! Each function fixes its order of operations: callers whose results are snapshot-tested rely
//! on it being bitwise stable.

pub mod band_cholesky;
pub mod rng;
pub mod shape;
pub mod vec3;
