//! What the commands refuse before any work, and what they refuse to call a success: every
//! path a command reads or writes checked together, bounds on what a motion, a frame count,
//! an f32 write or a USD name may be, and a settle server that checks each strand as the
//! in-process commands check a groom.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_preload")
}

fn run(args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/examples/wavy.usda")
}

/// `args` exit 2 with `expected` in the message.
fn refused(args: &[&str], expected: &str) {
    let o = run(args);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    assert!(stderr(&o).contains(expected), "{args:?}: {}", stderr(&o));
}

const MOTION: &str = "[[key]]\ntime = 0.0\n\n[[key]]\ntime = 0.5\nangle = 20.0\n";

#[test]
fn a_motion_file_is_never_overwritten_by_an_output() {
    let dir = tempfile::tempdir().unwrap();
    let motion = dir.path().join("m.toml");
    std::fs::write(&motion, MOTION).unwrap();
    let (m, example) = (motion.to_str().unwrap(), example());
    let example = example.to_str().unwrap();
    let out = dir.path().join("o.usda");
    let png = dir.path().join("f.png");
    for args in [
        vec![
            "simulate",
            example,
            "-o",
            out.to_str().unwrap(),
            "--motion",
            m,
            "--report",
            m,
        ],
        vec!["simulate", example, "-o", m, "--motion", m],
        vec![
            "figure",
            example,
            "-o",
            png.to_str().unwrap(),
            "--motion",
            m,
            "--frames",
            "1,2",
            "--report",
            m,
        ],
    ] {
        refused(&args, "are the same file");
        assert_eq!(
            std::fs::read_to_string(&motion).unwrap(),
            MOTION,
            "{args:?}"
        );
        assert!(!out.exists() && !png.exists(), "{args:?}");
    }
}

#[test]
fn frame_counts_that_cannot_be_held_are_refused_before_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.usda");
    let example = example();
    let example = example.to_str().unwrap();
    refused(
        &[
            "simulate",
            example,
            "-o",
            out.to_str().unwrap(),
            "--frames",
            "1000000000",
        ],
        "held in memory",
    );
    let png = dir.path().join("f.png");
    refused(
        &[
            "figure",
            example,
            "-o",
            png.to_str().unwrap(),
            "--motion",
            "turn",
            "--frames",
            "1,1000000000",
        ],
        "in 2 simulations",
    );
}

#[test]
fn absurd_motions_are_refused_or_fail_honestly() {
    let dir = tempfile::tempdir().unwrap();
    let example = example();
    let example = example.to_str().unwrap();
    let out = dir.path().join("o.usda");
    // An angle is an orientation: beyond a full turn it says nothing a smaller one does not.
    let spinning = dir.path().join("spin.toml");
    std::fs::write(
        &spinning,
        "[[key]]\ntime = 0.0\n\n[[key]]\ntime = 0.1\nangle = 1e300\n",
    )
    .unwrap();
    refused(
        &[
            "simulate",
            example,
            "-o",
            out.to_str().unwrap(),
            "--motion",
            spinning.to_str().unwrap(),
        ],
        "between -360 and 360",
    );
    // A translation of a million units in a tenth of a second stretches every strand far
    // beyond what hair can: the steps fail, named, and the command exits 1.
    let flung = dir.path().join("fling.toml");
    std::fs::write(
        &flung,
        "[[key]]\ntime = 0.0\n\n[[key]]\ntime = 0.1\ntranslation = [1e6, 0.0, 0.0]\n",
    )
    .unwrap();
    let o = run(&[
        "simulate",
        example,
        "-o",
        out.to_str().unwrap(),
        "--motion",
        flung.to_str().unwrap(),
        "--frames",
        "4",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("overstretched"), "{}", stderr(&o));
}

#[test]
fn a_usd_name_that_is_not_an_identifier_is_refused_before_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.usda");
    let example = example();
    for name in [
        "primvars:rest.foo",
        "primvars:1rest",
        "primvars:",
        "rest name",
    ] {
        refused(
            &[
                "run",
                example.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
                "--set",
                &format!("output.rest_name={name}"),
            ],
            "not a usable USD property name",
        );
        assert!(!out.exists());
    }
}

