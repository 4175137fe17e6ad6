//! The deformation gradient `F` of a strand, from positions alone.
//!
//! The paper's update `X += α F⁻¹ dx` needs, per vertex, the map `F` from the rest shape `X` to the
//! settled shape `x`, computed without any knowledge of the material. The construction:
//!
//! 1. **Bishop frames on both curves, from one root frame.** A root frame `D_c = [t_c u_c v_c]` is
//!    built on the clamp tangent `t_c` (the goal's first-segment direction; `u_c` a deterministic
//!    unit perpendicular, `v_c = t_c × u_c`) and shared by both curves. Each curve parallel-transports
//!    it along its own edges: `t_e = e / |e|`, `u_e = P(t_{e-1} → t_e) u_{e-1}` with `t_{-1} = t_c`,
//!    where `P` is the minimal rotation between consecutive tangents (about `t_{e-1} × t_e`). Equal
//!    consecutive tangents give `P = I`, so straight strands and straight runs are well defined (no
//!    Frenet normal is needed); an exact reversal (`t_e = -t_{e-1}`) turns by π about the current
//!    `u`. Because both curves start from the same clamped frame, the frames are twist-free relative
//!    to the clamp, like a clamped rod's material frame, and a rest shape whose first edge leaves
//!    `t_c` (a rest bend at the root) is transported like any other bend.
//! 2. **Per edge.** `R_e = D_e D̄_eᵀ` is the rotation taking the rest frame onto the deformed frame
//!    (so `R_e t̄_e = t_e`), `s_e = |e| / |ē|` is the stretch, and
//!    `F_e = R_e (I + (s_e − 1) t̄_e t̄_eᵀ)`: stretch along the rest tangent, then rotate. Hence
//!    `F_e ē = e` exactly and `det F_e = s_e`, and `F_e⁻¹ = (I + (1/s_e − 1) t̄_e t̄_eᵀ) R_eᵀ` is
//!    applied in a few flops without inverting a matrix: `F⁻¹ dx` is `dx` rotated back into the rest
//!    frame with its along-tangent part divided by the stretch.
//! 3. **Per vertex: the incoming edge.** Vertex `j ≥ 1` takes `F_{j-1}`; the root takes `I` (its
//!    virtual incoming edge is the clamp, identical in both shapes; the optimizer never moves the
//!    root anyway). Why not a blend of both adjacent edges: vertex `j` is the far end of edge `j-1`,
//!    so `x_j − x_{j-1} = F_j (X_j − X_{j-1})` holds exactly at every vertex, the tip included (it
//!    has no outgoing edge, so a blend would be one-sided there anyway), and `F_j⁻¹ dx_j` brings the
//!    error back through the rotation of the material that carries vertex `j` from its parent. A
//!    blend would lose this exactness and needs an average of rotations, which a linear blend of
//!    matrices is not.
//!
//! Properties: `x = X` gives bitwise-identical frames on both curves, hence `R_e = I`, `s_e = 1`
//! and `F = I` to rounding. For a planar motion (every tangent and `t_c` in one plane) `R_e` is
//! exactly the in-plane rotation of the edge. A rigid rotation of a whole strand that moves its first
//! edge away from the clamp is seen as that rotation composed with a twist about `t̄_e` (the
//! clamped root frame does not turn), which keeps `F_e ē = e`.
//!
//! Degenerate input: a zero-length or non-finite edge keeps the previous tangent and frame; a
//! collapsed rest edge gets stretch 1; the stretch is clamped below at [`MIN_STRETCH`] so that
//! `F⁻¹` stays finite.
//!
//! **The update in intrinsic coordinates** ([`intrinsic_update`], the fast method's update for
//! large motions). The same frames give every curve intrinsic coordinates: edge `e` expressed
//! in the Bishop frame of edge `e − 1` (the root frame for the first edge), that is its length
//! and its turn from its parent (the rotation vector of the minimal rotation from the parent's
//! tangent). Those coordinates determine the curve from the clamp, and they are what a rod's
//! elastic energy depends on. Writing `ℓ(c)` for them, the rest shape becomes the curve with
//! `ℓ(X) + ℓ(x_goal) − ℓ(x)` at the free vertices (lengths and turns added). For small motions
//! this is the position update `X + (x_goal − x)` to first order; for a strand that sags
//! through a large rotation it is exact wherever the settle changes the local shape by a strain
//! that does not depend on the rest shape (a constant moment, say; exactly so in the plane,
//! where turns add), where the position update is off by the rotation the displacement went
//! through, so only the change of the load's moment with the shape is left for the
//! fixed-point iteration, and the moment correction takes most of that too.
//!
//! **The extended preload** ([`extend_preload`], for the fast method's pin search): where a
//! test frees vertices that were held at the goal, the same intrinsic coordinates carry the
//! free part's bend preload onto their edges, scaled by the load's moment on each.

