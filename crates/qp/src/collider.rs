//! Body colliders as signed distance fields: sphere, capsule, plane and triangle mesh.
//!
//! A collider answers one query, [`Collider::signed_distance`]: the signed distance `φ(x)` from
//! its (offset) surface — positive outside, negative inside — and the unit gradient `∇φ(x)`,
//! the outward direction from the nearest surface point. Closest points and the inside test come
//! from parry3d-f64 (`Ball`, `Capsule`, `HalfSpace`, `TriMesh`); the skin `offset` is subtracted
//! afterwards, so `φ = dist_signed(x) - offset` keeps a unit gradient. Everything is in the units
//! of the coordinates given (the groom's, for a [`crate::Scene`]).
//!
//! # The sign rule for meshes
//!
//! A triangle mesh's inside test is parry's angle-weighted pseudo-normal test (Bærentzen and
//! Aanæs 2005, enabled by `TriMeshFlags::ORIENTED`): the point is inside when the vector from its
//! closest surface point to it points against the pseudo-normal of the closest feature (the face
//! normal on a face, the sum of the two face normals on an edge, the angle-weighted vertex normal
//! on a vertex). This is exact for a closed, manifold, consistently oriented mesh whose normals
//! point outward. Its limits:
//!
//! - **Orientation.** Faces must be consistently wound; a mesh where some directed edge is used
//!   twice is rejected ([`ColliderError::Mesh`]). Which side is "out" is chosen by
//!   [`MeshOrientation`]: by default from the sign of the enclosed volume (measured from the vertex
//!   centroid, so also meaningful for a mesh with small holes), flipping the winding if negative.
//! - **Open meshes.** Boundary edges (holes, cuts) are allowed and counted in [`MeshInfo`]. The
//!   pseudo-normal sign stays right wherever the closest surface point lies inside the surface;
//!   where it lies on a hole's rim, the rim's pseudo-normal is a single face's normal, which
//!   seen through the hole points the wrong way (a point inside the Sintel head whose closest
//!   feature is an eye hole's rim would read as outside). There the sign comes instead from the
//!   generalised winding number (Jacobson, Kavan and Sorkine-Hornung 2013; `> 1/2` is inside),
//!   which tolerates holes: it costs a pass over all triangles, paid only for such points.
//!   Across a hole the field still jumps sign instead of passing through zero (there is no
//!   surface there to be at distance zero from), and a point in the hole's plane is inside or
//!   outside as the winding number says. The Sintel bust has six holes: the neck cut, both arm
//!   cuts, both eyes and the mouth.
//! - **Duplicate vertices** at identical positions are merged first, so split normals or UV seams
//!   do not break the pseudo-normals.

use std::sync::Arc;

use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::{Isometry, Point, Vector};
use parry3d_f64::na::Unit;
use parry3d_f64::query::{PointQuery, PointQueryWithLocation};
use parry3d_f64::shape::{Ball, Capsule, HalfSpace, TriMesh, TriMeshFlags, TrianglePointLocation};

use crate::obj::TriangleMesh;

/// The signed distance `φ` at a point, its unit gradient `∇φ` and its Hessian `∇²φ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignedDistance {
    /// Signed distance from the offset surface: positive outside, negative inside, in the
    /// collider's units.
    pub distance: f64,
    /// Unit gradient of `φ`: the outward normal direction from the closest surface point.
    pub gradient: [f64; 3],
    /// Hessian of `φ` (1 / the collider's length unit): the curvature of the level set through
    /// the point, zero along `∇φ`. Sphere: `(I − n nᵀ) / |x − c|`; capsule side:
    /// `(I − t tᵀ − n nᵀ) / ρ` (`t` the axis, `ρ` the distance to it); plane and mesh face: 0;
    /// mesh edge or vertex: that of a line or point at the closest-point distance.
    pub hessian: [[f64; 3]; 3],
    /// Whether the closest surface point is on a mesh edge or vertex: a crease, where the
    /// surface itself has no curvature and `hessian` is that of the crease seen from the point
    /// (it grows without bound as the point approaches it).
    pub crease: bool,
}

/// The plane of a mesh triangle over which a point lies (see [`Collider::supporting_planes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportingPlane {
    /// The triangle's index in the mesh.
    pub triangle: u32,
    /// Signed distance of the point from the triangle's (offset) plane, positive on its outer
    /// side.
    pub distance: f64,
    /// The triangle's unit outward normal.
    pub normal: [f64; 3],
}

