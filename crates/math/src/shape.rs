//! Collider shapes as plain data, in the grooms' coordinates and units: what the constrained
//! settle builds its colliders from and what the figures draw, one type for both.

/// A collider's shape.
#[derive(Debug, Clone, PartialEq)]
pub enum ColliderShape {
    /// A ball.
    Sphere {
        /// Centre.
        center: [f64; 3],
        /// Radius (> 0).
        radius: f64,
    },
    /// The set of points within `radius` of the segment `a`–`b`.
    Capsule {
        /// One end of the axis.
        a: [f64; 3],
        /// The other end of the axis.
        b: [f64; 3],
        /// Radius (> 0).
        radius: f64,
    },
    /// The half-space behind the plane through `point` with outward `normal` (drawn as a
    /// square patch around the framed scene, never used for framing since it is unbounded).
    Plane {
        /// A point on the plane.
        point: [f64; 3],
        /// The outward normal (any non-zero length).
        normal: [f64; 3],
    },
    /// A triangle mesh (e.g. a head).
    Mesh {
        /// Vertex positions.
        vertices: Vec<[f64; 3]>,
        /// Triangles as indices into `vertices`.
        triangles: Vec<[usize; 3]>,
    },
}

impl ColliderShape {
    /// The shape grown by a skin `offset`: spheres and capsules get it on their radius; planes
    /// and meshes are drawn as they are (their offset is a distance from a surface).
    pub fn grown(self, offset: f64) -> ColliderShape {
        match self {
            ColliderShape::Sphere { center, radius } => ColliderShape::Sphere {
                center,
                radius: radius + offset,
            },
            ColliderShape::Capsule { a, b, radius } => ColliderShape::Capsule {
                a,
                b,
                radius: radius + offset,
            },
            other => other,
        }
    }
}
