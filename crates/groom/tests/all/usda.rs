//! The `.usda` reader and writer.

use crate::common;
use preload_groom::{CurveGroup, Groom, UpAxis, usda};

fn err_text(r: preload_groom::Result<Groom>) -> String {
    r.expect_err("should fail").to_string()
}

#[test]
fn full_groom_round_trips_with_f32_points_and_f64_rest_points() {
    let mut g = common::small_full_groom();
    // Rest points that f32 cannot hold: the writer keeps them as point3d.
    g.rest_points.as_mut().unwrap()[1] = [0.1, 1.0 / 3.0, 1e-9];
    g.rest_points.as_mut().unwrap()[4] = [1e20, -1e-300, 123456789.0];
    g.rest_points.as_mut().unwrap()[5] = [f64::MAX / 4.0, 5e-324, -2.5e15];
    let text = usda::write_string(&g).unwrap();
    assert!(
        text.contains("point3d[] primvars:preload:restPoints"),
        "{text}"
    );
    assert!(text.contains("bool[] primvars:preload:pinned"), "{text}");
    assert!(text.contains("uniform token type = \"linear\""), "{text}");
    let back = usda::read_str(&text).unwrap();
    let mut expected = common::rounded_to_f32(&g);
    expected.rest_points = g.rest_points.clone();
    assert_eq!(back, expected);
    // A second round trip of what was read is exact.
    assert_eq!(
        usda::read_str(&usda::write_string(&back).unwrap()).unwrap(),
        back
    );
}

#[test]
fn stage_metadata_round_trips() {
    for units in [
        1.0,
        100.0,
        1000.0,
        3.0,
        7.0,
        39.37007874015748,
        0.3048,
        1e-3,
        12.345,
    ] {
        for up in [UpAxis::Y, UpAxis::Z] {
            let mut g = common::small_full_groom();
            g.units_per_meter = units;
            g.up_axis = up;
            let back = usda::read_str(&usda::write_string(&g).unwrap()).unwrap();
            assert_eq!(back.units_per_meter, units);
            assert_eq!(back.up_axis, up);
        }
    }
}

const MINIMAL: &str = r#"#usda 1.0
def BasisCurves "Hair"
{
    uniform token type = "linear"
    int[] curveVertexCounts = [3]
    point3f[] points = [(0, 0, 0), (0, 1, 0), (0, 2, 1)]
}
"#;

#[test]
fn usd_fallbacks_for_absent_metadata() {
    let g = usda::read_str(MINIMAL).unwrap();
    // USD's fallbacks: upAxis Y, metersPerUnit 0.01 (centimetres).
    assert_eq!(g.up_axis, UpAxis::Y);
    assert_eq!(g.units_per_meter, 100.0);
    assert_eq!(
        g.groups,
        vec![CurveGroup {
            name: "/Hair".into(),
            curves: 1
        }]
    );
    assert_eq!(
        g.points,
        vec![[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 2.0, 1.0]]
    );
    assert!(g.widths.is_none() && g.primvars.is_empty() && g.rest_points.is_none());
}

#[test]
fn multi_prim_file_becomes_groups_and_is_written_back_in_order() {
    let path = common::fixtures().join("two_prims.usda");
    let g = preload_groom::read(&path).unwrap();
    assert_eq!(
        g.groups,
        vec![
            CurveGroup {
                name: "/Character/Groom/Bangs".into(),
                curves: 2
            },
            CurveGroup {
                name: "/Character/Groom/Back".into(),
                curves: 1
            },
        ]
    );
    assert_eq!(g.curve_vertex_counts, vec![3, 4, 3]);
    assert_eq!(g.up_axis, UpAxis::Z);
    assert_eq!(g.units_per_meter, 100.0);
    // Constant widths expand to every vertex of the prim; uniform primvars to every curve.
    let w = g.widths.as_ref().unwrap();
    assert!(w[..7].iter().all(|&x| x == f64::from(0.01_f32)));
    assert_eq!(w[7..], [0.02_f32, 0.015, 0.01].map(f64::from));
    assert_eq!(
        g.primvars["preload:map"],
        vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.25, 0.5, 0.75]
    );
    // Colour primvars are not read; class and inactive prims are skipped.
    assert_eq!(g.primvars.len(), 1);

    let text = usda::write_string(&g).unwrap();
    let bangs = text.find("def BasisCurves \"Bangs\"").unwrap();
    let back = text.find("def BasisCurves \"Back\"").unwrap();
    assert!(bangs < back, "{text}");
    assert!(text.contains("def Xform \"Character\""), "{text}");
    assert_eq!(usda::read_str(&text).unwrap(), g);
}