use preload_math::vec3::{Vec3, add, axpy, cross, dot, norm, normalized, scale, sub};

/// A 3×3 matrix, row-major: `m[row][column]`.
pub type Mat3 = [[f64; 3]; 3];

/// The identity matrix.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Smallest stretch `|e| / |ē|` used in `F`, so that `F⁻¹` stays finite on a collapsed edge.
pub const MIN_STRETCH: f64 = 1e-6;

/// The largest ratio of the goal's bending moment to the settled shape's at a hinge that the
/// moment correction of [`intrinsic_update`] trusts its compliance estimate at.
pub const MOMENT_RATIO_LIMIT: f64 = 4.0;

/// `1 + t_prev · t_next` below which two tangents count as exactly reversed.
const REVERSAL: f64 = 1e-12;

/// An orthonormal frame `[tangent normal binormal]` (columns of `D`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Unit tangent `t`.
    pub tangent: [f64; 3],
    /// Unit normal `u`, perpendicular to `t`.
    pub normal: [f64; 3],
    /// `t × u`.
    pub binormal: [f64; 3],
}

impl Frame {
    fn columns(&self) -> [Vec3; 3] {
        [self.tangent, self.normal, self.binormal]
    }
}

/// A deterministic unit vector perpendicular to unit `t`.
fn perpendicular(t: Vec3) -> Vec3 {
    // The axis least aligned with t gives the best-conditioned projection.
    let mut axis = 0;
    for k in 1..3 {
        if t[k].abs() < t[axis].abs() {
            axis = k;
        }
    }
    let mut e = [0.0; 3];
    e[axis] = 1.0;
    normalized(axpy(e, -dot(e, t), t)).unwrap_or([0.0, 0.0, 1.0])
}

/// Parallel transport of `u` (perpendicular to unit `a`) to unit `b`, re-orthonormalised.
fn transport(u: Vec3, a: Vec3, b: Vec3) -> Vec3 {
    let c = dot(a, b);
    let moved = if 1.0 + c > REVERSAL {
        // Rodrigues for the rotation taking a to b: u + v×u + v×(v×u)/(1+c), v = a×b.
        let v = cross(a, b);
        let vu = cross(v, u);
        add(add(u, vu), scale(cross(v, vu), 1.0 / (1.0 + c)))
    } else {
        // Exact reversal: rotate by π about u itself, which leaves u unchanged.
        u
    };
    // Remove the rounding drift so that the frame stays orthonormal along long strands.
    normalized(axpy(moved, -dot(moved, b), b)).unwrap_or_else(|| perpendicular(b))
}

/// Bishop (parallel-transported) frames of every edge of `points`, started from the root frame
/// built on `root_tangent` (see the module docs). Returns `None` when `root_tangent` is zero or
/// not finite. A polyline with fewer than 2 points has no edges and gives an empty list.
pub fn bishop_frames(points: &[[f64; 3]], root_tangent: [f64; 3]) -> Option<Vec<Frame>> {
    let root = root_frame(root_tangent)?;
    let (mut t, mut u) = (root.tangent, root.normal);
    let mut frames = Vec::with_capacity(points.len().saturating_sub(1));
    for w in points.windows(2) {
        advance_frame(&mut t, &mut u, sub(w[1], w[0]));
        frames.push(Frame {
            tangent: t,
            normal: u,
            binormal: cross(t, u),
        });
    }
    Some(frames)
}

/// The deformation of one edge: rest frame, deformed frame and stretch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeDeformation {
    /// The rest edge's Bishop frame `D̄_e`.
    pub rest_frame: Frame,
    /// The deformed edge's Bishop frame `D_e`.
    pub frame: Frame,
    /// Stretch `s_e = |e| / |ē|` (1 for a collapsed rest edge, at least [`MIN_STRETCH`]).
    pub stretch: f64,
}

