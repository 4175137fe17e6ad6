//! End-to-end tests of the `preload` binary: exit codes, atomic outputs, summaries, and the
//! main jobs on small fixtures and the real grooms.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_preload"))
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A vendored third-party file under `fixtures/` (`grooms/...`, `reference/...`).
fn shared(rel: &str) -> PathBuf {
    let p = workspace().join("fixtures").join(rel);
    assert!(
        p.exists(),
        "{} is missing: the tests read the vendored real grooms",
        p.display()
    );
    p
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

/// The bundled example groom (24 wavy strands).
fn example() -> PathBuf {
    workspace().join("fixtures/examples/wavy.usda")
}

/// `preload COMMAND <the example> -o OUTPUT EXTRA...`.
fn run_on_example(command: &str, output: &Path, extra: &[&str]) -> Output {
    let example = example();
    let mut args = vec![
        command,
        example.to_str().unwrap(),
        "-o",
        output.to_str().unwrap(),
    ];
    args.extend(extra);
    run(&args)
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn info_json_has_the_documented_keys_and_counts() {
    let sintel = shared("grooms/sintel/sintel_hair.tfx");
    let o = run(&["info", sintel.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["strands"], 228);
    assert_eq!(v["vertices"], 228 * 32);
    assert!(v["bbox_min"].is_array() && v["bbox_max"].is_array());
}

#[test]
fn info_tables_of_the_real_grooms() {
    for (name, rel, extra) in [
        ("sintel", "grooms/sintel/sintel_hair.hair", None),
        (
            "ratboy",
            "grooms/ratboy/ratboy_mohawk.tfx",
            Some("--drop-degenerate"),
        ),
        ("curlycue", "grooms/curlycue/swatch_frame00.obj", None),
    ] {
        let path = shared(rel);
        let mut args = vec!["info", path.to_str().unwrap()];
        args.extend(extra);
        let o = run(&args);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
        // The first line is the path, which differs between machines.
        let table: String = stdout(&o).lines().skip(1).collect::<Vec<_>>().join("\n");
        insta::assert_snapshot!(format!("info_{name}"), table);
    }
}

#[test]
fn ratboy_needs_the_degenerate_policy_and_info_counts_its_degenerate_strands() {
    let ratboy = shared("grooms/ratboy/ratboy_mohawk.tfx");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.json");
    let o = run(&["convert", ratboy.to_str().unwrap(), out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--drop-degenerate"), "{}", stderr(&o));
    // The diagnostic command describes the file and counts what the others refuse.
    let o = run(&["info", ratboy.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("strands            2219")
            && text.contains("degenerate strands 9 (")
            && text.contains("other commands need --drop-degenerate"),
        "{text}"
    );
    let o = run(&["info", ratboy.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["degenerate_strands"], 9);
    assert_eq!(v["strands"], 2219);
}

#[test]
fn malformed_files_exit_2_without_output_and_without_panic() {
    let dir = tempfile::tempdir().unwrap();
    let corpus = workspace().join("fixtures/format_cases/malformed");
    let mut seen = 0;
    for entry in std::fs::read_dir(&corpus).unwrap() {
        let path = entry.unwrap().path();
        let out = dir.path().join("out.json");
        for args in [
            vec!["info".to_string(), path.display().to_string()],
            vec![
                "convert".to_string(),
                path.display().to_string(),
                out.display().to_string(),
            ],
            vec![
                "settle".to_string(),
                path.display().to_string(),
                "-o".into(),
                out.display().to_string(),
            ],
        ] {
            let o = bin().args(&args).output().unwrap();
            // `info` describes a file whose only fault is degenerate strands, and counts them.
            if args[0] == "info" && o.status.code() == Some(0) {
                assert!(stdout(&o).contains("degenerate strands"), "{args:?}");
                continue;
            }
            assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
            let err = stderr(&o);
            assert!(err.starts_with("error: "), "{args:?}: {err}");
            assert!(!err.contains("panicked"), "{args:?}: {err}");
            assert!(
                err.contains(path.file_name().unwrap().to_str().unwrap()),
                "error names the file: {err}"
            );
            assert!(!out.exists(), "{args:?} left an output file");
        }
        seen += 1;
    }
    assert!(seen >= 20, "malformed corpus has only {seen} files");
    // Nothing but the (absent) outputs was written in the directory: no stray temp files.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(run(&["frobnicate"]).status.code(), Some(2));
    let o = run(&["config", "--set", "material.colour=3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("colour"), "{}", stderr(&o));
    let o = run(&["config", "--set", "material.radius=-1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("material.radius"), "{}", stderr(&o));
}

#[test]
fn config_prints_the_effective_configuration() {
    let o = run(&[
        "config",
        "--set",
        "material.model=mass-spring",
        "--set",
        "scene.gravity=[0, 0, -9.81]",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("model = \"mass-spring\""), "{text}");
    assert!(text.contains("density = 1300.0"), "{text}");
    assert!(text.contains("youngs_modulus = 3500000000.0"), "{text}");
}

#[test]
fn generate_convert_round_trip_through_every_writable_format() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("g.json");
    let o = run(&[
        "generate",
        "--style",
        "curly",
        "--strands",
        "5",
        "--points",
        "40",
        "--length",
        "0.1",
        "--seed",
        "4",
        "-o",
        json.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let original = preload_groom::read(&json).unwrap();
    assert_eq!(original.strand_count(), 5);
    for ext in ["usda", "hair", "obj", "json"] {
        let out = dir.path().join(format!("g2.{ext}"));
        let o = run(&["convert", json.to_str().unwrap(), out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{ext}: {}", stderr(&o));
        let back = preload_groom::read(&out).unwrap();
        assert_eq!(
            back.curve_vertex_counts, original.curve_vertex_counts,
            "{ext}"
        );
        for (a, b) in back.points.iter().zip(&original.points) {
            for k in 0..3 {
                assert!(
                    (a[k] - b[k]).abs() <= 1e-7 * b[k].abs().max(1e-3),
                    "{ext}: {a:?} vs {b:?}"
                );
            }
        }
    }
}

#[test]
fn a_draped_groom_preloads_and_verifies_on_the_head_sphere() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let head = workspace().join("fixtures/colliders/head_sphere.toml");
    let head = head.to_str().unwrap();
    let o = run(&[
        "generate",
        "--style",
        "draped",
        "--strands",
        "3",
        "--points",
        "12",
        "--length",
        "0.3",
        "-o",
        &p("d.json"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let goal = preload_groom::read(Path::new(&p("d.json"))).unwrap();
    // Every vertex outside the head sphere; the tips hang below its equator.
    assert!(
        goal.points
            .iter()
            .all(|q| q.iter().map(|x| x * x).sum::<f64>().sqrt() >= 0.1)
    );
    assert!((0..3).all(|s| goal.strand_points(s)[11][1] < -0.05));
    let o = run(&[
        "run",
        &p("d.json"),
        "-o",
        &p("r.json"),
        "--method",
        "fast",
        "--colliders",
        head,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = run(&["verify", &p("r.json"), "--colliders", head]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("passed 3, failed 0"), "{}", stdout(&o));
}

#[test]
fn generate_writes_lengths_and_positions_in_the_given_units() {
    let dir = tempfile::tempdir().unwrap();
    let generate = |name: &str, length: &str, units: Option<&str>| {
        let path = dir.path().join(name);
        let mut args = vec![
            "generate",
            "--style",
            "wavy",
            "--strands",
            "3",
            "--points",
            "12",
            "--length",
            length,
            "--seed",
            "2",
            "-o",
        ];
        args.push(path.to_str().unwrap());
        if let Some(u) = units {
            args.extend(["--units-per-meter", u]);
        }
        let o = run(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        preload_groom::read(&path).unwrap()
    };
    let metres = generate("m.json", "0.25", None);
    let centimetres = generate("cm.json", "25", Some("100"));
    assert_eq!(metres.units_per_meter, 1.0);
    assert_eq!(centimetres.units_per_meter, 100.0);
    for s in 0..3 {
        let l = centimetres.strand_length(s);
        assert!((l - 25.0).abs() < 1e-9, "strand {s}: length {l} cm");
    }
    for (cm, m) in centimetres.points.iter().zip(&metres.points) {
        for k in 0..3 {
            assert!(
                (cm[k] - 100.0 * m[k]).abs() <= 1e-12 * 100.0,
                "{cm:?} vs {m:?}"
            );
        }
    }
    let (w_cm, w_m) = (centimetres.widths.unwrap(), metres.widths.unwrap());
    assert!((w_cm[0] - 100.0 * w_m[0]).abs() < 1e-15);
    let o = run(&[
        "generate",
        "--style",
        "wavy",
        "--points",
        "12",
        "--length",
        "25",
        "--units-per-meter",
        "0",
        "-o",
        dir.path().join("bad.json").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--units-per-meter"), "{}", stderr(&o));
    assert!(!dir.path().join("bad.json").exists());
}

#[test]
fn two_paths_of_one_command_naming_the_same_file_are_refused_and_nothing_is_touched() {
    let dir = tempfile::tempdir().unwrap();
    let groom = dir.path().join("g.json");
    std::fs::copy(example(), dir.path().join("g.usda")).unwrap();
    let o = run(&[
        "convert",
        dir.path().join("g.usda").to_str().unwrap(),
        groom.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let before = std::fs::read(&groom).unwrap();
    let g = groom.to_str().unwrap();
    // The same file spelled another way (through `.`) is still the same file.
    let dotted = dir.path().join(".").join("g.json");
    let other = dir.path().join("o.json");
    let cases: [Vec<&str>; 6] = [
        vec![
            "run",
            g,
            "-o",
            other.to_str().unwrap(),
            "--method",
            "fast",
            "--report",
            g,
        ],
        vec!["run", g, "-o", dotted.to_str().unwrap(), "--method", "fast"],
        vec!["settle", g, "-o", g],
        vec!["verify", g, "--report", g],
        vec!["convert", g, dotted.to_str().unwrap()],
        vec![
            "run",
            g,
            "-o",
            other.to_str().unwrap(),
            "--report",
            other.to_str().unwrap(),
        ],
    ];
    for args in cases {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("are the same file"),
            "{args:?}: {}",
            stderr(&o)
        );
        assert_eq!(
            std::fs::read(&groom).unwrap(),
            before,
            "{args:?} touched the input"
        );
        assert!(!other.exists(), "{args:?} wrote an output");
    }
}

#[test]
fn a_closed_stdout_ends_quietly_and_output_files_are_complete() {
    // The read end is closed before the child starts, so its first write to stdout fails with
    // EPIPE (Rust ignores SIGPIPE): `println!` panicked there (exit 101).
    let dir = tempfile::tempdir().unwrap();
    let sintel = shared("grooms/sintel/sintel_hair.tfx");
    let out = dir.path().join("s.json");
    let cases: [Vec<&str>; 3] = [
        vec!["info", sintel.to_str().unwrap()],
        vec!["config"],
        vec!["convert", sintel.to_str().unwrap(), out.to_str().unwrap()],
    ];
    for args in cases {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = bin()
            .args(&args)
            .stdout(writer)
            .stderr(std::process::Stdio::piped())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{args:?}: {}", stderr(&o));
    }
    assert_eq!(
        preload_groom::read(&out).unwrap().strand_count(),
        228,
        "the output file is complete"
    );
}

#[test]
fn the_artist_map_compensates_and_does_not_pin() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let o = run(&[
        "generate",
        "--style",
        "cantilever",
        "--points",
        "21",
        "--length",
        "0.1",
        "-o",
        &path("c.json"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // The map: 0.5 at the root rising to 1 at the tip.
    let mut groom = preload_groom::read(Path::new(&path("c.json"))).unwrap();
    let map: Vec<f64> = (0..21).map(|i| 0.5 + 0.5 * i as f64 / 20.0).collect();
    groom.primvars.insert("map".into(), map);
    preload_groom::write(&groom, Path::new(&path("c.json"))).unwrap();
    for out in ["out.usda", "out.json"] {
        let o = run(&[
            "run",
            &path("c.json"),
            "-o",
            &path(out),
            "--method",
            "fast",
            "--map",
            "map",
        ]);
        assert_eq!(o.status.code(), Some(0), "{out}: {}", stderr(&o));
        let result = preload_groom::read(Path::new(&path(out))).unwrap();
        assert!(
            result.pinned.as_ref().unwrap().iter().all(|p| !p),
            "{out}: the map pins nothing"
        );
        let compensation = &result.primvars["preload:compensation"];
        assert_eq!(compensation[0], 1.0, "{out}");
        assert!(
            compensation.iter().filter(|&&c| c < 1.0).count() >= 10,
            "{out}: {compensation:?}"
        );
        assert!(
            compensation.iter().all(|&c| (0.5..=1.0).contains(&c)),
            "{out}"
        );
        // Verify releases the map vertices: a partial strand, not a failure.
        let o = run(&["verify", &path(out)]);
        assert_eq!(o.status.code(), Some(0), "{out}: {}", stderr(&o));
        assert!(
            stdout(&o).contains("partial strands 1"),
            "{out}: {}",
            stdout(&o)
        );
        let o = run(&["verify", &path(out), "--hold-map"]);
        assert_eq!(o.status.code(), Some(0), "{out}: {}", stderr(&o));
        // Held as the optimizer held them: the map's vertices are pinned, the strand judged.
        assert!(
            stdout(&o).contains("PASS") && !stdout(&o).contains("pinned strands 0"),
            "{}",
            stdout(&o)
        );
    }
    // A format that cannot hold the result is refused before computing, and nothing is written.
    for lossy in ["out.hair", "out.obj"] {
        let o = run(&[
            "run",
            &path("c.json"),
            "-o",
            &path(lossy),
            "--method",
            "fast",
            "--map",
            "map",
        ]);
        assert_eq!(o.status.code(), Some(2), "{lossy}");
        assert!(
            stderr(&o).contains("cannot hold the output's rest points"),
            "{}",
            stderr(&o)
        );
        assert!(!dir.path().join(lossy).exists(), "{lossy}");
    }
    let o = run(&[
        "render",
        &path("out.usda"),
        "--map",
        "preload:compensation",
        "-o",
        &path("m.png"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = run(&[
        "render",
        &path("out.usda"),
        "--map",
        "nosuch",
        "-o",
        &path("n.png"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("nosuch") && stderr(&o).contains("preload:compensation"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path().join("n.png").exists());
}

#[test]
fn run_then_verify_on_the_bundled_example_with_both_methods() {
    let dir = tempfile::tempdir().unwrap();
    let example = example();
    for method in ["fast", "paper"] {
        let out = dir.path().join(format!("pre_{method}.usda"));
        let report = dir.path().join(format!("report_{method}.json"));
        let o = run_on_example(
            "run",
            &out,
            &["--method", method, "--report", report.to_str().unwrap()],
        );
        assert_eq!(
            o.status.code(),
            Some(0),
            "{method}: {}{}",
            stdout(&o),
            stderr(&o)
        );
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        assert_eq!(r["totals"]["strands"], 24);
        assert!(r["totals"]["settle_calls"].as_u64().unwrap() > 0);
        let pre = preload_groom::read(&out).unwrap();
        let goal = preload_groom::read(&example).unwrap();
        assert_eq!(
            pre.points, goal.points,
            "run leaves the groom's points untouched"
        );
        assert!(pre.rest_points.is_some() && pre.pinned.is_some());
        let o = run(&["verify", out.to_str().unwrap()]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{method} verify: {}{}",
            stdout(&o),
            stderr(&o)
        );
        assert!(stdout(&o).contains("PASS"), "{}", stdout(&o));
    }
}

#[test]
fn verify_of_an_unpreloaded_groom_fails_with_exit_1() {
    let example = example();
    let o = run(&["verify", example.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("FAIL"));
}

#[test]
fn settle_writes_settled_points_and_keeps_the_rest_shape() {
    let dir = tempfile::tempdir().unwrap();
    let example = example();
    let out = dir.path().join("settled.json");
    let report = dir.path().join("settle.json");
    let o = run_on_example("settle", &out, &["--report", report.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let goal = preload_groom::read(&example).unwrap();
    let settled = preload_groom::read(&out).unwrap();
    assert_eq!(settled.rest_points.as_deref(), Some(goal.points.as_slice()));
    // Gravity is -Y: every tip went down.
    for (s, range) in goal.strand_ranges().into_iter().enumerate() {
        let tip = range.end - 1;
        assert!(
            settled.points[tip][1] < goal.points[tip][1],
            "strand {s} did not sag"
        );
    }
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["strands"].as_array().unwrap().len(), 24);
    assert_eq!(r["strands"][0]["status"], "converged");
}

#[test]
fn figure_panels_agree_and_differ_where_they_must() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("figure.png");
    let o = run_on_example("figure", &png, &["--size", "1200x480", "--view", "side"]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    let image = preload_render::load_png(&png).unwrap();
    assert_eq!((image.width(), image.height()), (1200, 480));
    let layout = preload_render::Layout::new(1200, 480, 3).unwrap();
    let groom = preload_render::panel_stats(&image, &layout, 0).unwrap();
    let with = preload_render::panel_stats(&image, &layout, 1).unwrap();
    let without = preload_render::panel_stats(&image, &layout, 2).unwrap();
    let (gc, wc, nc) = (
        groom.centroid.unwrap(),
        with.centroid.unwrap(),
        without.centroid.unwrap(),
    );
    // With preload the settled groom sits on the groom (sub-pixel); without, it sags (image y
    // grows downward).
    assert!(
        (wc.0 - gc.0).abs() < 0.5 && (wc.1 - gc.1).abs() < 0.5,
        "with {wc:?} groom {gc:?}"
    );
    assert!(nc.1 > gc.1 + 5.0, "without {nc:?} groom {gc:?}");
    let same = preload_render::panel_difference(&image, 0, &image, 1, &layout).unwrap();
    let differ = preload_render::panel_difference(&image, 0, &image, 2, &layout).unwrap();
    assert!(same.ink_overlap > 0.9, "{same:?}");
    assert!(differ.ink_overlap < same.ink_overlap, "{differ:?}");
}

#[test]
fn render_draws_one_panel_per_input() {
    let dir = tempfile::tempdir().unwrap();
    let example = example();
    let png = dir.path().join("r.png");
    let e = example.to_str().unwrap();
    let o = run(&[
        "render",
        e,
        e,
        "-o",
        png.to_str().unwrap(),
        "--size",
        "800x400",
        "--colour",
        "pinned",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let image = preload_render::load_png(&png).unwrap();
    assert_eq!((image.width(), image.height()), (800, 400));
    let layout = preload_render::Layout::new(800, 400, 2).unwrap();
    let d = preload_render::panel_difference(&image, 0, &image, 1, &layout).unwrap();
    assert_eq!(
        d.max_channel_difference, 0,
        "same groom, same framing: identical panels"
    );
    let o = run(&["render", e, "-o", png.to_str().unwrap(), "--size", "10x10"]);
    assert_eq!(o.status.code(), Some(2));
}

/// The names in `dir` (sorted), to show a refused command wrote nothing, not even a temporary.
fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn every_output_path_is_checked_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        // A result the format cannot hold: run and settle alike.
        (
            vec!["settle".into(), "-o".into(), d("s.obj")],
            "cannot hold the output's rest points",
        ),
        (
            vec!["settle".into(), "-o".into(), d("s.hair")],
            "cannot hold the output's rest points",
        ),
        (
            vec![
                "run".into(),
                "-o".into(),
                d("r.obj"),
                "--method".into(),
                "fast".into(),
            ],
            "cannot hold the output's rest points",
        ),
        (
            vec!["run".into(), "-o".into(), d("r.tfx")],
            "cannot be written",
        ),
        // A report into a folder that does not exist: found before the groom
        // output is written, not after.
        (
            vec![
                "run".into(),
                "-o".into(),
                d("r.json"),
                "--report".into(),
                d("nodir/report.json"),
            ],
            "does not exist",
        ),
        (
            vec![
                "settle".into(),
                "-o".into(),
                d("s.json"),
                "--report".into(),
                d("nodir/x.json"),
            ],
            "does not exist",
        ),
        (
            vec!["verify".into(), "--report".into(), d("nodir/v.json")],
            "does not exist",
        ),
        (
            vec!["figure".into(), "-o".into(), d("f.jpg")],
            "name it .png",
        ),
        (
            vec!["render".into(), "-o".into(), d("x.jpg")],
            "name it .png",
        ),
        (
            vec!["figure".into(), "-o".into(), d("nodir/f.png")],
            "does not exist",
        ),
        (vec!["convert".into(), d("nodir/c.json")], "does not exist"),
    ];
    let example = example();
    for (mut args, expected) in cases {
        args.insert(1, example.to_str().unwrap().to_string());
        let o = bin().args(&args).output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expected), "{args:?}: {err}");
        // Refused before computing: no progress line, no summary.
        assert!(
            !err.contains("strands") && stdout(&o).is_empty(),
            "{args:?}: {err}"
        );
        assert!(
            names_in(dir.path()).is_empty(),
            "{args:?} wrote {:?}",
            names_in(dir.path())
        );
    }
}

#[test]
fn figure_writes_the_report_it_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let image = dir.path().join("f.png");
    let report = dir.path().join("f.json");
    let o = run_on_example(
        "figure",
        &image,
        &["--size", "300x120", "--report", report.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["command"], "figure");
    assert_eq!(r["strands"].as_array().unwrap().len(), 24);
}

/// Start a long preload (the paper method on Sintel takes minutes), send `signal` once it has
/// started, and return its exit code, stderr and the files left in its output folder.
#[cfg(unix)]
fn interrupt_a_long_run(signal: &str) -> (Option<i32>, String, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let sintel = shared("grooms/sintel/sintel_hair.tfx");
    let out = dir.path().join("out.usda");
    let child = bin()
        .args(["run", sintel.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .args(["--set", "scene.units_per_meter=100", "--method", "paper"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let killed = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    (o.status.code(), stderr(&o), names_in(dir.path()))
}

#[cfg(unix)]
#[test]
fn ctrl_c_and_sigterm_say_what_was_interrupted_and_leave_nothing_behind() {
    for (signal, code, name) in [("-INT", 130, "SIGINT"), ("-TERM", 143, "SIGTERM")] {
        let (status, err, left) = interrupt_a_long_run(signal);
        assert_eq!(status, Some(code), "{err}");
        let line = format!(
            "preload run {}",
            shared("grooms/sintel/sintel_hair.tfx").display()
        );
        assert!(
            err.contains(&line) && err.contains(&format!("interrupted by {name}")),
            "{err}"
        );
        assert!(left.is_empty(), "left behind: {left:?}");
    }
}

#[test]
fn an_error_prints_each_cause_once() {
    let o = run(&["info", "/nonexistent/groom.json"]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.json");
    let o = run_on_example("run", &out, &["--set", "material.radius=1e-200"]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert_eq!(err.matches("material.radius = 1e-200").count(), 1, "{err}");
}

#[test]
fn roots_inside_a_collider_are_refused_alike_by_both_methods_and_settle() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    // Straight strands of 5 cm on a scalp sphere of radius 0.1 m.
    let o = run(&[
        "generate",
        "--style",
        "straight",
        "--strands",
        "4",
        "--points",
        "8",
        "--length",
        "0.05",
        "-o",
        &p("g.json"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let sphere = |radius: f64| {
        format!("[[collider]]\nkind = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = {radius}\n")
    };
    // 2 cm inside (40 % of the length): refused up front, the same way, by every command.
    std::fs::write(p("deep.toml"), sphere(0.12)).unwrap();
    for args in [
        vec!["run", "--method", "fast", "-o", "r.json"],
        vec!["run", "--method", "paper", "-o", "r.json"],
        vec!["settle", "-o", "s.json"],
    ] {
        let mut full: Vec<String> = args
            .iter()
            .map(|a| {
                if a.ends_with(".json") {
                    p(a)
                } else {
                    a.to_string()
                }
            })
            .collect();
        full.insert(1, p("g.json"));
        full.extend(["--colliders".into(), p("deep.toml")]);
        let o = bin().args(&full).output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{full:?}: {err}");
        assert!(
            err.contains("strand 0: its root is 2.000e-2 inside collider 0 (sphere)"),
            "{full:?}: {err}"
        );
    }
    // 0.4 mm inside (0.8 %, as a head collider leaves some roots): both methods preload it
    // and their results verify.
    std::fs::write(p("skin.toml"), sphere(0.1004)).unwrap();
    for method in ["fast", "paper"] {
        let o = run(&[
            "run",
            &p("g.json"),
            "-o",
            &p("r.json"),
            "--method",
            method,
            "--colliders",
            &p("skin.toml"),
        ]);
        assert_eq!(o.status.code(), Some(0), "{method}: {}", stderr(&o));
        let o = run(&["verify", &p("r.json"), "--colliders", &p("skin.toml")]);
        assert_eq!(o.status.code(), Some(0), "{method}: {}", stderr(&o));
    }
}

#[test]
fn run_without_a_method_uses_the_fast_method() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.json");
    let report = dir.path().join("report.json");
    let o = run_on_example("run", &out, &["--report", report.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("preload: method fast"),
        "{}",
        stdout(&o)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["config"]["preload"]["method"], "fast");
}

#[test]
fn shards_merged_equal_a_whole_run_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let ok = |o: Output| {
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    };
    // Strands that need fail-safe pins (upright, 15 cm: above Greenhill's load) in a shard of
    // their own, merged with one of free strands.
    ok(run(&[
        "generate",
        "--style",
        "straight",
        "--strands",
        "3",
        "--points",
        "12",
        "--length",
        "0.15",
        "-o",
        &p("up.json"),
    ]));
    ok(run(&["run", &p("up.json"), "-o", &p("up_whole.json")]));
    ok(run(&[
        "run",
        &p("up.json"),
        "-o",
        &p("up_a.json"),
        "--strands",
        "0..1",
    ]));
    ok(run(&[
        "run",
        &p("up.json"),
        "-o",
        &p("up_b.json"),
        "--strands",
        "1..3",
    ]));
    ok(run(&[
        "merge",
        &p("up_b.json"),
        &p("up_a.json"),
        "-o",
        &p("up_merged.json"),
    ]));
    let pinned = preload_groom::read(Path::new(&p("up_merged.json"))).unwrap();
    assert!(
        pinned.pinned.as_ref().unwrap().iter().any(|&b| b),
        "no pins: a weak test"
    );
    assert_eq!(
        std::fs::read(p("up_merged.json")).unwrap(),
        std::fs::read(p("up_whole.json")).unwrap()
    );
    // 24 free strands of the example, in three shards.
    let example = example();
    let example = example.to_str().unwrap();
    ok(run(&[
        "run",
        example,
        "-o",
        &p("whole.usda"),
        "--report",
        &p("whole_report.json"),
    ]));
    ok(run(&[
        "verify",
        &p("whole.usda"),
        "--report",
        &p("whole_verify.json"),
    ]));
    for (range, part) in [("0..7", "a.json"), ("7..8", "b.json"), ("8..24", "c.json")] {
        ok(run(&["run", example, "-o", &p(part), "--strands", range]));
        ok(run(&[
            "verify",
            &p("whole.usda"),
            "--strands",
            range,
            "-o",
            &p(&format!("v{part}")),
        ]));
    }
    // Parts in any order.
    ok(run(&[
        "merge",
        &p("c.json"),
        &p("a.json"),
        &p("b.json"),
        "-o",
        &p("merged.usda"),
        "--report",
        &p("merged_report.json"),
    ]));
    assert_eq!(
        std::fs::read(p("merged.usda")).unwrap(),
        std::fs::read(p("whole.usda")).unwrap(),
        "merged shards differ from the whole run"
    );
    let strands = |path: &str| {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        (v["strands"].clone(), v["totals"].clone())
    };
    assert_eq!(
        strands(&p("merged_report.json")),
        strands(&p("whole_report.json"))
    );
    ok(run(&[
        "merge",
        &p("vb.json"),
        &p("vc.json"),
        &p("va.json"),
        "-o",
        &p("merged_verify.json"),
    ]));
    let verify = |path: &str| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        v.as_object_mut().unwrap().remove("wall_seconds");
        v
    };
    assert_eq!(
        verify(&p("merged_verify.json")),
        verify(&p("whole_verify.json"))
    );

    // Parts that do not make one result are refused, naming the problem; nothing is written.
    let refused = |args: &[&str], expected: &str| {
        let o = run(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expected), "{args:?}: {}", stderr(&o));
        assert!(!Path::new(&p("bad.usda")).exists());
    };
    refused(
        &["merge", &p("a.json"), &p("c.json"), "-o", &p("bad.usda")],
        "no part covers strands 7..8",
    );
    refused(
        &["merge", &p("a.json"), &p("b.json"), "-o", &p("bad.usda")],
        "no part covers strands 8..24",
    );
    ok(run(&[
        "run",
        example,
        "-o",
        &p("a2.json"),
        "--strands",
        "0..8",
    ]));
    refused(
        &[
            "merge",
            &p("a2.json"),
            &p("b.json"),
            &p("c.json"),
            "-o",
            &p("bad.usda"),
        ],
        "overlaps",
    );
    ok(run(&[
        "run",
        example,
        "-o",
        &p("b2.json"),
        "--strands",
        "7..8",
        "--set",
        "preload.tolerance=1e-6",
    ]));
    refused(
        &[
            "merge",
            &p("a.json"),
            &p("b2.json"),
            &p("c.json"),
            "-o",
            &p("bad.usda"),
        ],
        "differ in their configuration",
    );
    refused(
        &["merge", &p("a.json"), &p("va.json"), "-o", &p("bad.usda")],
        "differ in their kind",
    );
    refused(
        &["merge", &p("whole_report.json"), "-o", &p("bad.usda")],
        "not a shard",
    );
    // An output or a report naming one of the parts is refused, the part untouched.
    let part = std::fs::read(p("c.json")).unwrap();
    for args in [
        vec![
            "merge",
            &p("a.json"),
            &p("b.json"),
            &p("c.json"),
            "-o",
            &p("c.json"),
        ],
        vec![
            "merge",
            &p("a.json"),
            &p("b.json"),
            &p("c.json"),
            "-o",
            &p("bad.usda"),
            "--report",
            &p("c.json"),
        ],
    ] {
        refused(&args, "are the same file");
        assert_eq!(std::fs::read(p("c.json")).unwrap(), part, "{args:?}");
    }
    // Verify shards have no report to write: `--report` is refused, not ignored.
    refused(
        &[
            "merge",
            &p("va.json"),
            &p("vb.json"),
            &p("vc.json"),
            "-o",
            &p("bad.usda"),
            "--report",
            &p("bad_report.json"),
        ],
        "--report is for `run` shards",
    );
    // A part edited by hand (a rest point of 1e300) is refused by its digest.
    let text = std::fs::read_to_string(p("b.json")).unwrap();
    let mut edited: serde_json::Value = serde_json::from_str(&text).unwrap();
    edited["preload"]["rest_points"][3][0] = serde_json::json!(1e300);
    std::fs::write(
        p("b_edited.json"),
        serde_json::to_string_pretty(&edited).unwrap(),
    )
    .unwrap();
    refused(
        &[
            "merge",
            &p("a.json"),
            &p("b_edited.json"),
            &p("c.json"),
            "-o",
            &p("bad.usda"),
        ],
        "do not match its digest",
    );
    // A device as a part is refused before it is read (reading /dev/zero never ends).
    #[cfg(unix)]
    refused(
        &["merge", &p("a.json"), "/dev/zero", "-o", &p("bad.usda")],
        "not a regular file",
    );
    // A shard given to verify: merge it first.
    let o = run(&["verify", &p("a.json")]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("preload merge"), "{}", stderr(&o));
    // A range past the groom, and a shard into a groom format.
    refused(
        &["run", example, "-o", &p("x.json"), "--strands", "20..30"],
        "the groom has 24 strands",
    );
    refused(
        &["run", example, "-o", &p("x.usda"), "--strands", "0..3"],
        "name it .json",
    );
    refused(
        &["run", example, "-o", &p("x.json"), "--strands", "3..3"],
        "empty",
    );
}

#[cfg(unix)]
#[test]
fn configs_scenes_meshes_links_and_special_files_are_not_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name);
    let s = |path: &Path| path.to_str().unwrap().to_string();
    let example = example();
    let example = s(&example);
    std::fs::write(p("cfg.toml"), "[settle]\ntolerance = 1e-9\n").unwrap();
    std::fs::write(
        p("scene.toml"),
        "[[collider]]\nkind = \"plane\"\npoint = [0.0, -10.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n",
    )
    .unwrap();
    std::fs::copy(&example, p("g.usda")).unwrap();
    // A collider mesh (OBJ text, far below the groom) in a file an output names.
    std::fs::write(
        p("mesh.json"),
        "v 0 -10 0\nv 1 -10 0\nv 0 -10 1\nv 0 -11 0\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    std::fs::write(
        p("mesh_scene.toml"),
        "[[collider]]\nkind = \"mesh\"\npath = \"mesh.json\"\n",
    )
    .unwrap();
    std::fs::hard_link(p("g.usda"), p("g_link.usda")).unwrap();
    std::os::unix::fs::symlink(p("elsewhere.json"), p("link.json")).unwrap();
    let before: Vec<(String, Vec<u8>)> = ["cfg.toml", "scene.toml", "g.usda", "mesh.json"]
        .iter()
        .map(|n| (n.to_string(), std::fs::read(p(n)).unwrap()))
        .collect();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "run".into(),
                example.clone(),
                "-o".into(),
                s(&p("r.json")),
                "--config".into(),
                s(&p("cfg.toml")),
                "--report".into(),
                s(&p("cfg.toml")),
            ],
            "the configuration",
        ),
        (
            vec![
                "run".into(),
                example.clone(),
                "-o".into(),
                s(&p("r.json")),
                "--colliders".into(),
                s(&p("scene.toml")),
                "--report".into(),
                s(&p("scene.toml")),
            ],
            "the collider scene",
        ),
        (
            vec![
                "run".into(),
                example.clone(),
                "-o".into(),
                s(&p("mesh.json")),
                "--colliders".into(),
                s(&p("mesh_scene.toml")),
            ],
            "the collider mesh",
        ),
        (
            vec![
                "run".into(),
                s(&p("g.usda")),
                "-o".into(),
                s(&p("g_link.usda")),
            ],
            "are the same file",
        ),
        (
            vec![
                "run".into(),
                example.clone(),
                "-o".into(),
                s(&p("link.json")),
            ],
            "symbolic link",
        ),
        (
            vec![
                "run".into(),
                example.clone(),
                "-o".into(),
                s(&p("r.json")),
                "--report".into(),
                "/dev/null".into(),
            ],
            "not a regular file",
        ),
        (
            vec![
                "run".into(),
                example.clone(),
                "-o".into(),
                format!("{}/", s(&p("new.json"))),
            ],
            "ends with a separator",
        ),
        (
            vec![
                "run".into(),
                example.clone(),
                "-o".into(),
                s(&p(&format!("{}.json", "c".repeat(240)))),
            ],
            "cannot create files",
        ),
        (
            vec![
                "verify".into(),
                s(&p("g.usda")),
                "--tolerance".into(),
                "1e300".into(),
            ],
            "must be in (0, 1)",
        ),
    ];
    for (args, expected) in cases {
        let o = bin().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expected), "{args:?}: {}", stderr(&o));
        assert!(
            !p("r.json").exists() && !p("elsewhere.json").exists(),
            "{args:?}"
        );
    }
    for (name, bytes) in before {
        assert_eq!(
            std::fs::read(p(&name)).unwrap(),
            bytes,
            "{name} was changed"
        );
    }
}

#[cfg(unix)]
#[test]
fn a_closed_stderr_does_not_stop_the_command_and_a_failing_stdout_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.json");
    // stderr into a pipe whose reader is gone before the first progress line.
    let mut child = bin()
        .args([
            "run",
            example().to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    drop(child.stderr.take());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0));
    preload_groom::read(&out).unwrap();
    // A full disk under `> file`: the printed table is lost, so not a success.
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full");
    if let Ok(full) = full {
        let o = bin().args(["config"]).stdout(full).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("cannot write to standard output"),
            "{}",
            stderr(&o)
        );
    }
}

#[cfg(unix)]
#[test]
fn inputs_that_are_not_regular_files_are_refused_not_read() {
    // `/dev/zero` would be read until memory runs out; a pipe would block.
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("zero.toml");
    std::fs::write(
        &scene,
        "[[collider]]\nkind = \"mesh\"\npath = \"/dev/zero\"\n",
    )
    .unwrap();
    let out = dir.path().join("r.json");
    for extra in [
        vec!["--colliders", scene.to_str().unwrap()],
        vec!["--config", "/dev/zero"],
    ] {
        let o = run_on_example("run", &out, &extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("not a regular file"),
            "{extra:?}: {}",
            stderr(&o)
        );
    }
    let fifo = dir.path().join("pipe.json");
    if Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        let o = run(&["info", fifo.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("not a regular file"), "{}", stderr(&o));
    }
}

#[test]
fn binary_usd_usdz_and_alembic_go_through_info_convert_run_verify_and_render() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).display().to_string();
    let example = example().display().to_string();
    for ext in ["usdc", "usd", "usdz"] {
        let o = run(&["convert", &example, &p(&format!("wavy.{ext}"))]);
        assert_eq!(o.status.code(), Some(0), "{ext}: {}", stderr(&o));
        let o = run(&["info", &p(&format!("wavy.{ext}")), "--json"]);
        assert_eq!(o.status.code(), Some(0), "{ext}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        assert_eq!(v["strands"], 24, "{ext}");
    }
    assert!(
        std::fs::read(p("wavy.usd"))
            .unwrap()
            .starts_with(b"PXR-USDC")
    );
    // `run` writes a crate file directly; verify reads it, and its .usdz conversion.
    let o = run(&[
        "run",
        &p("wavy.usdc"),
        "-o",
        &p("pre.usdc"),
        "--method",
        "fast",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    let pre = preload_groom::read(std::path::Path::new(&p("pre.usdc"))).unwrap();
    assert!(pre.rest_points.is_some() && pre.pinned.is_some());
    let o = run(&["convert", &p("pre.usdc"), &p("pre.usdz")]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for file in ["pre.usdc", "pre.usdz"] {
        let o = run(&["verify", &p(file)]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{file}: {}{}",
            stdout(&o),
            stderr(&o)
        );
        assert!(stdout(&o).contains("PASS"), "{}", stdout(&o));
    }
    // Alembic: read everywhere, written nowhere.
    let abc = workspace()
        .join("fixtures/format_cases/alembic/two_objects.abc")
        .display()
        .to_string();
    let o = run(&["info", &abc, "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["strands"], 5);
    let o = run(&["convert", &abc, &p("abc.usdc")]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = run(&["convert", &p("abc.usdc"), &p("back.abc")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cannot be written"), "{}", stderr(&o));
    let o = run(&[
        "render",
        &p("pre.usdz"),
        &abc,
        "-o",
        &p("r.png"),
        "--size",
        "400x200",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!std::path::Path::new(&p("back.abc")).exists());
}

#[test]
fn run_writes_the_rest_shape_under_the_configured_names_and_verify_finds_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pre.usda");
    let o = run_on_example(
        "run",
        &out,
        &[
            "--method",
            "fast",
            "--set",
            "output.rest_name=primvars:rest",
            "--set",
            "output.pinned_name=primvars:preload_pinned",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("point3d[] primvars:rest = ["), "{text}");
    assert!(
        text.contains("bool[] primvars:preload_pinned = ["),
        "{text}"
    );
    assert!(!text.contains("primvars:preload:restPoints"));
    let o = run(&["verify", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("PASS"), "{}", stdout(&o));
    // A name USD cannot take, or one the groom's own primvars hold, is refused before any work.
    for set in ["output.rest_name=points", "output.pinned_name=primvars:a b"] {
        let o = run_on_example("run", &out, &["--set", set]);
        assert_eq!(o.status.code(), Some(2), "{set}: {}", stderr(&o));
        assert!(stderr(&o).contains("output."), "{set}: {}", stderr(&o));
    }
}

#[test]
fn a_configuration_of_an_earlier_version_is_refused_naming_the_key_and_its_replacement() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("old.toml");
    std::fs::write(&config, "[preload.fast]\npin_search = false\n").unwrap();
    let out = dir.path().join("out.usda");
    let o = run_on_example("run", &out, &["--config", config.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let text = stderr(&o);
    assert!(
        text.contains("old.toml: preload.fast.pin_search is no longer a setting")
            && text.contains("preload.method = \"paper\""),
        "{text}"
    );
    assert!(!out.exists());
    // `preload config` shows the user tier; `--expert` every key.
    let user = run(&["config"]);
    assert_eq!(user.status.code(), Some(0), "{}", stderr(&user));
    let user = String::from_utf8(user.stdout).unwrap();
    assert!(
        !user.contains("topple_limit") && user.contains("--expert"),
        "{user}"
    );
    let fast_keys = user
        .split("[preload.fast]")
        .nth(1)
        .unwrap()
        .split("\n[")
        .next()
        .unwrap()
        .lines()
        .filter(|l| l.contains(" = "))
        .count();
    assert!((1..=10).contains(&fast_keys), "{user}");
    let expert = run(&["config", "--expert"]);
    let expert = String::from_utf8(expert.stdout).unwrap();
    assert!(expert.contains("topple_limit = 0.7"), "{expert}");
}