#[test]
fn groom_without_groups_round_trips_without_groups() {
    let g = common::small_full_groom();
    let text = usda::write_string(&g).unwrap();
    assert!(text.contains("def Xform \"Groom\""));
    assert!(text.contains("def BasisCurves \"Hair\""));
    assert!(text.contains("defaultPrim = \"Groom\""));
    assert!(usda::read_str(&text).unwrap().groups.is_empty());
}

#[test]
fn groups_that_cannot_keep_their_order_are_refused() {
    let mut g = common::small_full_groom();
    g.curve_vertex_counts = vec![3, 2, 2];
    g.curve_vertex_counts = vec![3, 4];
    let groups = |names: &[&str]| {
        names
            .iter()
            .map(|n| CurveGroup {
                name: n.to_string(),
                curves: 1,
            })
            .collect::<Vec<_>>()
    };
    g.groups = groups(&["/A/x", "/B/y"]);
    usda::write_string(&g).unwrap();
    g.groups = groups(&["/A/x", "/A/x"]);
    assert!(err_text(usda::write_string(&g).map(|_| Groom::default())).contains("two groups"));
    g.groups = groups(&["not a path", "/B"]);
    assert!(err_text(usda::write_string(&g).map(|_| Groom::default())).contains("prim path"));
    let mut three = common::small_full_groom();
    three.curve_vertex_counts = vec![3, 2, 2];
    three.points[4] = [1.0, 0.5, 0.0];
    three.widths = None;
    three.primvars.clear();
    three.rest_points = None;
    three.pinned = None;
    three.points = vec![
        [0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 2.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 2.0, 0.0],
        [2.0, 0.0, 0.0],
        [2.0, 1.0, 0.0],
        [2.0, 2.0, 0.0],
    ];
    three.curve_vertex_counts = vec![3, 3, 3];
    three.groups = groups(&["/A/x", "/B/y", "/A/z"]);
    assert!(err_text(usda::write_string(&three).map(|_| Groom::default())).contains("depth-first"));
}

#[test]
fn primvar_names_are_checked_on_write() {
    let mut g = common::small_full_groom();
    let map = g.primvars.remove("map").unwrap();
    g.primvars.insert("preload:restPoints".into(), map.clone());
    assert!(err_text(usda::write_string(&g).map(|_| Groom::default())).contains("collides"));
    g.primvars.clear();
    g.primvars.insert("bad name".into(), map);
    assert!(
        err_text(usda::write_string(&g).map(|_| Groom::default()))
            .contains("not a valid USD property name")
    );
}

fn with_attributes(attributes: &str) -> String {
    format!(
        r#"#usda 1.0
def BasisCurves "Hair"
{{
    uniform token type = "linear"
    int[] curveVertexCounts = [3, 3]
    point3f[] points = [(0, 0, 0), (0, 1, 0), (0, 2, 1), (1, 0, 0), (1, 1, 0), (1, 2, 1)]
{attributes}
}}
"#
    )
}

