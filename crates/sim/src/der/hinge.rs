//! Element kernels of the discrete elastic rod: one hinge (bend and twist between two edges) and
//! one edge (stretch).
//!
//! A hinge is written in reduced variables `y = (e0, e1, θ0, θ1)` (8 entries): the two edge
//! vectors and the two twist angles. Positions enter only through the edges, so the caller maps
//! the reduced gradient and Hessian onto the vertices (`x_{i-1}, x_i, x_{i+1}`) linearly.
//!
//! Notation: `t_j` unit tangents, `l_j` edge lengths, `χ = 1 + t0·t1`,
//! `κb = 2 t0 × t1 / χ` (curvature binormal), `(m1_j, m2_j)` the material frame of edge `j`.
//! Material curvatures in the frame of edge `j`: `κ1_j = κb·m2_j`, `κ2_j = -κb·m1_j`.
//! Energy: `E = 1/(4 l̄) Σ_j [B1 (κ1_j - κ̄1_j)² + B2 (κ2_j - κ̄2_j)²] + GJ/(2 l̄) (m - m̄)²` with
//! `m = θ1 - θ0 + m_ref`.
//!
//! Derivatives follow the frames as the model moves them: reference frames are carried by
//! parallel transport in time, so `dm_k = -(m_k·dt) t` for the material vectors of an edge and
//! `∂m_ref/∂e_j = κb / (2 l_j)` (Bergou et al. 2008, §6). Because `κb ⊥ t_j` the frame motion
//! drops out of the curvature gradients: `∇κ1_j = ∇_e (κb·w)|_{w = m2_j}` with `w` held fixed.
//!
//! The Hessian is the symmetric part of the Jacobian of that gradient field. That is exactly the
//! Hessian of `q' ↦ E(q', frames transported from q to q')` at `q`: transporting over two steps
//! instead of one rotates a frame about its tangent by the holonomy of the path, which acts like
//! a change of `θ_j` of second order in the step, and its contribution to the Jacobian,
//! `(∂E/∂θ_j) [t_j]× / (2 l_j²)`-like, is antisymmetric.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, DimDiff, DimSub, Matrix3, OMatrix, SMatrix, SVector, U1};

use super::frame::V3;

/// A 3 × 3 matrix.
pub(crate) type M3 = Matrix3<f64>;
/// The reduced Hessian of a hinge, over `(e0, e1, θ0, θ1)`.
pub(crate) type Mat8 = SMatrix<f64, 8, 8>;
/// The reduced gradient of a hinge.
pub(crate) type Vec8 = SVector<f64, 8>;
/// The reduced Hessian of the root hinge, over `(e0, θ0)` of the first real edge.
pub(crate) type Mat4 = SMatrix<f64, 4, 4>;

/// Offsets of the blocks in the reduced variables of a hinge.
pub(crate) const E0: usize = 0;
/// Offset of `e1`.
pub(crate) const E1: usize = 3;
/// Offset of `θ0`.
pub(crate) const THETA0: usize = 6;
/// Offset of `θ1`.
pub(crate) const THETA1: usize = 7;

/// Precomputed rest data of one hinge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HingeRest {
    /// `1 / l̄`, the inverse Voronoi length (half a segment at the root), 1/m.
    pub(crate) inv_length: f64,
    /// `(EI₁, EI₂)`, N·m², bending stiffness about the material directions.
    pub(crate) bend: [f64; 2],
    /// `GJ`, N·m².
    pub(crate) twist: f64,
    /// Rest material curvatures `(κ̄1_j, κ̄2_j)` in the rest frame of edge `j`.
    pub(crate) curvature: [[f64; 2]; 2],
    /// Rest twist `m̄`.
    pub(crate) rest_twist: f64,
}

/// Current state of one edge as the hinges see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EdgeState {
    /// `|e|`, m.
    pub(crate) length: f64,
    /// `e / |e|`.
    pub(crate) tangent: V3,
    /// First material vector `cos θ a1 + sin θ a2`.
    pub(crate) m1: V3,
    /// Second material vector `-sin θ a1 + cos θ a2 = t × m1`.
    pub(crate) m2: V3,
    /// Twist angle θ of the material frame against the reference frame.
    pub(crate) theta: f64,
}

