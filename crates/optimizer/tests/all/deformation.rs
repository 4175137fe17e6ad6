//! The deformation gradient `F` from positions alone.

use crate::common::*;
use preload_optimizer::{
    BodyLoad, EXTENDED_PRELOAD_LIMIT, IDENTITY, MIN_STRETCH, Mat3, StrandDeformation,
    bishop_frames, curve_from_local_edges, extend_preload, intrinsic_update, local_edges,
    vertex_deformation_gradients,
};

fn mat_vec(m: &Mat3, v: V3) -> V3 {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

fn max_abs_diff(a: &Mat3, b: &Mat3) -> f64 {
    let mut d: f64 = 0.0;
    for r in 0..3 {
        for c in 0..3 {
            d = d.max((a[r][c] - b[r][c]).abs());
        }
    }
    d
}

fn det(m: &Mat3) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

fn tangent(points: &[V3]) -> V3 {
    scale(sub(points[1], points[0]), 1.0 / dist(points[1], points[0]))
}

/// A 3D deformation with bending, twisting and non-uniform stretch of the wavy strand.
fn deform(points: &[V3]) -> Vec<V3> {
    let mut x = vec![points[0]; points.len()];
    for k in 0..points.len() - 1 {
        let e = sub(points[k + 1], points[k]);
        let a = 0.2 * k as f64;
        let e = rot_z(e, -a);
        // A rotation about x as well, so that the motion is not planar.
        let (s, c) = (0.15 * k as f64).sin_cos();
        let e = [e[0], c * e[1] - s * e[2], s * e[1] + c * e[2]];
        x[k + 1] = add(x[k], scale(e, 1.0 + 0.05 * k as f64));
    }
    x
}

#[test]
fn identity_when_nothing_moves() {
    let rest = wavy([0.0; 3], 12, 0.1, 0.4);
    let f = vertex_deformation_gradients(&rest, &rest, tangent(&rest)).unwrap();
    for (v, m) in f.iter().enumerate() {
        assert!(max_abs_diff(m, &IDENTITY) < 1e-14, "vertex {v}: {m:?}");
    }
    // Also with a clamp tangent that differs from the first edge (a rest bend at the root).
    let f = vertex_deformation_gradients(&rest, &rest, [0.0, 1.0, 0.0]).unwrap();
    for (v, m) in f.iter().enumerate() {
        assert!(max_abs_diff(m, &IDENTITY) < 1e-14, "vertex {v}: {m:?}");
    }
}

#[test]
fn straight_strand_is_well_defined() {
    let rest = horizontal([0.0; 3], 6, 0.2);
    let t = [1.0, 0.0, 0.0];
    // Uniform stretch by 1.5 along the strand: F = I + 0.5 t tᵀ exactly, no NaN anywhere.
    let stretched: Vec<V3> = rest.iter().map(|p| scale(*p, 1.5)).collect();
    let f = vertex_deformation_gradients(&rest, &stretched, t).unwrap();
    let expected: Mat3 = [[1.5, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert_eq!(f[0], IDENTITY, "the root's F is the identity");
    for (v, m) in f.iter().enumerate().skip(1) {
        assert!(max_abs_diff(m, &expected) < 1e-14, "vertex {v}: {m:?}");
    }
    // Straight along a diagonal, unstretched: identity again (no Frenet normal needed).
    let d = [1.0 / 3f64.sqrt(); 3];
    let diagonal: Vec<V3> = (0..5).map(|j| scale(d, 0.1 * j as f64)).collect();
    for (v, m) in vertex_deformation_gradients(&diagonal, &diagonal, d)
        .unwrap()
        .iter()
        .enumerate()
    {
        assert!(max_abs_diff(m, &IDENTITY) < 1e-14, "vertex {v}: {m:?}");
    }
}

#[test]
fn maps_rest_edges_onto_deformed_edges() {
    let rest = wavy([0.1, 0.2, 0.3], 15, 0.1, 1.1);
    let x = deform(&rest);
    let d = StrandDeformation::new(&rest, &x, tangent(&rest)).unwrap();
    assert_eq!(d.vertex_count(), rest.len());
    for (k, edge) in d.edges().iter().enumerate() {
        let rest_edge = sub(rest[k + 1], rest[k]);
        let edge_now = sub(x[k + 1], x[k]);
        let scale_k = norm(edge_now);
        assert!(
            dist(edge.apply(rest_edge), edge_now) < 1e-14 * scale_k.max(1.0) * 10.0,
            "edge {k}: F ē ≠ e"
        );
        assert!(
            dist(edge.apply_inverse(edge_now), rest_edge) < 1e-14 * 10.0,
            "edge {k}: F⁻¹ e ≠ ē"
        );
        let g = edge.gradient();
        assert!(
            dist(mat_vec(&g, rest_edge), edge_now) < 1e-13,
            "edge {k}: matrix F ē ≠ e"
        );
        // det F = stretch; the rotation part is orthonormal.
        assert!(
            (det(&g) - edge.stretch).abs() < 1e-13,
            "edge {k}: det {} vs stretch {}",
            det(&g),
            edge.stretch
        );
        assert!((edge.stretch - scale_k / norm(rest_edge)).abs() < 1e-13);
        let r = edge.rotation();
        let mut rtr = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                rtr[i][j] = (0..3).map(|l| r[l][i] * r[l][j]).sum();
            }
        }
        assert!(max_abs_diff(&rtr, &IDENTITY) < 1e-13, "edge {k}: RᵀR ≠ I");
        assert!((det(&r) - 1.0).abs() < 1e-13, "edge {k}: det R ≠ 1");
        // F at vertex k+1 is the incoming edge's: it maps the rest edge ending there exactly.
        assert!(dist(mat_vec(&d.vertex_gradient(k + 1), rest_edge), edge_now) < 1e-13);
        // F⁻¹ undoes F for any vector.
        let v = [0.3, -0.7, 0.2];
        assert!(dist(edge.apply_inverse(edge.apply(v)), v) < 1e-14 * 10.0);
    }
}

#[test]
fn planar_rigid_rotation_and_stretch_is_exact() {
    // A planar (xy) strand rotated rigidly about z through its root and stretched by 1.3: every
    // F_e is the rotation times the stretch along the rest tangent, and F⁻¹ dx is exact.
    let rest: Vec<V3> = (0..8)
        .map(|j| {
            let t = j as f64;
            [0.1 * t, 0.02 * (1.3 * t).sin(), 0.0]
        })
        .collect();
    let angle = -0.6;
    let s = 1.3;
    let x: Vec<V3> = rest
        .iter()
        .map(|p| add(rest[0], scale(rot_z(sub(*p, rest[0]), angle), s)))
        .collect();
    let clamp_tangent = tangent(&rest);
    let d = StrandDeformation::new(&rest, &x, clamp_tangent).unwrap();
    for (k, edge) in d.edges().iter().enumerate() {
        let t = edge.rest_frame.tangent;
        for v in [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.2, -0.4, 0.9],
        ] {
            let dot = t[0] * v[0] + t[1] * v[1] + t[2] * v[2];
            let expected = rot_z(add(v, scale(t, (s - 1.0) * dot)), angle);
            assert!(dist(edge.apply(v), expected) < 1e-14, "edge {k}, v {v:?}");
            assert!(
                dist(rot_z(edge.rotate_back(v), angle), v) < 1e-14,
                "edge {k}: R is not the rigid rotation"
            );
        }
    }
    // The update F⁻¹ dx of a displacement carried by the motion gives back the rest displacement.
    let rest_dx = [0.01, -0.02, 0.005];
    let dx = scale(rot_z(rest_dx, angle), 1.0);
    for v in 1..rest.len() {
        let back = d.apply_inverse_at_vertex(v, dx);
        let t = d.edges()[v - 1].rest_frame.tangent;
        let along = t[0] * rest_dx[0] + t[1] * rest_dx[1] + t[2] * rest_dx[2];
        // Rotated back, and the along-tangent part divided by the stretch.
        let expected = add(rest_dx, scale(t, along * (1.0 / s - 1.0)));
        assert!(dist(back, expected) < 1e-15, "vertex {v}");
    }
}