#[test]
fn interpolation_is_expanded_or_inferred() {
    let g = usda::read_str(&with_attributes(
        r#"    float[] primvars:c = [0.5] (interpolation = "constant")
    float[] primvars:u = [1, 2] (interpolation = "uniform")
    double[] primvars:v = [0, 1, 2, 3, 4, 5] (interpolation = "varying")
    float[] primvars:guess_uniform = [7, 8]
    float[] primvars:guess_vertex = [0, 0, 0, 1, 1, 1]
    float primvars:scalar = 3
    float[] primvars:indexed = [10, 20] (interpolation = "vertex")
    int[] primvars:indexed:indices = [0, 0, 1, 1, 0, 1]
    int[] primvars:preload:pinned = [1, 0, 0, 1, 1, 0]
    texCoord2f[] primvars:st = [(0, 0), (1, 1)] (interpolation = "uniform")"#,
    ))
    .unwrap();
    assert_eq!(g.primvars["c"], vec![0.5; 6]);
    assert_eq!(g.primvars["u"], vec![1.0, 1.0, 1.0, 2.0, 2.0, 2.0]);
    assert_eq!(g.primvars["v"], vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    assert_eq!(
        g.primvars["guess_uniform"],
        vec![7.0, 7.0, 7.0, 8.0, 8.0, 8.0]
    );
    assert_eq!(
        g.primvars["guess_vertex"],
        vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    );
    assert_eq!(g.primvars["scalar"], vec![3.0; 6]);
    assert_eq!(
        g.primvars["indexed"],
        vec![10.0, 10.0, 20.0, 20.0, 10.0, 20.0]
    );
    assert!(!g.primvars.contains_key("indexed:indices") && !g.primvars.contains_key("st"));
    assert_eq!(g.pinned, Some(vec![true, false, false, true, true, false]));
}

#[test]
fn primvars_widths_take_precedence_over_widths() {
    let g = usda::read_str(&with_attributes(
        r#"    float[] widths = [1, 1, 1, 1, 1, 1]
    float[] primvars:widths = [2, 3] (interpolation = "uniform")"#,
    ))
    .unwrap();
    assert_eq!(g.widths, Some(vec![2.0, 2.0, 2.0, 3.0, 3.0, 3.0]));
    assert!(g.primvars.is_empty());
}

#[test]
fn time_sampled_points_give_the_earliest_sample() {
    let g = usda::read_str(
        r#"#usda 1.0
def BasisCurves "Hair"
{
    uniform token type = "linear"
    int[] curveVertexCounts = [3]
    point3f[] points.timeSamples = {
        24: [(9, 0, 0), (9, 1, 0), (9, 2, 0)],
        1: [(0, 0, 0), (0, 1, 0), (0, 2, 0)],
    }
}
"#,
    )
    .unwrap();
    assert_eq!(g.points[2], [0.0, 2.0, 0.0]);
}

#[test]
fn wrong_primvar_lengths_name_the_prim() {
    let e = err_text(usda::read_str(&with_attributes(
        r#"    float[] primvars:m = [0, 1, 2] (interpolation = "vertex")"#,
    )));
    assert!(
        e.contains("prim /Hair")
            && e.contains("primvars:m has 3 values, but vertex interpolation needs 6"),
        "{e}"
    );
    let e = err_text(usda::read_str(&with_attributes(
        r#"    float[] primvars:m = [0, 1, 2, 4]"#,
    )));
    assert!(e.contains("no interpolation metadata"), "{e}");
    let e = err_text(usda::read_str(&with_attributes(
        r#"    point3d[] primvars:preload:restPoints = [(0, 0, 0)] (interpolation = "vertex")"#,
    )));
    assert!(e.contains("has 1 values but there are 6 points"), "{e}");
    let e = err_text(usda::read_str(&with_attributes(
        r#"    float[] primvars:m = [0, 1, 2, 4, 5, 6] (interpolation = "vertex"
        elementSize = 2)"#,
    )));
    assert!(e.contains("elementSize"), "{e}");
}

