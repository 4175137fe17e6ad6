//! DER invariance under rigid motions (configuration, rest shape and clamp moved together) and
//! positive semi-definiteness of the projected Hessian.

use crate::der_util::*;
use preload_sim::{ClampSi, RodModel};

fn moved(r: &[[f64; 3]; 3], c: [f64; 3], p: [f64; 3]) -> [f64; 3] {
    add(apply(r, p), c)
}

#[test]
fn energy_and_forces_are_invariant_under_rigid_motion() {
    let m = balanced_material();
    let seg = 0.1;
    let shapes = [curly(10), helix(10, 0.2, 0.1, 0.05, -1.0)];
    let motions = [
        (rotation([0.3, -0.5, 0.8], 1.1), [0.4, -2.0, 0.7]),
        (
            rotation([1.0, 0.0, 0.0], std::f64::consts::PI),
            [0.0, 0.0, 0.0],
        ),
        (rotation([-0.2, 0.9, 0.1], -2.4), [10.0, 3.0, -5.0]),
    ];
    let mut rng = Rng::new(19);
    for points in &shapes {
        // A clamp off the first segment, so the root hinge has rest curvature too.
        let tangent = {
            let d = sub(points[1], points[0]);
            let t = add(scale(d, 1.0 / norm(d)), [0.0, 0.2, -0.1]);
            scale(t, 1.0 / norm(t))
        };
        let clamp = ClampSi {
            root: points[0],
            tangent,
        };
        let s = strand(m, points, &clamp);
        let (q, frames) = s.deformed(&mut rng, 0.5, seg);
        let q_rest = s.model.rest_dofs(&s.rest);
        let bishop = s.model.initial_frames(&s.rest, &q);
        let e = s.energy(&frames, &q);
        let e_bishop = s.energy(&bishop, &q);
        assert!(e > 1e-3 && e_bishop > 1e-3);
        for (r, c) in &motions {
            let moved_points: Vec<[f64; 3]> = points.iter().map(|&p| moved(r, *c, p)).collect();
            let moved_clamp = ClampSi {
                root: moved(r, *c, clamp.root),
                tangent: apply(r, clamp.tangent),
            };
            let sm = strand(m, &moved_points, &moved_clamp);
            let move_dofs = |q: &[f64]| {
                let mut out = q.to_vec();
                for i in 0..s.n() {
                    let p = moved(r, *c, [q[4 * i], q[4 * i + 1], q[4 * i + 2]]);
                    out[4 * i..4 * i + 3].copy_from_slice(&p);
                }
                out
            };
            let qm = move_dofs(&q);
            // The same history of frames: Bishop at rest, then the same two transported steps.
            let qm_rest = sm.model.rest_dofs(&sm.rest);
            assert!(
                qm_rest
                    .iter()
                    .zip(move_dofs(&q_rest))
                    .all(|(a, b)| (a - b).abs() < 1e-12)
            );
            let frames_m =
                sm.transport(&sm.model.initial_frames(&sm.rest, &qm_rest), &qm_rest, &qm);
            let frames_direct = s.transport(&s.model.initial_frames(&s.rest, &q_rest), &q_rest, &q);
            let em = sm.energy(&frames_m, &qm);
            let e_direct = s.energy(&frames_direct, &q);
            assert!(
                (em - e_direct).abs() < 1e-11 * e_direct,
                "{em} vs {e_direct}"
            );
            let em_bishop = sm.energy(&sm.model.initial_frames(&sm.rest, &qm), &qm);
            assert!(
                (em_bishop - e_bishop).abs() < 1e-11 * e_bishop,
                "{em_bishop} vs {e_bishop}"
            );
            // Forces rotate with the strand; twist moments stay.
            let gm = sm.gradient(&frames_m, &qm);
            let gd = s.gradient(&frames_direct, &q);
            let scale_g = gd.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for i in 0..s.n() {
                let f = apply(r, [gd[4 * i], gd[4 * i + 1], gd[4 * i + 2]]);
                let fm = [gm[4 * i], gm[4 * i + 1], gm[4 * i + 2]];
                assert!(
                    norm(sub(f, fm)) < 1e-10 * scale_g,
                    "vertex {i}: {f:?} vs {fm:?}"
                );
                if i + 1 < s.n() {
                    assert!((gd[4 * i + 3] - gm[4 * i + 3]).abs() < 1e-10 * scale_g);
                }
            }
        }
        // Rotating the configuration alone (clamp and rest fixed) is not free: the clamp holds.
        let qr: Vec<f64> = {
            let r = rotation([0.0, 0.0, 1.0], 0.3);
            let mut out = q.clone();
            for i in 0..s.n() {
                let p = apply(&r, [q[4 * i], q[4 * i + 1], q[4 * i + 2]]);
                out[4 * i..4 * i + 3].copy_from_slice(&p);
            }
            out
        };
        let er = s.energy(&s.model.initial_frames(&s.rest, &qr), &qr);
        assert!((er - e_bishop).abs() > 1e-6 * e_bishop);
    }
}

#[test]
fn projected_hessian_is_positive_semidefinite() {
    let m = balanced_material();
    let seg = 0.1;
    let mut rng = Rng::new(23);
    let shapes = [
        curly(9),
        helix(9, 0.2, 0.11, 0.05, 1.0),
        straight(9, seg, [0.0; 3], [0.0, 0.0, 1.0]),
    ];
    for (k, points) in shapes.iter().enumerate() {
        let s = strand(m, points, &clamp_of(points));
        for trial in 0..3 {
            // Large deformations: compressed edges and bends well past the rest curvature.
            let (q, frames) = s.deformed(&mut rng, 1.2, seg);
            let exact = s.hessian(&frames, &q, false);
            let projected = s.hessian(&frames, &q, true);
            let scale = exact.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
            let min_exact = eigenvalues(&exact)
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            let min_projected = eigenvalues(&projected)
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            println!(
                "shape {k} #{trial}: min eigenvalue exact {:.3e}, projected {:.3e} (scale {scale:.2e})",
                min_exact, min_projected
            );
            assert!(
                min_exact < -1e-6 * scale,
                "the case must be indefinite to test anything"
            );
            assert!(min_projected > -1e-12 * scale, "{min_projected:e}");
        }
    }
}

#[test]
fn projection_keeps_a_positive_semidefinite_hessian() {
    // At rest every element Hessian is a sum of outer products: projection must not change it.
    let m = balanced_material();
    let points = helix(9, 0.2, 0.11, 0.05, -1.0);
    let s = strand(m, &points, &clamp_of(&points));
    let q = s.model.rest_dofs(&s.rest);
    let frames = s.model.initial_frames(&s.rest, &q);
    let exact = s.hessian(&frames, &q, false);
    let projected = s.hessian(&frames, &q, true);
    let scale = exact.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    for (a, b) in exact.iter().flatten().zip(projected.iter().flatten()) {
        assert!((a - b).abs() <= 1e-12 * scale, "{a} vs {b}");
    }
    let min = eigenvalues(&exact)
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    assert!(min > -1e-12 * scale);
}