/// `Σ_k (from_k · v) to_k`: `v` carried from the orthonormal frame `from` to the frame `to`.
fn carry(from: &[Vec3; 3], to: &[Vec3; 3], v: Vec3) -> Vec3 {
    let mut out = [0.0; 3];
    for k in 0..3 {
        out = axpy(out, dot(from[k], v), to[k]);
    }
    out
}

impl EdgeDeformation {
    /// `R_e v = D_e D̄_eᵀ v`.
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        carry(&self.rest_frame.columns(), &self.frame.columns(), v)
    }

    /// `R_eᵀ v = D̄_e D_eᵀ v`.
    pub fn rotate_back(&self, v: [f64; 3]) -> [f64; 3] {
        carry(&self.frame.columns(), &self.rest_frame.columns(), v)
    }

    /// The rotation `R_e` as a matrix.
    pub fn rotation(&self) -> Mat3 {
        columns_of(|v| self.rotate(v))
    }

    /// `F_e = R_e (I + (s_e − 1) t̄_e t̄_eᵀ)` as a matrix.
    pub fn gradient(&self) -> Mat3 {
        columns_of(|v| self.apply(v))
    }

    /// `F_e v`.
    pub fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        let t = self.rest_frame.tangent;
        self.rotate(axpy(v, (self.stretch - 1.0) * dot(t, v), t))
    }

    /// `F_e⁻¹ v = (I + (1/s_e − 1) t̄_e t̄_eᵀ) R_eᵀ v`.
    pub fn apply_inverse(&self, v: [f64; 3]) -> [f64; 3] {
        let t = self.rest_frame.tangent;
        let w = self.rotate_back(v);
        axpy(w, (1.0 / self.stretch - 1.0) * dot(t, w), t)
    }
}

/// The matrix of a linear map given by its action.
fn columns_of(map: impl Fn(Vec3) -> Vec3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (c, e) in IDENTITY.iter().enumerate() {
        let col = map(*e);
        for r in 0..3 {
            m[r][c] = col[r];
        }
    }
    m
}

/// The deformation gradient of a whole strand, per edge and per vertex (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct StrandDeformation {
    edges: Vec<EdgeDeformation>,
}

impl StrandDeformation {
    /// The deformation from `rest` to `deformed`, both root first, with the shared root frame on
    /// `root_tangent` (the clamp tangent).
    ///
    /// Returns `None` when the two polylines differ in length, have fewer than 2 points, or
    /// `root_tangent` is zero or not finite.
    pub fn new(
        rest: &[[f64; 3]],
        deformed: &[[f64; 3]],
        root_tangent: [f64; 3],
    ) -> Option<StrandDeformation> {
        if rest.len() != deformed.len() || rest.len() < 2 {
            return None;
        }
        let rest_frames = bishop_frames(rest, root_tangent)?;
        let frames = bishop_frames(deformed, root_tangent)?;
        let edges = (0..rest.len() - 1)
            .map(|e| {
                let rest_length = preload_math::vec3::distance(rest[e + 1], rest[e]);
                let length = preload_math::vec3::distance(deformed[e + 1], deformed[e]);
                let stretch = if rest_length > 0.0 && rest_length.is_finite() && length.is_finite()
                {
                    (length / rest_length).max(MIN_STRETCH)
                } else {
                    1.0
                };
                EdgeDeformation {
                    rest_frame: rest_frames[e],
                    frame: frames[e],
                    stretch,
                }
            })
            .collect();
        Some(StrandDeformation { edges })
    }

    /// Per-edge deformations, edge `e` joining vertices `e` and `e + 1`.
    pub fn edges(&self) -> &[EdgeDeformation] {
        &self.edges
    }

    /// Number of vertices of the strand.
    pub fn vertex_count(&self) -> usize {
        self.edges.len() + 1
    }

    /// `F` at `vertex`: the identity at the root, the incoming edge's `F_e` elsewhere.
    ///
    /// Panics if `vertex` is out of range (an internal misuse, not bad input).
    pub fn vertex_gradient(&self, vertex: usize) -> Mat3 {
        match vertex {
            0 => IDENTITY,
            v => self.edges[v - 1].gradient(),
        }
    }

