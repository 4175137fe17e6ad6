//! Mass-spring model: finite-difference checks, rest equilibrium, rigid-motion invariance.

use crate::common::{Rng, assert_relative, curly, straight};
use preload_sim::mass_spring::{MassSpring, MassSpringRest};
use preload_sim::{Band, ClampSi, Material, RodModel};

fn clamp_of(rest: &[[f64; 3]]) -> ClampSi {
    let d = [
        rest[1][0] - rest[0][0],
        rest[1][1] - rest[0][1],
        rest[1][2] - rest[0][2],
    ];
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    ClampSi {
        root: rest[0],
        tangent: [d[0] / n, d[1] / n, d[2] / n],
    }
}

/// A curly rest strand of about 3 cm with 20 vertices (every spring has a real lever).
fn curly_rest(rng: &mut Rng) -> Vec<[f64; 3]> {
    curly(20, 4e-3, 6e-3, 1.5, 0.2, rng)
}

/// Rest shapes covering every element kind: curly with unequal segments (direction and
/// torsion springs everywhere), exactly straight and nearly straight (no torsion springs),
/// a strand that is curly at the root and straight at the tip, and a zigzag with strongly
/// unequal segments and a sharp bend at the root.
fn rest_shapes(rng: &mut Rng) -> Vec<Vec<[f64; 3]>> {
    let straight_pts = straight(16, 0.015, [0.01, 0.0, 0.0], [0.6, 0.0, 0.8]);
    let nearly: Vec<[f64; 3]> = straight_pts
        .iter()
        .map(|p| {
            [
                p[0] + 1e-6 * rng.uniform(),
                p[1] + 1e-6 * rng.uniform(),
                p[2] + 1e-6 * rng.uniform(),
            ]
        })
        .collect();
    let mut mixed = curly(10, 4e-3, 6e-3, 1.0, 0.2, rng);
    let last = *mixed.last().unwrap();
    for i in 1..8 {
        mixed.push([last[0], last[1], last[2] + 1e-3 * i as f64]);
    }
    let mut zigzag = vec![[0.0; 3]];
    for i in 1..12 {
        let len = 1e-3 * (0.4 + 1.2 * (0.5 + 0.5 * rng.uniform()));
        let turn = 1.2 * i as f64;
        let dir = [turn.cos() * 0.8, turn.sin() * 0.8, 0.6];
        let p = zigzag[i - 1];
        zigzag.push([
            p[0] + len * dir[0],
            p[1] + len * dir[1],
            p[2] + len * dir[2],
        ]);
    }
    vec![curly_rest(rng), straight_pts, nearly, mixed, zigzag]
}

/// Rest plus a perturbation of relative size `amount` of the segment length.
fn perturbed(q: &[f64], amount: f64, seg: f64, rng: &mut Rng) -> Vec<f64> {
    q.iter().map(|v| v + amount * seg * rng.uniform()).collect()
}

/// `q` displaced by `+h` and by `-h` along DOF `d`.
fn displaced_pair(q: &[f64], d: usize, h: f64) -> (Vec<f64>, Vec<f64>) {
    let mut qp = q.to_vec();
    qp[d] += h;
    let mut qm = q.to_vec();
    qm[d] -= h;
    (qp, qm)
}

/// Central difference of the energy over the displaced pair `qp`, `qm` (step `h`).
fn fd_energy_slope(
    model: &MassSpring,
    rest: &MassSpringRest,
    qp: &[f64],
    qm: &[f64],
    h: f64,
) -> f64 {
    (model.energy(rest, &(), qp) - model.energy(rest, &(), qm)) / (2.0 * h)
}

fn dense(band: &Band) -> Vec<Vec<f64>> {
    let n = band.dim();
    (0..n)
        .map(|i| (0..n).map(|j| band.get(i, j)).collect())
        .collect()
}

/// The configurations the derivatives are checked at: the rest shape itself (straight or bent
/// hinges exactly at their rest turn), a small and a large generic perturbation of it.
fn configurations(model: &MassSpring, rest: &MassSpringRest, rng: &mut Rng) -> Vec<Vec<f64>> {
    let q0 = model.rest_dofs(rest);
    vec![
        q0.clone(),
        perturbed(&q0, 0.02, 1e-3, rng),
        perturbed(&q0, 0.3, 1e-3, rng),
    ]
}

