//! Collider signed distances, gradients and Hessians against analytic values and central
//! finite differences; the mesh sign rule on closed, reversed, open and real meshes.

use std::path::Path;

use crate::common::shared;

use preload_qp::{
    Collider, ColliderError, MeshOrientation, parse_obj_triangles, read_obj_triangles,
};

/// A deterministic xorshift generator, uniform in [-1, 1).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    fn point(&mut self, scale: f64) -> [f64; 3] {
        [
            scale * self.uniform(),
            scale * self.uniform(),
            scale * self.uniform(),
        ]
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Central differences of φ (against ∇φ) and of ∇φ (against ∇²φ) at `x`, step `h`.
fn check_derivatives(c: &Collider, x: [f64; 3], h: f64, tolerance: f64) {
    let d = c.signed_distance(x);
    for k in 0..3 {
        let mut xp = x;
        let mut xm = x;
        xp[k] += h;
        xm[k] -= h;
        let (dp, dm) = (c.signed_distance(xp), c.signed_distance(xm));
        let fd = (dp.distance - dm.distance) / (2.0 * h);
        assert!(
            (fd - d.gradient[k]).abs() < tolerance,
            "{} at {x:?}: ∂φ/∂x{k} = {} but finite differences give {fd}",
            c.kind(),
            d.gradient[k]
        );
        for j in 0..3 {
            let fd2 = (dp.gradient[j] - dm.gradient[j]) / (2.0 * h);
            assert!(
                (fd2 - d.hessian[j][k]).abs() < tolerance * (1.0 + d.hessian[j][k].abs()),
                "{} at {x:?}: ∂²φ/∂x{j}∂x{k} = {} but finite differences give {fd2}",
                c.kind(),
                d.hessian[j][k]
            );
        }
    }
    assert!(
        (norm(d.gradient) - 1.0).abs() < 1e-12,
        "gradient not unit: {:?}",
        d.gradient
    );
}

#[test]
fn sphere_matches_the_analytic_distance_inside_and_outside() {
    let center = [0.3, -1.2, 2.0];
    let (radius, offset) = (0.7, 0.05);
    let c = Collider::sphere(center, radius)
        .unwrap()
        .with_offset(offset)
        .unwrap();
    let mut rng = Rng(7);
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..200 {
        let x = {
            let p = rng.point(1.5);
            [center[0] + p[0], center[1] + p[1], center[2] + p[2]]
        };
        let r = norm(sub(x, center));
        if r < 0.05 {
            continue;
        }
        let d = c.signed_distance(x);
        assert!(
            (d.distance - (r - radius - offset)).abs() < 1e-14,
            "{x:?}: {}",
            d.distance
        );
        let n = sub(x, center).map(|v| v / r);
        for k in 0..3 {
            assert!((d.gradient[k] - n[k]).abs() < 1e-14);
            for j in 0..3 {
                let analytic = ((j == k) as u8 as f64 - n[j] * n[k]) / r;
                assert!((d.hessian[j][k] - analytic).abs() < 1e-12);
            }
        }
        if d.distance < 0.0 {
            inside += 1;
        } else {
            outside += 1;
        }
        check_derivatives(&c, x, 1e-6, 1e-6);
    }
    assert!(
        inside > 10 && outside > 10,
        "inside {inside}, outside {outside}"
    );
}

#[test]
fn capsule_matches_the_distance_to_its_segment() {
    let (a, b, radius) = ([0.0, 0.0, 0.0], [1.0, 2.0, -0.5], 0.4);
    let c = Collider::capsule(a, b, radius).unwrap();
    let ab = sub(b, a);
    let length2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let mut rng = Rng(11);
    let (mut side, mut caps) = (0, 0);
    for _ in 0..300 {
        let x = rng.point(2.0);
        let ax = sub(x, a);
        let raw = (ax[0] * ab[0] + ax[1] * ab[1] + ax[2] * ab[2]) / length2;
        let t = raw.clamp(0.0, 1.0);
        let closest = [a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]];
        let rho = norm(sub(x, closest));
        // Away from the axis and from the side–cap boundaries, where the Hessian jumps.
        if rho < 0.05 || raw.abs() < 1e-3 || (raw - 1.0).abs() < 1e-3 {
            continue;
        }
        let d = c.signed_distance(x);
        assert!(
            (d.distance - (rho - radius)).abs() < 1e-13,
            "{x:?}: {} vs {}",
            d.distance,
            rho - radius
        );
        if raw > 0.0 && raw < 1.0 {
            side += 1;
        } else {
            caps += 1;
        }
        check_derivatives(&c, x, 1e-6, 1e-6);
    }
    assert!(side > 20 && caps > 20, "side {side}, caps {caps}");
}

