//! Mass-spring rod model after Selle, Lentine and Fedkiw 2008 ("A mass spring model for hair
//! simulation"): positions only, with edge springs `(i, i+1)` and torsion springs `(i-1, i+2)`
//! whose rest lengths come from the rest positions, and — departing from Selle et al.'s
//! `(i-1, i+1)` bending springs, see *Why directional* — one signed, directional bending
//! element per hinge, a *minimal-rotation direction spring*, whose rest directions also come
//! from the rest positions.
//!
//! # Energy
//!
//! * A length spring stores `½ k (l - l̄)²`, `l` its current length and `l̄` its rest length.
//! * A [`DirectionSpring`] at the interior hinge vertex `i` (between edges `i-1` and `i`),
//!   with the current unit edge directions `d_{i-1}`, `d_i` and the rest ones `d̄_{i-1}`,
//!   `d̄_i`, measures the deviation
//!
//!   `δ_i = d_i - R(d̄_{i-1} → d_{i-1}) d̄_i`,
//!
//!   `R(a → b)` the minimal rotation taking the unit vector `a` to the unit vector `b`
//!   (Rodrigues: `R v = v + w × v + w × (w × v) / (1 + c)`, `w = a × b`, `c = a · b`; smooth
//!   for `c > -1`): the rest outgoing direction is carried along with the incoming edge and
//!   compared with the current outgoing one. `δ_i = 0` exactly when the hinge has its rest
//!   turn, in magnitude *and* direction; for a deviation by the angle `φ`,
//!   `|δ_i| = 2 sin(φ/2)`. The energy is
//!
//!   `E_i = ½ k_i g(|δ_i|²)`, `g(s) = s / (1 - s/4)`, i.e. `E_i = ½ k_i (2 tan(φ/2))²`,
//!
//!   `½ k_i φ²` to leading order (so `½ k_i |δ_i|²` near rest). The profile `g` makes the
//!   energy convex in `φ` up to a full reversal, as the DER's `2 tan(θ/2)` curvature is: the
//!   plain `|δ|² = 4 sin²(φ/2)` saturates and turns concave beyond 90°, which let a Newton step
//!   from a far-off start (a pin jumping a tip by several segments) sink into a buckled,
//!   half-stretched state it could not leave. Stencil `x_{i-1}, x_i, x_{i+1}`.
//! * The clamp's [`RootDirectionSpring`]: the clamp tangent is a fixed ghost edge that does not
//!   move, so the minimal rotation is the identity and `δ_0 = d_0 - d̄_0`, `E_0 = ½ k_0
//!   g(|δ_0|²)`. It holds the first edge's direction fully (both angles, including the azimuth
//!   of a root bent at rest), so no clamp frame springs are needed.
//!
//! `δ` is evaluated without the cancellation of subtracting nearly equal unit vectors (see
//! `unit_difference`), so the energy is accurate to rounding relative to itself even for the
//! tiny turns of near-straight hair, which the Newton line search relies on.
//!
//! Gradients and Hessians are exact (hand-derived through the edge vectors, checked against
//! central differences in the tests); with `project`, every element Hessian is clamped to its
//! closest positive semi-definite matrix.
//!
//! # Stiffnesses (derived from the material)
//!
//! * **Edge** `(i, i+1)`: `k = EA / l̄`, so `½ k (l - l̄)² = ½ EA (l/l̄ - 1)² l̄`, exactly the DER
//!   stretching energy.
//! * **Bending** at hinge `i`: `k_i = EI / ℓ_i` with the Voronoi length
//!   `ℓ_i = (l̄_{i-1} + l̄_i)/2`, so that for small deviations `E_i ≈ ½ (EI/ℓ_i) φ²`: the discrete
//!   elastica. On a straight rest shape it is exactly the DER bending energy of a planar bend
//!   (`½ (EI/ℓ) (2 tan(θ/2))²`); on a bent one DER takes the difference of the `2 tan(θ/2)`
//!   curvatures where this takes `2 tan` of the deviation angle, equal to leading order. `EI`
//!   from the radius at vertex `i`.
//! * **Root**: `k_0 = 2 EI / l̄₀`, the hinge counted over **half** a segment, which makes the
//!   clamp second order (see `fixtures/reference/README.md`).
//! * **Torsion** `(i-1, i+2)` over the middle edge `(i, i+1)` (Selle et al.'s springs, kept as
//!   they are): for a non-planar rest shape the spring length changes with the dihedral angle
//!   `φ` about the middle edge at the lever `Λ_φ = |ê · ((X_{i+2} - X_{i+1}) × d̂)|` (`d̂` the
//!   unit spring direction at rest, `ê` the middle edge's); matching `½ (GJ/ℓ_t) δφ²` (`ℓ_t`
//!   the middle edge rest length) gives `k_t = GJ / (ℓ_t Λ_φ²)`. The same spring also changes
//!   length when the chain bends at either inner vertex, so the lever used is the largest over
//!   all hinge rotations at the two inner vertices, `Λ_t = max(|(X_{i+2} - X_i) × d̂|,
//!   |(X_{i+2} - X_{i+1}) × d̂|) ≥ Λ_φ`: then no hinge rotation of unit angle costs more than
//!   `GJ/ℓ_t` from this spring. For a helix whose dihedral lever dominates this is the exact
//!   mapping; for a planar curl it adds at most `GJ/ℓ_t` (≈ 0.74 EI/ℓ for hair) to the bending
//!   stiffness. Torsion springs whose *dihedral* lever `Λ_φ` is below the floor
//!   `ℓ_t sin(κ_ref ℓ_t / 2)` (`κ_ref` the *reference curvature*,
//!   [`DEFAULT_REFERENCE_CURVATURE`] = 20 m⁻¹) are left out: on a straight run they would only
//!   add a stiff quartic term, and on a planar bend (no torsion to resist) only spurious
//!   bending, which the direction springs already carry. (The test is on `Λ_φ`, not `Λ_t`:
//!   with `Λ_t` planar bends would get torsion springs too, and at a straight goal such a
//!   spring, stretched by the chord difference, pulls with about `GJ/ℓ²` however slight the
//!   rest bend, which makes inverse statics of a cantilever a near-discontinuous problem.)
//!   Rather than switching at the floor,
//!   a spring's stiffness is faded in by a C¹ ramp of `Λ_φ` over `[floor/2, floor]` (full above
//!   it): with a hard switch the rest data jump where a lever crosses the floor, so the force
//!   of a goal as a function of the rest positions does too, and a Newton solve for rest
//!   positions (inverse statics; the closed-box preload moves them as well) stalls there.
//!
//! # Why directional
//!
//! A rest shape must be able to hold a loaded goal: the closed-box preload and the inverse
//! statics both look for rest positions that make the goal an equilibrium under gravity. A
//! length spring `(i-1, i+1)` pulls along its own goal direction whatever its rest length, so
//! across a near-straight goal vertex it acts along the chain and cannot carry a transverse
//! load; a bend measured by its magnitude only (an altitude spring, or an isotropic root hinge)
//! has zero force where the goal is straight, whatever its rest value, because the measure is
//! quadratic in the displacement there. The goal's first edge is always on the clamp line (the
//! clamp tangent is the goal's first segment), so with those elements the moment of the weight
//! about the root could never be balanced. A direction spring's force at the goal is
//! `k (d - R d̄)` projected: linear in the rest direction, of either sign, in any direction, so
//! every goal is the equilibrium of some rest shape. It also holds the direction of a bend, so
//! the chain keeps the bending stiffness about straight runs that magnitude-only elements lack
//! (a kink after a straight run does not swing freely about it).
//!
//! # Limits (what a positions-only chain does not do)
//!
//! * The comparison frame is world-anchored: the rest outgoing direction is carried by the
//!   minimal rotation from the rest incoming edge, not by a material frame. Minimal rotations do
//!   not compose to rotations of the whole chain, so the energy is **not invariant under a
//!   rigid rotation of the strand** (it is invariant under translations, and under rotating
//!   the rest shape together with the strand). That is acceptable here because the root is
//!   clamped: the strand cannot rotate rigidly.
//! * Twisting a bent section about its upstream edge moves `d_i` away from `R d̄_i` and costs
//!   bending energy (`≈ EI/ℓ` per radian² times `sin²` of the rest turn), which stands in for a
//!   torsional stiffness of the same order; there is no material-frame twist. `GJ` enters only
//!   through the torsion springs, so on a straight rest shape the twist of DER has no
//!   counterpart at all.
//! * The element is singular where an edge has turned by 180° from its rest direction relative
//!   to its upstream edge (`c = -1`); the rest shape is at `c = 1`, and settles under gravity
//!   stay far from it.
//!
//! On a straight rest shape the model is a discrete elastica and matches the DER closely
//! (cantilever tips within 2e-4 L of the elastica at 100 segments); on curly rest shapes it
//! differs from DER by the torsion-spring approximation and the twist above.
//!
//! # Clamp
//!
//! Vertex 0 is clamped ([`RodModel::clamped_dofs`]); the root tangent by the
//! [`RootDirectionSpring`] above. The rest shape is placed on the clamp root as it is (the rest
//! first edge may leave the clamp tangent: a root bent at rest keeps that bend).
//!
//! # Mass
//!
//! Lumped: every vertex gets half the mass `ρ π r_e² l̄_e` of each adjacent edge, with
//! `r_e² = (r_a² + r_b²)/2` from the per-vertex radii.

