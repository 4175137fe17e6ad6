//! The `.obj` and `.json` readers and writers.

use crate::common;
use preload_groom::{Format, Groom, GroomError, UpAxis, json, obj, unstorable_data};

/// Values that test shortest round-trip formatting: not f32-exact, tiny, huge, negative zero.
fn awkward_groom() -> Groom {
    let mut g = common::small_full_groom();
    g.points[0] = [0.1 + 0.2, -0.0, 1e-300];
    g.points[1] = [1.0 / 3.0, 1e20, 5e-324];
    g.points[3] = [f64::MAX / 4.0, -1.5e-7, 2.0_f64.sqrt()];
    g.widths.as_mut().unwrap()[2] = 1.0 / 7.0;
    g.primvars.get_mut("map").unwrap()[1] = 0.1;
    g.rest_points.as_mut().unwrap()[4] = [std::f64::consts::PI, -1e-310, 123456789.12345679];
    g.units_per_meter = 39.37007874015748;
    g.up_axis = UpAxis::Z;
    g
}

fn bits(g: &Groom) -> Vec<u64> {
    g.points
        .iter()
        .chain(g.rest_points.iter().flatten())
        .flatten()
        .chain(g.widths.iter().flatten())
        .chain(g.primvars.values().flatten())
        .map(|x| x.to_bits())
        .collect()
}

#[test]
fn json_round_trip_is_bit_exact() {
    let g = awkward_groom();
    let text = json::write_string(&g).unwrap();
    let back = json::read_str(&text).unwrap();
    assert_eq!(back, g);
    assert_eq!(bits(&back), bits(&g), "including the sign of zero");
    assert_eq!(unstorable_data(Format::Json, &g), Vec::<String>::new());
}

#[test]
fn json_schema_keys_and_optional_keys() {
    let g = common::small_full_groom();
    let value: serde_json::Value = serde_json::from_str(&json::write_string(&g).unwrap()).unwrap();
    assert_eq!(value["format"], "preload-groom");
    assert_eq!(value["version"], 1);
    assert_eq!(value["up_axis"], "Y");
    assert_eq!(value["units_per_meter"], 1.0);
    assert_eq!(value["curve_vertex_counts"], serde_json::json!([3, 4]));
    assert_eq!(value["points"][5], serde_json::json!([1.25, 2.0, 0.0]));
    assert_eq!(value["pinned"][0], true);
    assert_eq!(value["primvars"]["map"][1], 0.5);
    let bare = Groom::from_curves(g.curve_vertex_counts.clone(), g.points.clone());
    let value: serde_json::Value =
        serde_json::from_str(&json::write_string(&bare).unwrap()).unwrap();
    let keys: Vec<&String> = value.as_object().unwrap().keys().collect();
    assert_eq!(
        keys,
        [
            "curve_vertex_counts",
            "format",
            "points",
            "units_per_meter",
            "up_axis",
            "version"
        ]
    );
}

#[test]
fn json_minimal_document_uses_defaults() {
    let g = json::read_str(
        r#"{"format": "preload-groom", "version": 1, "curve_vertex_counts": [3],
            "points": [[0, 0, 0], [0, 1, 0], [0, 2, 0]]}"#,
    )
    .unwrap();
    assert_eq!(g.up_axis, UpAxis::Y);
    assert_eq!(g.units_per_meter, 1.0);
    assert_eq!(g.points[2], [0.0, 2.0, 0.0]);
}

