//! DER rest behaviour and closed-form energies: zero force at rest for straight, curved and
//! helical rest shapes of both handednesses; a mirrored helix is not at rest; twist-only and
//! planar-bend energies; masses, stiffness averaging, the DOF layout and bad input.

use crate::common::assert_relative;
use crate::der_util::*;
use preload_sim::{ClampSi, Der, Material, RodModel};

/// A straight strand of `n` vertices and segment `seg` along +x, of the balanced material,
/// and its bending stiffness EI.
fn straight_balanced(n: usize, seg: f64) -> (Strand, f64) {
    let m = balanced_material();
    let pts = straight(n, seg, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
    (strand(m, &pts, &clamp_of(&pts)), m.section(m.radius).bend)
}

/// Largest |gradient| at rest relative to the bending force scale EI / l̄².
fn rest_force(s: &Strand, material: &Material, seg: f64) -> f64 {
    let q = s.model.rest_dofs(&s.rest);
    let frames = s.model.initial_frames(&s.rest, &q);
    let g = s.gradient(&frames, &q);
    let scale = material.section(material.radius).bend / (seg * seg);
    g.iter().fold(0.0f64, |m, v| m.max(v.abs())) / scale
}

#[test]
fn rest_shapes_are_at_rest_without_load() {
    let m = balanced_material();
    let straight_pts = straight(8, 0.1, [0.3, -0.2, 1.0], [0.2, -1.0, 0.4]);
    let curly_pts = curly(10);
    let right = helix(14, 0.2, 0.09, 0.04, 1.0);
    let left = helix(14, 0.2, 0.09, 0.04, -1.0);
    let tilted = ClampSi {
        root: curly_pts[0],
        tangent: scale([0.8, -0.4, 0.3], 1.0 / norm([0.8, -0.4, 0.3])),
    };
    let cases: Vec<(&str, &[[f64; 3]], ClampSi)> = vec![
        ("straight", &straight_pts, clamp_of(&straight_pts)),
        ("curly", &curly_pts, clamp_of(&curly_pts)),
        ("right helix", &right, clamp_of(&right)),
        ("left helix", &left, clamp_of(&left)),
        ("curly, clamp off the first segment", &curly_pts, tilted),
    ];
    for (name, points, clamp) in cases {
        let s = strand(m, points, &clamp);
        let f = rest_force(&s, &m, 0.1);
        println!("{name}: max |force| at rest / (EI/l²) = {f:.1e}");
        assert!(f < 1e-12, "{name}: {f:e}");
        let q = s.model.rest_dofs(&s.rest);
        assert!(s.energy(&s.model.initial_frames(&s.rest, &q), &q).abs() < 1e-20);
    }
    // Real hair units, with per-vertex radii.
    let hair = Material::default();
    let pts = helix(30, 0.004, 0.05, 0.0003, -1.0);
    let radii: Vec<f64> = (0..30).map(|i| 50e-6 * (1.0 - 0.01 * i as f64)).collect();
    let model = Der::new(hair);
    let rest = model.prepare(&pts, &clamp_of(&pts), Some(&radii)).unwrap();
    let s = Strand { model, rest };
    let f = rest_force(&s, &hair, 1.3e-3);
    assert!(f < 1e-12, "hair helix: {f:e}");
}

/// The reflection of `p` across the plane through `origin` spanned by `a` and `b`.
fn reflect(p: [f64; 3], origin: [f64; 3], a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let n = cross(a, b);
    let n = scale(n, 1.0 / norm(n));
    let d = sub(p, origin);
    add(origin, sub(d, scale(n, 2.0 * dot(d, n))))
}

#[test]
fn a_mirrored_helix_is_not_at_rest() {
    // Mirror a right helix across the plane holding the first segment and the root's radial
    // direction: the root, the first segment (so the clamp), every length and every |κb| stay,
    // only the chirality flips. The left-handed image at rest is an equilibrium of its own.
    let m = balanced_material();
    let right = helix(14, 0.2, 0.09, 0.04, 1.0);
    let clamp = clamp_of(&right);
    let chord = sub(right[1], right[0]);
    let mirrored: Vec<[f64; 3]> = right
        .iter()
        .map(|&p| reflect(p, right[0], chord, [1.0, 0.0, 0.0]))
        .collect();
    assert!(norm(sub(mirrored[1], right[1])) < 1e-15);
    assert!(norm(sub(mirrored[5], right[5])) > 0.05);

    let image = strand(m, &mirrored, &clamp_of(&mirrored));
    assert!(rest_force(&image, &m, 0.1) < 1e-12);

    let s = strand(m, &right, &clamp);
    let mut q = s.model.rest_dofs(&s.rest);
    for (i, p) in mirrored.iter().enumerate() {
        q[4 * i..4 * i + 3].copy_from_slice(p);
    }
    let frames = s.model.initial_frames(&s.rest, &q);
    let g = s.gradient(&frames, &q);
    let force = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let bend_scale = m.section(m.radius).bend / (0.1 * 0.1);
    println!(
        "mirrored helix: energy {:.3e} J, max |force| / (EI/l²) = {:.3e}",
        s.energy(&frames, &q),
        force / bend_scale
    );
    assert!(force > 0.05 * bend_scale, "{force:e}");
    assert!(s.energy(&frames, &q) > 1e-5);
}

#[test]
fn twist_only_deformation_energy_is_half_gj_dtheta_squared_over_voronoi_length() {
    let m = balanced_material();
    let seg = 0.1;
    let pts = straight(7, seg, [0.0, 0.0, 0.0], [0.3, 0.4, -0.2]);
    let s = strand(m, &pts, &clamp_of(&pts));
    let gj = m.section(m.radius).twist;
    let q0 = s.model.rest_dofs(&s.rest);
    let frames = s.model.initial_frames(&s.rest, &q0);
    for dtheta in [1e-3, 0.3, 2.5] {
        // One hinge at a time: turn every edge from `k` on by Δθ.
        for k in 0..s.n() - 1 {
            let mut q = q0.clone();
            for j in k..s.n() - 1 {
                q[Der::twist_dof(j)] = dtheta;
            }
            let lbar = if k == 0 { seg / 2.0 } else { seg };
            assert!((s.rest.voronoi_length(k) - lbar).abs() < 1e-15);
            let expected = 0.5 * gj * dtheta * dtheta / lbar;
            let e = s.energy(&frames, &q);
            assert_relative(e, expected, 1e-12, &format!("hinge {k}"));
        }
        // Uniform twist rate: every hinge, the root one over half a segment.
        let mut q = q0.clone();
        for j in 0..s.n() - 1 {
            q[Der::twist_dof(j)] = (j + 1) as f64 * dtheta;
        }
        let expected = 0.5 * gj * dtheta * dtheta * (2.0 / seg + (s.n() - 2) as f64 / seg);
        let e = s.energy(&frames, &q);
        assert_relative(e, expected, 1e-12, "energy");
    }
}

#[test]
fn per_vertex_radii_average_onto_edges_and_hinges() {
    let m = balanced_material();
    let seg = 0.1;
    let pts = straight(5, seg, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
    let radii = [0.05, 0.04, 0.06, 0.03, 0.02];
    let model = Der::new(m);
    let rest = model.prepare(&pts, &clamp_of(&pts), Some(&radii)).unwrap();
    let edge_radius = |j: usize| 0.5 * (radii[j] + radii[j + 1]);
    // Masses: half of each adjacent edge.
    let masses = model.vertex_masses(&rest);
    let edge_mass = |j: usize| m.section(edge_radius(j)).mass_per_length * seg;
    assert!((masses[0] - 0.5 * edge_mass(0)).abs() < 1e-15);
    assert!((masses[2] - 0.5 * (edge_mass(1) + edge_mass(2))).abs() < 1e-15);
    assert!((masses[4] - 0.5 * edge_mass(3)).abs() < 1e-15);
    // Twist of hinge 2 alone: GJ is the mean of edges 1 and 2.
    let s = Strand { model, rest };
    let mut q = s.model.rest_dofs(&s.rest);
    let frames = s.model.initial_frames(&s.rest, &q);
    q[Der::twist_dof(2)] = 0.1;
    q[Der::twist_dof(3)] = 0.1;
    let gj = 0.5 * (m.section(edge_radius(1)).twist + m.section(edge_radius(2)).twist);
    let expected = 0.5 * gj * 0.01 / seg;
    let e = s.energy(&frames, &q);
    assert_relative(e, expected, 1e-12, "energy");
}

#[test]
fn planar_bend_energy_matches_the_discrete_formula() {
    // Straight rest, bent into a polygon arc with turning angle φ at each interior vertex:
    // |κb| = 2 tan(φ/2) in both frames, E = Σ ½ EI (2 tan(φ/2))² / l̄; the root hinge is straight.
    let (seg, n) = (0.1, 9);
    let (s, ei) = straight_balanced(n, seg);
    for phi in [1e-3, 0.2, 1.0] {
        let mut q = s.model.rest_dofs(&s.rest);
        let mut p = [0.0, 0.0, 0.0];
        for i in 1..n {
            let a = phi * (i - 1) as f64;
            p = add(p, [seg * a.cos(), seg * a.sin(), 0.0]);
            q[4 * i..4 * i + 3].copy_from_slice(&p);
        }
        let frames = s.model.initial_frames(&s.rest, &q);
        let k = 2.0 * (phi / 2.0).tan();
        let expected = (n - 2) as f64 * 0.5 * ei * k * k / seg;
        let e = s.energy(&frames, &q);
        assert_relative(e, expected, 1e-11, &format!("φ = {phi}"));
    }
}

#[test]
fn root_hinge_holds_the_clamp_direction_over_half_a_segment() {
    // Turning the whole strand rigidly about the root by φ bends only the root hinge, whose
    // Voronoi length is half a segment.
    let (seg, n) = (0.1, 4);
    let (s, ei) = straight_balanced(n, seg);
    for phi in [0.01f64, 0.3, 1.2] {
        let mut q = s.model.rest_dofs(&s.rest);
        for i in 1..n {
            let r = seg * i as f64;
            q[4 * i..4 * i + 3].copy_from_slice(&[r * phi.cos(), r * phi.sin(), 0.0]);
        }
        let frames = s.model.initial_frames(&s.rest, &q);
        let k = 2.0 * (phi / 2.0).tan();
        let expected = 0.5 * ei * k * k / (seg / 2.0);
        let e = s.energy(&frames, &q);
        assert_relative(e, expected, 1e-12, &format!("φ = {phi}"));
    }
}

#[test]
fn dof_layout_masses_and_clamp() {
    let m = Material::default();
    let n = 6;
    let seg = 0.002;
    let pts = straight(n, seg, [0.01, 0.02, 0.03], [0.0, -1.0, 0.0]);
    let s = strand(m, &pts, &clamp_of(&pts));
    assert_eq!(s.model.name(), "der");
    assert_eq!(s.dofs(), 4 * n - 1);
    assert_eq!(s.model.vertex_dof(3), 12);
    assert_eq!(Der::twist_dof(3), 15);
    assert_eq!(s.model.bandwidth(), 10);
    assert_eq!(s.model.clamped_dofs(&s.rest), vec![0, 1, 2]);
    let q = s.model.rest_dofs(&s.rest);
    for (i, p) in pts.iter().enumerate() {
        assert_eq!(&q[4 * i..4 * i + 3], p);
    }
    assert!((0..n - 1).all(|j| q[Der::twist_dof(j)] == 0.0));
    let masses = s.model.vertex_masses(&s.rest);
    let mu = m.section(m.radius).mass_per_length;
    let total: f64 = masses.iter().sum();
    assert!((total - mu * seg * (n - 1) as f64).abs() < 1e-12 * total);
    assert!((masses[0] - 0.5 * mu * seg).abs() < 1e-12 * masses[0]);
    assert!((masses[2] - mu * seg).abs() < 1e-12 * masses[2]);
    // The clamp frame is orthonormal and right-handed, along the clamp tangent.
    let [t, u, v] = s.rest.clamp_frame();
    assert!(norm(sub(t, [0.0, -1.0, 0.0])) < 1e-15);
    assert!(dot(t, u).abs() < 1e-15 && (norm(u) - 1.0).abs() < 1e-15);
    assert!(norm(sub(cross(t, u), v)) < 1e-15);
}

#[test]
fn bad_rest_data_names_the_vertex() {
    let model = Der::new(balanced_material());
    let pts = straight(6, 0.1, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
    let clamp = clamp_of(&pts);
    let err = |pts: &[[f64; 3]], clamp: &ClampSi, radii: Option<&[f64]>| {
        model.prepare(pts, clamp, radii).unwrap_err()
    };
    assert_eq!(err(&pts[..1], &clamp, None).vertex, 0);
    let mut p = pts.clone();
    p[3][1] = f64::NAN;
    assert_eq!(err(&p, &clamp, None).vertex, 3);
    let mut p = pts.clone();
    p[4] = p[3];
    let e = err(&p, &clamp, None);
    assert_eq!(e.vertex, 3, "{e}");
    let mut p = pts.clone();
    p[4] = p[2];
    let e = err(&p, &clamp, None);
    assert_eq!(e.vertex, 3, "fold back at vertex 3: {e}");
    let e = err(
        &pts,
        &ClampSi {
            root: pts[0],
            tangent: [0.0; 3],
        },
        None,
    );
    assert_eq!(e.vertex, 0);
    let e = err(
        &pts,
        &ClampSi {
            root: pts[0],
            tangent: [-1.0, 0.0, 0.0],
        },
        None,
    );
    assert_eq!(e.vertex, 0, "{e}");
    assert_eq!(err(&pts, &clamp, Some(&[0.01; 5])).vertex, 0);
    let mut r = [0.01; 6];
    r[4] = -1.0;
    assert_eq!(err(&pts, &clamp, Some(&r)).vertex, 4);
    let bad_material = Der::new(Material {
        density: -1.0,
        ..Material::default()
    });
    assert!(bad_material.prepare(&pts, &clamp, None).is_err());
    // Two vertices are enough: one edge and the root hinge.
    assert!(model.prepare(&pts[..2], &clamp, None).is_ok());
}
