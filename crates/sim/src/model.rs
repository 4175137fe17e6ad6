//! The rod material model interface: energy, gradient and banded Hessian of one strand.
//!
//! Models work in SI units (metres, kilograms, newtons). The DOF vector of a strand holds the
//! vertex positions and any internal DOFs of the model, in an order along the strand so that the
//! Hessian is banded (DER interleaves `x_i, y_i, z_i, θ_i`).

use crate::band::Band;

/// Bad rest data for a model (the caller maps it to a `SettleError`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("vertex {vertex}: {message}")]
pub struct ModelError {
    /// Vertex (index within the strand) concerned.
    pub vertex: usize,
    /// What is wrong.
    pub message: String,
}

/// Root clamp in SI units: root position and unit tangent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClampSi {
    /// Root position, metres.
    pub root: [f64; 3],
    /// Unit root tangent.
    pub tangent: [f64; 3],
}

/// A discrete rod material model.
///
/// The clamp is the model's business: it must hold the root vertex (listed in
/// [`RodModel::clamped_dofs`]) and the root tangent (e.g. with a fixed ghost vertex one segment
/// behind the root whose hinge counts over half a segment, see `fixtures/reference/README.md`).
pub trait RodModel: Send + Sync {
    /// Precomputed rest quantities of one strand (rest lengths, curvatures, stiffnesses, masses).
    type Rest: Send + Sync;
    /// Per-iterate auxiliary state (DER: reference frames carried by parallel transport; `()` for
    /// models that have none).
    type Frames: Clone + Send + Sync;

    /// Short name for reports (`der`, `mass-spring`).
    fn name(&self) -> &'static str;

    /// Prepare the rest data of a strand from rest positions (m), the clamp, and optional
    /// per-vertex radii (m; `None` uses the material radius).
    fn prepare(
        &self,
        rest: &[[f64; 3]],
        clamp: &ClampSi,
        radii: Option<&[f64]>,
    ) -> Result<Self::Rest, ModelError>;

    /// Number of vertices of the strand.
    fn vertex_count(&self, rest: &Self::Rest) -> usize;

    /// Total number of DOFs.
    fn dof_count(&self, rest: &Self::Rest) -> usize;

    /// Index of vertex `i`'s x coordinate in the DOF vector (y, z follow).
    fn vertex_dof(&self, i: usize) -> usize;

    /// Half-bandwidth of the Hessian in this DOF ordering.
    fn bandwidth(&self) -> usize;

    /// DOFs the clamp holds fixed (at least the root vertex's three coordinates).
    fn clamped_dofs(&self, rest: &Self::Rest) -> Vec<usize>;

    /// The DOF vector of the rest configuration (the default starting point).
    fn rest_dofs(&self, rest: &Self::Rest) -> Vec<f64>;

    /// Lumped mass of every vertex, kg.
    fn vertex_masses(&self, rest: &Self::Rest) -> Vec<f64>;

    /// Frames for the DOF vector `q` when nothing better is known (e.g. Bishop frames of `q`
    /// started from the clamp frame).
    fn initial_frames(&self, rest: &Self::Rest, q: &[f64]) -> Self::Frames;

    /// Frames for `q_new`, carried from `frames` (valid at `q_old`) by parallel transport over the
    /// step; used for every trial point of a line search and for accepted steps.
    fn transport_frames(
        &self,
        rest: &Self::Rest,
        frames: &Self::Frames,
        q_old: &[f64],
        q_new: &[f64],
    ) -> Self::Frames;

    /// Internal elastic energy at `q` (J).
    fn energy(&self, rest: &Self::Rest, frames: &Self::Frames, q: &[f64]) -> f64;

    /// Internal elastic energy at `q`, and its gradient added into `grad` (len = DOF count).
    fn gradient(
        &self,
        rest: &Self::Rest,
        frames: &Self::Frames,
        q: &[f64],
        grad: &mut [f64],
    ) -> f64;

    /// The Hessian of the internal energy at `q` added into `hess`. With `project`, every element
    /// Hessian is made positive semi-definite (eigenvalues clamped at zero) before it is added,
    /// so the sum is PSD; without it the exact Hessian is assembled.
    fn hessian(
        &self,
        rest: &Self::Rest,
        frames: &Self::Frames,
        q: &[f64],
        project: bool,
        hess: &mut Band,
    );
}
