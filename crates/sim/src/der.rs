//! The discrete elastic rod (DER) of Bergou et al. 2008 ("Discrete Elastic Rods") and 2010
//! ("Discrete Viscous Threads"): stretch per edge, bend and twist per hinge, reference frames
//! carried by parallel transport in time.
//!
//! DOFs interleave positions and twist angles along the strand,
//! `x0 y0 z0 θ0 x1 y1 z1 θ1 … x_{n-1} y_{n-1} z_{n-1}` (`4n - 1` in all), so that every hinge
//! stencil `x_{i-1}, θ_{i-1}, x_i, θ_i, x_{i+1}` is 11 consecutive DOFs (half-bandwidth 10).
//!
//! The clamp: a ghost edge before the root, fixed along the clamp tangent with a fixed material
//! frame (the clamp frame: the tangent and [`clamp_normal`] of it). Its hinge with edge 0 bends
//! and twists like any other but counts over half a segment (`l̄ = |ē_0| / 2`), which makes the
//! clamp second order (see `fixtures/reference/README.md`). The root vertex is held by the solver
//! ([`RodModel::clamped_dofs`]); θ0 stays free, held by the twist against the ghost frame.
//! Because the ghost edge is a constant vector, it is the same as a fixed ghost vertex one rest
//! segment behind the clamped root.
//!
//! Rest curvatures come from the rest positions in Bishop (space-parallel-transported) frames
//! started from the clamp frame, with θ̄ = 0 and m̄ = 0: curls keep their chirality.

mod frame;
mod hinge;
mod mixed;
mod strains;

pub use strains::{DerStrains, HingeMomentMap};

use crate::band::Band;
use crate::material::Material;
use crate::model::{ClampSi, ModelError, RodModel};

use frame::{V3, canonical_perpendicular, signed_angle, transported_frame, wrap_angle};
use hinge::{
    E0, E1, EdgeState, HingeRest, Mat4, Mat8, THETA0, THETA1, hinge_energy, hinge_gradient,
    hinge_hessian, project_interior, project_root, stretch_energy, stretch_gradient,
    stretch_hessian,
};

/// The discrete elastic rod model (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Der {
    material: Material,
}

impl Der {
    /// A DER model of the given material.
    pub fn new(material: Material) -> Der {
        Der { material }
    }

    /// The material.
    pub fn material(&self) -> &Material {
        &self.material
    }

    /// Index of edge `j`'s twist angle θ_j in the DOF vector.
    pub fn twist_dof(j: usize) -> usize {
        4 * j + 3
    }
}

/// The canonical unit normal of the clamp frame for a unit tangent: a deterministic function of
/// the tangent alone (the coordinate axis least aligned with it, made perpendicular).
pub fn clamp_normal(tangent: [f64; 3]) -> [f64; 3] {
    let u = canonical_perpendicular(&V3::from(tangent));
    [u.x, u.y, u.z]
}

/// Rest data of one edge.
#[derive(Debug, Clone, Copy, PartialEq)]
struct EdgeRest {
    /// `|ē|`, m.
    length: f64,
    /// `EA`, N.
    stretch: f64,
    /// Mass per length `ρ π r²`, kg/m (the lumped masses follow the rest length).
    mass_per_length: f64,
}

/// Precomputed rest data of one strand for [`Der`].
#[derive(Debug, Clone, PartialEq)]
pub struct DerRest {
    positions: Vec<[f64; 3]>,
    edges: Vec<EdgeRest>,
    /// Hinge `h` sits at vertex `h`, between edge `h - 1` (the ghost edge for `h = 0`) and `h`.
    hinges: Vec<HingeRest>,
    masses: Vec<f64>,
    /// The ghost edge: clamp tangent, clamp frame as material frame, θ = 0.
    ghost: EdgeState,
}

impl DerRest {
    /// Rest length of edge `j` (m).
    pub fn rest_length(&self, j: usize) -> f64 {
        self.edges[j].length
    }

    /// The Voronoi length `l̄` of hinge `h` (m): half of edge 0 at the root (`h = 0`), the mean of
    /// the adjacent rest lengths at interior vertices.
    pub fn voronoi_length(&self, h: usize) -> f64 {
        1.0 / self.hinges[h].inv_length
    }

