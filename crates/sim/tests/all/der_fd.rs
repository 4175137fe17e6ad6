//! Finite-difference checks of the DER gradient (against the energy) and Hessian (against the
//! gradient, and its quadratic form against the energy) at random configurations away from rest,
//! with curved and twisted rest shapes and frames transported from nearby configurations.
//!
//! Every finite difference transports the frames from the evaluation point to the displaced
//! point, exactly as the Newton line search does.

use crate::der_util::*;
use preload_sim::der::DerFrames;
use preload_sim::{ClampSi, RodModel};

/// Central-difference step: positions by `H_REL` of the segment scale, twists by `H_REL` rad.
const H_REL: f64 = 1e-5;

fn shapes() -> Vec<(&'static str, Vec<[f64; 3]>, ClampSi)> {
    let curly = curly(9);
    let c_curly = clamp_of(&curly);
    let right = helix(9, 0.2, 0.11, 0.05, 1.0);
    let c_right = clamp_of(&right);
    let left = helix(9, 0.2, 0.11, 0.05, -1.0);
    let c_left = clamp_of(&left);
    // A clamp not along the first rest segment: nonzero rest curvature at the root hinge.
    let tilted = curly.clone();
    let c_tilted = ClampSi {
        root: tilted[0],
        tangent: {
            let t = [0.9, 0.3, -0.3];
            scale(t, 1.0 / norm(t))
        },
    };
    vec![
        ("curly", curly, c_curly),
        ("right helix", right, c_right),
        ("left helix", left, c_left),
        ("tilted clamp", tilted, c_tilted),
    ]
}

/// Segment length scale of the test shapes.
const SEG: f64 = 0.1;

/// The test shapes as strands of the balanced material.
fn shape_strands() -> Vec<(&'static str, Strand)> {
    shapes()
        .into_iter()
        .map(|(name, points, clamp)| (name, strand(balanced_material(), &points, &clamp)))
        .collect()
}

fn step(s: &Strand, k: usize, seg: f64) -> f64 {
    if s.is_twist(k) { H_REL } else { H_REL * seg }
}

fn displaced(q: &[f64], k: usize, h: f64) -> Vec<f64> {
    let mut p = q.to_vec();
    p[k] += h;
    p
}

/// Central differences of the energy at `q` (frames transported to every displaced point).
fn fd_gradient(s: &Strand, frames: &DerFrames, q: &[f64], seg: f64) -> Vec<f64> {
    (0..q.len())
        .map(|k| {
            let h = step(s, k, seg);
            let qp = displaced(q, k, h);
            let qm = displaced(q, k, -h);
            let ep = s.energy(&s.transport(frames, q, &qp), &qp);
            let em = s.energy(&s.transport(frames, q, &qm), &qm);
            (ep - em) / (2.0 * h)
        })
        .collect()
}

#[test]
fn gradient_matches_central_differences_of_the_energy() {
    let mut rng = Rng::new(7);
    let mut worst: f64 = 0.0;
    for (name, s) in shape_strands() {
        for trial in 0..3 {
            let (q, frames) = s.deformed(&mut rng, 0.4, SEG);
            let g = s.gradient(&frames, &q);
            let fd = fd_gradient(&s, &frames, &q, SEG);
            let pos = relative_error(&g, &fd, |k| !s.is_twist(k));
            let twist = relative_error(&g, &fd, |k| s.is_twist(k));
            println!(
                "{name} #{trial}: gradient rel. error positions {pos:.2e}, twists {twist:.2e}"
            );
            assert!(
                pos < 1e-8 && twist < 1e-8,
                "{name} #{trial}: {pos:e} {twist:e}"
            );
            worst = worst.max(pos).max(twist);
        }
    }
    println!("worst gradient relative error {worst:.2e}");
}