#[test]
fn gradient_matches_central_differences() {
    let model = MassSpring::new(Material::default());
    let mut rng = Rng::new(7);
    let mut shapes = rest_shapes(&mut rng);
    shapes.push(curly_rest(&mut rng));
    for (trial, rest_pts) in shapes.into_iter().enumerate() {
        let rest = model
            .prepare(&rest_pts, &clamp_of(&rest_pts), None)
            .unwrap();
        let seg = 1e-3;
        for (config, q) in configurations(&model, &rest, &mut rng)
            .into_iter()
            .enumerate()
        {
            let mut g = vec![0.0; q.len()];
            let e = model.gradient(&rest, &(), &q, &mut g);
            assert!((e - model.energy(&rest, &(), &q)).abs() <= 1e-12 * e.abs());
            let h = 1e-7 * seg;
            // At the rest shape the gradient is zero: compare with the force scale instead (the
            // differences' truncation error is about (h/l̄)² of it).
            let scale = g
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()))
                .max(1e-4 * force_scale(&rest));
            for (d, gd) in g.iter().enumerate() {
                let (qp, qm) = displaced_pair(&q, d, h);
                let fd = fd_energy_slope(&model, &rest, &qp, &qm, h);
                assert!(
                    (fd - gd).abs() <= 1e-6 * scale,
                    "trial {trial} config {config} dof {d}: analytic {gd} fd {fd}"
                );
            }
        }
    }
}

/// The largest force scale `k·l̄` of the length springs, N.
fn force_scale(rest: &MassSpringRest) -> f64 {
    rest.springs()
        .iter()
        .map(|s| s.stiffness * s.rest_length)
        .fold(0.0f64, f64::max)
}

#[test]
fn hessian_matches_differences_of_the_gradient_and_projection_is_psd() {
    let model = MassSpring::new(Material::default());
    let mut rng = Rng::new(11);
    for (trial, rest_pts) in rest_shapes(&mut rng).into_iter().enumerate() {
        let rest = model
            .prepare(&rest_pts, &clamp_of(&rest_pts), None)
            .unwrap();
        let seg = 1e-3;
        // The last configuration is perturbed enough that some springs are compressed
        // (negative transverse stiffness): the exact Hessian is indefinite there.
        let configs = configurations(&model, &rest, &mut rng);
        let last = configs.len() - 1;
        for (config, q) in configs.into_iter().enumerate() {
            let n = q.len();
            let mut band = Band::zeros(n, model.bandwidth());
            model.hessian(&rest, &(), &q, false, &mut band);
            let exact = dense(&band);
            let hmax = exact.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            let h = 1e-6 * seg;
            // `d` is a DOF: it displaces `q` and picks the Hessian's column.
            #[allow(clippy::needless_range_loop)]
            for d in 0..n {
                let (qp, qm) = displaced_pair(&q, d, h);
                let mut gp = vec![0.0; n];
                let mut gm = vec![0.0; n];
                model.gradient(&rest, &(), &qp, &mut gp);
                model.gradient(&rest, &(), &qm, &mut gm);
                for i in 0..n {
                    let fd = (gp[i] - gm[i]) / (2.0 * h);
                    assert!(
                        (fd - exact[i][d]).abs() <= 1e-6 * hmax,
                        "trial {trial} config {config} entry ({i}, {d}): analytic {} fd {fd}",
                        exact[i][d]
                    );
                }
            }
            let mut projected = Band::zeros(n, model.bandwidth());
            model.hessian(&rest, &(), &q, true, &mut projected);
            let min_eig = |b: &Band| {
                let m = nalgebra::DMatrix::from_fn(n, n, |i, j| b.get(i, j));
                m.symmetric_eigenvalues()
                    .iter()
                    .copied()
                    .fold(f64::INFINITY, f64::min)
            };
            let projected_min = min_eig(&projected);
            assert!(
                projected_min >= -1e-12 * hmax,
                "trial {trial} config {config}: projected min eigenvalue {projected_min}"
            );
            if config == last {
                let exact_min = min_eig(&band);
                assert!(
                    exact_min < -1e-6 * hmax,
                    "trial {trial}: test configuration should be indefinite, min eig {exact_min}"
                );
            }
        }
    }
}