#[test]
fn only_linear_open_curves_in_one_layer_are_read() {
    let e = err_text(usda::read_str(&MINIMAL.replace("linear", "cubic")));
    assert!(e.contains("only linear"), "{e}");
    let e = err_text(usda::read_str(
        &MINIMAL.replace("    uniform token type = \"linear\"\n", ""),
    ));
    assert!(e.contains("fallback is cubic"), "{e}");
    let e = err_text(usda::read_str(&MINIMAL.replace(
        "uniform token type = \"linear\"",
        "uniform token type = \"linear\"\n    uniform token wrap = \"periodic\"",
    )));
    assert!(e.contains("wrap 'periodic'"), "{e}");
    let e = err_text(usda::read_str(&MINIMAL.replace(
        "#usda 1.0\n",
        "#usda 1.0\n(\n    subLayers = [@other.usda@]\n)\n",
    )));
    assert!(e.contains("subLayers"), "{e}");
    let e = err_text(usda::read_str(&MINIMAL.replace(
        "def BasisCurves \"Hair\"\n",
        "def BasisCurves \"Hair\" (\n    references = @groom.usda@</Hair>\n)\n",
    )));
    assert!(
        e.contains("references") && e.contains("usdcat --flatten"),
        "{e}"
    );
    let e = err_text(usda::read_str("#usda 1.0\ndef Xform \"World\"\n{\n}\n"));
    assert!(e.contains("no linear BasisCurves prims"), "{e}");
    let e = err_text(usda::read_str(&MINIMAL.replace("[3]", "[2]")));
    assert!(e.contains("sum to 2 but there are 3 points"), "{e}");
    let e = err_text(usda::read_str(&MINIMAL.replace("[3]", "[-3]")));
    assert!(e.contains("negative"), "{e}");
}

#[test]
fn prims_must_carry_the_same_optional_data() {
    let text = r#"#usda 1.0
def BasisCurves "A"
{
    uniform token type = "linear"
    int[] curveVertexCounts = [3]
    point3f[] points = [(0, 0, 0), (0, 1, 0), (0, 2, 1)]
    float[] widths = [1, 1, 1]
}
def BasisCurves "B"
{
    uniform token type = "linear"
    int[] curveVertexCounts = [3]
    point3f[] points = [(1, 0, 0), (1, 1, 0), (1, 2, 1)]
}
"#;
    let e = err_text(usda::read_str(text));
    assert!(e.contains("prim /B") && e.contains("same"), "{e}");
}

#[test]
fn values_are_validated_after_parsing() {
    let e = usda::read_str(&MINIMAL.replace("(0, 2, 1)", "(0, inf, 1)")).unwrap_err();
    common::assert_invalid_at(&e, Some(0), Some(2));
    let e = usda::read_str(&MINIMAL.replace("(0, 2, 1)", "(0, nan, 1)")).unwrap_err();
    common::assert_invalid_at(&e, Some(0), Some(2));
    let e = err_text(usda::read_str(&MINIMAL.replace("(0, 2, 1)", "(0, 2, 1")));
    assert!(e.contains("USD text parse error at line"), "{e}");
}

#[test]
fn update_keeps_the_rest_of_the_file() {
    let path = common::fixtures().join("two_prims.usda");
    let original = std::fs::read_to_string(&path).unwrap();
    let mut g = preload_groom::read(&path).unwrap();
    g.rest_points = Some(
        g.points
            .iter()
            .map(|p| [p[0] + 0.1, p[1], p[2] - 1e-9])
            .collect(),
    );
    let mut pinned = vec![false; g.vertex_count()];
    pinned[0] = true;
    g.pinned = Some(pinned);
    g.primvars.insert(
        "weight".into(),
        (0..g.vertex_count()).map(|i| i as f64).collect(),
    );
    let text = usda::update_string(&original, &g).unwrap();
    // Everything the groom does not describe is still there.
    for kept in [
        "def Mesh \"Head\"",
        "faceVertexIndices",
        "color3f[] primvars:displayColor",
        "class \"Template\"",
        "def BasisCurves \"Inactive\"",
        "Hand-written test groom",
    ] {
        assert!(text.contains(kept), "{kept} lost:\n{text}");
    }
    // Unchanged attributes keep their authored interpolation.
    assert!(text.contains("interpolation = \"constant\""), "{text}");
    assert!(text.contains("interpolation = \"uniform\""), "{text}");
    assert!(
        text.contains("point3d[] primvars:preload:restPoints"),
        "{text}"
    );
    assert_eq!(usda::read_str(&text).unwrap(), g);

    // Changed widths are re-authored per vertex; removed primvars disappear.
    let mut h = usda::read_str(&text).unwrap();
    h.widths.as_mut().unwrap()[0] = 0.5;
    h.primvars.remove("weight");
    h.rest_points = None;
    let text2 = usda::update_string(&text, &h).unwrap();
    assert!(
        !text2.contains("primvars:weight") && !text2.contains("restPoints"),
        "{text2}"
    );
    assert_eq!(usda::read_str(&text2).unwrap(), h);
}