    /// Rest material curvatures of hinge `h`: `[(κ̄1, κ̄2) in the frame of edge h-1, (κ̄1, κ̄2) in
    /// the frame of edge h]` (dimensionless, integrated over the hinge).
    pub fn rest_curvature(&self, h: usize) -> [[f64; 2]; 2] {
        self.hinges[h].curvature
    }

    /// The clamp frame `(tangent, normal, binormal)`: the ghost edge's fixed material frame.
    pub fn clamp_frame(&self) -> [[f64; 3]; 3] {
        let g = &self.ghost;
        [g.tangent.into(), g.m1.into(), g.m2.into()]
    }
}

/// Reference frames of one DER configuration, carried by parallel transport in time.
#[derive(Debug, Clone, PartialEq)]
pub struct DerFrames {
    /// Per edge, the reference frame `(a1, a2)` with `(t, a1, a2)` right-handed.
    reference: Vec<[V3; 2]>,
    /// Per hinge, the reference twist (radians), followed continuously (not wrapped to (-π, π]).
    reference_twist: Vec<f64>,
}

impl DerFrames {
    /// Reference frame `(a1, a2)` of edge `j`.
    pub fn reference_frame(&self, j: usize) -> [[f64; 3]; 2] {
        let [a1, a2] = &self.reference[j];
        [(*a1).into(), (*a2).into()]
    }

    /// Reference twist of hinge `h` (radians).
    pub fn reference_twist(&self, h: usize) -> f64 {
        self.reference_twist[h]
    }
}

fn bad(vertex: usize, message: impl Into<String>) -> ModelError {
    ModelError {
        vertex,
        message: message.into(),
    }
}

#[inline]
fn vertex(q: &[f64], i: usize) -> V3 {
    V3::new(q[4 * i], q[4 * i + 1], q[4 * i + 2])
}

#[inline]
fn edge_vector(q: &[f64], j: usize) -> V3 {
    vertex(q, j + 1) - vertex(q, j)
}

#[inline]
fn edge_state(q: &[f64], frames: &DerFrames, j: usize) -> EdgeState {
    let [a1, a2] = &frames.reference[j];
    EdgeState::new(edge_vector(q, j), a1, a2, q[4 * j + 3])
}

/// The reference twist of a hinge: the signed angle about `t1` from the space-parallel transport
/// of `a1_0` (from `t0` to `t1`) to `a1_1`.
#[inline]
fn reference_twist_angle(t0: &V3, a1_0: &V3, t1: &V3, a1_1: &V3) -> f64 {
    let u = frame::transport(a1_0, t0, t1);
    signed_angle(&u, a1_1, t1)
}

/// Bishop frames of the polyline `q` started from the ghost frame.
fn bishop_frames(ghost: &EdgeState, q: &[f64], edges: usize) -> DerFrames {
    let mut reference = Vec::with_capacity(edges);
    let mut reference_twist = Vec::with_capacity(edges);
    let (mut t_prev, mut a1_prev) = (ghost.tangent, ghost.m1);
    for j in 0..edges {
        let t = edge_vector(q, j).normalize();
        let (a1, a2) = transported_frame(&a1_prev, &t_prev, &t);
        reference_twist.push(reference_twist_angle(&t_prev, &a1_prev, &t, &a1));
        reference.push([a1, a2]);
        (t_prev, a1_prev) = (t, a1);
    }
    DerFrames {
        reference,
        reference_twist,
    }
}

impl RodModel for Der {
    type Rest = DerRest;
    type Frames = DerFrames;