#[test]
fn rest_bend_at_root_and_hairpin_stay_finite() {
    // The clamp tangent is +y but the strand leaves along +x, and one edge reverses exactly.
    let rest = vec![
        [0.0, 0.0, 0.0],
        [0.1, 0.0, 0.0],
        [0.2, 0.0, 0.0],
        [0.1, 0.0, 0.0],
        [0.1, 0.1, 0.0],
    ];
    let x = deform(&rest);
    let d = StrandDeformation::new(&rest, &x, [0.0, 1.0, 0.0]).unwrap();
    for (k, edge) in d.edges().iter().enumerate() {
        let g = edge.gradient();
        assert!(g.iter().flatten().all(|c| c.is_finite()), "edge {k}");
        let rest_edge = sub(rest[k + 1], rest[k]);
        assert!(
            dist(edge.apply(rest_edge), sub(x[k + 1], x[k])) < 1e-13,
            "edge {k}"
        );
    }
    let frames = bishop_frames(&rest, [0.0, 1.0, 0.0]).unwrap();
    // Reversal: the tangent flips and the frame stays orthonormal.
    assert!(dist(frames[2].tangent, [-1.0, 0.0, 0.0]) < 1e-15);
    for f in &frames {
        let n = f.normal;
        let t = f.tangent;
        assert!((t[0] * n[0] + t[1] * n[1] + t[2] * n[2]).abs() < 1e-15);
        assert!((norm(n) - 1.0).abs() < 1e-15);
    }
}