/// `s (I − Σ vᵢ vᵢᵀ) / d` for unit vectors `vᵢ`.
fn curvature(s: f64, d: f64, directions: &[[f64; 3]]) -> [[f64; 3]; 3] {
    let mut h = [[0.0; 3]; 3];
    if !(d > 0.0) || !d.is_finite() {
        return h;
    }
    for (a, row) in h.iter_mut().enumerate() {
        for (b, entry) in row.iter_mut().enumerate() {
            let mut v = if a == b { 1.0 } else { 0.0 };
            for dir in directions {
                v -= dir[a] * dir[b];
            }
            *entry = s * v / d;
        }
    }
    h
}

/// Bad collider parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ColliderError {
    /// A parameter is out of range; `key` names it as in the scene file.
    #[error("`{key}`: {message}")]
    InvalidParameter {
        /// The parameter (scene key) concerned.
        key: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A triangle mesh cannot serve as a collider.
    #[error("mesh: {0}")]
    Mesh(String),
}

/// Which side of a mesh's triangles is outside.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MeshOrientation {
    /// Decide from the sign of the enclosed volume (measured from the vertex centroid): flip the
    /// winding if it is negative, so normals point outward.
    #[default]
    Auto,
    /// Trust the file: counter-clockwise seen from outside (the OBJ convention).
    AsGiven,
    /// The file's winding is clockwise seen from outside: flip it.
    Reversed,
}

/// What was found when a triangle mesh was turned into a collider.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshInfo {
    /// Vertices after merging duplicate positions.
    pub vertices: usize,
    /// Triangles (degenerate ones with a repeated index removed).
    pub triangles: usize,
    /// Edges used by a single triangle (0 for a closed mesh).
    pub boundary_edges: usize,
    /// Volume enclosed, measured from the vertex centroid, after orientation (positive).
    pub volume: f64,
    /// Whether the file's winding was flipped.
    pub reversed: bool,
}

impl MeshInfo {
    /// Whether the mesh is closed (no boundary edge), so its inside test is exact.
    pub fn is_closed(&self) -> bool {
        self.boundary_edges == 0
    }
}

/// A triangle mesh collider's geometry (shared between clones).
struct MeshGeometry {
    trimesh: TriMesh,
    info: MeshInfo,
    /// Boundary edges (sorted vertex pairs) and vertices: the rims of holes, where the
    /// pseudo-normal sign is unreliable and the winding number decides instead.
    rim_edges: std::collections::HashSet<(u32, u32)>,
    rim_vertices: Vec<bool>,
    /// Distances below this are treated as on the surface at a crease (the gradient then comes
    /// from the pseudo-normal, since rounding has eaten the closest-point direction).
    tiny: f64,
}

#[derive(Clone)]
enum Geometry {
    Sphere {
        center: Point<f64>,
        ball: Ball,
    },
    Capsule(Capsule),
    Plane {
        point: Point<f64>,
        half_space: HalfSpace,
    },
    Mesh(Arc<MeshGeometry>),
}

/// A body collider: a sphere, capsule, plane (half-space) or closed/oriented triangle mesh, with
/// an optional skin `offset` added around it.
#[derive(Clone)]
pub struct Collider {
    geometry: Geometry,
    offset: f64,
}

impl std::fmt::Debug for Collider {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut d = f.debug_struct("Collider");
        d.field("kind", &self.kind());
        match &self.geometry {
            Geometry::Sphere { center, ball } => {
                d.field("center", &[center.x, center.y, center.z]);
                d.field("radius", &ball.radius);
            }
            Geometry::Capsule(c) => {
                d.field("a", &[c.segment.a.x, c.segment.a.y, c.segment.a.z]);
                d.field("b", &[c.segment.b.x, c.segment.b.y, c.segment.b.z]);
                d.field("radius", &c.radius);
            }
            Geometry::Plane { point, half_space } => {
                d.field("point", &[point.x, point.y, point.z]);
                let n = half_space.normal;
                d.field("normal", &[n.x, n.y, n.z]);
            }
            Geometry::Mesh(m) => {
                d.field("mesh", &m.info);
            }
        }
        d.field("offset", &self.offset).finish()
    }
}