#[test]
fn json_rejects_unknown_format_version_and_keys() {
    let doc = |head: &str| {
        format!(
            r#"{{{head} "curve_vertex_counts": [3], "points": [[0, 0, 0], [0, 1, 0], [0, 2, 0]]}}"#
        )
    };
    let cases = [
        (
            doc(r#""format": "preload-groom", "version": 2,"#),
            "unsupported preload-groom version 2",
        ),
        (
            doc(r#""format": "other", "version": 1,"#),
            "unknown format \"other\"",
        ),
        (doc(r#""version": 1,"#), "no \"format\" key"),
        (doc(r#""format": "preload-groom","#), "no \"version\" key"),
        (
            doc(r#""format": "preload-groom", "version": 1, "width": [1],"#),
            "unknown field `width`",
        ),
        (
            doc(r#""format": "preload-groom", "version": 1, "up_axis": "X","#),
            "unknown variant `X`",
        ),
        ("[1, 2".to_string(), "line 1"),
        (" \n".to_string(), "empty file"),
    ];
    for (text, fragment) in cases {
        let e = json::read_str(&text).unwrap_err();
        assert!(matches!(e, GroomError::Malformed { .. }), "{e}");
        assert!(e.to_string().contains(fragment), "'{fragment}' not in: {e}");
    }
}

#[test]
fn json_values_are_validated() {
    let e = json::read_str(
        r#"{"format": "preload-groom", "version": 1, "curve_vertex_counts": [3],
            "points": [[0, 0, 0], [0, 1, 0], [0, 2, 0]], "widths": [1, -1, 1]}"#,
    )
    .unwrap_err();
    common::assert_invalid_at(&e, Some(0), Some(1));
}

#[test]
fn obj_round_trip_is_bit_exact_for_points() {
    let g = awkward_groom();
    let text = obj::write_string(&g).unwrap();
    let back = obj::read_str(&text).unwrap();
    let expected = Groom::from_curves(g.curve_vertex_counts.clone(), g.points.clone());
    assert_eq!(back, expected);
    assert_eq!(bits(&back), bits(&expected));
    let lost = unstorable_data(Format::Obj, &g);
    for item in ["widths", "primvar 'map'", "rest_points", "pinned"] {
        assert!(lost.iter().any(|l| l == item), "{item} not in {lost:?}");
    }
    assert!(lost.iter().any(|l| l.starts_with("up axis Z")));
    assert!(lost.iter().any(|l| l.starts_with("units_per_meter")));
}

#[test]
fn obj_reader_handles_the_statements_of_the_format() {
    let text = "\
# a comment
o hair
v 0 0 0
v 0 1 0
v 0 2 0.5 1.0
vn 0 1 0
vt 0.5 0.5
v 1 0 0 # trailing comment
v 1 1 0
v 1 2 \\
  0.5
g strands
s off
l 1/1 2/1 3/1
usemtl hair
f 1 2 3
l -3 -2 -1
l 1 2 5 6
";
    let g = obj::read_str(text).unwrap();
    assert_eq!(g.curve_vertex_counts, vec![3, 3, 4]);
    assert_eq!(g.points[2], [0.0, 2.0, 0.5]);
    assert_eq!(
        &g.points[3..6],
        &[[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 2.0, 0.5]]
    );
    assert_eq!(g.points[8], [1.0, 1.0, 0.0]);
}

#[test]
fn obj_errors_give_the_line() {
    let cases = [
        (
            "v 0 0 0\nv 0 1 0\nv 0 2 0\nl 1 2 4\n",
            "line 4: vertex index 4 is out of range",
        ),
        ("v 0 0 0\nl 0 1\n", "line 2: vertex index 0"),
        ("v 0 0 0\nl -2 -1\n", "line 2: relative vertex index -2"),
        ("v 0 0\n", "line 1: vertex has 2 coordinates"),
        ("v 0 zero 0\n", "line 1: bad vertex coordinate 'zero'"),
        ("v 0 0 0\nl 1 x\n", "line 2: bad vertex index 'x'"),
        ("v 0 0 0\nl\n", "line 2: 'l' without vertex indices"),
        ("v 0 0 0\nf 1 1 1\n", "no polylines"),
        ("", "no polylines"),
    ];
    for (text, fragment) in cases {
        let e = obj::read_str(text).unwrap_err();
        assert!(matches!(e, GroomError::Malformed { .. }), "{e}");
        assert!(e.to_string().contains(fragment), "'{fragment}' not in: {e}");
    }
    let e = obj::read_str("v 0 0 0\nv 0 1 0\nv nan 2 0\nl 1 2 3\n").unwrap_err();
    common::assert_invalid_at(&e, Some(0), Some(2));
}