#[test]
fn degenerate_input_is_handled() {
    let rest = horizontal([0.0; 3], 4, 0.1);
    // Mismatched lengths, too few points, a zero clamp tangent: None.
    assert!(StrandDeformation::new(&rest, &rest[..3], [1.0, 0.0, 0.0]).is_none());
    assert!(StrandDeformation::new(&rest[..1], &rest[..1], [1.0, 0.0, 0.0]).is_none());
    assert!(StrandDeformation::new(&rest, &rest, [0.0, 0.0, 0.0]).is_none());
    // A collapsed deformed edge: the stretch is clamped, F⁻¹ stays finite.
    let mut x = rest.clone();
    x[2] = x[1];
    x[3] = add(x[1], [0.1, 0.0, 0.0]);
    let d = StrandDeformation::new(&rest, &x, [1.0, 0.0, 0.0]).unwrap();
    assert_eq!(d.edges()[1].stretch, MIN_STRETCH);
    let back = d.apply_inverse_at_vertex(2, [1.0, 1.0, 1.0]);
    assert!(back.iter().all(|c| c.is_finite()));
}

fn max_distance(a: &[V3], b: &[V3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| dist(*p, *q))
        .fold(0.0, f64::max)
}

#[test]
fn local_edges_and_the_curve_they_build_are_inverse() {
    let points = deform(&wavy([0.1, 0.2, 0.3], 16, 0.05, 0.7));
    // The clamp tangent need not be the first edge's direction (a rest bend at the root).
    for t in [tangent(&points), [0.0, 0.0, 1.0]] {
        let local = local_edges(&points, t).unwrap();
        assert_eq!(local.len(), points.len() - 1);
        for (e, l) in local.iter().enumerate() {
            let length = dist(points[e + 1], points[e]);
            assert!((norm(*l) - length).abs() < 1e-14, "edge {e}");
        }
        let rebuilt = curve_from_local_edges(points[0], t, &local).unwrap();
        assert!(max_distance(&rebuilt, &points) < 1e-13);
    }
    assert!(local_edges(&points, [0.0; 3]).is_none());
    assert!(curve_from_local_edges(points[0], [f64::NAN, 0.0, 0.0], &[]).is_none());
}