#[test]
fn update_refuses_a_groom_with_other_curves() {
    let path = common::fixtures().join("two_prims.usda");
    let original = std::fs::read_to_string(&path).unwrap();
    let mut g = preload_groom::read(&path).unwrap();
    g.remove_strands(&[1]);
    let e = usda::update_string(&original, &g).unwrap_err().to_string();
    assert!(e.contains("no longer match"), "{e}");
    let other = common::small_full_groom();
    let e = usda::update_string(&original, &other)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no longer match"), "{e}");
}

#[test]
fn update_file_rewrites_in_place_atomically() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("groom.usda");
    let g = common::small_full_groom();
    usda::write_string(&g)
        .map(|t| std::fs::write(&path, t))
        .unwrap()
        .unwrap();
    let mut moved = g.clone();
    moved.points[6][2] = -0.75;
    moved.units_per_meter = 100.0;
    moved.up_axis = UpAxis::Z;
    usda::update_file(&path, &moved, &path).unwrap();
    assert_eq!(
        preload_groom::read(&path).unwrap(),
        common::rounded_to_f32(&moved)
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    let e = usda::update_file(&dir.path().join("missing.usda"), &g, &path).unwrap_err();
    assert!(e.to_string().contains("missing.usda"), "{e}");
}

#[test]
fn metres_per_unit_out_of_range_is_reported_as_written() {
    for (value, shown) in [
        ("0", "got 0e0"),
        ("-0.01", "got -1e-2"),
        ("1e-320", "got 1e-320"),
    ] {
        let text = MINIMAL.replace(
            "#usda 1.0\n",
            &format!("#usda 1.0\n(\n    metersPerUnit = {value}\n)\n"),
        );
        let e = usda::read_str(&text).unwrap_err().to_string();
        assert!(
            e.contains("metersPerUnit must be finite and positive") && e.contains(shown),
            "{value}: {e}"
        );
    }
}

/// usd-core writes identifiers in UTF-8 (`crème`); they read, and round-trip through our
/// writer. What the reader does not keep (a Mesh, a colour primvar, a uniform primvar's
/// interpolation) is listed in the read report instead of dropped silently.
#[test]
fn utf8_identifiers_read_and_what_is_not_read_is_reported() {
    let text = r#"#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1.0
)

def BasisCurves "Hair" (
    doc = "a note with a crème string: not an identifier"
)
{
    uniform token type = "linear"
    int[] curveVertexCounts = [3]
    point3f[] points = [(0, 0, 0), (0, -1, 0), (0, -2, 0)]
    float[] primvars:crème = [1, 2, 3] (
        interpolation = "vertex"
    )
    color3f[] primvars:displayColor = [(1, 0, 0)] (
        interpolation = "constant"
    )
    float[] primvars:uni = [5] (
        interpolation = "uniform"
    )
}

def Mesh "Body"
{
}
"#;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.usda");
    std::fs::write(&path, text).unwrap();
    let (groom, report) =
        preload_groom::read_with(&path, &preload_groom::ReadOptions::default()).unwrap();
    assert_eq!(groom.primvars["crème"], vec![1.0, 2.0, 3.0]);
    assert_eq!(groom.primvars["uni"], vec![5.0; 3]);
    let notes = report.not_read.join("\n");
    assert!(notes.contains("prim /Body (Mesh)"), "{notes}");
    assert!(notes.contains("primvars:displayColor"), "{notes}");
    assert!(
        notes.contains("uniform interpolation of primvars:uni"),
        "{notes}"
    );
    let out = dir.path().join("out.usda");
    preload_groom::write(&groom, &out).unwrap();
    let back = preload_groom::read(&out).unwrap();
    assert_eq!(back.primvars["crème"], vec![1.0, 2.0, 3.0]);
}