    /// `F⁻¹ v` at `vertex` (identity at the root).
    ///
    /// Panics if `vertex` is out of range (an internal misuse, not bad input).
    pub fn apply_inverse_at_vertex(&self, vertex: usize, v: [f64; 3]) -> [f64; 3] {
        match vertex {
            0 => v,
            j => self.edges[j - 1].apply_inverse(v),
        }
    }
}

/// Per-vertex deformation gradients `F` from `rest` to `deformed` (see [`StrandDeformation`]).
pub fn vertex_deformation_gradients(
    rest: &[[f64; 3]],
    deformed: &[[f64; 3]],
    root_tangent: [f64; 3],
) -> Option<Vec<Mat3>> {
    let d = StrandDeformation::new(rest, deformed, root_tangent)?;
    Some(
        (0..d.vertex_count())
            .map(|v| d.vertex_gradient(v))
            .collect(),
    )
}

/// The intrinsic coordinates of `points` (see the module docs): edge `e` (vertex `e` to
/// `e + 1`) expressed in the Bishop frame of edge `e − 1`, `[along its tangent, normal,
/// binormal]`, the root frame on `root_tangent` standing in for the first edge's parent.
/// Returns `None` when `root_tangent` is zero or not finite; fewer than 2 points give no edges.
/// [`curve_from_local_edges`] is its inverse.
pub fn local_edges(points: &[[f64; 3]], root_tangent: [f64; 3]) -> Option<Vec<Vec3>> {
    Some(local_edges_and_frames(points, root_tangent)?.0)
}

/// [`local_edges`] with the Bishop frames ([`bishop_frames`]) they were expressed in.
fn local_edges_and_frames(
    points: &[[f64; 3]],
    root_tangent: [f64; 3],
) -> Option<(Vec<Vec3>, Vec<Frame>)> {
    let frames = bishop_frames(points, root_tangent)?;
    let mut parent = root_frame(root_tangent)?;
    let mut out = Vec::with_capacity(frames.len());
    for (e, frame) in frames.iter().enumerate() {
        let edge = sub(points[e + 1], points[e]);
        out.push([
            dot(parent.tangent, edge),
            dot(parent.normal, edge),
            dot(parent.binormal, edge),
        ]);
        parent = *frame;
    }
    Some((out, frames))
}

/// The body load of a strand for [`intrinsic_update`]'s moment correction: the acceleration of
/// the load and each vertex's share of the strand's mass (any common scale; the root's is
/// unused).
#[derive(Debug, Clone, Copy)]
pub struct BodyLoad<'a> {
    /// The load's acceleration (its direction and relative size along the strand matter, not
    /// its scale).
    pub acceleration: [f64; 3],
    /// Per vertex, its share of the mass (e.g. Voronoi length times radius squared).
    pub weights: &'a [f64],
}

