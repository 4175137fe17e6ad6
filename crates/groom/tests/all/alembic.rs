//! Alembic curves written by a real Alembic writer (PyAlembic 1.8.12, the `alembic3d` wheel:
//! `fixtures/format_cases/alembic/make_fixtures.py`) read with the counts, world points, widths and
//! float attributes the writer's own reader printed (`expected.json`).

use crate::common;
use preload_groom::{Format, GroomError, ReadOptions, read, read_bytes};
use serde_json::Value;

fn dir() -> std::path::PathBuf {
    common::fixtures().join("alembic")
}

fn expected(name: &str) -> Value {
    let text = std::fs::read_to_string(dir().join("expected.json")).unwrap();
    let all: Value = serde_json::from_str(&text).unwrap();
    all[name].clone()
}

/// Equal to rounding: PyAlembic composes the transform with its own order of operations (f64).
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-13 * a.abs().max(b.abs()).max(1.0)
}

/// The file `name` reads as `expected.json` says: counts, world points, widths, primvars.
fn assert_as_printed(name: &str) -> preload_groom::Groom {
    let e = expected(name);
    let g = read(&dir().join(name)).unwrap();
    let counts: Vec<usize> = e["counts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(g.curve_vertex_counts, counts, "{name}");
    let points: Vec<Vec<f64>> = e["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(common::f64s)
        .collect();
    assert_eq!(points.len(), g.vertex_count(), "{name}");
    for (i, (p, q)) in g.points.iter().zip(&points).enumerate() {
        for k in 0..3 {
            assert!(
                close(p[k], q[k]),
                "{name} point {i}: {p:?} vs the writer's {q:?}"
            );
        }
    }
    assert_eq!(
        g.widths.as_ref().unwrap(),
        &common::f64s(&e["widths"]),
        "{name}"
    );
    let primvars = e["primvars"].as_object().unwrap();
    assert_eq!(g.primvars.len(), primvars.len(), "{name}");
    for (p, values) in primvars {
        assert_eq!(&g.primvars[p], &common::f64s(values), "{name}: {p}");
    }
    g
}

#[test]
fn a_matrix_a_slanted_rotation_and_a_non_inheriting_xform_apply_as_alembic_composes_them() {
    let g = assert_as_printed("xforms.abc");
    let groups: Vec<(&str, usize)> = g
        .groups
        .iter()
        .map(|c| (c.name.as_str(), c.curves))
        .collect();
    assert_eq!(groups, [("/Rig/Tilt/hair", 2), ("/Rig/Free/hair2", 1)]);
    // The non-inheriting Xform: only its own translation, the rig's matrix ignored.
    assert!(
        close(g.points[8][0], 6.0) && close(g.points[8][1], 1.0),
        "{:?}",
        g.points[8]
    );
    // Constant scope: one value for every vertex.
    assert_eq!(g.primvars["groom_roughness"][..8], [f64::from(0.3f32); 8]);
}

#[test]
fn two_curve_objects_under_transforms_load_as_the_writer_printed() {
    // Counts, points (to rounding), widths (exact: plain in one object, indexed in the other)
    // and every primvar's values as the writer printed them.
    let g = assert_as_printed("two_objects.abc");
    assert_eq!(g.strand_count(), 5);
    assert_eq!(g.vertex_count(), 22);
    // The transforms were applied: the first root is at (1, 5, 3), not at the authored
    // (0, 1, 0).
    assert!(close(g.points[0][1], 5.0) && close(g.points[0][2], 3.0));
    // Float attributes (vertex and uniform scope) are primvars; the int groom_group_id is not.
    let names: Vec<&String> = g.primvars.keys().collect();
    assert_eq!(names, ["groom_guide_weight", "groom_roughness"]);
    // One group per curves object, by object path.
    let groups: Vec<(&str, usize)> = g
        .groups
        .iter()
        .map(|c| (c.name.as_str(), c.curves))
        .collect();
    assert_eq!(groups, [("/Groom/Scalp/hairA", 3), ("/Groom/hairB", 2)]);
    assert!(g.rest_points.is_none() && g.pinned.is_none());
}

#[test]
fn an_alembic_groom_converts_to_usd_and_back() {
    let g = read(&dir().join("two_objects.abc")).unwrap();
    for format in [Format::Usdc, Format::Usda] {
        let bytes = preload_groom::write_bytes(format, &g).unwrap();
        let back = read_bytes(format, &bytes, &ReadOptions::default())
            .unwrap()
            .0;
        assert_eq!(back, common::rounded_to_f32(&g), "{format}");
    }
}

#[test]
fn cubic_curves_are_refused_saying_so() {
    let path = dir().join("cubic.abc");
    let e = read(&path).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, GroomError::Invalid { .. }), "{text}");
    assert!(text.starts_with(&path.display().to_string()), "{text}");
    assert!(
        text.contains("cubic curves (b-spline) are not supported"),
        "{text}"
    );
}

#[test]
fn every_damaged_byte_and_every_truncation_fails_cleanly() {
    let bytes = std::fs::read(dir().join("two_objects.abc")).unwrap();
    let options = ReadOptions::default();
    let valid = read_bytes(Format::Abc, &bytes, &options).unwrap().0;
    for len in 0..bytes.len() {
        let e = read_bytes(Format::Abc, &bytes[..len], &options).unwrap_err();
        assert!(
            matches!(e, GroomError::Malformed { .. } | GroomError::Invalid { .. }),
            "cut at {len}: {e}"
        );
    }
    let (mut failed, mut same) = (0, 0);
    for i in 0..bytes.len() {
        for value in [
            0x00,
            0xff,
            bytes[i] ^ 0x01,
            bytes[i] ^ 0x80,
            bytes[i].wrapping_add(7),
        ] {
            if value == bytes[i] {
                continue;
            }
            let mut b = bytes.clone();
            b[i] = value;
            match read_bytes(Format::Abc, &b, &options) {
                Ok((g, _)) => {
                    if g == valid {
                        same += 1;
                    }
                }
                Err(e) => {
                    assert!(
                        matches!(e, GroomError::Malformed { .. } | GroomError::Invalid { .. }),
                        "byte {i} set to {value:#04x}: {e}"
                    );
                    failed += 1;
                }
            }
        }
    }
    assert!(
        failed > 1000 && same > 0,
        "{failed} failed, {same} unchanged"
    );
}