/// A planar settle (in the xy-plane) that turns every edge `e` of `rest` from its parent by
/// `turns[e]` more and lengthens it by `stretches[e]`, whatever the rest shape.
fn turn_and_stretch(rest: &[V3], turns: &[f64], stretches: &[f64]) -> Vec<V3> {
    let mut x = vec![rest[0]; rest.len()];
    let mut extra = 0.0;
    for e in 0..rest.len() - 1 {
        extra += turns[e];
        let edge = sub(rest[e + 1], rest[e]);
        let length = norm(edge) + stretches[e];
        let angle = edge[1].atan2(edge[0]) + extra;
        x[e + 1] = add(x[e], [length * angle.cos(), length * angle.sin(), 0.0]);
    }
    x
}

#[test]
fn intrinsic_update_is_exact_for_a_local_strain_that_does_not_depend_on_the_rest_shape() {
    // A settle that turns each edge 0.1 rad further from its parent and stretches it 1 % (a
    // strain fixed by the load, not by the rest shape): the tip of the 30-edge strand swings
    // through 3 rad. Planar, where turns add exactly.
    let goal: Vec<V3> = wavy([0.0; 3], 31, 0.03, 0.4)
        .iter()
        .map(|p| [p[0], p[1], 0.0])
        .collect();
    let t = tangent(&goal);
    let turns: Vec<f64> = (0..30)
        .map(|e| 0.1 + 0.02 * (e as f64 * 0.5).sin())
        .collect();
    let stretches: Vec<f64> = (0..30).map(|e| 0.01 * dist(goal[e + 1], goal[e])).collect();
    let settle = |rest: &[V3]| turn_and_stretch(rest, &turns, &stretches);
    let free = vec![true; goal.len()];
    let length: f64 = goal.windows(2).map(|w| dist(w[0], w[1])).sum();
    let x = settle(&goal);
    assert!(
        max_distance(&x, &goal) > 0.5 * length,
        "the settle barely moves"
    );
    let rest = intrinsic_update(&goal, &x, &goal, &free, t, None).unwrap();
    assert!(max_distance(&settle(&rest), &goal) < 1e-12 * length);
    // The position update `X + F⁻¹ (x_goal − x)` is off by the rotation along the strand.
    let f = StrandDeformation::new(&goal, &x, t).unwrap();
    let position: Vec<V3> = (0..goal.len())
        .map(|j| add(goal[j], f.apply_inverse_at_vertex(j, sub(goal[j], x[j]))))
        .collect();
    assert!(max_distance(&settle(&position), &goal) > 0.1 * length);
}

#[test]
fn intrinsic_update_keeps_the_vertices_that_are_not_free() {
    let rest = wavy([0.0; 3], 12, 0.05, 0.2);
    let goal = deform(&rest);
    let t = tangent(&goal);
    // Vertices 1 to 3 pinned, 7 held by a map; the root is never free.
    let free: Vec<bool> = (0..12).map(|j| j > 3 && j != 7).collect();
    // An unmoved settle: the free vertices get the goal's local shape, placed from the kept ones.
    let updated = intrinsic_update(&rest, &rest, &goal, &free, t, None).unwrap();
    for j in [0, 1, 2, 3, 7] {
        assert_eq!(updated[j], rest[j], "vertex {j}");
    }
    let l_updated = local_edges(&updated, t).unwrap();
    let l_goal = local_edges(&goal, t).unwrap();
    for e in (3..11).filter(|&e| e != 6) {
        assert!(dist(l_updated[e], l_goal[e]) < 1e-13, "edge {e}");
    }
    // Everything free: the goal itself.
    let all = vec![true; 12];
    assert!(
        max_distance(
            &intrinsic_update(&rest, &rest, &goal, &all, t, None).unwrap(),
            &goal
        ) < 1e-13
    );
    // Mismatched input.
    assert!(intrinsic_update(&rest, &rest[..11], &goal, &all, t, None).is_none());
    assert!(intrinsic_update(&rest, &rest, &goal, &all[..11], t, None).is_none());
    assert!(intrinsic_update(&rest[..1], &rest[..1], &goal[..1], &all[..1], t, None).is_none());
    assert!(intrinsic_update(&rest, &rest, &goal, &all, [0.0; 3], None).is_none());
}