/// The largest magnitude of a collider coordinate or size, groom units: distances are squared
/// on the way (a radius of 1e300 would make every depth infinite).
pub const MAX_COLLIDER_SIZE: f64 = 1e30;

fn finite3(key: &'static str, v: [f64; 3]) -> Result<(), ColliderError> {
    if v.iter().all(|c| c.abs() <= MAX_COLLIDER_SIZE) {
        Ok(())
    } else {
        Err(ColliderError::InvalidParameter {
            key,
            message: format!(
                "must be finite and at most {MAX_COLLIDER_SIZE:e} in magnitude, got {v:?}"
            ),
        })
    }
}

fn positive(key: &'static str, v: f64) -> Result<(), ColliderError> {
    if v > 0.0 && v <= MAX_COLLIDER_SIZE {
        Ok(())
    } else {
        Err(ColliderError::InvalidParameter {
            key,
            message: format!("must be positive and at most {MAX_COLLIDER_SIZE:e}, got {v}"),
        })
    }
}

fn point(v: [f64; 3]) -> Point<f64> {
    Point::new(v[0], v[1], v[2])
}

fn unit_or(v: Vector<f64>, fallback: [f64; 3]) -> [f64; 3] {
    let n = v.norm();
    if n > 0.0 && n.is_finite() {
        [v.x / n, v.y / n, v.z / n]
    } else {
        fallback
    }
}

/// A collider's shape as plain data (groom units, offset not included), e.g. for drawing.
pub use preload_math::shape::ColliderShape as ColliderShapeData;

impl Collider {
    /// The shape as plain data (the skin offset is [`Collider::offset`]).
    pub fn shape_data(&self) -> ColliderShapeData {
        let p = |q: &Point<f64>| [q.x, q.y, q.z];
        match &self.geometry {
            Geometry::Sphere { center, ball } => ColliderShapeData::Sphere {
                center: p(center),
                radius: ball.radius,
            },
            Geometry::Capsule(c) => ColliderShapeData::Capsule {
                a: p(&c.segment.a),
                b: p(&c.segment.b),
                radius: c.radius,
            },
            Geometry::Plane { point, half_space } => {
                let n = half_space.normal;
                ColliderShapeData::Plane {
                    point: p(point),
                    normal: [n.x, n.y, n.z],
                }
            }
            Geometry::Mesh(m) => ColliderShapeData::Mesh {
                vertices: m.trimesh.vertices().iter().map(p).collect(),
                triangles: m
                    .trimesh
                    .indices()
                    .iter()
                    .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
                    .collect(),
            },
        }
    }
}

impl Collider {
    /// A sphere of `radius` around `center`.
    pub fn sphere(center: [f64; 3], radius: f64) -> Result<Collider, ColliderError> {
        finite3("center", center)?;
        positive("radius", radius)?;
        Ok(Collider {
            geometry: Geometry::Sphere {
                center: point(center),
                ball: Ball::new(radius),
            },
            offset: 0.0,
        })
    }

    /// A capsule: the points within `radius` of the segment `a`–`b` (`a == b` is a sphere).
    pub fn capsule(a: [f64; 3], b: [f64; 3], radius: f64) -> Result<Collider, ColliderError> {
        finite3("a", a)?;
        finite3("b", b)?;
        positive("radius", radius)?;
        Ok(Collider {
            geometry: Geometry::Capsule(Capsule::new(point(a), point(b), radius)),
            offset: 0.0,
        })
    }

    /// The half-space behind the plane through `point` with outward `normal` (any nonzero
    /// length; it is normalised): points with `normal · (x - point) < 0` are inside.
    pub fn plane(point_on_plane: [f64; 3], normal: [f64; 3]) -> Result<Collider, ColliderError> {
        finite3("point", point_on_plane)?;
        finite3("normal", normal)?;
        let n = Vector::new(normal[0], normal[1], normal[2]);
        let length = n.norm();
        if !(length > 0.0 && length.is_finite()) {
            return Err(ColliderError::InvalidParameter {
                key: "normal",
                message: format!("must be nonzero, got {normal:?}"),
            });
        }
        Ok(Collider {
            geometry: Geometry::Plane {
                point: point(point_on_plane),
                half_space: HalfSpace::new(Unit::new_normalize(n)),
            },
            offset: 0.0,
        })
    }