use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::band::Band;
use crate::material::Material;
use crate::model::{ClampSi, ModelError, RodModel};

type V3 = Vector3<f64>;
type M3 = Matrix3<f64>;

/// Default reference curvature, 1/m (a 5 cm bend radius): torsion springs whose rest lever is
/// below that of a bend of this curvature (a straight run) are left out; see the module
/// documentation.
pub const DEFAULT_REFERENCE_CURVATURE: f64 = 20.0;

/// The mass-spring rod model (Selle et al. 2008, with directional bending). See the
/// [module documentation](self) for the energy, the stiffness mapping and its limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassSpring {
    material: Material,
    reference_curvature: f64,
}

/// What a spring models.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpringKind {
    /// Edge spring `(i, i+1)`: stretching.
    Edge,
    /// Torsion spring `(i-1, i+2)`.
    Torsion,
}

/// A spring between two strand vertices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring {
    /// What it models.
    pub kind: SpringKind,
    /// First vertex.
    pub a: usize,
    /// Second vertex.
    pub b: usize,
    /// Rest length, m.
    pub rest_length: f64,
    /// Stiffness, N/m.
    pub stiffness: f64,
}

/// The minimal-rotation direction spring at the interior hinge vertex `i` (between edges `i-1`
/// and `i`): `½ k |d_i - R(d̄_{i-1} → d_{i-1}) d̄_i|²`; see the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionSpring {
    /// The hinge vertex `i` (`1 ≤ i ≤ n - 2`).
    pub vertex: usize,
    /// Rest unit direction `d̄_{i-1}` of the incoming edge.
    pub rest_incoming: [f64; 3],
    /// Rest unit direction `d̄_i` of the outgoing edge.
    pub rest_outgoing: [f64; 3],
    /// The rest turn `d̄_i - d̄_{i-1}`, computed without cancellation (see the module docs).
    pub rest_turn: [f64; 3],
    /// Stiffness `k = EI / ℓ`, N·m (J per unit squared direction change).
    pub stiffness: f64,
}