/// The direction springs' derivatives where they dominate: a rod as thick as its segments are
/// long (for hair, EA/l̄ is about 1600 times EI/ℓ³, so the generic checks above see the bending
/// Hessian only through a tolerance relative to the edge springs'), at the rest shape, at pure
/// rotations of the edges (edge springs at rest), and at a generic perturbation; rest turns
/// from straight to nearly folded, unequal segments.
#[test]
fn direction_spring_derivatives_match_differences_on_a_thick_rod() {
    let model = MassSpring::new(Material {
        radius: 1e-3,
        ..Material::default()
    });
    let mut rng = Rng::new(23);
    let (a, b) = (1e-3, 0.37e-3);
    for theta in [0.0f64, 0.4, 2.0, 2.9] {
        let pts = vec![
            [0.0, 0.0, 0.0],
            [a, 0.0, 0.0],
            [a + b * theta.cos(), b * theta.sin(), 0.0],
            [a + b * theta.cos(), b * theta.sin() + a, 0.2 * a],
        ];
        let rest = model.prepare(&pts, &clamp_of(&pts), None).unwrap();
        // Rotate each edge by a random rotation of up to 1 rad, keeping its length.
        let mut rotated = vec![0.0; 12];
        let mut p = nalgebra::Vector3::zeros();
        for e in 0..3 {
            let d = nalgebra::Vector3::from(pts[e + 1]) - nalgebra::Vector3::from(pts[e]);
            let axis = nalgebra::Vector3::new(rng.uniform(), rng.uniform(), rng.uniform());
            let rot = nalgebra::Rotation3::from_scaled_axis(axis * 0.6);
            p += rot * d;
            rotated[3 * (e + 1)..3 * (e + 2)].copy_from_slice(p.as_slice());
        }
        let q0 = model.rest_dofs(&rest);
        let generic = perturbed(&q0, 0.2, b, &mut rng);
        for q in [q0, rotated, generic] {
            let mut g = vec![0.0; 12];
            model.gradient(&rest, &(), &q, &mut g);
            let mut band = Band::zeros(12, model.bandwidth());
            model.hessian(&rest, &(), &q, false, &mut band);
            let exact = dense(&band);
            let gmax = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let hmax = exact.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            let h = 1e-9;
            for d in 0..12 {
                let (qp, qm) = displaced_pair(&q, d, h);
                let fd = fd_energy_slope(&model, &rest, &qp, &qm, h);
                assert!(
                    (fd - g[d]).abs() <= 1e-6 * gmax.max(1e-4 * force_scale(&rest)),
                    "θ {theta} dof {d}: analytic {} fd {fd}",
                    g[d]
                );
                let mut gp = vec![0.0; 12];
                let mut gm = vec![0.0; 12];
                model.gradient(&rest, &(), &qp, &mut gp);
                model.gradient(&rest, &(), &qm, &mut gm);
                for i in 0..12 {
                    let fd = (gp[i] - gm[i]) / (2.0 * h);
                    assert!(
                        (fd - exact[i][d]).abs() <= 1e-6 * hmax,
                        "θ {theta} entry ({i}, {d}): analytic {} fd {fd}",
                        exact[i][d]
                    );
                }
            }
        }
    }
}

#[test]
fn rest_is_force_free_and_energy_zero() {
    let model = MassSpring::new(Material::default());
    let mut rng = Rng::new(3);
    for rest_pts in rest_shapes(&mut rng) {
        let rest = model
            .prepare(&rest_pts, &clamp_of(&rest_pts), None)
            .unwrap();
        let q = model.rest_dofs(&rest);
        let mut g = vec![0.0; q.len()];
        let e = model.gradient(&rest, &(), &q, &mut g);
        assert!(e.abs() < 1e-25, "rest energy {e}");
        // Forces are relative to the stiffest spring's force scale k·l̄.
        let scale = rest
            .springs()
            .iter()
            .map(|s| s.stiffness * s.rest_length)
            .fold(0.0f64, f64::max);
        for v in &g {
            assert!(v.abs() < 1e-12 * scale, "rest force {v} vs scale {scale}");
        }
    }
}