#[test]
fn plane_is_a_half_space_with_a_normalised_normal() {
    let c = Collider::plane([0.0, 1.0, 0.0], [0.0, 3.0, 4.0])
        .unwrap()
        .with_offset(0.1)
        .unwrap();
    let mut rng = Rng(3);
    for _ in 0..50 {
        let x = rng.point(3.0);
        let d = c.signed_distance(x);
        let expected = (3.0 * (x[1] - 1.0) + 4.0 * x[2]) / 5.0 - 0.1;
        assert!((d.distance - expected).abs() < 1e-14);
        assert_eq!(d.gradient, [0.0, 0.6, 0.8]);
        assert_eq!(d.hessian, [[0.0; 3]; 3]);
    }
}

#[test]
fn bad_parameters_name_their_key() {
    let key = |e: ColliderError| match e {
        ColliderError::InvalidParameter { key, .. } => key,
        other => panic!("unexpected {other:?}"),
    };
    assert_eq!(key(Collider::sphere([0.0; 3], 0.0).unwrap_err()), "radius");
    assert_eq!(
        key(Collider::sphere([f64::NAN, 0.0, 0.0], 1.0).unwrap_err()),
        "center"
    );
    assert_eq!(
        key(Collider::capsule([0.0; 3], [1.0; 3], -1.0).unwrap_err()),
        "radius"
    );
    assert_eq!(
        key(Collider::plane([0.0; 3], [0.0; 3]).unwrap_err()),
        "normal"
    );
    assert_eq!(
        key(Collider::sphere([0.0; 3], 1.0)
            .unwrap()
            .with_offset(-0.1)
            .unwrap_err()),
        "offset"
    );
}

/// The eight corners of the unit cube [0, 1]³ (OBJ vertices 1 to 8), shared by the cube
/// meshes below.
macro_rules! cube_vertices {
    () => {
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
    };
}

/// The unit cube [0, 1]³ as six quads, counter-clockwise seen from outside.
const CUBE: &str = concat!(
    cube_vertices!(),
    "\
f 1 4 3 2
f 5 6 7 8
f 1 2 6 5
f 4 8 7 3
f 1 5 8 4
f 2 3 7 6
"
);

/// The exact signed distance of the unit cube.
fn cube_distance(x: [f64; 3]) -> f64 {
    let q = x.map(|v| (v - 0.5).abs() - 0.5);
    let outside = norm(q.map(|v| v.max(0.0)));
    let inside = q[0].max(q[1]).max(q[2]).min(0.0);
    outside + inside
}

fn cube(text: &str, orientation: MeshOrientation) -> Collider {
    let mesh = parse_obj_triangles(text, Path::new("cube.obj")).unwrap();
    assert_eq!(mesh.triangles.len(), 12, "quads are fan-triangulated");
    Collider::mesh(&mesh, orientation).unwrap()
}

#[test]
fn closed_cube_mesh_has_the_exact_signed_distance() {
    let c = cube(CUBE, MeshOrientation::Auto);
    let info = c.mesh_info().unwrap();
    assert!(info.is_closed() && !info.reversed, "{info:?}");
    assert!((info.volume - 1.0).abs() < 1e-12);
    let mut rng = Rng(5);
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..500 {
        let x = rng.point(0.8).map(|v| v + 0.5);
        let d = c.signed_distance(x);
        let exact = cube_distance(x);
        assert!(
            (d.distance - exact).abs() < 1e-12,
            "{x:?}: {} vs {exact}",
            d.distance
        );
        if exact < 0.0 {
            inside += 1;
        } else {
            outside += 1;
        }
    }
    assert!(
        inside > 50 && outside > 50,
        "inside {inside}, outside {outside}"
    );
}

#[test]
fn cube_mesh_derivatives_on_faces_edges_and_corners() {
    let c = cube(CUBE, MeshOrientation::Auto);
    // Over a face (flat: zero Hessian), over an edge (a line), over a corner (a point).
    let face = [0.4, 0.3, 1.2];
    assert!(!c.signed_distance(face).crease);
    assert_eq!(c.signed_distance(face).hessian, [[0.0; 3]; 3]);
    check_derivatives(&c, face, 1e-6, 1e-7);
    let edge = [1.2, 0.4, 1.3];
    assert!(c.signed_distance(edge).crease);
    check_derivatives(&c, edge, 1e-6, 1e-6);
    let corner = [1.2, 1.1, 1.3];
    assert!(c.signed_distance(corner).crease);
    check_derivatives(&c, corner, 1e-6, 1e-6);
    // Inside, nearest a face.
    check_derivatives(&c, [0.5, 0.45, 0.2], 1e-6, 1e-7);
}