    fn name(&self) -> &'static str {
        "der"
    }

    fn prepare(
        &self,
        rest: &[[f64; 3]],
        clamp: &ClampSi,
        radii: Option<&[f64]>,
    ) -> Result<DerRest, ModelError> {
        self.material
            .validate()
            .map_err(|e| bad(0, e.to_string()))?;
        let n = rest.len();
        if n < 2 {
            return Err(bad(
                0,
                format!("a strand needs at least 2 vertices, got {n}"),
            ));
        }
        for (i, p) in rest.iter().enumerate() {
            if !p.iter().all(|c| c.is_finite()) {
                return Err(bad(i, format!("non-finite rest position {p:?}")));
            }
        }
        if !clamp.root.iter().all(|c| c.is_finite()) {
            return Err(bad(0, format!("non-finite clamp root {:?}", clamp.root)));
        }
        let tangent = V3::from(clamp.tangent);
        let tangent_norm = tangent.norm();
        if !(tangent_norm.is_finite() && tangent_norm > 0.0) {
            return Err(bad(0, format!("invalid clamp tangent {:?}", clamp.tangent)));
        }
        let tangent = tangent / tangent_norm;
        if let Some(r) = radii {
            if r.len() != n {
                return Err(bad(0, format!("{} radii for {n} vertices", r.len())));
            }
            for (i, &v) in r.iter().enumerate() {
                if !(v.is_finite() && v > 0.0) {
                    return Err(bad(
                        i,
                        format!("radius must be finite and positive, got {v}"),
                    ));
                }
            }
        }

        let edge_count = n - 1;
        let mut edges = Vec::with_capacity(edge_count);
        let mut sections = Vec::with_capacity(edge_count);
        for j in 0..edge_count {
            let e = V3::from(rest[j + 1]) - V3::from(rest[j]);
            let length = e.norm();
            if !(length > 0.0 && length.is_finite()) {
                return Err(bad(
                    j,
                    format!("zero-length rest segment to vertex {}", j + 1),
                ));
            }
            let radius = radii.map_or(self.material.radius, |r| 0.5 * (r[j] + r[j + 1]));
            let section = self.material.section(radius);
            edges.push(EdgeRest {
                length,
                stretch: section.stretch,
                mass_per_length: section.mass_per_length,
            });
            sections.push(section);
        }

        let u = canonical_perpendicular(&tangent);
        let ghost = EdgeState {
            length: edges[0].length,
            tangent,
            m1: u,
            m2: tangent.cross(&u),
            theta: 0.0,
        };

        let mut positions_dofs = vec![0.0; 4 * n - 1];
        for (i, p) in rest.iter().enumerate() {
            positions_dofs[4 * i..4 * i + 3].copy_from_slice(p);
        }
        let bishop = bishop_frames(&ghost, &positions_dofs, edge_count);

        let mut hinges = Vec::with_capacity(edge_count);
        let mut prev = ghost;
        for j in 0..edge_count {
            let cur = edge_state(&positions_dofs, &bishop, j);
            let chi = 1.0 + prev.tangent.dot(&cur.tangent);
            if chi.is_nan() || chi <= 1e-8 {
                let what = if j == 0 {
                    "first rest segment points back along the clamp tangent".to_string()
                } else {
                    "rest segments fold back onto each other".to_string()
                };
                return Err(bad(j, what));
            }
            let kb = prev.tangent.cross(&cur.tangent) * (2.0 / chi);
            let (length, bend, twist) = if j == 0 {
                (0.5 * edges[0].length, sections[0].bend, sections[0].twist)
            } else {
                (
                    0.5 * (edges[j - 1].length + edges[j].length),
                    0.5 * (sections[j - 1].bend + sections[j].bend),
                    0.5 * (sections[j - 1].twist + sections[j].twist),
                )
            };
            hinges.push(HingeRest {
                inv_length: 1.0 / length,
                // Circular sections: EI₁ = EI₂. The kernels keep them separate.
                bend: [bend, bend],
                twist,
                curvature: [
                    [kb.dot(&prev.m2), -kb.dot(&prev.m1)],
                    [kb.dot(&cur.m2), -kb.dot(&cur.m1)],
                ],
                // The same routine as `initial_frames` (zero up to roundoff for Bishop frames),
                // so that the rest configuration is an exact equilibrium.
                rest_twist: bishop.reference_twist[j],
            });
            prev = cur;
        }

        let mut masses = vec![0.0; n];
        for (j, (edge, section)) in edges.iter().zip(&sections).enumerate() {
            let half = 0.5 * section.mass_per_length * edge.length;
            masses[j] += half;
            masses[j + 1] += half;
        }

        Ok(DerRest {
            positions: rest.to_vec(),
            edges,
            hinges,
            masses,
            ghost,
        })
    }

    fn vertex_count(&self, rest: &DerRest) -> usize {
        rest.positions.len()
    }

    fn dof_count(&self, rest: &DerRest) -> usize {
        4 * rest.positions.len() - 1
    }

    fn vertex_dof(&self, i: usize) -> usize {
        4 * i
    }

    fn bandwidth(&self) -> usize {
        10
    }

    fn clamped_dofs(&self, _rest: &DerRest) -> Vec<usize> {
        vec![0, 1, 2]
    }

    fn rest_dofs(&self, rest: &DerRest) -> Vec<f64> {
        let mut q = vec![0.0; self.dof_count(rest)];
        for (i, p) in rest.positions.iter().enumerate() {
            q[4 * i..4 * i + 3].copy_from_slice(p);
        }
        q
    }

    fn vertex_masses(&self, rest: &DerRest) -> Vec<f64> {
        rest.masses.clone()
    }

    fn initial_frames(&self, rest: &DerRest, q: &[f64]) -> DerFrames {
        debug_assert_eq!(q.len(), self.dof_count(rest));
        bishop_frames(&rest.ghost, q, rest.edges.len())
    }

    fn transport_frames(
        &self,
        rest: &DerRest,
        frames: &DerFrames,
        q_old: &[f64],
        q_new: &[f64],
    ) -> DerFrames {
        let edge_count = rest.edges.len();
        debug_assert_eq!(frames.reference.len(), edge_count);
        let mut reference = Vec::with_capacity(edge_count);
        let mut reference_twist = Vec::with_capacity(edge_count);
        let (mut t_prev, mut a1_prev) = (rest.ghost.tangent, rest.ghost.m1);
        for j in 0..edge_count {
            let t_old = edge_vector(q_old, j).normalize();
            let t = edge_vector(q_new, j).normalize();
            let (a1, a2) = transported_frame(&frames.reference[j][0], &t_old, &t);
            let angle = reference_twist_angle(&t_prev, &a1_prev, &t, &a1);
            // Follow the twist continuously through ±π.
            let old = frames.reference_twist[j];
            reference_twist.push(old + wrap_angle(angle - old));
            reference.push([a1, a2]);
            (t_prev, a1_prev) = (t, a1);
        }
        DerFrames {
            reference,
            reference_twist,
        }
    }

    fn energy(&self, rest: &DerRest, frames: &DerFrames, q: &[f64]) -> f64 {
        let mut total = 0.0;
        let mut prev = rest.ghost;
        for (j, (edge, hinge)) in rest.edges.iter().zip(&rest.hinges).enumerate() {
            let cur = edge_state(q, frames, j);
            total += stretch_energy(edge.stretch, edge.length, cur.length);
            total += hinge_energy(hinge, &prev, &cur, frames.reference_twist[j]);
            prev = cur;
        }
        total
    }

    fn gradient(&self, rest: &DerRest, frames: &DerFrames, q: &[f64], grad: &mut [f64]) -> f64 {
        debug_assert_eq!(grad.len(), self.dof_count(rest));
        let mut total = 0.0;
        let mut prev = rest.ghost;
        for (j, (edge, hinge)) in rest.edges.iter().zip(&rest.hinges).enumerate() {
            let cur = edge_state(q, frames, j);
            total += stretch_energy(edge.stretch, edge.length, cur.length);
            let gs = stretch_gradient(edge.stretch, edge.length, cur.length, &cur.tangent);
            for c in 0..3 {
                grad[4 * j + c] -= gs[c];
                grad[4 * j + 4 + c] += gs[c];
            }
            let Some((e, g)) = hinge_gradient(hinge, &prev, &cur, frames.reference_twist[j]) else {
                grad.iter_mut().for_each(|v| *v = f64::NAN);
                return f64::INFINITY;
            };
            total += e;
            if j == 0 {
                // Only edge 0 and θ0 move; the ghost's entries of g are dropped.
                for c in 0..3 {
                    grad[c] -= g[E1 + c];
                    grad[4 + c] += g[E1 + c];
                }
                grad[3] += g[THETA1];
            } else {
                let base = 4 * (j - 1);
                for c in 0..3 {
                    grad[base + c] -= g[E0 + c];
                    grad[base + 4 + c] += g[E0 + c] - g[E1 + c];
                    grad[base + 8 + c] += g[E1 + c];
                }
                grad[base + 3] += g[THETA0];
                grad[base + 7] += g[THETA1];
            }
            prev = cur;
        }
        total
    }

    fn hessian(
        &self,
        rest: &DerRest,
        frames: &DerFrames,
        q: &[f64],
        project: bool,
        hess: &mut Band,
    ) {
        debug_assert_eq!(hess.dim(), self.dof_count(rest));
        debug_assert!(hess.bandwidth() >= 10);
        let mut prev = rest.ghost;
        for (j, (edge, hinge)) in rest.edges.iter().zip(&rest.hinges).enumerate() {
            let cur = edge_state(q, frames, j);
            let stretch =
                stretch_hessian(edge.stretch, edge.length, cur.length, &cur.tangent, project);
            let h = hinge_hessian(hinge, &prev, &cur, frames.reference_twist[j])
                .unwrap_or_else(|| Mat8::from_element(f64::NAN));
            // Hinge j's second edge is edge j: its stretch (projected on its own, above) joins
            // the hinge's block after the hinge's projection, only to assemble both at once.
            if j == 0 {
                let idx = [E1, E1 + 1, E1 + 2, THETA1];
                let mut root = Mat4::from_fn(|r, c| h[(idx[r], idx[c])]);
                if project {
                    root = project_root(&root);
                }
                let mut block = root.fixed_view_mut::<3, 3>(0, 0);
                block += stretch;
                hess.add_block(0, 7, &expand_root(&root));
            } else {
                let mut h = if project { project_interior(&h) } else { h };
                let mut block = h.fixed_view_mut::<3, 3>(E1, E1);
                block += stretch;
                hess.add_block(4 * (j - 1), 11, &expand_interior(&h));
            }
            prev = cur;
        }
    }
}