#[test]
fn hessian_matches_central_differences_of_the_gradient() {
    let mut rng = Rng::new(11);
    for (name, s) in shape_strands() {
        for trial in 0..2 {
            let (q, frames) = s.deformed(&mut rng, 0.4, SEG);
            let h = s.hessian(&frames, &q, false);
            let n = q.len();
            // Column k of the Jacobian of the gradient field along transported frames.
            let mut jac = vec![vec![0.0; n]; n];
            for k in 0..n {
                let hk = step(&s, k, SEG);
                let qp = displaced(&q, k, hk);
                let qm = displaced(&q, k, -hk);
                let gp = s.gradient(&s.transport(&frames, &q, &qp), &qp);
                let gm = s.gradient(&s.transport(&frames, &q, &qm), &qm);
                for (row, (p, m)) in jac.iter_mut().zip(gp.iter().zip(&gm)) {
                    row[k] = (p - m) / (2.0 * hk);
                }
            }
            // The Hessian of the transported energy is the symmetric part of that Jacobian (the
            // antisymmetric part is the frame holonomy times ∂E/∂θ).
            let mut worst = [0.0f64; 3];
            let mut scale = [0.0f64; 3];
            for i in 0..n {
                for j in 0..n {
                    let sym = 0.5 * (jac[i][j] + jac[j][i]);
                    let block = usize::from(s.is_twist(i)) + usize::from(s.is_twist(j));
                    worst[block] = worst[block].max((h[i][j] - sym).abs());
                    scale[block] = scale[block].max(sym.abs());
                }
            }
            let rel: Vec<f64> = (0..3).map(|b| worst[b] / scale[b]).collect();
            // The configuration exercises the frames: the Jacobian is visibly non-symmetric.
            let asym = (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| (jac[i][j] - jac[j][i]).abs())
                .fold(0.0f64, f64::max);
            assert!(
                asym > 1e-4 * scale[0],
                "{name} #{trial}: asymmetry {asym:e}"
            );
            println!(
                "{name} #{trial}: Hessian rel. error pos-pos {:.2e}, pos-twist {:.2e}, \
                 twist-twist {:.2e}",
                rel[0], rel[1], rel[2]
            );
            for (b, r) in rel.iter().enumerate() {
                assert!(*r < 1e-7, "{name} #{trial}: block {b} relative error {r:e}");
            }
            // The entries outside the stencil band are structurally zero.
            for (i, row) in jac.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    if i.abs_diff(j) > s.model.bandwidth() {
                        assert!(v.abs() < 1e-9 * scale[0], "({i}, {j}) = {v}");
                    }
                }
            }
        }
    }
}

#[test]
fn hessian_quadratic_form_matches_second_differences_of_the_energy() {
    // Independent of the gradient: vᵀ H v = d²/dα² E(q + α v, frames transported from q).
    let mut rng = Rng::new(5);
    for (name, s) in shape_strands() {
        let (q, frames) = s.deformed(&mut rng, 0.4, SEG);
        let h = s.hessian(&frames, &q, false);
        let n = q.len();
        for trial in 0..6 {
            let mut v = vec![0.0; n];
            for (k, x) in v.iter_mut().enumerate().skip(3) {
                *x = rng.symmetric() * if s.is_twist(k) { 1.0 } else { SEG };
            }
            let quad: f64 = (0..n)
                .map(|i| (0..n).map(|j| v[i] * h[i][j] * v[j]).sum::<f64>())
                .sum();
            // Richardson-extrapolated second difference (fourth order in α).
            let second = |alpha: f64| {
                let at = |a: f64| {
                    let p: Vec<f64> = q.iter().zip(&v).map(|(x, d)| x + a * d).collect();
                    s.energy(&s.transport(&frames, &q, &p), &p)
                };
                (at(alpha) - 2.0 * at(0.0) + at(-alpha)) / (alpha * alpha)
            };
            let alpha = 2e-3;
            let fd = (4.0 * second(alpha / 2.0) - second(alpha)) / 3.0;
            let curvature_scale: f64 = (0..n).map(|i| h[i][i] * v[i] * v[i]).sum();
            let rel = (quad - fd).abs() / curvature_scale;
            println!("{name} #{trial}: vᵀHv = {quad:.6e}, FD {fd:.6e}, rel. error {rel:.1e}");
            assert!(rel < 1e-6, "{name} #{trial}: {quad} vs {fd}");
        }
    }
}

#[test]
fn real_hair_material_gradient_matches_central_differences() {
    // SI hair (r = 50 µm, 1 mm segments, stretch ~1e3 times stiffer than bending): the scales
    // the settle really sees, checked for roundoff trouble.
    let points = helix(12, 0.003, 0.06, 0.0004, 1.0);
    let clamp = clamp_of(&points);
    let s = strand(preload_sim::Material::default(), &points, &clamp);
    let seg = 1e-3;
    let mut rng = Rng::new(3);
    let (q, frames) = s.deformed(&mut rng, 0.05, seg);
    let g = s.gradient(&frames, &q);
    let fd = fd_gradient(&s, &frames, &q, seg);
    let pos = relative_error(&g, &fd, |k| !s.is_twist(k));
    let twist = relative_error(&g, &fd, |k| s.is_twist(k));
    println!("hair: gradient rel. error positions {pos:.2e}, twists {twist:.2e}");
    assert!(pos < 1e-7 && twist < 1e-7, "{pos:e} {twist:e}");
}