/// The equilibrium of a planar rod of linear hinges (in the xy-plane, clamped along the
/// direction `clamp_angle`) under gravity `g`: every edge turns from its parent by its rest turn
/// plus `c` times the z-moment, about its base vertex, of the weights `w` beyond it. Solved by
/// damped fixed-point iteration on the turns to 1e-13.
fn linear_hinge_settle(rest: &[V3], clamp_angle: f64, c: f64, w: &[f64], g: V3) -> Vec<V3> {
    linear_hinges_settle(rest, clamp_angle, &vec![c; rest.len() - 1], w, g)
}

/// [`linear_hinge_settle`] with a compliance per hinge: `c[e]` for edge `e`'s turn.
fn linear_hinges_settle(rest: &[V3], clamp_angle: f64, c: &[f64], w: &[f64], g: V3) -> Vec<V3> {
    let n = rest.len();
    let angle = |e: usize| (rest[e + 1][1] - rest[e][1]).atan2(rest[e + 1][0] - rest[e][0]);
    let lengths: Vec<f64> = (0..n - 1).map(|e| dist(rest[e + 1], rest[e])).collect();
    let rest_turns: Vec<f64> = (0..n - 1)
        .map(|e| angle(e) - if e == 0 { clamp_angle } else { angle(e - 1) })
        .collect();
    let build = |turns: &[f64]| {
        let mut x = vec![rest[0]; n];
        let mut phi = clamp_angle;
        for e in 0..n - 1 {
            phi += turns[e];
            x[e + 1] = add(x[e], [lengths[e] * phi.cos(), lengths[e] * phi.sin(), 0.0]);
        }
        x
    };
    let mut turns = rest_turns.clone();
    for _ in 0..10_000 {
        let x = build(&turns);
        let mut change: f64 = 0.0;
        for e in 0..n - 1 {
            let moment: f64 = (e + 1..n)
                .map(|j| {
                    let arm = sub(x[j], x[e]);
                    w[j] * (arm[0] * g[1] - arm[1] * g[0])
                })
                .sum();
            let target = rest_turns[e] + c[e] * moment;
            change = change.max((target - turns[e]).abs());
            turns[e] += 0.5 * (target - turns[e]);
        }
        if change < 1e-13 {
            return build(&turns);
        }
    }
    panic!("the mock rod did not settle");
}

/// A horizontal cantilever of 25 vertices, 0.96 m: the goal, its clamp tangent and angle, its
/// length and its Voronoi-length weights.
fn horizontal_cantilever() -> (Vec<V3>, V3, f64, f64, Vec<f64>) {
    let goal: Vec<V3> = (0..25).map(|j| [0.04 * j as f64, 0.0, 0.0]).collect();
    let t = tangent(&goal);
    let clamp_angle = t[1].atan2(t[0]);
    let length: f64 = goal.windows(2).map(|w| dist(w[0], w[1])).sum();
    let mut w = vec![0.0; goal.len()];
    for e in 0..goal.len() - 1 {
        let half = 0.5 * dist(goal[e], goal[e + 1]);
        w[e] += half;
        w[e + 1] += half;
    }
    (goal, t, clamp_angle, length, w)
}

