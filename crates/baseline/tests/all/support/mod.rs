//! Shared helpers of the baseline tests: fixtures, materials, loads, a small random generator.

#![allow(dead_code)]

use preload_groom::{GenerateParams, Groom, Style, generate};
use preload_math::vec3::{div, norm, sub};
use preload_sim::{ClampSi, Material};

/// The deterministic generator of the test vectors.
pub use preload_math::rng::SplitMix64 as Rng;

/// Stretch, bend and twist of comparable size for segments of ~0.1 m (as in the sim tests), so
/// that no term hides the others in a relative error.
pub fn balanced_material() -> Material {
    Material {
        density: 1000.0,
        radius: 0.05,
        youngs_modulus: 1000.0,
        shear_modulus: 400.0,
    }
}

/// A generic curved, twisted polyline (varying curvature and torsion, uneven segments), m.
pub fn curly(n: usize, seg: f64) -> Vec<[f64; 3]> {
    let mut p = vec![[0.0, 0.0, 0.0]];
    let mut t = [1.0f64, 0.0, 0.0];
    for i in 1..n {
        let a = 0.35 + 0.1 * (i as f64).sin();
        let b = 0.25 * (0.7 * i as f64).cos();
        let (sa, ca) = a.sin_cos();
        let (sb, cb) = b.sin_cos();
        let t1 = [ca * t[0] - sa * t[1], sa * t[0] + ca * t[1], t[2]];
        t = [t1[0], cb * t1[1] - sb * t1[2], sb * t1[1] + cb * t1[2]];
        let s = seg * (1.0 + 0.2 * (1.3 * i as f64).sin());
        let last = p[i - 1];
        p.push([last[0] + s * t[0], last[1] + s * t[1], last[2] + s * t[2]]);
    }
    p
}

/// The clamp of a polyline: first point, first segment direction.
pub fn clamp_of(points: &[[f64; 3]]) -> ClampSi {
    let d = sub(points[1], points[0]);
    ClampSi {
        root: points[0],
        tangent: div(d, norm(d)),
    }
}

/// The straight horizontal cantilever (along +X) of `points` points and `length` m, no widths.
pub fn cantilever(points: usize, length: f64) -> Groom {
    preload_tests::single_strand(Style::Cantilever, points, length)
}

/// A small wavy groom (planar waves in planes that do not contain gravity), no widths.
pub fn wavy(strands: usize, points: usize, length: f64, seed: u64) -> Groom {
    scalp_groom(Style::Wavy, strands, points, length, seed)
}

/// A small curly groom (helices), no widths.
pub fn curly_groom(strands: usize, points: usize, length: f64, seed: u64) -> Groom {
    scalp_groom(Style::Curly, strands, points, length, seed)
}

/// A generated groom of `style` on the scalp, no widths (the material radius applies).
fn scalp_groom(style: Style, strands: usize, points: usize, length: f64, seed: u64) -> Groom {
    let mut g = generate(&GenerateParams {
        strands,
        points,
        length,
        seed,
        ..GenerateParams::for_style(style)
    })
    .expect("valid generator parameters");
    g.widths = None;
    g
}

/// Largest |a - b| over max |b|.
pub fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}