#[test]
fn energy_is_invariant_under_translation_and_under_rotating_rest_and_strand_together() {
    // The direction springs compare with rest directions carried by minimal rotations from the
    // world-anchored rest edges, so a rigid rotation of the strand alone changes the energy
    // (the root is clamped; see the module documentation); rotating the rest shape and the
    // clamp with it does not, nor does a translation of everything.
    let model = MassSpring::new(Material::default());
    let mut rng = Rng::new(5);
    let axis = nalgebra::Unit::new_normalize(nalgebra::Vector3::new(0.3, -0.5, 0.8));
    let rot = nalgebra::Rotation3::from_axis_angle(&axis, 1.1);
    let offset = nalgebra::Vector3::new(0.1, -0.2, 0.05);
    let rotate = |p: [f64; 3]| -> [f64; 3] {
        let v = rot * nalgebra::Vector3::from(p) + offset;
        [v.x, v.y, v.z]
    };
    let shift = |p: [f64; 3]| -> [f64; 3] {
        let v = nalgebra::Vector3::from(p) + offset;
        [v.x, v.y, v.z]
    };
    for rest_pts in rest_shapes(&mut rng) {
        let clamp = clamp_of(&rest_pts);
        let rest = model.prepare(&rest_pts, &clamp, None).unwrap();
        let q = perturbed(&model.rest_dofs(&rest), 0.2, 1e-3, &mut rng);
        let e0 = model.energy(&rest, &(), &q);
        assert!(e0 > 0.0);
        for (name, motion, tangent) in [
            ("rotated", &rotate as &dyn Fn([f64; 3]) -> [f64; 3], {
                let t = rot * nalgebra::Vector3::from(clamp.tangent);
                [t.x, t.y, t.z]
            }),
            ("translated", &shift, clamp.tangent),
        ] {
            let moved_rest: Vec<[f64; 3]> = rest_pts.iter().map(|p| motion(*p)).collect();
            let moved_clamp = ClampSi {
                root: motion(clamp.root),
                tangent,
            };
            let rest2 = model.prepare(&moved_rest, &moved_clamp, None).unwrap();
            let q2: Vec<f64> = q
                .chunks(3)
                .flat_map(|p| motion([p[0], p[1], p[2]]))
                .collect();
            let e1 = model.energy(&rest2, &(), &q2);
            assert!((e1 - e0).abs() <= 1e-8 * e0, "{name}: energy {e0} -> {e1}");
        }
    }
}

#[test]
fn clamp_hinge_is_isotropic_and_matched_to_a_half_segment() {
    // Rotating the first edge by δ about any axis ⟂ t costs ½ (2 EI / l̄₀) (2 tan(δ/2))², δ² to
    // leading order; a two-vertex strand has nothing but the edge spring (unchanged) and the
    // root spring.
    let material = Material::default();
    let model = MassSpring::new(material);
    let l0 = 1e-3;
    let rest_pts = straight(2, l0, [0.0; 3], [1.0, 0.0, 0.0]);
    let rest = model
        .prepare(&rest_pts, &clamp_of(&rest_pts), None)
        .unwrap();
    assert!(rest.direction_springs().is_empty());
    let ei = material.section(material.radius).bend;
    for axis in [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.6, 0.8]] {
        for delta in [1e-4f64, 0.3, 2.5] {
            let t = [1.0, 0.0, 0.0];
            let w = [
                axis[1] * t[2] - axis[2] * t[1],
                axis[2] * t[0] - axis[0] * t[2],
                axis[0] * t[1] - axis[1] * t[0],
            ];
            let q: Vec<f64> = vec![
                0.0,
                0.0,
                0.0,
                l0 * (delta.cos() * t[0] + delta.sin() * w[0]),
                l0 * (delta.cos() * t[1] + delta.sin() * w[1]),
                l0 * (delta.cos() * t[2] + delta.sin() * w[2]),
            ];
            let e = model.energy(&rest, &(), &q);
            let expected = 0.5 * (2.0 * ei / l0) * (2.0 * (0.5 * delta).tan()).powi(2);
            assert_relative(e, expected, 1e-9, &format!("axis {axis:?} δ {delta}"));
        }
    }
}