#[test]
fn the_moment_correction_makes_one_step_exact_for_linear_hinges() {
    // A horizontal cantilever of 25 vertices, 0.96 m, sagging by a third of its length.
    let (goal, t, clamp_angle, length, w) = horizontal_cantilever();
    let g = [0.0, -9.81, 0.0];
    let c = 0.012;
    let settle = |rest: &[V3]| linear_hinge_settle(rest, clamp_angle, c, &w, g);
    let free = vec![true; goal.len()];
    let x = settle(&goal);
    let sag = max_distance(&x, &goal) / length;
    assert!(sag > 0.25, "the mock barely sags: {sag}");
    let load = BodyLoad {
        acceleration: g,
        weights: &w,
    };
    let plain = intrinsic_update(&goal, &x, &goal, &free, t, None).unwrap();
    let corrected = intrinsic_update(&goal, &x, &goal, &free, t, Some(load)).unwrap();
    let plain_residual = max_distance(&settle(&plain), &goal) / length;
    let corrected_residual = max_distance(&settle(&corrected), &goal) / length;
    eprintln!(
        "sag {sag:.3}, after one step: plain {plain_residual:e}, corrected {corrected_residual:e}"
    );
    // Exact up to rounding: in the plane, turns add and a linear hinge turns by `C M`.
    assert!(corrected_residual < 1e-10, "{corrected_residual:e}");
    assert!(plain_residual > 1e-2, "{plain_residual:e}");
    // At the fixed point the correction vanishes, whatever the weights.
    let exact = {
        let mut rest = corrected.clone();
        for _ in 0..50 {
            rest = intrinsic_update(&rest, &settle(&rest), &goal, &free, t, Some(load)).unwrap();
        }
        rest
    };
    let x_exact = settle(&exact);
    assert!(max_distance(&x_exact, &goal) < 1e-10 * length);
    let skewed: Vec<f64> = w
        .iter()
        .enumerate()
        .map(|(j, v)| v * (1.0 + j as f64))
        .collect();
    let skewed_load = BodyLoad {
        acceleration: [0.3, -9.81, 0.0],
        weights: &skewed,
    };
    for update in [
        intrinsic_update(&exact, &x_exact, &goal, &free, t, Some(load)).unwrap(),
        intrinsic_update(&exact, &x_exact, &goal, &free, t, Some(skewed_load)).unwrap(),
    ] {
        assert!(max_distance(&update, &exact) < 1e-9 * length);
    }
    // Weights of the wrong length are misuse.
    let short = BodyLoad {
        acceleration: g,
        weights: &w[1..],
    };
    assert!(intrinsic_update(&goal, &x, &goal, &free, t, Some(short)).is_none());
}

#[test]
fn the_moment_correction_does_not_trust_a_hinge_whose_settled_moment_vanishes() {
    // The last edge hangs straight down: the load's moment about vertex 2 on the tip is
    // nearly zero in the settled shape, the goal's is not, so a compliance estimate there
    // would be near-infinite and the step arbitrary.
    let goal: Vec<V3> = (0..4).map(|j| [j as f64, 0.0, 0.0]).collect();
    let w = [0.5, 1.0, 1.0, 0.5];
    let load = BodyLoad {
        acceleration: [0.0, -9.81, 0.0],
        weights: &w,
    };
    let free = [false, true, true, true];
    let t = [1.0, 0.0, 0.0];
    let plain_for = |eps: f64| {
        let x = [
            [0.0, 0.0, 0.0],
            [0.98, -0.2, 0.0],
            [1.94, -0.48, 0.0],
            [1.94 + eps, -1.48, 0.0],
        ];
        (
            intrinsic_update(&goal, &x, &goal, &free, t, None).unwrap(),
            intrinsic_update(&goal, &x, &goal, &free, t, Some(load)).unwrap(),
        )
    };
    let (plain, reference) = plain_for(1e-3);
    for eps in [1e-6, 1e-9, 0.0] {
        let (p, corrected) = plain_for(eps);
        assert!(max_distance(&p, &plain) < 1e-2);
        // The trusted hinges' corrections do not depend on the vanishing one.
        assert!(
            max_distance(&corrected, &reference) < 1e-2,
            "{eps}: {corrected:?}"
        );
        assert!(corrected.iter().all(|p| p.iter().all(|c| c.is_finite())));
    }
}

