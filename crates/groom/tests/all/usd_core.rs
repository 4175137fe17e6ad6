//! Pixar's own USD (`usd-core` from the Python package index, pinned in
//! `tests/usd_core/requirements.txt`) as the independent check of our USD files, both ways:
//! it opens every `.usdc`, `.usda`, `.usd` and `.usdz` we write and reads back the same
//! counts, points, widths, rest points (point3d[], bit for bit), pins and primvars; and we read
//! the BasisCurves files it writes (crate, text and package) with the same data it reports.
//!
//! The venv is made (once, then reused) under the workspace's `target/py-venv/usd-core` by
//! `.ci/py-venv`; the tests skip, printing why, only when the machine has no `python3`. A pip
//! failure is a test failure.

use crate::common;
use std::path::{Path, PathBuf};
use std::process::Command;

use preload_groom::{CurveGroup, Format, Groom, UpAxis, read, write};
use serde_json::Value;

fn workspace() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

fn script() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/usd_core/check.py"
    ))
}

/// The venv's python with usd-core, or `None` (printed) when there is no python3.
fn usd_python() -> Option<PathBuf> {
    let out = Command::new("bash")
        .arg(workspace().join(".ci/py-venv"))
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/usd_core/requirements.txt"
        ))
        .arg(workspace().join("target/py-venv/usd-core"))
        .output()
        .expect("bash runs .ci/py-venv");
    if out.status.code() == Some(3) {
        println!(
            "skipping the usd-core check: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
        return None;
    }
    assert!(
        out.status.success(),
        ".ci/py-venv failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(PathBuf::from(String::from_utf8(out.stdout).unwrap().trim()))
}

fn run_script(python: &Path, args: &[&std::ffi::OsStr]) -> Value {
    let out = Command::new(python)
        .arg(script())
        .args(args)
        .output()
        .expect("the venv's python runs");
    assert!(
        out.status.success(),
        "check.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("check.py prints JSON")
}

fn vec3s(v: &Value) -> Vec<[f64; 3]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let c = common::f64s(p);
            [c[0], c[1], c[2]]
        })
        .collect()
}

/// The groom usd-core reports for one file: its prims concatenated, one group per prim.
fn groom_of(file: &Value) -> Groom {
    let mut g = Groom {
        up_axis: match file["up_axis"].as_str().unwrap() {
            "Z" => UpAxis::Z,
            _ => UpAxis::Y,
        },
        units_per_meter: 1.0 / file["meters_per_unit"].as_f64().unwrap(),
        ..Groom::default()
    };
    for prim in file["prims"].as_array().unwrap() {
        assert_eq!(prim["type"], "linear");
        assert_eq!(prim["point_type"], "point3f[]");
        let counts: Vec<usize> = prim["counts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_u64().unwrap() as usize)
            .collect();
        g.groups.push(CurveGroup {
            name: prim["path"].as_str().unwrap().to_string(),
            curves: counts.len(),
        });
        g.curve_vertex_counts.extend(counts);
        g.points.extend(vec3s(&prim["points"]));
        if !prim["widths"].is_null() {
            assert_eq!(prim["widths_interpolation"], "vertex");
            g.widths
                .get_or_insert_with(Vec::new)
                .extend(common::f64s(&prim["widths"]));
        }
        if let Some(rest) = prim.get("rest_points") {
            assert_eq!(prim["rest_type"], "point3d[]");
            g.rest_points
                .get_or_insert_with(Vec::new)
                .extend(vec3s(rest));
        }
        if let Some(pinned) = prim.get("pinned") {
            assert_eq!(prim["pinned_type"], "bool[]");
            g.pinned.get_or_insert_with(Vec::new).extend(
                pinned
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|b| b.as_bool().unwrap()),
            );
        }
        for (name, values) in prim["primvars"].as_object().unwrap() {
            g.primvars
                .entry(name.clone())
                .or_default()
                .extend(common::f64s(values));
        }
    }
    g
}