/// The rest-shape update in the strand's intrinsic coordinates (see the module docs): every
/// edge whose far vertex is `free` gets the rest edge's length and turn from its parent plus
/// the difference between the goal's and the `deformed` (settled) edge's, each in its own
/// curve's parent frame; the rest shape is then rebuilt from the root `rest[0]`, and the
/// vertices that are not free keep their rest positions (the edges after them are placed
/// from there). Hence `deformed == rest` gives the goal at every free vertex.
///
/// With `load`, the bend of every edge in the free part beyond the last vertex that is not
/// free is also corrected for the change of the load's moment between the settled shape and
/// the goal (the **moment correction**). The edge's turn from its parent responds to the
/// moment `M` of the load on the part beyond it as `C M` for a hinge compliance `C` that the
/// update does not know; the settle shows it: the settled turn minus the rest turn, projected
/// on the moment of the settled shape, is `C` times that moment. The corrected edge is the
/// goal's minus `C` times the goal's moment, which is exact for a linear hinge, and is the
/// plain update plus `C (μ(x) − μ(x_goal))`, `μ` the turn the moment gives per unit
/// compliance. Where the estimate is not positive and finite, or the goal's moment is more
/// than [`MOMENT_RATIO_LIMIT`] times the settled shape's, the plain update stands. Where the
/// settle reproduces the goal (`deformed` the goal) the correction vanishes whatever `C` and
/// the weights are, so the closed-box solution is a fixed point with it as without it; the
/// load and the mass model only shape the steps (and an attempt is accepted by its residual
/// alone, so a spurious fixed point could stall one, never pass it).
///
/// Returns the new rest positions, or `None` when the slices differ in length (the weights
/// included), have fewer than 2 points, or `root_tangent` is zero or not finite.
pub fn intrinsic_update(
    rest: &[[f64; 3]],
    deformed: &[[f64; 3]],
    goal: &[[f64; 3]],
    free: &[bool],
    root_tangent: [f64; 3],
    load: Option<BodyLoad<'_>>,
) -> Option<Vec<[f64; 3]>> {
    let n = rest.len();
    if deformed.len() != n
        || goal.len() != n
        || free.len() != n
        || n < 2
        || load.is_some_and(|l| l.weights.len() != n)
    {
        return None;
    }
    let l_rest = local_edges(rest, root_tangent)?;
    let (l_x, frames_x) = local_edges_and_frames(deformed, root_tangent)?;
    let (l_goal, frames_goal) = local_edges_and_frames(goal, root_tangent)?;
    // The moment correction's data: the first vertex of the free suffix (before it, a held
    // vertex carries a reaction the load's moment leaves out).
    let moments = load.map(|load| {
        let mut suffix = n;
        while suffix > 1 && free[suffix - 1] {
            suffix -= 1;
        }
        (load, suffix)
    });
    let root = root_frame(root_tangent)?;
    let mut t = root.tangent;
    let mut u = root.normal;
    let mut out = Vec::with_capacity(n);
    out.push(rest[0]);
    for e in 0..n - 1 {
        let next = if free[e + 1] {
            let (len_rest, turn_rest) = length_and_turn(l_rest[e]);
            let (len_x, turn_x) = length_and_turn(l_x[e]);
            let (len_goal, turn_goal) = length_and_turn(l_goal[e]);
            let length = len_rest + len_goal - len_x;
            let mut turn = add(turn_rest, sub(turn_goal, turn_x));
            if let Some((load, suffix)) = &moments
                && e + 1 >= *suffix
            {
                let m_x = bending_moment(deformed, parent_frame(root, &frames_x, e), e, load);
                let m_goal = bending_moment(goal, parent_frame(root, &frames_goal, e), e, load);
                let compliance = dot(sub(turn_x, turn_rest), m_x) / dot(m_x, m_x);
                // Where the goal's moment is many times the settled one's (near a zero of the
                // moment along a wavy strand, or where a contact, not the load, turned the
                // edge), the estimate says little and the step it gives is huge.
                let trusted = dot(m_goal, m_goal) <= MOMENT_RATIO_LIMIT.powi(2) * dot(m_x, m_x);
                if trusted && compliance.is_finite() && compliance > 0.0 {
                    turn = add(turn, scale(sub(m_x, m_goal), compliance));
                }
            }
            add(out[e], from_frame(t, u, edge_of(length, turn)))
        } else {
            rest[e + 1]
        };
        advance_frame(&mut t, &mut u, sub(next, out[e]));
        out.push(next);
    }
    Some(out)
}

/// The largest turn (radians) that [`extend_preload`] gives the newly freed edges beyond the
/// goal's, summed over them: where the reference hinge's moment is tiny (the part beyond it
/// hangs nearly along the load), a small error in its turn gives a huge compliance, and the
/// extension is scaled down to this total.
pub const EXTENDED_PRELOAD_LIMIT: f64 = 1.0;