/// The clamp's direction spring on the first edge: `½ k |d_0 - d̄_0|²` (the clamp tangent is a
/// fixed ghost edge, so the minimal rotation is the identity).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RootDirectionSpring {
    /// Rest unit direction `d̄_0` of the first edge.
    pub rest_direction: [f64; 3],
    /// Rest first edge vector `X_1 - X_0`, m.
    pub rest_edge: [f64; 3],
    /// Stiffness `k = 2 EI / l̄₀` (a hinge over half a segment), N·m.
    pub stiffness: f64,
}

impl RootDirectionSpring {
    /// Energy and derivatives in the edge vectors at `q` (the Hessian with `want_hessian`).
    fn derivatives(&self, q: &[f64], want_hessian: bool) -> DirectionDerivatives {
        direction_derivatives(
            None,
            vertex(q, 1) - vertex(q, 0),
            &v3(self.rest_direction),
            &v3(self.rest_edge),
            self.stiffness,
            want_hessian,
        )
    }

    /// Its energy at the DOF vector `q`, J.
    pub fn energy(&self, q: &[f64]) -> f64 {
        let e = vertex(q, 1) - vertex(q, 0);
        0.5 * self.stiffness
            * bend_profile(unit_difference(&e, &v3(self.rest_edge)).norm_squared()).0
    }
}

impl DirectionSpring {
    /// Energy and derivatives in the edge vectors `(e_in, e_out) = (x_i - x_{i-1},
    /// x_{i+1} - x_i)` at `q` (the Hessian with `want_hessian`).
    fn derivatives(&self, q: &[f64], want_hessian: bool) -> DirectionDerivatives {
        let i = self.vertex;
        let (xm, xi, xp) = (vertex(q, i - 1), vertex(q, i), vertex(q, i + 1));
        direction_derivatives(
            Some((xi - xm, v3(self.rest_incoming), v3(self.rest_turn))),
            xp - xi,
            &v3(self.rest_outgoing),
            &V3::zeros(),
            self.stiffness,
            want_hessian,
        )
    }

    /// Its energy at the DOF vector `q`, J.
    pub fn energy(&self, q: &[f64]) -> f64 {
        let i = self.vertex;
        let (xm, xi, xp) = (vertex(q, i - 1), vertex(q, i), vertex(q, i + 1));
        let (e_in, e_out) = (xi - xm, xp - xi);
        let b = e_in.normalize();
        let delta = hinge_deviation(
            &e_in,
            &e_out,
            &v3(self.rest_incoming),
            &b,
            &v3(self.rest_turn),
        );
        0.5 * self.stiffness * bend_profile(delta.norm_squared()).0
    }
}

/// Rest data of one strand for [`MassSpring`].
#[derive(Debug, Clone, PartialEq)]
pub struct MassSpringRest {
    vertices: usize,
    springs: Vec<Spring>,
    hinges: Vec<DirectionSpring>,
    root: RootDirectionSpring,
    masses: Vec<f64>,
    rest_dofs: Vec<f64>,
}

impl MassSpringRest {
    /// The springs between strand vertices (edge and torsion springs).
    pub fn springs(&self) -> &[Spring] {
        &self.springs
    }

    /// The direction springs of the interior hinges, root to tip.
    pub fn direction_springs(&self) -> &[DirectionSpring] {
        &self.hinges
    }

    /// The clamp's direction spring on the first edge.
    pub fn root_spring(&self) -> &RootDirectionSpring {
        &self.root
    }
}