/// What a groom written by us looks like to a reader: f32 points, widths and primvars, the
/// default prim path when it has no groups.
fn as_written(g: &Groom) -> Groom {
    let mut g = common::rounded_to_f32(g);
    if g.groups.is_empty() {
        g.groups = vec![CurveGroup {
            name: "/Groom/Hair".into(),
            curves: g.strand_count(),
        }];
    }
    g
}

fn preload_result(mut g: Groom) -> Groom {
    let rest: Vec<[f64; 3]> = g
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| p.map(|x| x + 1e-9 * (1.0 + (i % 5) as f64) + x * 1e-10))
        .collect();
    g.rest_points = Some(rest);
    let mut pinned = vec![false; g.vertex_count()];
    for r in g.strand_ranges() {
        pinned[r.start] = true;
    }
    g.pinned = Some(pinned);
    g.primvars.insert(
        "preload_compensation".into(),
        (0..g.vertex_count())
            .map(|i| (i % 9) as f64 / 8.0)
            .collect(),
    );
    g
}

#[test]
fn usd_core_reads_every_usd_file_we_write_with_the_same_data() {
    let Some(python) = usd_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut small = common::small_full_groom();
    small.groups = vec![
        CurveGroup {
            name: "/Groom/Left".into(),
            curves: 1,
        },
        CurveGroup {
            name: "/Groom/Right".into(),
            curves: 1,
        },
    ];
    small.up_axis = UpAxis::Z;
    small.units_per_meter = 100.0;
    let ratboy = preload_groom::read_with(
        &common::ratboy_tfx(),
        &preload_groom::ReadOptions {
            drop_degenerate: true,
            ..Default::default()
        },
    )
    .unwrap()
    .0;
    let grooms = [
        ("small", small),
        (
            "sintel",
            preload_result(read(&common::sintel_tfx()).unwrap()),
        ),
        ("ratboy", preload_result(ratboy)),
        (
            "curlycue",
            preload_result(read(&common::curlycue_obj()).unwrap()),
        ),
    ];
    let mut files = Vec::new();
    for (name, g) in &grooms {
        for format in [Format::Usdc, Format::Usda, Format::Usd, Format::Usdz] {
            let path = dir.path().join(format!("{name}.{}", format.extension()));
            write(g, &path).unwrap();
            files.push((path, g));
        }
    }
    let args: Vec<&std::ffi::OsStr> = std::iter::once("read".as_ref())
        .chain(files.iter().map(|(p, _)| p.as_os_str()))
        .collect();
    let report = run_script(&python, &args);
    let report = report.as_array().unwrap();
    assert_eq!(report.len(), files.len());
    // usd-core re-saves each crate file in its own crate version (compressed int and float
    // arrays, its own layout): we read back exactly the same groom.
    for (path, g) in files
        .iter()
        .filter(|(p, _)| p.extension().unwrap() == "usdc")
    {
        let resaved = path.with_extension("pxr.usdc");
        run_script(
            &python,
            &["resave".as_ref(), path.as_os_str(), resaved.as_os_str()],
        );
        let bytes = std::fs::read(&resaved).unwrap();
        let version = preload_groom::usdc::check(&bytes).unwrap().version;
        assert!(version < (0, 12, 0), "usd-core wrote crate {version:?}");
        assert_eq!(
            read(&resaved).unwrap(),
            common::rounded_to_f32(g),
            "{}",
            resaved.display()
        );
    }
    for ((path, g), seen) in files.iter().zip(report) {
        let theirs = groom_of(seen);
        assert_eq!(
            theirs,
            as_written(g),
            "usd-core reads {} differently",
            path.display()
        );
        // And so do we.
        assert_eq!(
            read(path).unwrap(),
            common::rounded_to_f32(g),
            "{}",
            path.display()
        );
    }
}