/// The rest shape `rest` with the preload of its free part extended onto the vertices
/// `first..reference`, which were held at the goal and are about to be freed (a pin-search
/// test with fewer pins than the state it starts from), `reference` being the first vertex
/// that was free. The preloaded edge into `reference` shows the hinge's compliance the way
/// [`intrinsic_update`]'s moment correction reads it off a settle: its turn beyond the goal's,
/// projected on the `load`'s moment about its base at the goal, per unit of that moment. Each
/// newly freed edge then turns from the goal's turn by that compliance, scaled as a discrete
/// rod's bending compliance (the hinge's Voronoi length over its radius to the fourth, where
/// `radii` are given, relative to the reference hinge's), times the load's moment about its
/// own base at the goal; their turns beyond the goal's add up to at most
/// [`EXTENDED_PRELOAD_LIMIT`]. A freed edge keeps the rest edge's length, and its rest turn is
/// replaced (a preload an earlier ramp step gave it was for a smaller load). Every edge from
/// `reference` on keeps its intrinsic coordinates, so the free part rides on the new preload
/// as it rode on the held one; the vertices before `first` keep their rest positions exactly.
/// Without it the freed edges start straight from the goal, and the load's moment on them,
/// largest at the root side, bends the whole free part down at the first settle.
///
/// Returns `None` (keep `rest`) where there is nothing to extend (`first` is 0, or
/// `reference` is not after `first` or is past the tip), where the reference edge shows no
/// positive, finite compliance or a radius makes a hinge's compliance infinite or not a
/// number (a zero radius), or where the slices differ in length or `root_tangent` is zero or
/// not finite.
pub fn extend_preload(
    rest: &[[f64; 3]],
    goal: &[[f64; 3]],
    radii: Option<&[f64]>,
    first: usize,
    reference: usize,
    root_tangent: [f64; 3],
    load: BodyLoad<'_>,
) -> Option<Vec<[f64; 3]>> {
    let n = rest.len();
    if goal.len() != n
        || load.weights.len() != n
        || radii.is_some_and(|r| r.len() != n)
        || first == 0
        || reference <= first
        || reference >= n
    {
        return None;
    }
    let mut local = local_edges(rest, root_tangent)?;
    let (l_goal, frames_goal) = local_edges_and_frames(goal, root_tangent)?;
    let root = root_frame(root_tangent)?;
    let parent = |e: usize| parent_frame(root, &frames_goal, e);
    // The bending compliance of the hinge at vertex `e` (edge `e`'s turn from its parent) up to
    // the material's modulus: its Voronoi length (only half the first edge at the clamp, whose
    // hinge counts over half a segment as a clamped discrete rod's does: its parent is a fixed
    // ghost edge) over the second moment of its section.
    let voronoi = voronoi_lengths(goal);
    let hinge_compliance = |e: usize| voronoi[e] / radii.map_or(1.0, |r| r[e].powi(4));
    let e_ref = reference - 1;
    let (_, turn_rest_ref) = length_and_turn(local[e_ref]);
    let (_, turn_goal_ref) = length_and_turn(l_goal[e_ref]);
    let m_ref = bending_moment(goal, parent(e_ref), e_ref, &load);
    // At the preload the goal settles on, the goal's turn is the rest turn plus the compliance
    // times the goal's moment.
    let compliance =
        dot(sub(turn_goal_ref, turn_rest_ref), m_ref) / dot(m_ref, m_ref) / hinge_compliance(e_ref);
    if !(compliance.is_finite() && compliance > 0.0) {
        return None;
    }
    let mut extra = Vec::with_capacity(e_ref + 1 - first);
    for e in first - 1..e_ref {
        let h = hinge_compliance(e);
        if !(h.is_finite() && h >= 0.0) {
            return None;
        }
        extra.push(scale(
            bending_moment(goal, parent(e), e, &load),
            -compliance * h,
        ));
    }
    let total: f64 = extra.iter().map(|x| norm(*x)).sum();
    let shrink = if total > EXTENDED_PRELOAD_LIMIT {
        EXTENDED_PRELOAD_LIMIT / total
    } else {
        1.0
    };
    for (e, x) in (first - 1..e_ref).zip(extra) {
        let (length, _) = length_and_turn(local[e]);
        let (_, turn_goal) = length_and_turn(l_goal[e]);
        local[e] = edge_of(length, add(turn_goal, scale(x, shrink)));
    }
    let mut out = curve_from_local_edges(rest[0], root_tangent, &local)?;
    out[..first].copy_from_slice(&rest[..first]);
    Some(out)
}

/// Carry the frame `(t, u)` of one edge onto the next edge `edge` by parallel transport; a
/// zero-length or non-finite edge keeps the frame.
fn advance_frame(t: &mut Vec3, u: &mut Vec3, edge: Vec3) {
    if let Some(next) = normalized(edge) {
        *u = transport(*u, *t, next);
        *t = next;
    }
}

/// The frame of edge `e`'s parent among a curve's Bishop `frames`: the root frame `root` for
/// the first edge.
fn parent_frame(root: Frame, frames: &[Frame], e: usize) -> Frame {
    if e == 0 { root } else { frames[e - 1] }
}