/// The upper triangle (row-major, 11 × 11) of an interior hinge's vertex-space element matrix
/// `Aᵀ H A` over `x_{i-1}, θ_{i-1}, x_i, θ_i, x_{i+1}`, where `A` maps them to the reduced
/// variables: `e0 = x_i - x_{i-1}`, `e1 = x_{i+1} - x_i`.
#[inline]
fn expand_interior(h: &Mat8) -> [f64; 121] {
    // t = Aᵀ H, row by row.
    let mut t = [[0.0f64; 8]; 11];
    for r in 0..8 {
        for c in 0..3 {
            let (a, b) = (h[(E0 + c, r)], h[(E1 + c, r)]);
            t[c][r] = -a;
            t[4 + c][r] = a - b;
            t[8 + c][r] = b;
        }
        t[3][r] = h[(THETA0, r)];
        t[7][r] = h[(THETA1, r)];
    }
    let mut out = [0.0f64; 121];
    for (p, tp) in t.iter().enumerate() {
        for c in 0..3 {
            let (a, b) = (tp[E0 + c], tp[E1 + c]);
            out[p * 11 + c] = -a;
            out[p * 11 + 4 + c] = a - b;
            out[p * 11 + 8 + c] = b;
        }
        out[p * 11 + 3] = tp[THETA0];
        out[p * 11 + 7] = tp[THETA1];
    }
    out
}

/// The same for the root hinge over `x_0, θ_0, x_1` (7 × 7) from its reduced Hessian over
/// `(e, θ)` of edge 0, `e = x_1 - x_0`.
#[inline]
fn expand_root(h: &Mat4) -> [f64; 49] {
    let mut t = [[0.0f64; 4]; 7];
    for r in 0..4 {
        for c in 0..3 {
            t[c][r] = -h[(c, r)];
            t[4 + c][r] = h[(c, r)];
        }
        t[3][r] = h[(3, r)];
    }
    let mut out = [0.0f64; 49];
    for (p, tp) in t.iter().enumerate() {
        for c in 0..3 {
            out[p * 7 + c] = -tp[c];
            out[p * 7 + 4 + c] = tp[c];
        }
        out[p * 7 + 3] = tp[3];
    }
    out
}