#[test]
fn root_spring_holds_a_root_bent_at_rest_in_direction_not_only_in_angle() {
    // A rest first edge 0.4 rad off the clamp tangent: spinning it about the tangent (same
    // angle to the clamp, other azimuth) costs energy, and with the first edge *on* the clamp
    // line (where a magnitude-only hinge exerts no force) the root spring pushes vertex 1
    // towards the rest direction with the force k₀ (I - d dᵀ)(d̄ - d) / l̄₀.
    let material = Material::default();
    let model = MassSpring::new(material);
    let l0 = 1e-3;
    let bent = 0.4f64;
    let rest_pts = vec![[0.0; 3], [l0 * bent.cos(), l0 * bent.sin(), 0.0]];
    let clamp = ClampSi {
        root: [0.0; 3],
        tangent: [1.0, 0.0, 0.0],
    };
    let rest = model.prepare(&rest_pts, &clamp, None).unwrap();
    let ei = material.section(material.radius).bend;
    let k0 = 2.0 * ei / l0;
    let spun = [0.0, 0.0, 0.0, l0 * bent.cos(), 0.0, l0 * bent.sin()];
    let e = model.energy(&rest, &(), &spun);
    // Spun by 90° about the tangent: |d - d̄|² = s = 2 sin²(0.4), and the measure is 4s/(4 - s).
    let chord2 = 2.0 * bent.sin().powi(2);
    let expected = 0.5 * k0 * 4.0 * chord2 / (4.0 - chord2);
    assert_relative(e, expected, 1e-9, "energy");
    // On the clamp line: d = t, d̄ = (cos, sin, 0); the force on vertex 1 is
    // -∂E/∂x_1 = k0 g'(s) (I - t tᵀ)(d̄ - t) / l̄₀ = k0 g'(s) sin(0.4) / l̄₀ along +y, with
    // s = |t - d̄|² = 4 sin²(0.2) and g'(s) = 16 / (4 - s)².
    let on_line = [0.0, 0.0, 0.0, l0, 0.0, 0.0];
    let mut g = vec![0.0; 6];
    model.gradient(&rest, &(), &on_line, &mut g);
    let s_line = 4.0 * (0.5 * bent).sin().powi(2);
    let expected_force = k0 * 16.0 / (4.0 - s_line).powi(2) * bent.sin() / l0;
    assert!(
        (-g[4] - expected_force).abs() < 1e-9 * expected_force,
        "force {} vs {expected_force}",
        -g[4]
    );
    assert!(g[3].abs() < 1e-9 * expected_force && g[5].abs() < 1e-12 * expected_force);
}