#[test]
fn winding_is_detected_and_fixed_or_rejected() {
    // Every face reversed: `auto` flips it back, `as-given` believes it (inside out).
    let reversed: String = CUBE
        .lines()
        .map(|l| {
            if let Some(rest) = l.strip_prefix("f ") {
                let mut c: Vec<&str> = rest.split_whitespace().collect();
                c.reverse();
                format!("f {}\n", c.join(" "))
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let auto = cube(&reversed, MeshOrientation::Auto);
    assert!(auto.mesh_info().unwrap().reversed);
    let as_given = cube(&reversed, MeshOrientation::AsGiven);
    let forced = cube(CUBE, MeshOrientation::Reversed);
    let centre = [0.5, 0.5, 0.5];
    assert!((auto.signed_distance(centre).distance + 0.5).abs() < 1e-12);
    assert!((as_given.signed_distance(centre).distance - 0.5).abs() < 1e-12);
    assert!((forced.signed_distance(centre).distance - 0.5).abs() < 1e-12);

    // One face flipped: inconsistent winding is an error naming the triangles.
    let mixed = CUBE.replace("f 5 6 7 8", "f 8 7 6 5");
    let mesh = parse_obj_triangles(&mixed, Path::new("mixed.obj")).unwrap();
    match Collider::mesh(&mesh, MeshOrientation::Auto) {
        Err(ColliderError::Mesh(m)) => assert!(m.contains("winding"), "{m}"),
        other => panic!("expected a winding error, got {other:?}"),
    }
}

#[test]
fn open_mesh_counts_its_boundary_and_keeps_its_sign_away_from_the_hole() {
    // The cube without its top face (z = 1): a hole of 4 boundary edges.
    let open = CUBE.replace("f 5 6 7 8\n", "");
    let c = cube_open(&open);
    let info = c.mesh_info().unwrap();
    assert_eq!(info.boundary_edges, 4);
    assert!(!info.is_closed());
    let low = [0.5, 0.5, 0.2];
    assert!((c.signed_distance(low).distance + 0.2).abs() < 1e-12);
    // Above the hole, outside: the nearest point is on the rim.
    let above = [0.5, 0.5, 1.3];
    let d = c.signed_distance(above);
    assert!(
        (d.distance - (0.5f64 * 0.5 + 0.3 * 0.3).sqrt()).abs() < 1e-12,
        "{d:?}"
    );
}

/// The unit cube with a square hole (0.3..0.7)² in its top and a lip hanging from the hole's
/// edge down to z = 0.9, open at its bottom: the lip's outward normals face the hole's axis.
const LIPPED: &str = concat!(
    cube_vertices!(),
    "\
v 0.3 0.3 1
v 0.7 0.3 1
v 0.7 0.7 1
v 0.3 0.7 1
v 0.3 0.3 0.9
v 0.7 0.3 0.9
v 0.7 0.7 0.9
v 0.3 0.7 0.9
f 1 4 3 2
f 1 2 6 5
f 4 8 7 3
f 1 5 8 4
f 2 3 7 6
f 5 6 10 9
f 6 7 11 10
f 7 8 12 11
f 8 5 9 12
f 9 10 14 13
f 10 11 15 14
f 11 12 16 15
f 12 9 13 16
"
);

#[test]
fn open_mesh_uses_the_winding_number_at_a_hole_rim() {
    let c = cube_open(LIPPED);
    assert_eq!(c.mesh_info().unwrap().boundary_edges, 4);
    // Inside the cube just below the lip's bottom rim, on the side of the hole's axis: the
    // nearest feature is the rim edge, whose pseudo-normal (the lip's normal, toward the axis)
    // would call the point outside. The winding number (about 0.8 here) calls it inside.
    let x = [0.32, 0.5, 0.86];
    let d = c.signed_distance(x);
    assert!(d.crease, "{d:?}");
    let rim_distance = (0.02f64 * 0.02 + 0.04 * 0.04).sqrt();
    assert!((d.distance + rim_distance).abs() < 1e-12, "{d:?}");
    // Within the hole, above the lip: outside.
    let hole = [0.5, 0.5, 0.95];
    assert!((c.signed_distance(hole).distance - 0.2).abs() < 1e-12);
}

fn cube_open(text: &str) -> Collider {
    let mesh = parse_obj_triangles(text, Path::new("open.obj")).unwrap();
    Collider::mesh(&mesh, MeshOrientation::Auto).unwrap()
}

#[test]
fn supporting_planes_cover_valleys_but_not_ridges() {
    // An L-shaped step: the floor z = 0 for x > 0 meets a wall x = 0 (solid where x < 0 or
    // z < 0) — a concave crease along y. Closed as a box so the orientation is unambiguous.
    let step = "\
v -1 -1 -1
v 1 -1 -1
v 1 1 -1
v -1 1 -1
v -1 -1 1
v -1 1 1
v 0 -1 1
v 0 1 1
v 0 -1 0
v 0 1 0
v 1 -1 0
v 1 1 0
f 1 4 3 2
f 5 7 8 6
f 7 9 10 8
f 9 11 12 10
f 1 2 11 9 7 5
f 4 6 8 10 12 3
f 1 5 6 4
f 2 3 12 11
";
    let mesh = parse_obj_triangles(step, Path::new("step.obj")).unwrap();
    let c = Collider::mesh(&mesh, MeshOrientation::Auto).unwrap();
    assert!(c.mesh_info().unwrap().is_closed());
    // In the valley, equally near floor and wall: both planes support it.
    let valley = [0.1, 0.0, 0.1];
    let phi = c.signed_distance(valley).distance;
    assert!((phi - 0.1).abs() < 1e-12);
    let planes = c.supporting_planes(valley, phi - 1e-9, 0.5);
    let normals: Vec<[f64; 3]> = planes.iter().map(|p| p.normal).collect();
    assert!(
        normals.iter().any(|n| (n[0] - 1.0).abs() < 1e-12),
        "wall missing: {planes:?}"
    );
    assert!(
        normals.iter().any(|n| (n[2] - 1.0).abs() < 1e-12),
        "floor missing: {planes:?}"
    );
    // Over the ridge (the top edge of the wall at x = 0, z = 1), outside the edge's region:
    // neither the wall top nor the upper wall face projects the point inside itself.
    let ridge = [0.2, 0.0, 1.2];
    assert!(c.signed_distance(ridge).crease);
    assert!(
        c.supporting_planes(ridge, 0.0, 1.0).is_empty(),
        "{:?}",
        c.supporting_planes(ridge, 0.0, 1.0)
    );
}

#[test]
fn sintel_bust_is_open_but_signs_its_inside() {
    let mesh = read_obj_triangles(&shared("grooms/sintel/sintel_head.obj")).unwrap();
    let c = Collider::mesh(&mesh, MeshOrientation::Auto).unwrap();
    let info = c.mesh_info().unwrap();
    assert_eq!(
        (info.vertices, info.triangles, info.boundary_edges),
        (3046, 5952, 148)
    );
    assert!(!info.reversed && info.volume > 0.0);
    // Inside the head, above the shoulders, inside the head behind the eye holes (whose rim
    // is the nearest feature), and outside.
    for (x, inside) in [
        ([0.0, 40.0, 0.0], true),
        ([0.0, 30.0, 0.0], true),
        ([0.0, 36.0, 2.0], true),
        ([0.0, 60.0, 0.0], false),
        ([30.0, 30.0, 0.0], false),
    ] {
        let d = c.signed_distance(x);
        assert_eq!(d.distance < 0.0, inside, "{x:?}: {d:?}");
    }
}

#[test]
fn curly_cue_scalp_has_no_faces() {
    let e = read_obj_triangles(&shared("grooms/curlycue/swatch_scalp.obj")).unwrap_err();
    let message = e.to_string();
    assert!(
        message.contains("no faces") && message.contains("3176 vertices"),
        "{message}"
    );
}

#[test]
fn obj_reader_handles_corner_forms_and_reports_lines() {
    let text =
        "v 0 0 0\nv 1 0 0\nv 0 1 0 # comment\nv 0 0 1\nvn 0 0 1\nf 1/1/1 2//1 3\nf -4 -2 -1\n";
    let mesh = parse_obj_triangles(text, Path::new("t.obj")).unwrap();
    assert_eq!(mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    let e = parse_obj_triangles("v 0 0 0\nf 1 2 3\n", Path::new("bad.obj")).unwrap_err();
    assert!(e.to_string().starts_with("bad.obj:2:"), "{e}");
    let e = parse_obj_triangles("v 0 0\n", Path::new("bad.obj")).unwrap_err();
    assert!(e.to_string().contains("bad.obj:1:"), "{e}");
    let e = parse_obj_triangles("v 0 0 0\nv 1 0 0\nf 1 2\n", Path::new("bad.obj")).unwrap_err();
    assert!(e.to_string().contains("at least 3"), "{e}");
}