impl MassSpring {
    /// The model for `material`, with the default reference curvature.
    pub fn new(material: Material) -> MassSpring {
        MassSpring {
            material,
            reference_curvature: DEFAULT_REFERENCE_CURVATURE,
        }
    }

    /// The same model with another reference curvature (1/m, finite and positive), below which
    /// a rest shape counts as straight for the torsion springs; see the module documentation.
    pub fn with_reference_curvature(self, reference_curvature: f64) -> MassSpring {
        MassSpring {
            reference_curvature,
            ..self
        }
    }

    /// The material.
    pub fn material(&self) -> &Material {
        &self.material
    }

    /// The reference curvature, 1/m.
    pub fn reference_curvature(&self) -> f64 {
        self.reference_curvature
    }

    /// The lever floor of a spring whose associated length is `len`: the lever of a bend of the
    /// reference curvature over that length (the turning angle is capped at π/2).
    fn lever_floor(&self, len: f64) -> f64 {
        len * (0.5 * (self.reference_curvature * len).min(std::f64::consts::FRAC_PI_2)).sin()
    }
}

/// The torsion springs' fade-in at the lever floor, as a function of `t = lever / floor`: 0 up to
/// `t = ½`, 1 from `t = 1`, the C¹ smoothstep `3u² - 2u³` (`u = 2t - 1`) in between.
#[inline]
fn floor_ramp(t: f64) -> f64 {
    let u = (2.0 * t - 1.0).clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

#[inline]
fn v3(a: [f64; 3]) -> V3 {
    V3::new(a[0], a[1], a[2])
}

#[inline]
fn vertex(q: &[f64], i: usize) -> V3 {
    V3::new(q[3 * i], q[3 * i + 1], q[3 * i + 2])
}

#[inline]
fn to_array(v: V3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Spring energy `½ k (l - l̄)²` of the vector `d = x_b - x_a`.
#[inline]
fn spring_energy(d: V3, rest_length: f64, k: f64) -> f64 {
    let s = d.norm() - rest_length;
    0.5 * k * s * s
}

/// The 3×3 block `K` of a spring's Hessian with respect to `x_b` (`∂²E/∂x_b²`).
/// `K = k [d̂ d̂ᵀ + (1 - l̄/l)(I - d̂ d̂ᵀ)]`; with `project`, the transverse factor (negative for a
/// compressed spring) is clamped at zero, which is the closest PSD matrix: the element Hessian
/// `[[K, -K], [-K, K]]` has the eigenvalues `2 eig(K)` and 0.
#[inline]
fn spring_block(d: V3, rest_length: f64, k: f64, project: bool) -> M3 {
    let l = d.norm();
    let n = d / l;
    let mut transverse = 1.0 - rest_length / l;
    if project && transverse < 0.0 {
        transverse = 0.0;
    }
    let nn = n * n.transpose();
    (nn + (M3::identity() - nn) * transverse) * k
}

/// The cross-product matrix `[a]×` (`[a]× x = a × x`).
#[inline]
fn skew(a: &V3) -> M3 {
    M3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// `Σ_m λ_m ∂²u_m/∂e²` for the unit vector `u = e/|e|` (`l = |e|`):
/// `-[λ uᵀ + u λᵀ + (λ·u)(I - 3 u uᵀ)] / l²`.
#[inline]
fn normalisation_curvature(u: &V3, l: f64, lambda: &V3) -> M3 {
    let lu = lambda.dot(u);
    let m = lambda * u.transpose()
        + u * lambda.transpose()
        + (M3::identity() - u * u.transpose() * 3.0) * lu;
    m * (-1.0 / (l * l))
}

/// The rest direction `v` carried by the minimal rotation from `a` to `b`,
/// `r = v + w × v + w × (w × v)/(1 + c)` (`w = a × b`, `c = a · b`), as a function of the
/// 3-vector `b`: its Jacobian `∂r/∂b` (and [`carry_curvature`] the Hessian of `λ · r`).
struct CarriedDirection {
    jacobian: M3,
}

fn carry(a: &V3, v: &V3, b: &V3) -> CarriedDirection {
    let w = a.cross(b);
    let s = 1.0 / (1.0 + a.dot(b));
    let wv = w.dot(v);
    // f = w × (w × v) = w (w·v) - v |w|².
    let f = w * wv - v * w.norm_squared();
    let am = skew(a);
    let jacobian = -skew(v) * am
        + (w * v.transpose() + M3::identity() * wv - v * w.transpose() * 2.0) * am * s
        - f * a.transpose() * (s * s);
    CarriedDirection { jacobian }
}

/// `∇²_b (λ · r(b))` for the carried direction of [`carry`].
fn carry_curvature(a: &V3, v: &V3, b: &V3, lambda: &V3) -> M3 {
    let s = 1.0 / (1.0 + a.dot(b));
    // λ · (w × v) is linear in b; λ · f = (p·b)(q·b) - (λ·v) bᵀ(|a|² I - a aᵀ) b with
    // p = λ × a, q = v × a (since λ·w = (λ × a)·b and w·v = (v × a)·b).
    let p = lambda.cross(a);
    let q = v.cross(a);
    let lv = lambda.dot(v);
    let ata = M3::identity() * a.norm_squared() - a * a.transpose();
    let g = p.dot(b) * q.dot(b) - lv * b.dot(&(ata * b));
    let grad_g = p * q.dot(b) + q * p.dot(b) - ata * b * (2.0 * lv);
    let hess_g = p * q.transpose() + q * p.transpose() - ata * (2.0 * lv);
    // s g with ∇s = -s² a, ∇²s = 2 s³ a aᵀ.
    a * a.transpose() * (2.0 * s * s * s * g)
        - (a * grad_g.transpose() + grad_g * a.transpose()) * (s * s)
        + hess_g * s
}

/// The bending measure `g(s) = s / (1 - s/4) = 4s / (4 - s)` of the squared deviation
/// `s = |δ|² = (2 sin(φ/2))²` (`φ` the deviation angle), and `g'`, `g''`: `g = (2 tan(φ/2))²`,
/// the DER's measure, `φ²` to leading order; convex in `φ` up to a full reversal (where it is
/// infinite), unlike `s` itself, which saturates and turns concave beyond 90°.
#[inline]
fn bend_profile(s: f64) -> (f64, f64, f64) {
    let d = 4.0 - s;
    (4.0 * s / d, 16.0 / (d * d), 32.0 / (d * d * d))
}

/// `p/|p| - q/|q|` without the cancellation of subtracting two unit vectors:
/// `(p - q)/|p| + q (|q| - |p|)/(|p| |q|)` with `|q| - |p| = (q - p)·(q + p)/(|q| + |p|)`. For
/// nearly equal directions the difference of the rounded unit vectors has an absolute error
/// of `ε`, hence an energy `½ k |δ|²` with a relative error `ε/|δ|`, which for near-straight
/// hair (turns of 1e-4 to 1e-3) is far above the rounding level the Newton line search
/// assumes; edge vectors of neighbouring vertices subtract nearly exactly, so this form is
/// accurate to a few `ε` relative to the difference itself.
fn unit_difference(p: &V3, q: &V3) -> V3 {
    let (lp, lq) = (p.norm(), q.norm());
    let pq = p - q;
    let shrink = -(pq.dot(&(q + p))) / (lq + lp);
    pq / lp + q * (shrink / (lp * lq))
}

/// The deviation `δ = d_i - R(a → b) d̄_i` of a hinge, in the cancellation-free form
/// `(d_i - b) - R(a → b)(d̄_i - a)` (`R(a → b) a = b`), `a = d̄_{i-1}`, `b = d_{i-1}`: both
/// turns are differences of nearly equal unit vectors computed by [`unit_difference`].
fn hinge_deviation(e_in: &V3, e_out: &V3, a: &V3, b: &V3, rest_turn: &V3) -> V3 {
    unit_difference(e_out, e_in) - minimal_rotation(a, b, rest_turn)
}

/// `R(a → b) x = x + w × x + w × (w × x)/(1 + c)`, `w = a × b`, `c = a · b`.
#[inline]
fn minimal_rotation(a: &V3, b: &V3, x: &V3) -> V3 {
    let w = a.cross(b);
    let wx = w.cross(x);
    x + wx + w.cross(&wx) / (1.0 + a.dot(b))
}

/// A direction spring's energy, gradient in the edge vectors `(e_in, e_out)` and, with
/// `want_hessian`, its Hessian (6×6, `e_in` first); without an incoming edge (the root) the
/// `e_in` parts are zero.
struct DirectionDerivatives {
    energy: f64,
    grad_in: V3,
    grad_out: V3,
    hess: SMatrix<f64, 6, 6>,
}

/// `incoming = (e_in, d̄_{i-1}, d̄_i - d̄_{i-1})`; for the root, `rest` is the rest edge vector
/// and `v` its direction.
fn direction_derivatives(
    incoming: Option<(V3, V3, V3)>,
    e_out: V3,
    v: &V3,
    rest: &V3,
    k: f64,
    want_hessian: bool,
) -> DirectionDerivatives {
    let l_out = e_out.norm();
    let u = e_out / l_out;
    let ju = (M3::identity() - u * u.transpose()) / l_out; // ∂u/∂e_out, symmetric
    let (delta, jr, b_data) = match incoming {
        Some((e_in, a, rest_turn)) => {
            let l_in = e_in.norm();
            let b = e_in / l_in;
            let jb = (M3::identity() - b * b.transpose()) / l_in; // ∂b/∂e_in, symmetric
            let c = carry(&a, v, &b);
            let delta = hinge_deviation(&e_in, &e_out, &a, &b, &rest_turn);
            (delta, c.jacobian * jb, Some((a, b, l_in, jb, c.jacobian)))
        }
        None => (unit_difference(&e_out, rest), M3::zeros(), None),
    };
    let (g, g1, g2) = bend_profile(delta.norm_squared());
    let energy = 0.5 * k * g;
    // With s = |δ|²: ∂E/∂e = ½ k g' ∂s/∂e = k g' Jᵀδ, and the Hessian is k g' (JᵀJ + Σ δ_m ∇²δ_m)
    // + 2 k g'' (Jᵀδ)(Jᵀδ)ᵀ.
    let s_out = ju * delta;
    let s_in = -(jr.transpose() * delta);
    let grad_out = s_out * (k * g1);
    let grad_in = s_in * (k * g1);
    let mut hess = SMatrix::<f64, 6, 6>::zeros();
    if want_hessian {
        let kg = k * g1;
        let rank_one = 2.0 * k * g2;
        let h_oo = (ju * ju + normalisation_curvature(&u, l_out, &delta)) * kg
            + s_out * s_out.transpose() * rank_one;
        hess.fixed_view_mut::<3, 3>(3, 3).copy_from(&h_oo);
        if let Some((a, b, l_in, jb, jr_b)) = b_data {
            let mu = jr_b.transpose() * delta;
            let second = jb * carry_curvature(&a, v, &b, &delta) * jb
                + normalisation_curvature(&b, l_in, &mu);
            let h_ii = (jr.transpose() * jr - second) * kg + s_in * s_in.transpose() * rank_one;
            let h_io = -(jr.transpose() * ju) * kg + s_in * s_out.transpose() * rank_one;
            hess.fixed_view_mut::<3, 3>(0, 0).copy_from(&h_ii);
            hess.fixed_view_mut::<3, 3>(0, 3).copy_from(&h_io);
            hess.fixed_view_mut::<3, 3>(3, 0)
                .copy_from(&h_io.transpose());
        }
    }
    DirectionDerivatives {
        energy,
        grad_in,
        grad_out,
        hess,
    }
}

/// The closest positive semi-definite matrix: eigenvalues clamped at zero.
macro_rules! project_psd_fn {
    ($name:ident, $n:literal) => {
        fn $name(m: SMatrix<f64, $n, $n>) -> SMatrix<f64, $n, $n> {
            let eig = m.symmetric_eigen();
            if eig.eigenvalues.iter().all(|&l| l >= 0.0) {
                return m;
            }
            let clamped = eig.eigenvalues.map(|l| l.max(0.0));
            eig.eigenvectors
                * SMatrix::<f64, $n, $n>::from_diagonal(&clamped)
                * eig.eigenvectors.transpose()
        }
    };
}
project_psd_fn!(project_psd3, 3);
project_psd_fn!(project_psd9, 9);

/// Add the 3×3 block `m` at DOF offsets `(r0, c0)` into the upper triangle of `hess`
/// (`r0 ≤ c0`; a diagonal block adds its upper triangle only).
#[inline]
fn add_block(hess: &mut Band, r0: usize, c0: usize, m: &M3) {
    for r in 0..3 {
        let c_start = if r0 == c0 { r } else { 0 };
        for c in c_start..3 {
            hess.add(r0 + r, c0 + c, m[(r, c)]);
        }
    }
}

impl RodModel for MassSpring {
    type Rest = MassSpringRest;
    type Frames = ();

    fn name(&self) -> &'static str {
        "mass-spring"
    }

    fn prepare(
        &self,
        rest: &[[f64; 3]],
        clamp: &ClampSi,
        radii: Option<&[f64]>,
    ) -> Result<MassSpringRest, ModelError> {
        let n = rest.len();
        let err = |vertex: usize, message: String| ModelError { vertex, message };
        if n < 2 {
            return Err(err(
                0,
                format!("a strand needs at least 2 vertices, got {n}"),
            ));
        }
        if !(self.reference_curvature.is_finite() && self.reference_curvature > 0.0) {
            return Err(err(
                0,
                format!(
                    "reference curvature must be finite and positive, got {}",
                    self.reference_curvature
                ),
            ));
        }
        self.material
            .validate()
            .map_err(|e| err(0, e.to_string()))?;
        for (i, p) in rest.iter().enumerate() {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(err(i, "non-finite rest position".into()));
            }
        }
        if !clamp
            .root
            .iter()
            .chain(&clamp.tangent)
            .all(|v| v.is_finite())
        {
            return Err(err(0, "non-finite clamp".into()));
        }
        let tangent_norm = v3(clamp.tangent).norm();
        if tangent_norm.is_nan() || tangent_norm <= 0.0 {
            return Err(err(0, "zero clamp tangent".into()));
        }
        let radius: Vec<f64> = match radii {
            Some(r) => {
                if r.len() != n {
                    return Err(err(0, format!("{} radii given for {n} vertices", r.len())));
                }
                for (i, &v) in r.iter().enumerate() {
                    if !(v.is_finite() && v > 0.0) {
                        return Err(err(
                            i,
                            format!("radius must be finite and positive, got {v}"),
                        ));
                    }
                }
                r.to_vec()
            }
            None => vec![self.material.radius; n],
        };
        let x: Vec<V3> = rest.iter().map(|p| v3(*p)).collect();

        // Edge lengths; a zero-length segment has no direction.
        let total: f64 = x.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let mut lengths = Vec::with_capacity(n - 1);
        let mut directions = Vec::with_capacity(n - 1);
        for i in 0..n - 1 {
            let e = x[i + 1] - x[i];
            let l = e.norm();
            if l.is_nan() || l <= 1e-12 * total {
                return Err(err(i + 1, format!("zero-length segment ({i}, {})", i + 1)));
            }
            lengths.push(l);
            directions.push(e / l);
        }

        let m = &self.material;
        let sec = |r: f64| m.section(r);
        // Edge cross-section: area-averaged radius squared (and the 4th power for J).
        let edge_r2 = |e: usize| 0.5 * (radius[e] * radius[e] + radius[e + 1] * radius[e + 1]);
        let edge_r4 = |e: usize| 0.5 * (radius[e].powi(4) + radius[e + 1].powi(4));
        let area_of = |r2: f64| std::f64::consts::PI * r2;
        let twist_of = |r4: f64| m.shear_modulus * std::f64::consts::PI * r4 / 2.0;

        let mut springs = Vec::new();
        let mut masses = vec![0.0; n];
        for (e, &l) in lengths.iter().enumerate() {
            let area = area_of(edge_r2(e));
            springs.push(Spring {
                kind: SpringKind::Edge,
                a: e,
                b: e + 1,
                rest_length: l,
                stiffness: m.youngs_modulus * area / l,
            });
            let mass = m.density * area * l;
            masses[e] += 0.5 * mass;
            masses[e + 1] += 0.5 * mass;
        }

        // A strand folding back onto itself (vertex i+1 on vertex i-1) is degenerate rest data
        // (DER rejects it too), though a direction spring itself would be well defined there.
        let fold_tol = 1e-9;
        let mut hinges = Vec::with_capacity(n.saturating_sub(2));
        for i in 1..n.saturating_sub(1) {
            let chord = (x[i + 1] - x[i - 1]).norm();
            let voronoi = 0.5 * (lengths[i - 1] + lengths[i]);
            if chord.is_nan() || chord <= fold_tol * voronoi {
                return Err(err(
                    i,
                    "the strand folds back onto itself at this vertex".into(),
                ));
            }
            hinges.push(DirectionSpring {
                vertex: i,
                rest_incoming: to_array(directions[i - 1]),
                rest_outgoing: to_array(directions[i]),
                rest_turn: to_array(unit_difference(&(x[i + 1] - x[i]), &(x[i] - x[i - 1]))),
                stiffness: sec(radius[i]).bend / voronoi,
            });
        }
        for i in 1..n.saturating_sub(2) {
            let d = x[i + 2] - x[i - 1];
            let l = d.norm();
            let mid = lengths[i];
            if l.is_nan() || l <= fold_tol * mid {
                return Err(err(i + 2, "the strand folds back onto itself here".into()));
            }
            let dh = d / l;
            let lever_a = (x[i + 2] - x[i]).cross(&dh).norm();
            let lever_b = (x[i + 2] - x[i + 1]).cross(&dh).norm();
            let lever = lever_a.max(lever_b);
            // The dihedral lever: what the spring has to do with torsion at all.
            let middle = (x[i + 1] - x[i]) / mid;
            let dihedral = middle.dot(&(x[i + 2] - x[i + 1]).cross(&dh)).abs();
            // Without a dihedral lever (a straight run, or a planar bend) the spring would only
            // add a stiff quartic term, or spurious bending; it is faded in over
            // [floor/2, floor] so that the rest data stay continuous in the rest positions (see
            // the module documentation).
            let fade = floor_ramp(dihedral / self.lever_floor(mid));
            if fade > 0.0 {
                springs.push(Spring {
                    kind: SpringKind::Torsion,
                    a: i - 1,
                    b: i + 2,
                    rest_length: l,
                    stiffness: fade * twist_of(edge_r4(i)) / (mid * lever * lever),
                });
            }
        }

        // The clamp: the clamp tangent is a fixed ghost edge, and the root hinge counts over
        // half a segment.
        let root = RootDirectionSpring {
            rest_direction: to_array(directions[0]),
            rest_edge: to_array(x[1] - x[0]),
            stiffness: 2.0 * sec(radius[0]).bend / lengths[0],
        };

        // The rest configuration placed on the clamp root (the energy is translation invariant).
        let shift = v3(clamp.root) - x[0];
        let rest_dofs = x.iter().flat_map(|p| to_array(p + shift)).collect();
        Ok(MassSpringRest {
            vertices: n,
            springs,
            hinges,
            root,
            masses,
            rest_dofs,
        })
    }

    fn vertex_count(&self, rest: &MassSpringRest) -> usize {
        rest.vertices
    }

    fn dof_count(&self, rest: &MassSpringRest) -> usize {
        3 * rest.vertices
    }

    fn vertex_dof(&self, i: usize) -> usize {
        3 * i
    }

    fn bandwidth(&self) -> usize {
        // Torsion springs couple vertices i and i+3: DOFs 3i..3i+2 with 3i+9..3i+11.
        11
    }

    fn clamped_dofs(&self, _rest: &MassSpringRest) -> Vec<usize> {
        vec![0, 1, 2]
    }

    fn rest_dofs(&self, rest: &MassSpringRest) -> Vec<f64> {
        rest.rest_dofs.clone()
    }

    fn vertex_masses(&self, rest: &MassSpringRest) -> Vec<f64> {
        rest.masses.clone()
    }

    fn initial_frames(&self, _rest: &MassSpringRest, _q: &[f64]) {}

    fn transport_frames(
        &self,
        _rest: &MassSpringRest,
        _frames: &(),
        _q_old: &[f64],
        _q_new: &[f64],
    ) {
    }

    fn energy(&self, rest: &MassSpringRest, _frames: &(), q: &[f64]) -> f64 {
        let mut e = 0.0;
        for s in &rest.springs {
            e += spring_energy(vertex(q, s.b) - vertex(q, s.a), s.rest_length, s.stiffness);
        }
        for h in &rest.hinges {
            e += h.energy(q);
        }
        e + rest.root.energy(q)
    }

    fn gradient(&self, rest: &MassSpringRest, _frames: &(), q: &[f64], grad: &mut [f64]) -> f64 {
        let mut e = 0.0;
        let mut add = |v: usize, f: V3| {
            for c in 0..3 {
                grad[3 * v + c] += f[c];
            }
        };
        for s in &rest.springs {
            let d = vertex(q, s.b) - vertex(q, s.a);
            let l = d.norm();
            let stretch = l - s.rest_length;
            e += 0.5 * s.stiffness * stretch * stretch;
            let f = d * (s.stiffness * stretch / l);
            add(s.b, f);
            add(s.a, -f);
        }
        for h in &rest.hinges {
            let i = h.vertex;
            let d = h.derivatives(q, false);
            e += d.energy;
            // e_in = x_i - x_{i-1}, e_out = x_{i+1} - x_i.
            add(i - 1, -d.grad_in);
            add(i, d.grad_in - d.grad_out);
            add(i + 1, d.grad_out);
        }
        let d = rest.root.derivatives(q, false);
        e += d.energy;
        add(0, -d.grad_out);
        add(1, d.grad_out);
        e
    }

    fn hessian(
        &self,
        rest: &MassSpringRest,
        _frames: &(),
        q: &[f64],
        project: bool,
        hess: &mut Band,
    ) {
        for s in &rest.springs {
            let d = vertex(q, s.b) - vertex(q, s.a);
            let k = spring_block(d, s.rest_length, s.stiffness, project);
            let (a, b) = (3 * s.a, 3 * s.b);
            // [[K, -K], [-K, K]], upper triangle only (a < b).
            add_block(hess, a, a, &k);
            add_block(hess, b, b, &k);
            add_block(hess, a, b, &-k);
        }
        for h in &rest.hinges {
            let i = h.vertex;
            let d = h.derivatives(q, true);
            // Vertex blocks from the edge blocks: x_{i-1} = -e_in, x_i = e_in - e_out,
            // x_{i+1} = e_out, i.e. H9 = T H6 Tᵀ.
            let h_ii = d.hess.fixed_view::<3, 3>(0, 0).into_owned();
            let h_io = d.hess.fixed_view::<3, 3>(0, 3).into_owned();
            let h_oo = d.hess.fixed_view::<3, 3>(3, 3).into_owned();
            let h_oi = h_io.transpose();
            let mut m = SMatrix::<f64, 9, 9>::zeros();
            let blocks: [[M3; 3]; 3] = [
                [h_ii, -h_ii + h_io, -h_io],
                [-h_ii + h_oi, h_ii - h_io - h_oi + h_oo, h_io - h_oo],
                [-h_oi, h_oi - h_oo, h_oo],
            ];
            for (bi, row) in blocks.iter().enumerate() {
                for (bj, blk) in row.iter().enumerate() {
                    m.fixed_view_mut::<3, 3>(3 * bi, 3 * bj).copy_from(blk);
                }
            }
            if project {
                m = project_psd9(m);
            }
            let base = 3 * (i - 1);
            for r in 0..9 {
                for c in r..9 {
                    hess.add(base + r, base + c, m[(r, c)]);
                }
            }
        }
        let d = rest.root.derivatives(q, true);
        // [[H, -H], [-H, H]] on (x_0, x_1): its eigenvalues are 2 eig(H) and 0, so projecting H
        // is the closest PSD element Hessian.
        let mut h = d.hess.fixed_view::<3, 3>(3, 3).into_owned();
        if project {
            h = project_psd3(h);
        }
        add_block(hess, 0, 0, &h);
        add_block(hess, 3, 3, &h);
        add_block(hess, 0, 3, &-h);
    }
}