impl EdgeState {
    /// The state of edge `e` with reference frame `(a1, a2)` and twist `theta`.
    #[inline]
    pub(crate) fn new(e: V3, a1: &V3, a2: &V3, theta: f64) -> EdgeState {
        let length = e.norm();
        let (s, c) = theta.sin_cos();
        EdgeState {
            length,
            tangent: e / length,
            m1: a1 * c + a2 * s,
            m2: a2 * c - a1 * s,
            theta,
        }
    }
}

/// Quantities of a hinge shared by its energy, gradient and Hessian.
struct Kinematics {
    chi: f64,
    kb: V3,
    /// `(κ1_j - κ̄1_j, κ2_j - κ̄2_j)` per edge `j`.
    excess: [[f64; 2]; 2],
    /// `(κ1_j, κ2_j)` per edge `j`.
    kappa: [[f64; 2]; 2],
    /// `m - m̄`.
    twist_excess: f64,
}

#[inline]
fn kinematics(r: &HingeRest, a: &EdgeState, b: &EdgeState, ref_twist: f64) -> Option<Kinematics> {
    let chi = 1.0 + a.tangent.dot(&b.tangent);
    // χ → 0 is a hairpin (κb → ∞); χ ≤ 0 or NaN has no meaningful curvature.
    let valid = chi > 0.0 && a.length > 0.0 && b.length > 0.0;
    if !valid {
        return None;
    }
    let kb = a.tangent.cross(&b.tangent) * (2.0 / chi);
    let kappa = [
        [kb.dot(&a.m2), -kb.dot(&a.m1)],
        [kb.dot(&b.m2), -kb.dot(&b.m1)],
    ];
    let excess = [
        [
            kappa[0][0] - r.curvature[0][0],
            kappa[0][1] - r.curvature[0][1],
        ],
        [
            kappa[1][0] - r.curvature[1][0],
            kappa[1][1] - r.curvature[1][1],
        ],
    ];
    Some(Kinematics {
        chi,
        kb,
        excess,
        kappa,
        twist_excess: b.theta - a.theta + ref_twist - r.rest_twist,
    })
}

/// Energy of a hinge (J); `+∞` for a hairpin or a zero-length edge.
#[inline]
pub(crate) fn hinge_energy(r: &HingeRest, a: &EdgeState, b: &EdgeState, ref_twist: f64) -> f64 {
    let Some(k) = kinematics(r, a, b, ref_twist) else {
        return f64::INFINITY;
    };
    let mut bend = 0.0;
    for d in &k.excess {
        bend += r.bend[0] * d[0] * d[0] + r.bend[1] * d[1] * d[1];
    }
    r.inv_length * (0.25 * bend + 0.5 * r.twist * k.twist_excess * k.twist_excess)
}

/// `(∇_{e0} f, ∇_{e1} f)` of `f(e0, e1) = κb·w` for a fixed vector `w`.
#[inline]
fn binormal_dot_gradient(t0: &V3, t1: &V3, l0: f64, l1: f64, k: &Kinematics, w: &V3) -> (V3, V3) {
    let f = k.kb.dot(w);
    let s = t0 + t1;
    (
        (t1.cross(w) * 2.0 - s * f) / (k.chi * l0),
        (w.cross(t0) * 2.0 - s * f) / (k.chi * l1),
    )
}

/// Per-hinge coefficients: `c[j] = (B1 (κ1_j - κ̄1_j), B2 (κ2_j - κ̄2_j)) / (2 l̄)`, the twist
/// moment `GJ (m - m̄) / l̄`, and `W = Σ_j c1_j m2_j - c2_j m1_j` (the bending gradient with
/// respect to the edges is `∇_e (κb·W)` by linearity).
struct Moments {
    c: [[f64; 2]; 2],
    twist: f64,
    w: V3,
    energy: f64,
}

#[inline]
fn moments(r: &HingeRest, a: &EdgeState, b: &EdgeState, k: &Kinematics) -> Moments {
    let half_inv = 0.5 * r.inv_length;
    let mut c = [[0.0; 2]; 2];
    let mut w = V3::zeros();
    let mut energy = 0.0;
    for (j, edge) in [a, b].into_iter().enumerate() {
        let c1 = r.bend[0] * half_inv * k.excess[j][0];
        let c2 = r.bend[1] * half_inv * k.excess[j][1];
        energy += 0.5 * (c1 * k.excess[j][0] + c2 * k.excess[j][1]);
        w += edge.m2 * c1 - edge.m1 * c2;
        c[j] = [c1, c2];
    }
    let twist = r.twist * r.inv_length * k.twist_excess;
    energy += 0.5 * twist * k.twist_excess;
    Moments {
        c,
        twist,
        w,
        energy,
    }
}

