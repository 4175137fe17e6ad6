//! End-to-end tests of `preload simulate`: bad motion files, the animated outputs and their
//! report, and stepping with colliders.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_preload"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn example() -> String {
    workspace()
        .join("fixtures/examples/wavy.usda")
        .to_str()
        .unwrap()
        .to_string()
}

#[test]
fn bad_motion_files_exit_2_naming_the_key_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.json");
    let cases: [(&str, &str); 7] = [
        ("[[key]]\ntim = 0.0\n", "key[0].tim"),
        ("[[key]]\ntime = 0.0\n[[key]]\ntime = 0.0\n", "key[1].time"),
        ("[[key]]\ntime = 0.0\naxis = \"up\"\n", "key[0].axis"),
        (
            "[[key]]\ntime = 0.5\nangle = 10\naxis = [0, 0, 0]\n",
            "key[0].axis",
        ),
        ("[[key]]\ntranslation = [1, 2, 3]\n", "key[0].time"),
        ("pivot = [1, 2]\n[[key]]\ntime = 0\n", "pivot"),
        ("speed = 3\n", "speed"),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let motion = dir.path().join(format!("m{i}.toml"));
        std::fs::write(&motion, text).unwrap();
        let o = run(&[
            "simulate",
            &example(),
            "-o",
            out.to_str().unwrap(),
            "--frames",
            "2",
            "--motion",
            motion.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{text}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(key), "{text}: {err}");
        assert!(err.contains(&format!("m{i}.toml")), "{text}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.exists());
    }
    // Neither a preset nor a file.
    let o = run(&[
        "simulate",
        &example(),
        "-o",
        out.to_str().unwrap(),
        "--motion",
        "spin",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("still, turn, nod, shake"),
        "{}",
        stderr(&o)
    );
    // A bad setting names its key.
    let o = run(&[
        "simulate",
        &example(),
        "-o",
        out.to_str().unwrap(),
        "--set",
        "dynamics.mass_damping=-1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("dynamics.mass_damping"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

#[test]
fn a_turn_writes_json_frames_usda_time_samples_and_a_report() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let o = run(&[
        "simulate",
        &example(),
        "-o",
        &p("t.json"),
        "--frames",
        "7",
        "--motion",
        "turn",
        "--fps",
        "12",
        "--report",
        &p("r.json"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let groom = preload_groom::read(Path::new(&example())).unwrap();
    let out: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("t.json")).unwrap()).unwrap();
    let frames = out["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 7);
    assert!(
        frames
            .iter()
            .all(|f| f.as_array().unwrap().len() == groom.points.len())
    );
    // Frame 1 is the groom; the roots turn with the scalp (the turn is under way at 0.5 s).
    assert_eq!(frames[0][0][0].as_f64(), Some(groom.points[0][0]));
    let root_moved = (0..3)
        .map(|c| frames[6][0][c].as_f64().unwrap() - groom.points[0][c])
        .map(|d| d * d)
        .sum::<f64>()
        .sqrt();
    assert!(root_moved > 1e-4, "{root_moved}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("r.json")).unwrap()).unwrap();
    let rows = report["frames"].as_array().unwrap();
    assert_eq!(rows.len(), 7);
    for key in [
        "frame",
        "time",
        "wall_seconds",
        "solver_iterations",
        "max_sag",
        "median_sag",
        "kinetic_energy",
    ] {
        assert!(rows[3].get(key).is_some(), "{key}");
    }
    assert_eq!(report["totals"]["frames"].as_u64(), Some(7));
    assert_eq!(report["totals"]["steps"].as_u64(), Some(6));
    assert_eq!(report["totals"]["failed_steps"].as_u64(), Some(0));
    // The groom as its own rest shape sags.
    assert!(report["totals"]["max_sag"].as_f64().unwrap() > 1e-3);

    let o = run(&[
        "simulate",
        &example(),
        "-o",
        &p("t.usda"),
        "--frames",
        "3",
        "--motion",
        "nod",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(p("t.usda")).unwrap();
    assert!(text.contains("timeCodesPerSecond = 24.0"));
    assert!(text.contains("endTimeCode = 3.0"));
    assert!(text.contains("points.timeSamples"));
    // The same animation as a crate file: a groom the readers take (its default points are the
    // groom's), bigger than nothing, and usd-core reads its samples (crates/groom/tests/usd_core.rs).
    let o = run(&[
        "simulate",
        &example(),
        "-o",
        &p("t.usdc"),
        "--frames",
        "3",
        "--motion",
        "nod",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let crate_groom = preload_groom::read(Path::new(&p("t.usdc"))).unwrap();
    let text_groom = preload_groom::read(Path::new(&p("t.usda"))).unwrap();
    assert_eq!(crate_groom.points, text_groom.points);
    // Other outputs are refused before any work.
    let o = run(&["simulate", &example(), "-o", &p("t.hair")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!Path::new(&p("t.hair")).exists());
}

/// The deepest point of `frames` inside the sphere of radius 0.1 whose centre at frame `k` is
/// `centre(k)`, m (negative: every point outside).
fn deepest(frames: &[serde_json::Value], centre: impl Fn(usize) -> [f64; 3]) -> f64 {
    let mut deepest = f64::NEG_INFINITY;
    for (k, frame) in frames.iter().enumerate() {
        let c = centre(k);
        for p in frame.as_array().unwrap() {
            let d = (0..3)
                .map(|i| p[i].as_f64().unwrap() - c[i])
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt();
            deepest = deepest.max(0.1 - d);
        }
    }
    deepest
}

#[test]
fn with_colliders_the_qp_backend_keeps_a_draped_groom_outside_the_moving_head() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let head = workspace().join("fixtures/colliders/head_sphere.toml");
    let o = run(&[
        "generate",
        "--style",
        "draped",
        "--strands",
        "2",
        "--points",
        "10",
        "--length",
        "0.3",
        "-o",
        &p("d.json"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // The head moves 5 cm along x in 0.25 s (smoothstep), carrying the collider with it.
    std::fs::write(
        p("m.toml"),
        "[[key]]\ntime = 0.0\n[[key]]\ntime = 0.25\ntranslation = [0.05, 0.0, 0.0]\n",
    )
    .unwrap();
    let centre = |k: usize| {
        let u = (k as f64 / 24.0 / 0.25).min(1.0);
        [0.05 * u * u * (3.0 - 2.0 * u), 0.0, 0.0]
    };
    let simulate = |backend: &str, out: &str| {
        let mut args = vec![
            "simulate".to_string(),
            p("d.json"),
            "-o".into(),
            p(out),
            "--frames".into(),
            "10".into(),
            "--motion".into(),
            p("m.toml"),
            "--report".into(),
            p("r.json"),
            "--backend".into(),
            backend.into(),
        ];
        if backend == "qp" {
            args.extend(["--colliders".into(), head.to_str().unwrap().to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let out: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p(out)).unwrap()).unwrap();
        let frames = out["frames"].as_array().unwrap().clone();
        assert_eq!(frames.len(), 10);
        deepest(&frames, centre)
    };
    let with_head = simulate("qp", "q.json");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("r.json")).unwrap()).unwrap();
    assert!(report["backend"].as_str().unwrap().starts_with("qp/"));
    let without = simulate("newton", "n.json");
    // Without colliders the hair lying on the head falls into it; with them it stays out
    // (within 1e-6 of the strand length; the SQP converges to 1e-7 L of penetration).
    assert!(without > 1e-3, "newton: {without}");
    assert!(with_head < 1e-6 * 0.3 + 1e-9, "qp: {with_head}");
}

#[test]
fn figure_with_motion_draws_two_rows_of_the_selected_frames() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("f.png");
    let report = dir.path().join("r.json");
    let o = run(&[
        "figure",
        &example(),
        "--motion",
        "nod",
        "--frames",
        "1,3",
        "--size",
        "400x500",
        "-o",
        png.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let bytes = std::fs::read(&png).unwrap();
    // PNG header: width and height (big endian) at bytes 16..24.
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!((width, height), (400, 500));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let without = r["without_preload"].as_array().unwrap();
    let with = r["with_preload"].as_array().unwrap();
    assert_eq!((without.len(), with.len()), (2, 2));
    // Frame 1 is the groom in both rows; by frame 3 the groom as rest has sagged more than
    // the preloaded groom has moved.
    assert!(without[0]["max_sag"].as_f64().unwrap() < 1e-12);
    assert!(without[1]["max_sag"].as_f64().unwrap() > with[1]["max_sag"].as_f64().unwrap());
    // Frame 0 does not exist.
    let o = run(&[
        "figure",
        &example(),
        "--motion",
        "still",
        "--frames",
        "0,2",
        "-o",
        dir.path().join("g.png").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}
