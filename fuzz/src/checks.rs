//! The checks the fuzz targets run (`fuzz_targets/*.rs`), one function per target.
//!
//! This file has no libFuzzer dependency: the replay test `crates/pipeline/tests/fuzz_replay.rs`
//! includes it (`#[path]`) and runs the same checks on every committed regression input
//! (`fixtures/fuzz/<target>/`), the malformed groom corpus and the seed corpora, in CI, without
//! cargo-fuzz or nightly. A check panics only when the invariant breaks: every input must give a
//! value (a valid groom, configuration, scene or mesh) or an error.

use std::path::Path;

use preload_groom::{Format, ReadOptions, read_bytes};

/// Read `data` as a groom of `format`, with both degenerate-strand policies; a groom that
/// reads must pass [`preload_groom::Groom::validate`] and have strands. Returns whether the read
/// with the default options (degenerate strands are an error) gave a groom.
pub fn check_groom(format: Format, data: &[u8]) -> bool {
    let mut read = false;
    for drop_degenerate in [false, true] {
        let options = ReadOptions {
            drop_degenerate,
            ..ReadOptions::default()
        };
        if let Ok((groom, _report)) = read_bytes(format, data, &options) {
            if let Err(e) = groom.validate() {
                panic!("{format}: read returned a groom that fails validation: {e}");
            }
            assert!(
                groom.strand_count() > 0,
                "{format}: read returned no strands"
            );
            read |= !drop_degenerate;
        }
    }
    read
}

/// Feed `data` to the configuration parser twice: as the text of a TOML configuration file, and
/// as `--set` override lines (one per line of the input, without a file). A configuration that
/// loads prints as TOML that loads back identically. Returns whether either gave a configuration.
pub fn check_config(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    let file = preload_pipeline::Config::from_text(Some((text, Path::new("fuzz.toml"))), &[]);
    if let Ok(config) = &file {
        round_trip(config);
    }
    let overrides: Vec<String> = text.lines().map(str::to_string).collect();
    let set = preload_pipeline::Config::from_text(None, &overrides);
    if let Ok(config) = &set {
        round_trip(config);
    }
    file.is_ok() || set.is_ok()
}

/// The printed configuration loads back identically.
fn round_trip(config: &preload_pipeline::Config) {
    let printed = config.to_toml();
    let back =
        preload_pipeline::Config::from_text(Some((&printed, Path::new("printed.toml"))), &[])
            .unwrap_or_else(|e| panic!("printed config does not load back: {e}\n{printed}"));
    assert_eq!(
        &back, config,
        "printed config loads back differently:\n{printed}"
    );
}

/// A unit tetrahedron, which the `scene` target hands to every mesh collider instead of
/// reading the file the input names.
pub fn tetrahedron() -> preload_qp::TriangleMesh {
    preload_qp::TriangleMesh {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    }
}

/// Parse `data` as a collider scene (TOML) without touching the disk: mesh colliders get
/// [`tetrahedron`]. A scene that parses answers a signed-distance query. Returns whether it
/// parsed.
pub fn check_scene(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    let mut mesh = |_: &Path| Ok(tetrahedron());
    if let Ok(scene) = preload_qp::Scene::from_toml_str_with(
        text,
        Path::new("/fuzz"),
        Path::new("fuzz.toml"),
        &mut mesh,
    ) {
        if let Some((index, d)) = scene.closest([0.25, 0.25, 0.25]) {
            assert!(index < scene.colliders.len());
            assert!(!d.distance.is_nan(), "signed distance is NaN");
        }
        return true;
    }
    false
}

/// Parse `data` as an OBJ triangle mesh (a mesh collider's file): a mesh that parses has
/// triangles, all indexing its vertices. Returns whether it parsed.
pub fn check_obj_triangles(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    if let Ok(mesh) = preload_qp::parse_obj_triangles(text, Path::new("fuzz.obj")) {
        assert!(!mesh.triangles.is_empty());
        let n = mesh.vertices.len();
        assert!(
            mesh.triangles.iter().flatten().all(|&i| (i as usize) < n),
            "triangle index out of range"
        );
        return true;
    }
    false
}

/// Parse `data` as a motion file (TOML, `preload simulate --motion`): a motion that parses is
/// valid and gives a finite rigid transform at every time sampled. Returns whether it parsed.
pub fn check_motion(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    let Ok(motion) = preload_pipeline::parse_motion(text, Path::new("fuzz.toml")) else {
        return false;
    };
    let motion = motion.with_default_pivot([0.0; 3], [0.0, 1.0, 0.0]);
    assert!(
        motion.validate().is_ok(),
        "a parsed motion fails validation"
    );
    for t in [0.0, 0.05, 0.5, 1.0, 10.0, 1e6] {
        let pose = motion.at(t);
        let p = pose.apply(&[0.1, 0.2, 0.3]);
        assert!(p.iter().all(|x| x.is_finite()), "motion at {t} s: {p:?}");
    }
    true
}

/// Parse `data` as a farm shard (JSON, `run --strands` / `verify --strands`): a shard that
/// reads passed its digest and its validation, and encodes again to a document that reads
/// back equal. Returns whether it read.
pub fn check_shard(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    let Ok(shard) = preload_pipeline::shard::Shard::from_text(text, "fuzz.json") else {
        return false;
    };
    let mut again = shard.clone();
    let bytes = again.encode().expect("a shard that read encodes");
    let back = preload_pipeline::shard::Shard::from_text(
        std::str::from_utf8(&bytes).expect("UTF-8"),
        "again.json",
    )
    .unwrap_or_else(|e| panic!("a shard encoded again does not read: {e}"));
    assert_eq!(
        back.digest, shard.digest,
        "the digest changed on encoding again"
    );
    true
}