/// Energy and reduced gradient of a hinge. Returns `None` where the energy is infinite.
#[inline]
pub(crate) fn hinge_gradient(
    r: &HingeRest,
    a: &EdgeState,
    b: &EdgeState,
    ref_twist: f64,
) -> Option<(f64, Vec8)> {
    let k = kinematics(r, a, b, ref_twist)?;
    let mo = moments(r, a, b, &k);
    let (l0, l1) = (a.length, b.length);
    let (g0, g1) = binormal_dot_gradient(&a.tangent, &b.tangent, l0, l1, &k, &mo.w);
    let g0 = g0 + k.kb * (0.5 * mo.twist / l0);
    let g1 = g1 + k.kb * (0.5 * mo.twist / l1);
    let mut g = Vec8::zeros();
    g.fixed_rows_mut::<3>(E0).copy_from(&g0);
    g.fixed_rows_mut::<3>(E1).copy_from(&g1);
    for j in 0..2 {
        // ∂κ1_j/∂θ_j = κ2_j, ∂κ2_j/∂θ_j = -κ1_j.
        g[THETA0 + j] = mo.c[j][0] * k.kappa[j][1] - mo.c[j][1] * k.kappa[j][0];
    }
    g[THETA0] -= mo.twist;
    g[THETA1] += mo.twist;
    Some((mo.energy, g))
}

/// Columns of [`hinge_moment_map`]: the unit moments `c_{0,1}, c_{0,2}, c_{1,1}, c_{1,2}, τ`.
pub(crate) type MomentMatrix = SMatrix<f64, 8, 5>;

/// The reduced gradient of a hinge as a linear map of its moments, and its current strains.
///
/// The hinge gradient is linear in the moments `c_{j,k} = B_k (κ_{j,k} - κ̄_{j,k}) / (2 l̄)`
/// (edge `j` = 0, 1 of the hinge, material component `k` = 1, 2) and `τ = GJ (m - m̄) / l̄`:
/// `g = P (c_{0,1}, c_{0,2}, c_{1,1}, c_{1,2}, τ)` with `P` the returned 8 × 5 matrix over the
/// reduced variables `(e0, e1, θ0, θ1)`. Also returns the current material curvatures
/// `κ_{j,k}` and the current twist `m = θ1 - θ0 + m_ref`. `None` where the energy is infinite.
///
/// Column `2j + k` (k = 0 for the first material component) is also, by construction, the
/// gradient of `κ_{j,k+1}` itself with respect to `(e0, e1, θ0, θ1)` with the frames carried by
/// parallel transport, and the τ column's edge rows are `∇_e m_ref`.
pub(crate) fn hinge_moment_map(
    a: &EdgeState,
    b: &EdgeState,
    ref_twist: f64,
) -> Option<(MomentMatrix, [[f64; 2]; 2], f64)> {
    let chi = 1.0 + a.tangent.dot(&b.tangent);
    if !(chi > 0.0 && a.length > 0.0 && b.length > 0.0) {
        return None;
    }
    let kb = a.tangent.cross(&b.tangent) * (2.0 / chi);
    let kappa = [
        [kb.dot(&a.m2), -kb.dot(&a.m1)],
        [kb.dot(&b.m2), -kb.dot(&b.m1)],
    ];
    let k = Kinematics {
        chi,
        kb,
        excess: [[0.0; 2]; 2],
        kappa,
        twist_excess: 0.0,
    };
    let (t0, t1) = (&a.tangent, &b.tangent);
    let (l0, l1) = (a.length, b.length);
    let mut p = MomentMatrix::zeros();
    for (j, edge) in [a, b].into_iter().enumerate() {
        for c in 0..2 {
            // κ_{j,1} = κb·m2_j, κ_{j,2} = -κb·m1_j.
            let w = if c == 0 { edge.m2 } else { -edge.m1 };
            let (g0, g1) = binormal_dot_gradient(t0, t1, l0, l1, &k, &w);
            let col = 2 * j + c;
            p.fixed_view_mut::<3, 1>(E0, col).copy_from(&g0);
            p.fixed_view_mut::<3, 1>(E1, col).copy_from(&g1);
            // ∂κ1_j/∂θ_j = κ2_j, ∂κ2_j/∂θ_j = -κ1_j.
            p[(THETA0 + j, col)] = if c == 0 { kappa[j][1] } else { -kappa[j][0] };
        }
    }
    p.fixed_view_mut::<3, 1>(E0, 4)
        .copy_from(&(kb * (0.5 / l0)));
    p.fixed_view_mut::<3, 1>(E1, 4)
        .copy_from(&(kb * (0.5 / l1)));
    p[(THETA0, 4)] = -1.0;
    p[(THETA1, 4)] = 1.0;
    Some((p, kappa, b.theta - a.theta + ref_twist))
}

