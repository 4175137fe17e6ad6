//! Shared helpers of the DER tests: rest shapes, a small deterministic random generator, a test
//! material whose stretch, bend and twist stiffnesses are of similar size (so that no term hides
//! the others in relative error measures), and dense views of the model's outputs.

#![allow(dead_code)]

use preload_sim::der::{DerFrames, DerRest};
use preload_sim::{Band, ClampSi, Der, Material, RodModel};

/// The deterministic generator of the test vectors.
pub use preload_math::rng::SplitMix64 as Rng;

/// Stretch, bend and twist of comparable magnitude for segments of ~0.1 m: radius 0.05 m gives
/// EA ≈ 7.9 N, EI ≈ 4.9e-3 N·m² (EI/l² ≈ 0.5 N), GJ ≈ 3.9e-3 N·m².
pub fn balanced_material() -> Material {
    Material {
        density: 1000.0,
        radius: 0.05,
        youngs_modulus: 1000.0,
        shear_modulus: 400.0,
    }
}

/// A straight rest strand of `n` vertices with segment `seg` from `root` along `dir`.
pub fn straight(n: usize, seg: f64, root: [f64; 3], dir: [f64; 3]) -> Vec<[f64; 3]> {
    let norm = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
    (0..n)
        .map(|i| {
            let s = seg * i as f64 / norm;
            [
                root[0] + s * dir[0],
                root[1] + s * dir[1],
                root[2] + s * dir[2],
            ]
        })
        .collect()
}

/// A helix about the z axis, root at `(radius, 0, 0)`, `handedness` +1 (right) or -1 (left),
/// `turns_per_vertex` of a turn between vertices, rising `pitch_per_vertex` per vertex.
pub fn helix(
    n: usize,
    radius: f64,
    turns_per_vertex: f64,
    pitch_per_vertex: f64,
    handedness: f64,
) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * turns_per_vertex * i as f64;
            [
                radius * a.cos(),
                handedness * radius * a.sin(),
                pitch_per_vertex * i as f64,
            ]
        })
        .collect()
}

/// A generic curved rest strand (varying curvature and torsion, uneven segment lengths).
pub fn curly(n: usize) -> Vec<[f64; 3]> {
    let mut p = vec![[0.0, 0.0, 0.0]];
    let mut t = [1.0f64, 0.0, 0.0];
    for i in 1..n {
        let a = 0.35 + 0.1 * (i as f64).sin();
        let b = 0.25 * (0.7 * i as f64).cos();
        // Turn the tangent by small rotations about z then x.
        let (sa, ca) = a.sin_cos();
        let (sb, cb) = b.sin_cos();
        let t1 = [ca * t[0] - sa * t[1], sa * t[0] + ca * t[1], t[2]];
        t = [t1[0], cb * t1[1] - sb * t1[2], sb * t1[1] + cb * t1[2]];
        let seg = 0.1 * (1.0 + 0.2 * (1.3 * i as f64).sin());
        let last = p[i - 1];
        p.push([
            last[0] + seg * t[0],
            last[1] + seg * t[1],
            last[2] + seg * t[2],
        ]);
    }
    p
}

/// The clamp of a polyline: first point, first segment direction.
pub fn clamp_of(points: &[[f64; 3]]) -> ClampSi {
    let d = sub(points[1], points[0]);
    ClampSi {
        root: points[0],
        tangent: scale(d, 1.0 / norm(d)),
    }
}

pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The rotation matrix about the unit `axis` by `angle`.
pub fn rotation(axis: [f64; 3], angle: f64) -> [[f64; 3]; 3] {
    let a = scale(axis, 1.0 / norm(axis));
    let (s, c) = angle.sin_cos();
    let k = 1.0 - c;
    [
        [
            c + a[0] * a[0] * k,
            a[0] * a[1] * k - a[2] * s,
            a[0] * a[2] * k + a[1] * s,
        ],
        [
            a[1] * a[0] * k + a[2] * s,
            c + a[1] * a[1] * k,
            a[1] * a[2] * k - a[0] * s,
        ],
        [
            a[2] * a[0] * k - a[1] * s,
            a[2] * a[1] * k + a[0] * s,
            c + a[2] * a[2] * k,
        ],
    ]
}

