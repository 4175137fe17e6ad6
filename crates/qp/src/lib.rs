//! Constrained settle: sequential QP solved by clarabel, with body colliders and pins as
//! constraints.
//!
//! - [`collider`]: sphere, capsule, plane and triangle-mesh colliders as signed distance
//!   fields (parry3d-f64), with the mesh sign rule and its limits documented there.
//! - [`scene`]: the collider scene file (TOML, groom units) and [`Scene::load`].
//! - [`obj`]: a small OBJ triangle reader for mesh colliders.
//! - [`sqp`]: [`QpSettle`], the [`preload_settle::Settle`] backend: sequential QP on the rod
//!   model's energy (the same problem, units and residual as the Newton backend of
//!   `preload-sim`), colliders as linearised inequality constraints and the clamp and pins as
//!   equalities, solved by clarabel and polished by an exact active-set solve, with a line
//!   search on an exact-penalty merit; [`qp_backend`] builds one for a model kind.
//! - [`settings`]: [`QpSettings`], every field documented with its default.
//! - [`dynamics`]: backward-Euler time stepping with the colliders acting in every step
//!   ([`qp_dynamics`]); each step is the SQP loop on the strand problem with its inertia term.
//!
//! Contact forces are reported per strand in [`preload_settle::StrandReport`] (`contacts`,
//! `max_contact_force`, `min_contact_force`, newtons).

// `!(x > 0.0)` is deliberate throughout: it is true for NaN, which must fail every check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod band_cholesky;
pub mod collider;
pub mod dynamics;
pub mod obj;
pub mod scene;
pub mod settings;
pub mod sqp;
mod strand;
mod subproblem;
mod tangent;

pub use collider::{
    Collider, ColliderError, ColliderShapeData, MeshInfo, MeshOrientation, SignedDistance,
    SupportingPlane,
};
pub use dynamics::qp_dynamics;
pub use obj::{ObjError, TriangleMesh, parse_obj_triangles, read_obj_triangles};
pub use scene::{Scene, SceneError};
pub use settings::QpSettings;
pub use sqp::{QpSettle, qp_backend};