    /// A triangle mesh collider (see the module documentation for the sign rule and its limits).
    ///
    /// Duplicate vertex positions are merged and triangles with a repeated vertex dropped; the
    /// mesh must then be non-empty, finite and consistently wound.
    pub fn mesh(
        mesh: &TriangleMesh,
        orientation: MeshOrientation,
    ) -> Result<Collider, ColliderError> {
        let (vertices, mut triangles) = merge_duplicates(mesh)?;
        if triangles.is_empty() {
            return Err(ColliderError::Mesh(
                "no non-degenerate triangle (every face repeats a vertex)".into(),
            ));
        }
        let rim_edges = check_winding(&triangles)?;
        let boundary_edges = rim_edges.len();
        let mut rim_vertices = vec![false; vertices.len()];
        for &(a, b) in &rim_edges {
            rim_vertices[a as usize] = true;
            rim_vertices[b as usize] = true;
        }
        let signed_volume = centroid_volume(&vertices, &triangles);
        let reversed = match orientation {
            MeshOrientation::AsGiven => false,
            MeshOrientation::Reversed => true,
            MeshOrientation::Auto => {
                if signed_volume == 0.0 {
                    return Err(ColliderError::Mesh(
                        "the mesh encloses no volume, so its outside cannot be told from its \
                         winding: set `orientation` to \"as-given\" or \"reversed\""
                            .into(),
                    ));
                }
                signed_volume < 0.0
            }
        };
        if reversed {
            for t in &mut triangles {
                t.swap(1, 2);
            }
        }
        let (lo, hi) = bounds(&vertices);
        let diagonal =
            ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt();
        let info = MeshInfo {
            vertices: vertices.len(),
            triangles: triangles.len(),
            boundary_edges,
            volume: if reversed {
                -signed_volume
            } else {
                signed_volume
            },
            reversed,
        };
        let points = vertices.iter().map(|&v| point(v)).collect();
        let trimesh = TriMesh::with_flags(points, triangles, TriMeshFlags::ORIENTED)
            .map_err(|e| ColliderError::Mesh(format!("parry rejected the mesh: {e:?}")))?;
        Ok(Collider {
            geometry: Geometry::Mesh(Arc::new(MeshGeometry {
                trimesh,
                info,
                rim_edges,
                rim_vertices,
                tiny: 1e-9 * diagonal.max(f64::MIN_POSITIVE),
            })),
            offset: 0.0,
        })
    }

    /// The same collider with a skin of thickness `offset` (finite, ≥ 0) around it.
    pub fn with_offset(mut self, offset: f64) -> Result<Collider, ColliderError> {
        if !(offset.is_finite() && offset >= 0.0) {
            return Err(ColliderError::InvalidParameter {
                key: "offset",
                message: format!("must be finite and non-negative, got {offset}"),
            });
        }
        self.offset = offset;
        Ok(self)
    }

    /// The skin thickness.
    pub fn offset(&self) -> f64 {
        self.offset
    }

