//! The collider scene file: parsing, path resolution, and errors that name file, table and key.

use std::path::{Path, PathBuf};

use preload_qp::{Scene, SceneError};

fn fixtures() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/colliders"
    ))
}

fn parse(text: &str) -> Result<Scene, SceneError> {
    Scene::from_toml_str(text, &fixtures(), Path::new("scene.toml"))
}

fn error(text: &str) -> String {
    parse(text).expect_err("should be rejected").to_string()
}

/// The error of `text`, which must mention every one of `parts`.
fn error_mentions(text: &str, parts: &[&str]) {
    let e = error(text);
    for part in parts {
        assert!(e.contains(part), "{part:?} not in: {e}");
    }
}

#[test]
fn every_kind_parses_with_its_keys_and_default_offset() {
    let scene = parse(
        r#"
[[collider]]
kind = "sphere"
center = [0.0, 1.0, 0.0]
radius = 0.5

[[collider]]
kind = "capsule"
a = [0, 0, 0]
b = [0, 1, 0]
radius = 0.1
offset = 0.01

[[collider]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 2.0, 0.0]

[[collider]]
kind = "mesh"
path = "../grooms/sintel/sintel_head.obj"
orientation = "as-given"
offset = 0.1
"#,
    )
    .unwrap();
    let kinds: Vec<&str> = scene.colliders.iter().map(|c| c.kind()).collect();
    assert_eq!(kinds, ["sphere", "capsule", "plane", "mesh"]);
    let offsets: Vec<f64> = scene.colliders.iter().map(|c| c.offset()).collect();
    assert_eq!(offsets, [0.0, 0.01, 0.0, 0.1]);
    // The sphere: distance from its centre minus the radius.
    let d = scene.colliders[0].signed_distance([0.0, 3.0, 0.0]);
    assert!((d.distance - 1.5).abs() < 1e-15);
    // The plane's normal was normalised; the mesh was read relative to `base`.
    assert!((scene.colliders[2].signed_distance([0.0, 2.0, 0.0]).distance - 2.0).abs() < 1e-15);
    assert_eq!(scene.colliders[3].mesh_info().unwrap().triangles, 5952);
}

#[test]
fn fixtures_load_and_resolve_mesh_paths_against_their_folder() {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(fixtures()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(!scene.is_empty(), "{} has no collider", path.display());
            assert_eq!(scene.source.as_deref(), Some(path.as_path()));
            names.push(path.file_name().unwrap().to_string_lossy().into_owned());
        }
    }
    names.sort();
    assert_eq!(
        names,
        ["head_sphere.toml", "primitives.toml", "sintel_bust.toml"]
    );
    let bust = Scene::load(&fixtures().join("sintel_bust.toml")).unwrap();
    assert_eq!(bust.colliders[0].mesh_info().unwrap().boundary_edges, 148);
}

#[test]
fn an_empty_file_is_an_empty_scene() {
    assert!(parse("").unwrap().is_empty());
    assert!(parse("collider = []").unwrap().is_empty());
}

#[test]
fn errors_name_the_table_and_the_key() {
    let one = |body: &str| {
        format!(
            "[[collider]]\nkind = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\n\n[[collider]]\n{body}"
        )
    };
    let e = error(&one("kind = \"sphere\"\ncenter = [0, 0, 0]\nradius = 0"));
    assert!(
        e.starts_with("scene.toml: [[collider]] #2, key `radius`:"),
        "{e}"
    );
    error_mentions(
        &one("kind = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nradiu = 2"),
        &["[[collider]] #2", "unknown field `radiu`"],
    );
    error_mentions(
        &one("kind = \"sphere\"\ncenter = [0, 0, 0]"),
        &["[[collider]] #2, key `radius`: missing"],
    );
    // Required and optional keys are told apart.
    error_mentions(
        &one("kind = \"mesh\""),
        &["key `path`: missing: kind = \"mesh\" needs `path` (optional: `orientation`, `offset`)"],
    );
    error_mentions(
        &one("kind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]\nradius = 1"),
        &["[[collider]] #2, key `radius`: not a key of kind = \"plane\""],
    );
    error_mentions(
        &one("kind = \"cube\"\ncenter = [0, 0, 0]"),
        &["[[collider]] #2", "cube"],
    );
    error_mentions(
        &one("center = [0, 0, 0]\nradius = 1"),
        &["[[collider]] #2", "missing field `kind`"],
    );
    error_mentions(
        &one("kind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 0]"),
        &["#2, key `normal`: must be nonzero"],
    );
    error_mentions(
        &one("kind = \"capsule\"\na = [0, 0, 0]\nb = [0, 1, 0]\nradius = 1\noffset = -1"),
        &["#2, key `offset`"],
    );
    // A shape error names the line (9 of the file) and shows the key.
    error_mentions(
        &one("kind = \"sphere\"\ncenter = [0, 0]\nradius = 1"),
        &["[[collider]] #2", "line 8", "center = [0, 0]"],
    );
}

