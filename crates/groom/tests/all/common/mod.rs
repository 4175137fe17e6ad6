//! Helpers shared by the integration tests (included with `mod common;`).
#![allow(dead_code)]

use std::path::PathBuf;

use preload_groom::{Groom, GroomError};

/// The vendored real grooms (`fixtures/grooms`); missing is a hard failure, never a skip.
pub fn shared_groom(relative: &str) -> PathBuf {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/grooms"
    ));
    assert!(
        dir.is_dir(),
        "the vendored grooms folder {} is missing",
        dir.display()
    );
    let path = dir.join(relative);
    assert!(path.is_file(), "missing shared groom {}", path.display());
    path
}

/// This crate's fixtures folder (`fixtures/format_cases` at the workspace root).
pub fn fixtures() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/format_cases"
    ))
}

/// Sintel, TressFX.
pub fn sintel_tfx() -> PathBuf {
    shared_groom("sintel/sintel_hair.tfx")
}
/// Sintel, Cem Yuksel .hair.
pub fn sintel_hair() -> PathBuf {
    shared_groom("sintel/sintel_hair.hair")
}
/// Ratboy mohawk, TressFX.
pub fn ratboy_tfx() -> PathBuf {
    shared_groom("ratboy/ratboy_mohawk.tfx")
}
/// Curly-Cue swatch, frame 0, OBJ.
pub fn curlycue_obj() -> PathBuf {
    shared_groom("curlycue/swatch_frame00.obj")
}

/// A small valid groom: two strands of 3 and 4 points, every optional field set.
pub fn small_full_groom() -> Groom {
    let mut g = Groom::from_curves(
        vec![3, 4],
        vec![
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 2.0, 0.5],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.25, 2.0, 0.0],
            [1.5, 3.0, -0.5],
        ],
    );
    g.widths = Some(vec![0.1, 0.09, 0.08, 0.1, 0.09, 0.08, 0.07]);
    g.primvars
        .insert("map".into(), vec![0.0, 0.5, 1.0, 0.0, 0.25, 0.5, 1.0]);
    g.rest_points = Some(
        g.points
            .iter()
            .map(|p| [p[0], p[1] + 0.125, p[2]])
            .collect(),
    );
    g.pinned = Some(vec![true, false, false, true, true, false, false]);
    g
}

/// Assert two grooms agree on the data a format stores, exactly (`==` on f64).
pub fn assert_same_geometry(a: &Groom, b: &Groom) {
    assert_eq!(a.curve_vertex_counts, b.curve_vertex_counts);
    assert_eq!(a.points.len(), b.points.len());
    for (i, (p, q)) in a.points.iter().zip(&b.points).enumerate() {
        assert_eq!(p, q, "point {i} differs");
    }
}

/// `groom` with every value rounded to f32, what an f32 format stores.
pub fn rounded_to_f32(groom: &Groom) -> Groom {
    let r = |x: f64| f64::from(x as f32);
    let mut g = groom.clone();
    g.points.iter_mut().flatten().for_each(|x| *x = r(*x));
    if let Some(w) = &mut g.widths {
        w.iter_mut().for_each(|x| *x = r(*x));
    }
    g.primvars
        .values_mut()
        .for_each(|v| v.iter_mut().for_each(|x| *x = r(*x)));
    g
}

/// Assert that `e` is an invalid-groom error at `strand` and `vertex`.
pub fn assert_invalid_at(e: &GroomError, strand: Option<usize>, vertex: Option<usize>) {
    assert!(
        matches!(e, GroomError::Invalid { strand: s, vertex: v, .. } if (*s, *v) == (strand, vertex)),
        "{e}"
    );
}

/// The numbers of a JSON array (what the fixture writers and `check.py` print).
pub fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}