/// Each vertex's Voronoi length along `points`: half of each adjacent edge (one edge at the
/// ends).
pub(crate) fn voronoi_lengths(points: &[[f64; 3]]) -> Vec<f64> {
    let mut lengths = vec![0.0; points.len()];
    for e in 0..points.len().saturating_sub(1) {
        let half = 0.5 * norm(sub(points[e + 1], points[e]));
        lengths[e] += half;
        lengths[e + 1] += half;
    }
    lengths
}

/// The root frame on `root_tangent` that [`bishop_frames`] starts from.
fn root_frame(root_tangent: [f64; 3]) -> Option<Frame> {
    let t = normalized(root_tangent)?;
    let u = perpendicular(t);
    Some(Frame {
        tangent: t,
        normal: u,
        binormal: cross(t, u),
    })
}

/// The bending part of the load's moment about vertex `e` of `curve` on the part beyond, in
/// the frame `parent` of edge `e`'s parent (`[0, normal, binormal]`: the twist part moves no
/// position to first order): the turn of edge `e` from its parent that a hinge of unit
/// compliance gives.
fn bending_moment(curve: &[[f64; 3]], parent: Frame, e: usize, load: &BodyLoad<'_>) -> Vec3 {
    let mut moment = [0.0; 3];
    for j in e + 1..curve.len() {
        let arm = sub(curve[j], curve[e]);
        moment = axpy(moment, load.weights[j], cross(arm, load.acceleration));
    }
    [
        0.0,
        dot(moment, parent.normal),
        dot(moment, parent.binormal),
    ]
}

/// An edge in its parent's frame (`l`, from [`local_edges`]) as its length and its turn from
/// the parent's tangent, the rotation vector `[0, φ_u, φ_b]` of the minimal rotation taking
/// `[1, 0, 0]` to `l / |l|`. Lengths and turns add where the vectors do only to first order:
/// a rotated edge keeps its length. An edge reversed onto its parent turns by π about the
/// normal; a zero edge has no turn.
fn length_and_turn(l: Vec3) -> (f64, Vec3) {
    let length = norm(l);
    let across = (l[1] * l[1] + l[2] * l[2]).sqrt();
    let angle = across.atan2(l[0]);
    let turn = if across > 0.0 {
        // R [1, 0, 0] = cos θ [1, 0, 0] + sin θ (a × [1, 0, 0]), a × [1, 0, 0] = [0, a_b, −a_u].
        [0.0, -angle * l[2] / across, angle * l[1] / across]
    } else if l[0] < 0.0 {
        [0.0, std::f64::consts::PI, 0.0]
    } else {
        [0.0; 3]
    };
    (length, turn)
}

/// The inverse of [`length_and_turn`].
fn edge_of(length: f64, turn: Vec3) -> Vec3 {
    let angle = (turn[1] * turn[1] + turn[2] * turn[2]).sqrt();
    if angle == 0.0 {
        return [length, 0.0, 0.0];
    }
    let (sin, cos) = angle.sin_cos();
    [
        length * cos,
        length * sin * turn[2] / angle,
        -length * sin * turn[1] / angle,
    ]
}

/// The curve from `root` whose intrinsic coordinates ([`local_edges`] with `root_tangent`) are
/// `local`. Returns `None` when `root_tangent` is zero or not finite.
pub fn curve_from_local_edges(
    root: [f64; 3],
    root_tangent: [f64; 3],
    local: &[Vec3],
) -> Option<Vec<[f64; 3]>> {
    let root_frame = root_frame(root_tangent)?;
    let (mut t, mut u) = (root_frame.tangent, root_frame.normal);
    let mut out = Vec::with_capacity(local.len() + 1);
    out.push(root);
    for (e, l) in local.iter().enumerate() {
        let next = add(out[e], from_frame(t, u, *l));
        advance_frame(&mut t, &mut u, sub(next, out[e]));
        out.push(next);
    }
    Some(out)
}

/// `l` given in the frame `[t u t×u]`, in world coordinates.
fn from_frame(t: Vec3, u: Vec3, l: Vec3) -> Vec3 {
    add(
        add(scale(t, l[0]), scale(u, l[1])),
        scale(cross(t, u), l[2]),
    )
}