#[test]
fn a_groom_far_from_the_origin_is_not_written_through_f32() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("g.json");
    let o = run(&[
        "convert",
        example().to_str().unwrap(),
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut groom: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for p in groom["points"].as_array_mut().unwrap() {
        p[0] = serde_json::json!(p[0].as_f64().unwrap() + 1e6);
    }
    let far = dir.path().join("far.json");
    std::fs::write(&far, serde_json::to_string(&groom).unwrap()).unwrap();
    let out = dir.path().join("far.usda");
    refused(
        &["run", far.to_str().unwrap(), "-o", out.to_str().unwrap()],
        "stores points as f32",
    );
    assert!(!out.exists());
}

#[test]
fn bad_sizes_and_settings_are_refused_before_work() {
    let dir = tempfile::tempdir().unwrap();
    let example = example();
    let example = example.to_str().unwrap();
    let png = dir.path().join("f.png");
    let png = png.to_str().unwrap();
    refused(
        &["figure", example, "-o", png, "--size", "1800x72O"],
        "1800x72O",
    );
    // A size inside the documented range that two rows of frames cannot take: the message
    // names the size given.
    refused(
        &[
            "figure", example, "-o", png, "--motion", "turn", "--frames", "1,2", "--size",
            "9000x720",
        ],
        "image size 9000x720",
    );
    let out = dir.path().join("o.usda");
    let out = out.to_str().unwrap();
    refused(
        &["run", example, "-o", out, "--set", "settle.tolerance=1.5"],
        "settle.tolerance",
    );
    refused(
        &[
            "simulate",
            example,
            "-o",
            out,
            "--set",
            "dynamics.fps=1e300",
        ],
        "dynamics.fps",
    );
    refused(
        &[
            "simulate",
            example,
            "-o",
            out,
            "--set",
            "dynamics.substeps=100000",
        ],
        "dynamics.substeps",
    );
    refused(
        &[
            "run",
            example,
            "-o",
            out,
            "--set",
            "preload.step_size=1e-300",
        ],
        "preload.step_size",
    );
}

#[test]
fn small_conveniences_of_the_front_end() {
    let dir = tempfile::tempdir().unwrap();
    // `-vv` is `-v`.
    let o = run(&["-vv", "info", example().to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A JSON groom saved with a byte-order mark reads.
    let json = dir.path().join("g.json");
    assert!(
        run(&[
            "convert",
            example().to_str().unwrap(),
            json.to_str().unwrap()
        ])
        .status
        .success()
    );
    let mut bytes = "\u{feff}".as_bytes().to_vec();
    bytes.extend(std::fs::read(&json).unwrap());
    let bom = dir.path().join("bom.json");
    std::fs::write(&bom, bytes).unwrap();
    let o = run(&["info", bom.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `preload serve` refuses, strand by strand, what in-process commands refuse before work:
/// through it a job with gravity out of the physical range, or roots inside a collider, ends
/// with exit 2 as in-process, not with a success.
#[test]
fn the_server_checks_what_in_process_commands_check() {
    let dir = tempfile::tempdir().unwrap();
    let example = example();
    let example = example.to_str().unwrap();
    let out = dir.path().join("o.json");
    let out = out.to_str().unwrap();
    for gravity in ["[0, -1e-40, 0]", "[0, -1e40, 0]"] {
        let set = format!("scene.gravity={gravity}");
        refused(
            &["run", example, "-o", out, "--set", &set],
            "outside the range",
        );
        let serve = format!("'{}' serve --set '{set}'", bin());
        refused(
            &[
                "run",
                example,
                "-o",
                out,
                "--set",
                &set,
                "--settle-cmd",
                &serve,
            ],
            "outside the range",
        );
        assert!(!Path::new(out).exists());
    }
    // Every root of the example inside one sphere.
    let scene = dir.path().join("sphere.toml");
    std::fs::write(
        &scene,
        "[[collider]]\nkind = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1e3\n",
    )
    .unwrap();
    let scene = scene.to_str().unwrap();
    refused(
        &["run", example, "-o", out, "--colliders", scene],
        "inside collider",
    );
    let serve = format!("'{}' serve --colliders '{scene}'", bin());
    refused(
        &["run", example, "-o", out, "--settle-cmd", &serve],
        "inside collider",
    );
}

/// A request the server cannot use (radii that do not match the rest points, a root held
/// inside its collider while the rest shape's first point lies outside) is answered with an
/// `error` entry; the server neither crashes nor settles it.
#[test]
fn the_server_answers_malformed_strands_with_an_error() {
    use std::io::{BufRead, Write};
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("sphere.toml");
    std::fs::write(
        &scene,
        "[[collider]]\nkind = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\n",
    )
    .unwrap();
    let mut server = Command::new(bin())
        .args(["serve", "--colliders", scene.to_str().unwrap()])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = server.stdin.take().unwrap();
    let mut output = std::io::BufReader::new(server.stdout.take().unwrap());
    let mut ask = |line: &str| -> serde_json::Value {
        writeln!(input, "{line}").unwrap();
        input.flush().unwrap();
        let mut reply = String::new();
        output.read_line(&mut reply).unwrap();
        serde_json::from_str(&reply).unwrap_or_else(|e| panic!("{e}: {reply:?}"))
    };
    assert_eq!(ask(r#"{"op":"hello","protocol":1}"#)["protocol"], 1);
    let strand = |id: usize, root: &str, rest0: &str, radii: &str| {
        format!(
            r#"{{"id":{id},"rest":[{rest0},[0,2.5,0],[0,3,0]],"units_per_meter":100,"clamp":{{"root":{root},"tangent":[0,1,0]}},"pins":[],"load":{{"gravity":[0,-9.81,0],"factor":1}},"radii":{radii},"warm":null}}"#
        )
    };
    let reply = ask(&format!(
        r#"{{"op":"settle","batch":1,"strands":[{},{},{}]}}"#,
        strand(0, "[0,2,0]", "[0,2,0]", "[0.004,0.004]"),
        strand(1, "[0,0.5,0]", "[0,2,0]", "null"),
        strand(2, "[0,2,0]", "[0,2,0]", "null"),
    ));
    let strands = reply["strands"].as_array().unwrap();
    let error = |s: usize| {
        strands[s]["error"]["message"]
            .as_str()
            .unwrap_or_default()
            .to_string()
    };
    assert!(error(0).contains("2 radii for 3 rest points"), "{reply}");
    assert!(error(1).contains("inside collider"), "{reply}");
    assert_eq!(strands[2]["status"], "converged", "{reply}");
    drop(input);
    assert!(server.wait().unwrap().success());
}

/// Points that f32 would round onto their neighbour are found before any work, not when the
/// result is written after the whole simulation.
#[test]
fn an_f32_collapse_is_found_before_the_simulation() {
    let dir = tempfile::tempdir().unwrap();
    let groom = dir.path().join("g.json");
    std::fs::write(
        &groom,
        r#"{"format":"preload-groom","version":1,"curve_vertex_counts":[3],
            "points":[[0,0,0],[0,0.5,0],[0,0.500000001,0]],"units_per_meter":100}"#,
    )
    .unwrap();
    let out = dir.path().join("o.usda");
    let args = [
        "simulate",
        groom.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--frames",
        "20000",
    ];
    refused(&args, "rounds onto the previous one");
    // Refused before the simulation: it printed no summary of frames.
    let o = run(&args);
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(!out.exists());
}

/// Messages say what is wrong once, name the file, and stay readable.
#[test]
fn messages_name_the_file_and_stay_short() {
    let dir = tempfile::tempdir().unwrap();
    let example = example();
    let example = example.to_str().unwrap();
    let out = dir.path().join("o.usda");
    let out = out.to_str().unwrap();
    // The physical range names the input file, and a subnormal gravity gets a number.
    for gravity in ["[0, -1e-40, 0]", "[0, -5e-324, 0]"] {
        let o = run(&[
            "run",
            example,
            "-o",
            out,
            "--set",
            &format!("scene.gravity={gravity}"),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("wavy.usda") && err.contains("outside the range"),
            "{err}"
        );
        assert!(!err.contains("NaN"), "{err}");
    }
    // A bound said once.
    let o = run(&[
        "simulate",
        example,
        "-o",
        out,
        "--set",
        "dynamics.max_splits=17",
    ]);
    let err = stderr(&o);
    assert!(
        err.contains("dynamics.max_splits must lie in [0, 16]"),
        "{err}"
    );
    assert!(!err.contains("(17) (17)"), "{err}");
    // A configuration file of one 400 KB line is not echoed whole.
    let config = dir.path().join("c.toml");
    std::fs::write(
        &config,
        format!("[material]\nradius = {}\n", "9".repeat(400_000) + "x"),
    )
    .unwrap();
    let o = run(&[
        "run",
        example,
        "-o",
        out,
        "--config",
        config.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).len() < 5_000,
        "{} bytes of message",
        stderr(&o).len()
    );
    // A width that f32 would write as 0 is refused before work.
    let json = dir.path().join("g.json");
    assert!(
        run(&["convert", example, json.to_str().unwrap()])
            .status
            .success()
    );
    let mut groom: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    groom["widths"][5] = serde_json::json!(1e-50);
    std::fs::write(&json, serde_json::to_string(&groom).unwrap()).unwrap();
    refused(
        &["run", json.to_str().unwrap(), "-o", out],
        "it would be written as 0",
    );
}
