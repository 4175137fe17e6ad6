//! Deeply nested `.usda`: 10,000 nested prims or 7,000 nested dictionaries
//! in the layer metadata (~180 KB files) used to overflow the stack inside the USD text parser,
//! which recurses once per level, and abort the process (SIGABRT, exit 134). The reader bounds
//! the nesting before parsing (`preload_groom::usda::MAX_NESTING`) and returns a clean error
//! naming the file and the line.

use preload_groom::{Format, GroomError, ReadOptions, read, read_bytes};

/// `depth` nested `def Xform "a" { ... }` prims, with a valid linear curve at the bottom.
fn nested_prims(depth: usize) -> String {
    let mut s = String::from("#usda 1.0\n(\n    metersPerUnit = 1\n)\n\n");
    for _ in 0..depth {
        s.push_str("def Xform \"a\" {\n");
    }
    s.push_str(
        "def BasisCurves \"Hair\" {\n    uniform token type = \"linear\"\n    int[] \
         curveVertexCounts = [3]\n    point3f[] points = [(0, 0, 0), (0, 0.1, 0), (0, 0.2, 0)]\n}\n",
    );
    for _ in 0..depth {
        s.push_str("}\n");
    }
    s
}

/// `depth` nested `dictionary` values in the layer's `customLayerData`.
fn nested_dictionaries(depth: usize) -> String {
    let mut s = String::from("#usda 1.0\n(\n    customLayerData = {\n");
    for _ in 0..depth {
        s.push_str("dictionary a = {\n");
    }
    for _ in 0..depth {
        s.push_str("}\n");
    }
    s.push_str("    }\n)\n");
    s
}

/// The error for `text` read from a file `name` (as the CLI reads it).
fn read_error(name: &str, text: &str) -> (std::path::PathBuf, GroomError) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    let err = read(&path).expect_err("a deeply nested file must not read");
    (path, err)
}

#[test]
fn ten_thousand_nested_prims_are_a_clean_error() {
    let text = nested_prims(10_000);
    assert!(text.len() > 150_000, "{} bytes", text.len());
    let (path, err) = read_error("deep.usda", &text);
    assert!(matches!(err, GroomError::Malformed { .. }), "{err:?}");
    let message = err.to_string();
    assert!(message.contains(&path.display().to_string()), "{message}");
    // The 201st `{` is on line 5 + 201 (4 header lines, a blank line, one prim per line).
    assert!(message.contains("line 206"), "{message}");
    assert!(message.contains("200"), "{message}");
}

#[test]
fn seven_thousand_nested_dictionaries_are_a_clean_error() {
    let text = nested_dictionaries(7_000);
    assert!(text.len() > 100_000, "{} bytes", text.len());
    let (path, err) = read_error("deep_dict.usda", &text);
    assert!(matches!(err, GroomError::Malformed { .. }), "{err:?}");
    let message = err.to_string();
    assert!(message.contains(&path.display().to_string()), "{message}");
    // `(` on line 2 is level 1, `{` on line 3 level 2, dictionaries from line 4 (level 3) on:
    // level 201 opens on line 202.
    assert!(message.contains("line 202"), "{message}");
}

#[test]
fn nesting_at_the_limit_still_reads() {
    // 197 Xforms, the curve's `{` and its points' `[` and `(` make 200 levels.
    let depth = preload_groom::usda::MAX_NESTING - 3;
    let groom = read_bytes(
        Format::Usda,
        nested_prims(depth).as_bytes(),
        &ReadOptions::default(),
    )
    .expect("200 levels are allowed")
    .0;
    assert_eq!(groom.strand_count(), 1);
    assert_eq!(groom.groups[0].name.matches('/').count(), depth + 1);
    // One more level is refused.
    let err = read_bytes(
        Format::Usda,
        nested_prims(depth + 1).as_bytes(),
        &ReadOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("nest"), "{err}");
}

#[test]
fn brackets_in_strings_comments_and_asset_paths_do_not_count() {
    let open = "{".repeat(300);
    let text = nested_prims(3).replacen(
        "def Xform",
        &format!(
            "# {open}\n/* {open} */\ndef Xform \"{open}\" (\n doc = \"\"\"{open}\n\"\"\"\n \
             customData = {{ asset a = @{open}@ string s = '{open}' string t = '''{open}''' \
             string u = \"\\\"{open}\" }}\n)\n{{\n}}\ndef Xform"
        ),
        1,
    );
    let groom = read_bytes(Format::Usda, text.as_bytes(), &ReadOptions::default())
        .unwrap_or_else(|e| panic!("{e}\n{text}"))
        .0;
    assert_eq!(groom.strand_count(), 1);
}

/// A groom of one strand in the group `/a/a/.../a` with `depth` elements.
fn groom_in_group_of_depth(depth: usize) -> preload_groom::Groom {
    let mut groom = preload_groom::Groom::from_curves(
        vec![3],
        vec![[0.0, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.2, 0.05]],
    );
    groom.groups = vec![preload_groom::CurveGroup {
        name: "/a".repeat(depth),
        curves: 1,
    }];
    groom
}

#[test]
fn the_writer_makes_no_file_the_reader_refuses() {
    // The deepest group the writer accepts reads back.
    let depth = preload_groom::usda::MAX_PRIM_DEPTH;
    let groom = groom_in_group_of_depth(depth);
    let text = preload_groom::usda::write_string(&groom).unwrap();
    let back = preload_groom::usda::read_str(&text).unwrap();
    assert_eq!(back.groups, groom.groups);
    // One element more is an error, not a file (10,000 elements made a 600 MB file).
    let err = preload_groom::usda::write_string(&groom_in_group_of_depth(depth + 1)).unwrap_err();
    assert!(err.to_string().contains("prim path elements"), "{err}");
    assert!(preload_groom::usda::write_string(&groom_in_group_of_depth(10_000)).is_err());
}