#[test]
fn the_extended_preload_is_exact_for_linear_hinges() {
    // A horizontal cantilever of linear hinges whose free part beyond vertex 12 carries the
    // exact preload (goal turn minus compliance times the goal's moment), the edges before it
    // held at the goal. Extending the preload onto vertices 4..12 gives the exact preload of
    // the strand free from vertex 4 on, which settles onto the goal; without it the freed
    // part sags.
    let (goal, t, clamp_angle, length, w) = horizontal_cantilever();
    let g = [0.0, -9.81, 0.0];
    let c = 0.012;
    let load = BodyLoad {
        acceleration: g,
        weights: &w,
    };
    // The mock's hinge `e` turns by `c` times the z-moment about vertex `e` of the part beyond.
    let moment = |e: usize| -> f64 {
        (e + 1..goal.len())
            .map(|j| {
                let arm = sub(goal[j], goal[e]);
                w[j] * (arm[0] * g[1] - arm[1] * g[0])
            })
            .sum()
    };
    let preloaded_from = |first_free_edge: usize| -> Vec<V3> {
        let mut rest = vec![goal[0]; goal.len()];
        let mut phi = clamp_angle;
        for e in 0..goal.len() - 1 {
            if e >= first_free_edge {
                phi -= c * moment(e);
            }
            let l = dist(goal[e + 1], goal[e]);
            rest[e + 1] = add(rest[e], [l * phi.cos(), l * phi.sin(), 0.0]);
        }
        rest
    };
    let held_to_12 = preloaded_from(12);
    let exact = preloaded_from(3);
    let extended = extend_preload(&held_to_12, &goal, None, 4, 13, t, load).unwrap();
    assert!(
        max_distance(&extended, &exact) < 1e-12 * length,
        "{:e}",
        max_distance(&extended, &exact) / length
    );
    // With vertices 1..=3 pinned at the goal, the part beyond is a cantilever clamped at
    // vertex 3 along the goal's edge 2: the extended rest shape settles onto the goal, the
    // one with the freed edges straight from the goal sags.
    let edge_2 = sub(goal[3], goal[2]);
    let settle_beyond_3 =
        |rest: &[V3]| linear_hinge_settle(&rest[3..], edge_2[1].atan2(edge_2[0]), c, &w[3..], g);
    assert!(max_distance(&settle_beyond_3(&extended), &goal[3..]) < 1e-10 * length);
    assert!(max_distance(&settle_beyond_3(&held_to_12), &goal[3..]) > 1e-2 * length);
    // Nothing to extend, or no compliance to read: the caller keeps its rest shape.
    assert!(extend_preload(&held_to_12, &goal, None, 0, 13, t, load).is_none());
    assert!(extend_preload(&held_to_12, &goal, None, 13, 13, t, load).is_none());
    assert!(extend_preload(&held_to_12, &goal, None, 4, 25, t, load).is_none());
    assert!(extend_preload(&goal, &goal, None, 4, 13, t, load).is_none());
    let short = BodyLoad {
        acceleration: g,
        weights: &w[1..],
    };
    assert!(extend_preload(&held_to_12, &goal, None, 4, 13, t, short).is_none());
    assert!(extend_preload(&held_to_12, &goal, Some(&w[1..]), 4, 13, t, load).is_none());
    let zero_radius = vec![0.0; goal.len()];
    assert!(extend_preload(&held_to_12, &goal, Some(&zero_radius), 4, 13, t, load).is_none());
}