pub fn apply(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [dot(r[0], v), dot(r[1], v), dot(r[2], v)]
}

/// A prepared strand and its model.
pub struct Strand {
    pub model: Der,
    pub rest: DerRest,
}

pub fn strand(material: Material, points: &[[f64; 3]], clamp: &ClampSi) -> Strand {
    let model = Der::new(material);
    let rest = model
        .prepare(points, clamp, None)
        .expect("valid rest shape");
    Strand { model, rest }
}

impl Strand {
    pub fn n(&self) -> usize {
        self.model.vertex_count(&self.rest)
    }

    pub fn dofs(&self) -> usize {
        self.model.dof_count(&self.rest)
    }

    pub fn energy(&self, frames: &DerFrames, q: &[f64]) -> f64 {
        self.model.energy(&self.rest, frames, q)
    }

    pub fn gradient(&self, frames: &DerFrames, q: &[f64]) -> Vec<f64> {
        let mut g = vec![0.0; self.dofs()];
        let e = self.model.gradient(&self.rest, frames, q, &mut g);
        assert!(
            (e - self.energy(frames, q)).abs() <= 1e-13 * e.abs().max(1e-300),
            "gradient() returns the energy"
        );
        g
    }

    /// The dense Hessian (row-major).
    pub fn hessian(&self, frames: &DerFrames, q: &[f64], project: bool) -> Vec<Vec<f64>> {
        let n = self.dofs();
        let mut band = Band::zeros(n, self.model.bandwidth());
        self.model
            .hessian(&self.rest, frames, q, project, &mut band);
        (0..n)
            .map(|i| (0..n).map(|j| band.get(i, j)).collect())
            .collect()
    }

    pub fn transport(&self, frames: &DerFrames, from: &[f64], to: &[f64]) -> DerFrames {
        self.model.transport_frames(&self.rest, frames, from, to)
    }

    /// Whether DOF `k` is a twist angle.
    pub fn is_twist(&self, k: usize) -> bool {
        k % 4 == 3
    }

    /// A configuration away from rest, with frames that went through two transported steps
    /// from the rest's Bishop frames (so that they are not the Bishop frames of the result):
    /// positions move by up to `amplitude` times the segment scale `seg`, twists by up to
    /// `amplitude` radians, the root stays.
    pub fn deformed(&self, rng: &mut Rng, amplitude: f64, seg: f64) -> (Vec<f64>, DerFrames) {
        let q0 = self.model.rest_dofs(&self.rest);
        let mut frames = self.model.initial_frames(&self.rest, &q0);
        let mut q = q0.clone();
        for _ in 0..2 {
            let mut next = q.clone();
            for (k, v) in next.iter_mut().enumerate().skip(3) {
                let step = if self.is_twist(k) { 1.0 } else { seg };
                *v += 0.5 * amplitude * step * rng.symmetric();
            }
            frames = self.transport(&frames, &q, &next);
            q = next;
        }
        (q, frames)
    }
}

/// `max_k |a_k - b_k| / max_k |b_k|` over the indices selected by `keep`.
pub fn relative_error(a: &[f64], b: &[f64], keep: impl Fn(usize) -> bool) -> f64 {
    let mut num: f64 = 0.0;
    let mut den: f64 = 0.0;
    for k in 0..a.len() {
        if keep(k) {
            num = num.max((a[k] - b[k]).abs());
            den = den.max(b[k].abs());
        }
    }
    num / den
}

/// Eigenvalues of a dense symmetric matrix.
pub fn eigenvalues(m: &[Vec<f64>]) -> Vec<f64> {
    let n = m.len();
    let dm = nalgebra::DMatrix::from_fn(n, n, |i, j| m[i][j]);
    dm.symmetric_eigenvalues().iter().copied().collect()
}