#[test]
fn we_read_the_basis_curves_files_usd_core_writes() {
    let Some(python) = usd_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let report = run_script(&python, &["write".as_ref(), dir.path().as_os_str()]);
    let report = report.as_array().unwrap();
    let names: Vec<&str> = report.iter().map(|f| f["file"].as_str().unwrap()).collect();
    assert_eq!(names.len(), 3, "{names:?}");
    for (file, name) in report.iter().zip(&names) {
        let expected = groom_of(file);
        assert_eq!(expected.strand_count(), 3, "{name}");
        assert!(expected.rest_points.is_some() && expected.pinned.is_some());
        assert!(expected.primvars.contains_key("clump"), "{name}");
        let ours = read(Path::new(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(ours, expected, "{name}");
        if name.ends_with(".usdc") {
            let bytes = std::fs::read(name).unwrap();
            assert!(bytes.starts_with(b"PXR-USDC"));
            let check = preload_groom::usdc::check(&bytes).unwrap();
            assert!(check.version.1 >= 4, "{:?}", check.version);
        }
    }
}

#[test]
fn usd_core_finds_rest_points_written_under_other_names() {
    let Some(python) = usd_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let g = common::small_full_groom();
    let mut files = Vec::new();
    for (i, rest) in ["primvars:rest", "restShapePoints"].into_iter().enumerate() {
        let names = preload_groom::UsdNames {
            rest_points: rest.into(),
            pinned: "primvars:preload:pinned".into(),
        };
        let path = dir.path().join(format!("named{i}.usdc"));
        preload_groom::write_with_names(&g, &path, &names).unwrap();
        files.push((path, rest));
    }
    let args: Vec<&std::ffi::OsStr> = std::iter::once("read".as_ref())
        .chain(files.iter().map(|(p, _)| p.as_os_str()))
        .collect();
    let report = run_script(&python, &args);
    for ((path, rest), seen) in files.iter().zip(report.as_array().unwrap()) {
        let prim = &seen["prims"][0];
        let attr = &prim["point3d"][*rest];
        assert_eq!(
            vec3s(&attr["values"]),
            g.rest_points.clone().unwrap(),
            "{}",
            path.display()
        );
        assert_eq!(attr["custom_data"]["preload"], "restPoints");
        assert!(prim.get("rest_points").is_none());
        assert_eq!(read(path).unwrap(), common::rounded_to_f32(&g));
    }
}

/// An animation (what `preload simulate` writes) as `.usda` and as `.usdc`: usd-core sees the
/// same timing and every time sample of the points, at f32 (`point3f[]` samples), per prim.
#[test]
fn usd_core_reads_our_animations_in_text_and_crate_files() {
    let Some(python) = usd_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let groom = common::small_full_groom();
    let frames: Vec<Vec<[f64; 3]>> = (0..3)
        .map(|f| {
            groom
                .points
                .iter()
                .map(|p| [p[0] + 0.01 * f as f64, p[1] - 0.02 * f as f64, p[2]])
                .collect()
        })
        .collect();
    let animation = preload_groom::usda::Animation {
        frames: &frames,
        fps: 24.0,
        start: 1.0,
    };
    let text = dir.path().join("anim.usda");
    let crate_file = dir.path().join("anim.usdc");
    std::fs::write(
        &text,
        preload_groom::usda::write_string_animated(&groom, &animation).unwrap(),
    )
    .unwrap();
    std::fs::write(
        &crate_file,
        preload_groom::usdc::write_bytes_animated(&groom, &animation).unwrap(),
    )
    .unwrap();
    let mut seen = Vec::new();
    for file in [&text, &crate_file] {
        let report = run_script(&python, &["samples".as_ref(), file.as_os_str()]);
        assert_eq!(report["tcps"], 24.0, "{}", file.display());
        assert_eq!(report["start"], 1.0);
        assert_eq!(report["end"], 3.0);
        let mut points: Vec<Vec<[f64; 3]>> = vec![Vec::new(); frames.len()];
        for prim in report["prims"].as_array().unwrap() {
            assert_eq!(prim["times"], serde_json::json!([1.0, 2.0, 3.0]));
            for (f, frame) in prim["frames"].as_array().unwrap().iter().enumerate() {
                points[f].extend(vec3s(frame));
            }
        }
        for (f, frame) in frames.iter().enumerate() {
            let f32s: Vec<[f64; 3]> = frame
                .iter()
                .map(|p| p.map(|c| f64::from(c as f32)))
                .collect();
            assert_eq!(points[f], f32s, "{} frame {f}", file.display());
        }
        seen.push(report);
    }
    assert_eq!(seen[0], seen[1]);
}