#[test]
fn the_extended_preload_follows_edge_lengths_radii_and_the_clamp() {
    // Uneven edges on a tilted strand of tapered linear hinges whose compliance is a discrete
    // rod's (Voronoi length over radius⁴, half a segment at the clamp). Freed from vertex 1,
    // the clamp's hinge included, the extension is again the exact preload.
    let n = 20;
    let mut goal = vec![[0.0; 3]];
    for e in 0..n - 1 {
        let l = 0.02 + 0.03 * ((e * 7) % 5) as f64 / 4.0;
        let phi = 0.4 - 0.03 * e as f64;
        let p = goal[e];
        goal.push([p[0] + l * phi.cos(), p[1] + l * phi.sin(), 0.0]);
    }
    let t = tangent(&goal);
    let clamp_angle = t[1].atan2(t[0]);
    let length: f64 = goal.windows(2).map(|w| dist(w[0], w[1])).sum();
    let radii: Vec<f64> = (0..n).map(|j| 1.0 - 0.4 * j as f64 / n as f64).collect();
    let edge = |k: usize| dist(goal[k + 1], goal[k]);
    let c: Vec<f64> = (0..n - 1)
        .map(|e| {
            let voronoi = 0.5 * (if e == 0 { 0.0 } else { edge(e - 1) } + edge(e));
            0.02 * voronoi / radii[e].powi(4)
        })
        .collect();
    let mut w = vec![0.0; n];
    for e in 0..n - 1 {
        w[e] += 0.5 * edge(e) * radii[e] * radii[e];
        w[e + 1] += 0.5 * edge(e) * radii[e + 1] * radii[e + 1];
    }
    let g = [0.0, -9.81, 0.0];
    let moment = |e: usize| -> f64 {
        (e + 1..n)
            .map(|j| {
                let arm = sub(goal[j], goal[e]);
                w[j] * (arm[0] * g[1] - arm[1] * g[0])
            })
            .sum()
    };
    let goal_angle = |e: usize| (goal[e + 1][1] - goal[e][1]).atan2(goal[e + 1][0] - goal[e][0]);
    let preloaded_from = |first_free_edge: usize| -> Vec<V3> {
        let mut rest = vec![goal[0]; n];
        let mut shift = 0.0;
        for e in 0..n - 1 {
            if e >= first_free_edge {
                shift -= c[e] * moment(e);
            }
            let phi = goal_angle(e) + shift;
            rest[e + 1] = add(rest[e], [edge(e) * phi.cos(), edge(e) * phi.sin(), 0.0]);
        }
        rest
    };
    let load = BodyLoad {
        acceleration: g,
        weights: &w,
    };
    let held_to_9 = preloaded_from(9);
    let exact = preloaded_from(0);
    let extended = extend_preload(&held_to_9, &goal, Some(&radii), 1, 10, t, load).unwrap();
    let error = max_distance(&extended, &exact) / length;
    assert!(error < 1e-12, "{error:e}");
    let x = linear_hinges_settle(&extended, clamp_angle, &c, &w, g);
    assert!(max_distance(&x, &goal) < 1e-10 * length);
    // Without the radii every hinge looks as stiff as the reference one: not the preload.
    let uniform = extend_preload(&held_to_9, &goal, None, 1, 10, t, load).unwrap();
    assert!(max_distance(&uniform, &exact) > 1e-3 * length);
}

#[test]
fn the_extended_preload_is_capped_where_the_reference_moment_is_tiny() {
    // Horizontal for 10 edges, then hanging straight down: the reference hinge at vertex 16
    // carries almost no moment, so a 1e-4 rad error in its turn reads as a huge compliance.
    // The freed edges' turns beyond the goal's add up to the cap, not to several radians.
    let mut goal: Vec<V3> = (0..11).map(|j| [0.05 * j as f64, 0.0, 0.0]).collect();
    for k in 1..15 {
        goal.push([0.5 + 1e-6 * k as f64, -0.05 * k as f64, 0.0]);
    }
    let t = tangent(&goal);
    let w = vec![0.05; goal.len()];
    let load = BodyLoad {
        acceleration: [0.0, -9.81, 0.0],
        weights: &w,
    };
    let mut local = local_edges(&goal, t).unwrap();
    let e = 15;
    let (angle, l) = (1e-4_f64, local[e][0]);
    local[e] = [l * angle.cos(), l * angle.sin(), 0.0];
    let rest = curve_from_local_edges(goal[0], t, &local).unwrap();
    let extended = extend_preload(&rest, &goal, None, 2, 16, t, load).unwrap();
    let (before, after) = (
        local_edges(&goal, t).unwrap(),
        local_edges(&extended, t).unwrap(),
    );
    let total: f64 = (1..15)
        .map(|e| {
            let turn = |l: V3| l[1].atan2(l[0]);
            (turn(after[e]) - turn(before[e])).abs()
        })
        .sum();
    assert!(total <= EXTENDED_PRELOAD_LIMIT + 1e-9, "{total}");
    assert!(total > 0.5 * EXTENDED_PRELOAD_LIMIT, "{total}");
    // The vertices before `first` are kept exactly.
    assert_eq!(&extended[..2], &rest[..2]);
}