    /// The scene spelling of the collider's kind: `sphere`, `capsule`, `plane` or `mesh`.
    pub fn kind(&self) -> &'static str {
        match self.geometry {
            Geometry::Sphere { .. } => "sphere",
            Geometry::Capsule(_) => "capsule",
            Geometry::Plane { .. } => "plane",
            Geometry::Mesh(_) => "mesh",
        }
    }

    /// What was found in a mesh collider's triangles (`None` for the analytic shapes).
    pub fn mesh_info(&self) -> Option<&MeshInfo> {
        match &self.geometry {
            Geometry::Mesh(m) => Some(&m.info),
            _ => None,
        }
    }

    /// Signed distance `φ(x)` from the offset surface, its unit gradient and its Hessian.
    pub fn signed_distance(&self, x: [f64; 3]) -> SignedDistance {
        self.signed_distance_within(x, f64::MAX)
    }

    /// [`Collider::signed_distance`] given an upper bound `reach` of the distance from `x` to
    /// the surface without its offset (e.g. a previous distance plus the motion since): a mesh
    /// query then prunes everything farther. A bound that is too small is detected and the full
    /// query made, so the result is the same.
    pub fn signed_distance_within(&self, x: [f64; 3], reach: f64) -> SignedDistance {
        let p = point(x);
        let mut crease = false;
        let (distance, gradient, hessian) = match &self.geometry {
            Geometry::Sphere { center, ball } => {
                let local = Point::from(p - center);
                let proj = ball.project_local_point(&local, false);
                let fallback = unit_or(local.coords, [0.0, 0.0, 1.0]);
                // The analytic normal: `p − q` loses its direction to rounding near the surface.
                let (d, g) = signed_from_projection(
                    &local,
                    &proj.point,
                    proj.is_inside,
                    f64::INFINITY,
                    fallback,
                );
                (d, g, curvature(1.0, local.coords.norm(), &[g]))
            }
            Geometry::Capsule(capsule) => {
                let proj = capsule.project_local_point(&p, false);
                // Off the surface the direction from the closest point is the gradient; on it,
                // the direction away from the axis.
                let (a, b) = (capsule.segment.a, capsule.segment.b);
                let axis = b - a;
                let length2 = axis.norm_squared();
                let t = if length2 > 0.0 {
                    ((p - a).dot(&axis) / length2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let axis_point = a + axis * t;
                let rho = (p - axis_point).norm();
                let fallback = unit_or(p - axis_point, [0.0, 0.0, 1.0]);
                let (d, g) = signed_from_projection(
                    &p,
                    &proj.point,
                    proj.is_inside,
                    f64::INFINITY,
                    fallback,
                );
                let h = if t > 0.0 && t < 1.0 {
                    let u = axis / length2.sqrt();
                    curvature(1.0, rho, &[g, [u.x, u.y, u.z]])
                } else {
                    curvature(1.0, rho, &[g])
                };
                (d, g, h)
            }
            Geometry::Plane { point, half_space } => {
                let iso = Isometry::translation(point.x, point.y, point.z);
                let proj = half_space.project_point(&iso, &p, false);
                let n = half_space.normal;
                let (d, g) = signed_from_projection(
                    &p,
                    &proj.point,
                    proj.is_inside,
                    f64::INFINITY,
                    [n.x, n.y, n.z],
                );
                (d, g, [[0.0; 3]; 3])
            }
            Geometry::Mesh(mesh) => {
                let (mut proj, (triangle, location)) = mesh
                    .trimesh
                    .project_local_point_and_get_location_with_max_dist(&p, false, reach)
                    .unwrap_or_else(|| {
                        mesh.trimesh.project_local_point_and_get_location(&p, false)
                    });
                if mesh.on_rim(triangle, &location) {
                    // The pseudo-normal of a hole's rim is a single face's normal: seen through
                    // the hole it gives the wrong side. The generalised winding number does not.
                    proj.is_inside = mesh.winding_number(&p) > 0.5;
                }
                let fallback = mesh.pseudo_normal(triangle, &location);
                // On a face the face normal is the exact gradient; at a crease the direction
                // from the closest point, unless rounding has eaten it.
                let tiny = match location {
                    TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => {
                        f64::INFINITY
                    }
                    _ => mesh.tiny,
                };
                let (d, g) =
                    signed_from_projection(&p, &proj.point, proj.is_inside, tiny, fallback);
                let sign = if proj.is_inside { -1.0 } else { 1.0 };
                let h = match location {
                    TrianglePointLocation::OnEdge(i, _) => {
                        crease = true;
                        let tri = mesh.trimesh.triangle(triangle);
                        let (from, to) = match i {
                            0 => (tri.a, tri.b),
                            1 => (tri.b, tri.c),
                            _ => (tri.a, tri.c),
                        };
                        let e = unit_or(to - from, [1.0, 0.0, 0.0]);
                        curvature(sign, d.abs(), &[g, e])
                    }
                    TrianglePointLocation::OnVertex(_) => {
                        crease = true;
                        curvature(sign, d.abs(), &[g])
                    }
                    TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => {
                        [[0.0; 3]; 3]
                    }
                };
                let h = if d.abs() > mesh.tiny {
                    h
                } else {
                    [[0.0; 3]; 3]
                };
                (d, g, h)
            }
        };
        SignedDistance {
            distance: distance - self.offset,
            gradient,
            hessian,
            crease,
        }
    }
}

impl Collider {
    /// Mesh colliders only (empty for the analytic shapes): the planes of the triangles over
    /// which `x` lies — its projection onto the triangle's plane falls inside the triangle — at
    /// a signed plane distance (offset subtracted) in `[lower, upper]`.
    ///
    /// Outside a mesh near a concave crease (a valley) the signed distance is the smallest of
    /// several such plane distances, a kink that one linearisation cannot represent: these
    /// planes are the extra linearisations a constrained solver needs there. Near a convex
    /// crease the point projects outside the adjacent triangles, so they are not returned (their
    /// planes would cut into free space). A `lower` bound at the point's own signed distance
    /// keeps out the far side of a thin part of the mesh.
    pub fn supporting_planes(&self, x: [f64; 3], lower: f64, upper: f64) -> Vec<SupportingPlane> {
        let Geometry::Mesh(mesh) = &self.geometry else {
            return Vec::new();
        };
        let p = point(x);
        let reach = (lower.abs().max(upper.abs()) + self.offset).max(0.0);
        let aabb = Aabb::from_half_extents(p, Vector::new(reach, reach, reach));
        let mut planes = Vec::new();
        for t in mesh.trimesh.bvh().intersect_aabb(&aabb) {
            let tri = mesh.trimesh.triangle(t);
            let Some(n) = tri.normal() else {
                continue;
            };
            let distance = (p - tri.a).dot(&n) - self.offset;
            if !(distance >= lower && distance <= upper) {
                continue;
            }
            // The projection is inside when it is on the inner side of every edge line (within
            // a rounding allowance `tiny`): `(e × (q − start)) · n = |e| · distance to the line`.
            let q = p - n.into_inner() * (p - tri.a).dot(&n);
            let (e0, e1, e2) = (tri.b - tri.a, tri.c - tri.b, tri.a - tri.c);
            let tolerance = -mesh.tiny;
            let inside = e0.cross(&(q - tri.a)).dot(&n) >= tolerance * e0.norm()
                && e1.cross(&(q - tri.b)).dot(&n) >= tolerance * e1.norm()
                && e2.cross(&(q - tri.c)).dot(&n) >= tolerance * e2.norm();
            if inside {
                planes.push(SupportingPlane {
                    triangle: t,
                    distance,
                    normal: [n.x, n.y, n.z],
                });
            }
        }
        planes.sort_by_key(|plane| plane.triangle);
        planes
    }
}

/// Signed distance and gradient from a closest surface point `q` of `p` and the inside flag.
/// Within `tiny` of the surface the direction `p - q` is unreliable and `normal` is used.
fn signed_from_projection(
    p: &Point<f64>,
    q: &Point<f64>,
    inside: bool,
    tiny: f64,
    normal: [f64; 3],
) -> (f64, [f64; 3]) {
    let d = p - q;
    let distance = d.norm();
    let sign = if inside { -1.0 } else { 1.0 };
    if distance > tiny {
        let g = d * (sign / distance);
        (sign * distance, [g.x, g.y, g.z])
    } else {
        (sign * distance, normal)
    }
}

impl MeshGeometry {
    /// Whether the closest point, at `location` on `triangle`, is on a boundary edge or vertex.
    fn on_rim(&self, triangle: u32, location: &TrianglePointLocation) -> bool {
        if self.rim_vertices.is_empty() || self.rim_edges.is_empty() {
            return false;
        }
        let idx = self.trimesh.indices()[triangle as usize];
        match location {
            TrianglePointLocation::OnEdge(i, _) => {
                // parry's edge numbering: 0 = ab, 1 = bc, 2 = ac.
                let (a, b) = match i {
                    0 => (idx[0], idx[1]),
                    1 => (idx[1], idx[2]),
                    _ => (idx[0], idx[2]),
                };
                self.rim_edges.contains(&(a.min(b), a.max(b)))
            }
            TrianglePointLocation::OnVertex(i) => self.rim_vertices[idx[*i as usize] as usize],
            _ => false,
        }
    }

    /// The generalised winding number of the mesh around `p` (Jacobson et al. 2013): the sum of
    /// the triangles' signed solid angles over 4π (Van Oosterom–Strackee). 1 inside a closed
    /// outward mesh, 0 outside, and close to those away from the holes of an open one.
    fn winding_number(&self, p: &Point<f64>) -> f64 {
        let mut total = 0.0;
        for tri in self.trimesh.triangles() {
            let (a, b, c) = (tri.a - p, tri.b - p, tri.c - p);
            let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
            let numerator = a.dot(&b.cross(&c));
            let denominator = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
            total += 2.0 * numerator.atan2(denominator);
        }
        total / (4.0 * std::f64::consts::PI)
    }

    /// The unit pseudo-normal of the closest feature: the outward normal on the surface.
    fn pseudo_normal(&self, triangle: u32, location: &TrianglePointLocation) -> [f64; 3] {
        let tri = self.trimesh.triangle(triangle);
        let face = tri.scaled_normal();
        let fallback = unit_or(face, [0.0, 0.0, 1.0]);
        let Some(pn) = self.trimesh.pseudo_normals() else {
            return fallback;
        };
        let v = match location {
            TrianglePointLocation::OnEdge(i, _) => pn
                .edges_pseudo_normal
                .get(triangle as usize)
                .map(|e| e[*i as usize])
                .unwrap_or(face),
            TrianglePointLocation::OnVertex(i) => {
                let idx = self.trimesh.indices()[triangle as usize][*i as usize];
                pn.vertices_pseudo_normal
                    .get(idx as usize)
                    .copied()
                    .unwrap_or(face)
            }
            TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => face,
        };
        unit_or(v, fallback)
    }
}

/// Merge vertices at identical positions and drop triangles that repeat a vertex.
/// Vertices and triangles of a mesh.
type MeshArrays = (Vec<[f64; 3]>, Vec<[u32; 3]>);

fn merge_duplicates(mesh: &TriangleMesh) -> Result<MeshArrays, ColliderError> {
    let mut index_of = std::collections::HashMap::new();
    let mut vertices = Vec::new();
    let mut remap = Vec::with_capacity(mesh.vertices.len());
    for (i, v) in mesh.vertices.iter().enumerate() {
        if !v.iter().all(|c| c.is_finite()) {
            return Err(ColliderError::Mesh(format!(
                "vertex {i} is not finite: {v:?}"
            )));
        }
        // -0.0 and 0.0 are the same position.
        let key = v.map(|c| (c + 0.0).to_bits());
        let id = *index_of.entry(key).or_insert_with(|| {
            vertices.push(*v);
            vertices.len() - 1
        });
        remap.push(id as u32);
    }
    let mut triangles = Vec::with_capacity(mesh.triangles.len());
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let mut out = [0u32; 3];
        for (slot, &i) in out.iter_mut().zip(tri) {
            *slot = *remap.get(i as usize).ok_or_else(|| {
                ColliderError::Mesh(format!(
                    "triangle {t} refers to vertex {i}, but the mesh has {} vertices",
                    mesh.vertices.len()
                ))
            })?;
        }
        if out[0] != out[1] && out[1] != out[2] && out[0] != out[2] {
            triangles.push(out);
        }
    }
    Ok((vertices, triangles))
}