#[test]
fn mesh_errors_name_the_resolved_path() {
    error_mentions(
        "[[collider]]\nkind = \"mesh\"\npath = \"missing.obj\"\n",
        &["[[collider]] #1, key `path`", "missing.obj"],
    );
    // A point cloud: no faces.
    error_mentions(
        "[[collider]]\nkind = \"mesh\"\npath = \"../grooms/curlycue/swatch_scalp.obj\"\n",
        &["swatch_scalp.obj", "no faces"],
    );
    error_mentions(
        "[[collider]]\nkind = \"mesh\"\npath = \"x.obj\"\norientation = \"sideways\"\n",
        &["sideways"],
    );
}

#[test]
fn top_level_and_syntax_errors() {
    let e = error("colliders = []");
    assert!(
        e.starts_with("scene.toml: ") && e.contains("unknown field `colliders`"),
        "{e}"
    );
    let e = error("collider = 3");
    assert!(
        e.starts_with("scene.toml: ") && e.contains("collider = 3"),
        "{e}"
    );
    let e = error("[[collider]\nkind = 1");
    assert!(e.starts_with("scene.toml: "), "{e}");
    let e = Scene::load(Path::new("/nonexistent/scene.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/nonexistent/scene.toml:"), "{e}");
}

#[test]
fn closest_collider_is_the_deepest() {
    let scene = parse(
        "[[collider]]\nkind = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\n\n\
         [[collider]]\nkind = \"plane\"\npoint = [0, 0.5, 0]\nnormal = [0, 1, 0]\n",
    )
    .unwrap();
    // Inside both: the sphere by 0.9, the plane by 0.4.
    let (index, d) = scene.closest([0.0, 0.1, 0.0]).unwrap();
    assert_eq!(index, 0);
    assert!((d.distance + 0.9).abs() < 1e-15);
    let (index, d) = scene.closest([0.0, 3.0, 0.0]).unwrap();
    assert_eq!(index, 0);
    assert!((d.distance - 2.0).abs() < 1e-15);
    let (index, _) = scene.closest([5.0, 0.6, 0.0]).unwrap();
    assert_eq!(index, 1);
    assert!(Scene::empty().closest([0.0; 3]).is_none());
}

#[test]
fn meshes_can_come_from_a_callback_instead_of_the_disk() {
    let tetrahedron = preload_qp::TriangleMesh {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    };
    let mut asked = Vec::new();
    let text = "[[collider]]\nkind = \"mesh\"\npath = \"no_such_file.obj\"\n";
    let scene = Scene::from_toml_str_with(
        text,
        Path::new("/base"),
        Path::new("scene.toml"),
        &mut |p: &Path| {
            asked.push(p.to_path_buf());
            Ok(tetrahedron.clone())
        },
    )
    .unwrap();
    assert_eq!(asked, [PathBuf::from("/base/no_such_file.obj")]);
    assert_eq!(scene.colliders.len(), 1);
    // A point inside the tetrahedron is inside the collider.
    let (_, d) = scene.closest([0.1, 0.1, 0.1]).unwrap();
    assert!(d.distance < 0.0, "{}", d.distance);
    // The callback's error is the scene's mesh error, naming the scene file and the table.
    let e = Scene::from_toml_str_with(
        text,
        Path::new("/base"),
        Path::new("scene.toml"),
        &mut |p: &Path| {
            Err(preload_qp::ObjError::Empty {
                path: p.to_path_buf(),
                message: "no faces".into(),
            })
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("scene.toml") && e.contains("#1") && e.contains("no faces"),
        "{e}"
    );
}