/// Skew matrix `[v]×` with `[v]× x = v × x`.
#[inline]
fn skew(v: &V3) -> M3 {
    M3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `a bᵀ + b aᵀ`.
#[inline]
fn sym_outer(a: &V3, b: &V3) -> M3 {
    a * b.transpose() + b * a.transpose()
}

/// Reduced Hessian of a hinge (symmetric, exact; see the module documentation). Returns `None`
/// where the energy is infinite.
pub(crate) fn hinge_hessian(
    r: &HingeRest,
    a: &EdgeState,
    b: &EdgeState,
    ref_twist: f64,
) -> Option<Mat8> {
    let k = kinematics(r, a, b, ref_twist)?;
    let mo = moments(r, a, b, &k);
    let (t0, t1) = (&a.tangent, &b.tangent);
    let (l0, l1) = (a.length, b.length);
    let chi = k.chi;
    let kb = &k.kb;
    let s = t0 + t1;
    let mut h = Mat8::zeros();

    // Gauss-Newton part: Σ k ∇κ ∇κᵀ over the four material curvatures and the twist.
    let half_inv = 0.5 * r.inv_length;
    for (j, edge) in [a, b].into_iter().enumerate() {
        let (a0, a1) = binormal_dot_gradient(t0, t1, l0, l1, &k, &edge.m2);
        let (b0, b1) = binormal_dot_gradient(t0, t1, l0, l1, &k, &edge.m1);
        let mut grad_k1 = Vec8::zeros();
        grad_k1.fixed_rows_mut::<3>(E0).copy_from(&a0);
        grad_k1.fixed_rows_mut::<3>(E1).copy_from(&a1);
        grad_k1[THETA0 + j] = k.kappa[j][1];
        let mut grad_k2 = Vec8::zeros();
        grad_k2.fixed_rows_mut::<3>(E0).copy_from(&(-b0));
        grad_k2.fixed_rows_mut::<3>(E1).copy_from(&(-b1));
        grad_k2[THETA0 + j] = -k.kappa[j][0];
        h.ger(r.bend[0] * half_inv, &grad_k1, &grad_k1, 1.0);
        h.ger(r.bend[1] * half_inv, &grad_k2, &grad_k2, 1.0);

        // Curvature of κ in the θ_j directions: ∂²κ1/∂e∂θ = -∇(κb·m1), ∂²κ2/∂e∂θ = -∇(κb·m2),
        // ∂²κ1/∂θ² = -κ1, ∂²κ2/∂θ² = -κ2; weighted by the moments c.
        let [c1, c2] = mo.c[j];
        let cross0 = -(b0 * c1 + a0 * c2);
        let cross1 = -(b1 * c1 + a1 * c2);
        for row in 0..3 {
            h[(E0 + row, THETA0 + j)] += cross0[row];
            h[(THETA0 + j, E0 + row)] += cross0[row];
            h[(E1 + row, THETA0 + j)] += cross1[row];
            h[(THETA0 + j, E1 + row)] += cross1[row];
        }
        h[(THETA0 + j, THETA0 + j)] -= c1 * k.kappa[j][0] + c2 * k.kappa[j][1];
    }
    let mut grad_m = Vec8::zeros();
    grad_m.fixed_rows_mut::<3>(E0).copy_from(&(kb * (0.5 / l0)));
    grad_m.fixed_rows_mut::<3>(E1).copy_from(&(kb * (0.5 / l1)));
    grad_m[THETA0] = -1.0;
    grad_m[THETA1] = 1.0;
    h.ger(r.twist * r.inv_length, &grad_m, &grad_m, 1.0);

    // ∇²_e (κb·W) with W held fixed:
    //   ∂²/∂e0² = -(s g0ᵀ + g0 sᵀ + (f/l0) P0) / (χ l0), likewise for e1, and
    //   ∂²/∂e0∂e1 = -(2[W]×P1 + f P1 + l1 s g1ᵀ + l0 g0 (P1 t0)ᵀ) / (χ l0 l1),
    // with g_j = ∇_{e_j}(κb·W), f = κb·W, s = t0 + t1 (projectors expanded as rank-1 updates).
    let w = &mo.w;
    let f = kb.dot(w);
    let (g0, g1) = binormal_dot_gradient(t0, t1, l0, l1, &k, w);
    let c = t0.dot(t1);
    let p0t1 = t1 - t0 * c;
    let p1t0 = t0 - t1 * c;
    let eye = M3::identity();
    let mut d00 = -(sym_outer(&s, &g0) + (eye - t0 * t0.transpose()) * (f / l0)) / (chi * l0);
    let mut d11 = -(sym_outer(&s, &g1) + (eye - t1 * t1.transpose()) * (f / l1)) / (chi * l1);
    let mut d01 = skew(w) * 2.0 + eye * f - (w.cross(t1) * 2.0 + t1 * f) * t1.transpose()
        + s * (g1 * l1).transpose()
        + (g0 * l0) * p1t0.transpose();
    d01 *= -1.0 / (chi * l0 * l1);

    // Frames turning with their edges: W's own change, sym(κb V_jᵀ) / l_j² with
    // V_j = c1_j m2_j - c2_j m1_j.
    let v0 = a.m2 * mo.c[0][0] - a.m1 * mo.c[0][1];
    let v1 = b.m2 * mo.c[1][0] - b.m1 * mo.c[1][1];
    d00 += sym_outer(kb, &v0) * (0.5 / (l0 * l0));
    d11 += sym_outer(kb, &v1) * (0.5 / (l1 * l1));

    // Twist moment times the symmetrised Jacobian of ∇_e m_ref = (κb / 2l0, κb / 2l1), using
    // ∂κb/∂e0 = -(2[t1]×P0 + κb (P0 t1)ᵀ) / (χ l0), ∂κb/∂e1 = (2[t0]×P1 - κb (P1 t0)ᵀ) / (χ l1):
    //   e0e0: -sym_outer(κb, χ t0 + s) / (4 χ l0²), e1e1 likewise,
    //   e0e1: (2[s]× - χ (κb t1ᵀ + t0 κbᵀ) - κb (P1 t0)ᵀ - (P0 t1) κbᵀ) / (4 χ l0 l1).
    let tw = mo.twist;
    d00 -= sym_outer(kb, &(t0 * chi + s)) * (tw / (4.0 * chi * l0 * l0));
    d11 -= sym_outer(kb, &(t1 * chi + s)) * (tw / (4.0 * chi * l1 * l1));
    d01 += (skew(&s) * 2.0
        - (kb * t1.transpose() + t0 * kb.transpose()) * chi
        - kb * p1t0.transpose()
        - p0t1 * kb.transpose())
        * (tw / (4.0 * chi * l0 * l1));

    let mut block = h.fixed_view_mut::<3, 3>(E0, E0);
    block += d00;
    let mut block = h.fixed_view_mut::<3, 3>(E1, E1);
    block += d11;
    let mut block = h.fixed_view_mut::<3, 3>(E0, E1);
    block += d01;
    let mut block = h.fixed_view_mut::<3, 3>(E1, E0);
    block += d01.transpose();
    Some(h)
}

/// Energy of an edge's stretch `½ EA (l - l̄)² / l̄` (J).
#[inline]
pub(crate) fn stretch_energy(stiffness: f64, rest_length: f64, length: f64) -> f64 {
    let d = length - rest_length;
    0.5 * stiffness * d * d / rest_length
}

/// Gradient of the stretch energy with respect to the edge vector (N).
#[inline]
pub(crate) fn stretch_gradient(stiffness: f64, rest_length: f64, length: f64, tangent: &V3) -> V3 {
    tangent * (stiffness * (length - rest_length) / rest_length)
}

/// Hessian of the stretch energy with respect to the edge vector,
/// `EA/l̄ (t tᵀ + (1 - l̄/l) P)`; with `project` the transverse coefficient, negative under
/// compression, is clamped at zero (the element's only possibly negative eigenvalue).
#[inline]
pub(crate) fn stretch_hessian(
    stiffness: f64,
    rest_length: f64,
    length: f64,
    tangent: &V3,
    project: bool,
) -> M3 {
    let axial = stiffness / rest_length;
    let mut transverse = axial * (1.0 - rest_length / length);
    if project {
        transverse = transverse.max(0.0);
    }
    tangent * tangent.transpose() * (axial - transverse) + M3::identity() * transverse
}

/// Projection of the vertex-space element matrix through the reduced variables.
///
/// The vertex-space element matrix `Aᵀ H A` (11 × 11) vanishes on rigid translations; on their
/// orthogonal complement, with an orthonormal basis `Q` (11 × 8), it is `Qᵀ Aᵀ H A Q = Mᵀ H M`
/// with `M = A Q` (8 × 8, invertible). So clamping the eigenvalues of `Mᵀ H M` and mapping back,
/// `H' = M⁻ᵀ P(Mᵀ H M) M⁻¹`, gives exactly the eigenvalue-clamped 11 × 11 element matrix
/// `Aᵀ H' A`, from an 8 × 8 eigenproblem.
///
/// The basis: over the three vertices `(x_{i-1}, x_i, x_{i+1})`, `(-1, 1, 0)/√2` and
/// `(1, 1, -2)/√6` (per coordinate), and the two twists. Then `e0 = √2 z1` and
/// `e1 = -z1/√2 - 3 z2/√6`; conversely `z1 = e0/√2`, `z2 = -(√6/6) e0 - (√6/3) e1`.
/// Coordinates of `z`: `z1` at 0..3, `z2` at 3..6, the twists at 6 and 7.
#[inline]
fn times_m(x: &Mat8) -> Mat8 {
    let sqrt2 = std::f64::consts::SQRT_2;
    let c2 = -3.0 / 6f64.sqrt();
    let mut out = Mat8::zeros();
    for r in 0..8 {
        for c in 0..3 {
            out[(r, c)] = sqrt2 * x[(r, E0 + c)] - x[(r, E1 + c)] / sqrt2;
            out[(r, 3 + c)] = c2 * x[(r, E1 + c)];
        }
        out[(r, THETA0)] = x[(r, THETA0)];
        out[(r, THETA1)] = x[(r, THETA1)];
    }
    out
}

/// `x M⁻¹` for the basis of [`times_m`].
#[inline]
fn times_m_inv(x: &Mat8) -> Mat8 {
    let sqrt2 = std::f64::consts::SQRT_2;
    let sqrt6 = 6f64.sqrt();
    let mut out = Mat8::zeros();
    for r in 0..8 {
        for c in 0..3 {
            out[(r, E0 + c)] = x[(r, c)] / sqrt2 - x[(r, 3 + c)] * (sqrt6 / 6.0);
            out[(r, E1 + c)] = -x[(r, 3 + c)] * (sqrt6 / 3.0);
        }
        out[(r, THETA0)] = x[(r, THETA0)];
        out[(r, THETA1)] = x[(r, THETA1)];
    }
    out
}

/// The eigenvalue-clamped (positive semi-definite) part of the symmetric `hq`, or `None` when
/// `hq` already is positive semi-definite (then the caller keeps its own matrix bitwise).
fn psd_part<D>(hq: OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>>
where
    D: DimSub<U1>,
    DefaultAllocator: Allocator<D, D> + Allocator<D> + Allocator<DimDiff<D, U1>>,
{
    let eig = nalgebra::SymmetricEigen::new(hq);
    if eig.eigenvalues.iter().all(|&v| v >= 0.0) {
        return None;
    }
    let mut clamped = eig.eigenvectors.clone();
    for (mut col, &v) in clamped.column_iter_mut().zip(eig.eigenvalues.iter()) {
        col *= v.max(0.0);
    }
    Some(clamped * eig.eigenvectors.transpose())
}

/// Project an interior hinge's reduced Hessian so that its vertex-space element matrix is the
/// eigenvalue-clamped (positive semi-definite) one; see [`times_m`].
pub(crate) fn project_interior(h: &Mat8) -> Mat8 {
    // Mᵀ H M = ((H M)ᵀ M) for symmetric H.
    let hq = times_m(&times_m(h).transpose());
    let Some(hq_psd) = psd_part(hq) else {
        return *h;
    };
    times_m_inv(&times_m_inv(&hq_psd).transpose())
}

/// Project the root hinge's reduced Hessian over `(e, θ)` of the first edge (the ghost edge is
/// fixed). The translation-free basis is `(x_1 - x_0)/√2`, so `e = √2 z`.
pub(crate) fn project_root(h: &Mat4) -> Mat4 {
    let scale = [
        std::f64::consts::SQRT_2,
        std::f64::consts::SQRT_2,
        std::f64::consts::SQRT_2,
        1.0,
    ];
    let hq = Mat4::from_fn(|i, j| h[(i, j)] * scale[i] * scale[j]);
    let Some(hq_psd) = psd_part(hq) else {
        return *h;
    };
    Mat4::from_fn(|i, j| hq_psd[(i, j)] / (scale[i] * scale[j]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SMatrix;

    type Mat11 = SMatrix<f64, 11, 11>;

    /// `A` of the interior hinge: reduced `(e0, e1, θ0, θ1)` from the 11 stencil DOFs.
    fn stencil_map() -> SMatrix<f64, 8, 11> {
        let mut a = SMatrix::<f64, 8, 11>::zeros();
        for c in 0..3 {
            a[(E0 + c, c)] = -1.0;
            a[(E0 + c, 4 + c)] = 1.0;
            a[(E1 + c, 4 + c)] = -1.0;
            a[(E1 + c, 8 + c)] = 1.0;
        }
        a[(THETA0, 3)] = 1.0;
        a[(THETA1, 7)] = 1.0;
        a
    }

    fn project_full(m: &Mat11) -> Mat11 {
        let eig = nalgebra::SymmetricEigen::new(*m);
        let mut v = eig.eigenvectors;
        for (mut col, &l) in v.column_iter_mut().zip(eig.eigenvalues.iter()) {
            col *= l.max(0.0);
        }
        v * eig.eigenvectors.transpose()
    }

    /// A deterministic generator (a 64-bit LCG) of values in [-0.5, 0.5).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    #[test]
    fn reduced_projection_equals_projection_of_the_stencil_matrix() {
        let mut next = uniform(12345);
        let a = stencil_map();
        for _ in 0..20 {
            let r = Mat8::from_fn(|_, _| next());
            let h = r + r.transpose();
            let full = a.transpose() * h * a;
            let expected = project_full(&full);
            let got = a.transpose() * project_interior(&h) * a;
            let scale = full.amax();
            assert!(
                (got - expected).amax() < 1e-12 * scale,
                "{}",
                (got - expected).amax()
            );
            let min = got.symmetric_eigenvalues().min();
            assert!(min > -1e-12 * scale);
        }
    }

    #[test]
    fn reduced_root_projection_equals_projection_of_the_stencil_matrix() {
        let mut next = uniform(999);
        // (x0, θ0, x1) → (e, θ) with e = x1 - x0.
        let mut a = SMatrix::<f64, 4, 7>::zeros();
        for c in 0..3 {
            a[(c, c)] = -1.0;
            a[(c, 4 + c)] = 1.0;
        }
        a[(3, 3)] = 1.0;
        for _ in 0..20 {
            let r = Mat4::from_fn(|_, _| next());
            let h = r + r.transpose();
            let full = a.transpose() * h * a;
            let eig = nalgebra::SymmetricEigen::new(full);
            let mut v = eig.eigenvectors;
            for (mut col, &l) in v.column_iter_mut().zip(eig.eigenvalues.iter()) {
                col *= l.max(0.0);
            }
            let expected = v * eig.eigenvectors.transpose();
            let got = a.transpose() * project_root(&h) * a;
            assert!((got - expected).amax() < 1e-12 * full.amax());
        }
    }
}
