//! Replay of the fuzz inputs (see `fuzz/README.md`), what CI runs instead of fuzzing: every
//! committed regression input under `fixtures/fuzz/<target>/` (crashes, timeouts and
//! out-of-memory inputs the fuzzers found, minimised), the malformed groom corpus
//! `fixtures/format_cases/malformed/` and the seed corpora `fuzz/corpus/<target>/` go through the same
//! entry points and checks as the fuzz targets (`fuzz/src/checks.rs`, included here): each
//! input gives a valid groom (configuration, scene, mesh) or an error, never a panic.

use crate::checks;
use std::path::{Path, PathBuf};

use preload_groom::Format;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Run `target`'s check on `data`; `None` for an unknown target name.
fn check(target: &str, data: &[u8]) -> Option<bool> {
    Some(match target {
        "groom_json" => checks::check_groom(Format::Json, data),
        "groom_obj" => checks::check_groom(Format::Obj, data),
        "groom_hair" => checks::check_groom(Format::Hair, data),
        "groom_tfx" => checks::check_groom(Format::Tfx, data),
        "groom_usda" => checks::check_groom(Format::Usda, data),
        "groom_usdc" => checks::check_groom(Format::Usdc, data),
        "groom_usdz" => checks::check_groom(Format::Usdz, data),
        "groom_abc" => checks::check_groom(Format::Abc, data),
        "config" => checks::check_config(data),
        "scene" => checks::check_scene(data),
        "obj_triangles" => checks::check_obj_triangles(data),
        "motion" => checks::check_motion(data),
        "shard" => checks::check_shard(data),
        _ => return None,
    })
}

/// The files directly in `dir`, sorted (none if it does not exist).
fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.file_name().is_some_and(|n| n != "README.md"))
        .collect();
    files.sort();
    files
}

/// Replay every file of every `<target>/` folder in `dir`; returns (files, of which valid).
fn replay_folders(dir: &Path) -> (usize, usize) {
    let mut counts = (0, 0);
    let mut targets: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    targets.sort();
    for folder in targets {
        let target = folder.file_name().unwrap().to_string_lossy().into_owned();
        for file in files(&folder) {
            let data = std::fs::read(&file).unwrap();
            let valid = check(&target, &data).unwrap_or_else(|| {
                panic!(
                    "{}: the folder names no fuzz target (groom_json, groom_obj, groom_hair, \
                     groom_tfx, groom_usda, config, scene, obj_triangles, motion, shard)",
                    folder.display()
                )
            });
            counts.0 += 1;
            counts.1 += usize::from(valid);
        }
    }
    counts
}

#[test]
fn fuzz_regressions_read_or_fail_cleanly() {
    let (n, valid) = replay_folders(&root().join("fixtures/fuzz"));
    assert!(n > 0, "fixtures/fuzz holds no regression inputs");
    // Every committed regression input was a crash, hang or blow-up that is now an error.
    assert_eq!(
        valid, 0,
        "a regression input now reads as valid: was it a real defect?"
    );
}

#[test]
fn malformed_grooms_fail_cleanly() {
    let mut n = 0;
    for file in files(&root().join("fixtures/format_cases/malformed")) {
        let format = Format::from_path(&file).unwrap();
        let data = std::fs::read(&file).unwrap();
        assert!(
            !checks::check_groom(format, &data),
            "{} reads as a valid groom",
            file.display()
        );
        n += 1;
    }
    assert!(n >= 30, "only {n} malformed grooms");
}

#[test]
fn seed_corpora_read_or_fail_cleanly() {
    let (n, valid) = replay_folders(&root().join("fuzz/corpus"));
    assert!(n >= 50, "only {n} seed inputs");
    // The seeds include real grooms, configurations and scenes, which must still parse.
    assert!(valid >= 15, "only {valid} of {n} seeds are valid");
}

#[test]
fn motion_files_and_shards_have_valid_and_invalid_seeds() {
    for (target, valid_seeds) in [("motion", 2), ("shard", 2)] {
        let folder = root().join("fuzz/corpus").join(target);
        let results: Vec<bool> = files(&folder)
            .iter()
            .map(|f| check(target, &std::fs::read(f).unwrap()).unwrap())
            .collect();
        assert_eq!(
            results.iter().filter(|&&v| v).count(),
            valid_seeds,
            "{target}: {results:?}"
        );
        assert!(results.iter().any(|&v| !v), "{target}: no invalid seed");
    }
}