/// Check that no directed edge is used twice (consistent winding, at most two faces an edge);
/// returns the boundary edges as sorted vertex pairs.
fn check_winding(
    triangles: &[[u32; 3]],
) -> Result<std::collections::HashSet<(u32, u32)>, ColliderError> {
    let mut directed = std::collections::HashMap::new();
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let edge = (tri[k], tri[(k + 1) % 3]);
            if let Some(first) = directed.insert(edge, t) {
                return Err(ColliderError::Mesh(format!(
                    "triangles {first} and {t} both run along the edge from vertex {} to vertex \
                     {}: the winding is inconsistent or the edge is non-manifold, so inside and \
                     outside cannot be told apart",
                    edge.0, edge.1
                )));
            }
        }
    }
    Ok(directed
        .keys()
        .filter(|(a, b)| !directed.contains_key(&(*b, *a)))
        .map(|&(a, b)| (a.min(b), a.max(b)))
        .collect())
}

/// Signed volume of the cones from the vertex centroid to every triangle.
fn centroid_volume(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> f64 {
    let n = vertices.len() as f64;
    let mut c = [0.0; 3];
    for v in vertices {
        for k in 0..3 {
            c[k] += v[k] / n;
        }
    }
    let rel = |i: u32| {
        let v = vertices[i as usize];
        Vector::new(v[0] - c[0], v[1] - c[1], v[2] - c[2])
    };
    triangles
        .iter()
        .map(|t| rel(t[0]).dot(&rel(t[1]).cross(&rel(t[2]))) / 6.0)
        .sum()
}

fn bounds(vertices: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in vertices {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    (lo, hi)
}