#[test]
fn direction_spring_matches_ei_over_the_voronoi_length_in_every_direction() {
    // A bent rest hinge with unequal segments: turning the tail about the hinge vertex by the
    // rotation Q costs ½ (EI/ℓ) g(|Q d̄ - d̄|²) from the direction spring, g(s) = 4s/(4 - s),
    // ℓ = (a + b)/2 (three vertices: the root spring and the edge springs are unchanged). The
    // chord |Q d̄ - d̄| is 2 sin(δ/2) about an axis perpendicular to d̄ (then g = (2 tan(δ/2))²,
    // δ² to leading order), and 2 sin(δ/2) sin θ̄ about the incoming edge (a twist of the bent
    // tail).
    let material = Material::default();
    let model = MassSpring::new(material);
    let (a, b) = (1e-3, 0.6e-3);
    let theta: f64 = 0.3;
    let pts = vec![
        [0.0, 0.0, 0.0],
        [a, 0.0, 0.0],
        [a + b * theta.cos(), b * theta.sin(), 0.0],
    ];
    let rest = model.prepare(&pts, &clamp_of(&pts), None).unwrap();
    let ei = material.section(material.radius).bend;
    let ell = 0.5 * (a + b);
    for axis in [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.36, 0.48, 0.8]] {
        for delta in [1e-4f64, 0.5] {
            let rot = nalgebra::Rotation3::from_axis_angle(
                &nalgebra::Unit::new_normalize(nalgebra::Vector3::from(axis)),
                delta,
            );
            let rest_tail = nalgebra::Vector3::from(pts[2]) - nalgebra::Vector3::from(pts[1]);
            let tail = rot * rest_tail;
            let q = [0.0, 0.0, 0.0, a, 0.0, 0.0, a + tail.x, tail.y, tail.z];
            let e = model.energy(&rest, &(), &q);
            let chord = (tail - rest_tail).norm() / b;
            let expected = 0.5 * ei / ell * 4.0 * chord * chord / (4.0 - chord * chord);
            let closed_form = match axis {
                [0.0, 0.0, 1.0] => 2.0 * (0.5 * delta).sin(),
                [1.0, 0.0, 0.0] => 2.0 * (0.5 * delta).sin() * theta.sin(),
                _ => chord,
            };
            assert!(
                (chord - closed_form).abs() < 1e-12,
                "{chord} vs {closed_form}"
            );
            assert_relative(e, expected, 1e-9, &format!("axis {axis:?} δ {delta}"));
        }
    }
    // Rotating the whole strand about the root in the bend's plane (the hinge keeps its turn,
    // the incoming edge carries the rest direction along) costs only the root spring.
    let delta = 0.2f64;
    let rot = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), delta);
    let q: Vec<f64> = pts
        .iter()
        .flat_map(|p| {
            let v = rot * nalgebra::Vector3::from(*p);
            [v.x, v.y, v.z]
        })
        .collect();
    let e = model.energy(&rest, &(), &q);
    let expected = 0.5 * (2.0 * ei / a) * (2.0 * (0.5 * delta).tan()).powi(2);
    assert_relative(e, expected, 1e-9, "energy");
}

#[test]
fn bad_rest_data_is_an_error_naming_the_vertex() {
    let model = MassSpring::new(Material::default());
    let mut pts = straight(6, 0.01, [0.0; 3], [1.0, 0.0, 0.0]);
    pts[3] = pts[2];
    let err = model.prepare(&pts, &clamp_of(&pts[..2]), None).unwrap_err();
    assert_eq!(err.vertex, 3);
    let mut pts = straight(6, 0.01, [0.0; 3], [1.0, 0.0, 0.0]);
    pts[4][1] = f64::NAN;
    assert_eq!(
        model
            .prepare(&pts, &clamp_of(&pts), None)
            .unwrap_err()
            .vertex,
        4
    );
    let pts = straight(6, 0.01, [0.0; 3], [1.0, 0.0, 0.0]);
    let radii = [1e-5, 1e-5, -1.0, 1e-5, 1e-5, 1e-5];
    assert_eq!(
        model
            .prepare(&pts, &clamp_of(&pts), Some(&radii))
            .unwrap_err()
            .vertex,
        2
    );
    // Folding back: vertex 2 on top of vertex 0.
    let pts = vec![
        [0.0, 0.0, 0.0],
        [1e-3, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [1e-3, 1e-3, 0.0],
    ];
    assert_eq!(
        model
            .prepare(&pts, &clamp_of(&pts), None)
            .unwrap_err()
            .vertex,
        1
    );
}

#[test]
fn lumped_masses_sum_to_the_strand_mass() {
    let material = Material::default();
    let model = MassSpring::new(material);
    let pts = straight(11, 0.1, [0.0; 3], [0.0, 1.0, 0.0]);
    let radii: Vec<f64> = (0..11).map(|i| 40e-6 + 2e-6 * i as f64).collect();
    let rest = model.prepare(&pts, &clamp_of(&pts), Some(&radii)).unwrap();
    let m: f64 = model.vertex_masses(&rest).iter().sum();
    let expected: f64 = (0..10)
        .map(|e| {
            material.density
                * std::f64::consts::PI
                * 0.5
                * (radii[e].powi(2) + radii[e + 1].powi(2))
                * 0.01
        })
        .sum();
    assert!((m - expected).abs() < 1e-12 * expected);
}
