//! The external settle backend end to end: `preload serve` behind the protocol gives the
//! in-process result bit for bit, the numpy server of `examples/python-settle` preloads a groom,
//! and every fault of a server ends the job with a clear error, no output file and no process
//! left behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_preload")
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(args: &[&str]) -> Output {
    Command::new(bin()).args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn report(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The strands' reports without what names the backend or times it.
fn strand_reports(report: &serde_json::Value) -> &serde_json::Value {
    &report["strands"]
}

/// A preload through `preload serve` writes the same file, byte for byte, as the in-process
/// backend, with the same settle counts per strand; the in-process run is driven per strand,
/// the external one in lock-step rounds.
fn serve_matches_in_process(groom: &Path, extra: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let (inner, outer) = (dir.path().join("in.json"), dir.path().join("ex.json"));
    let (inner_report, outer_report) = (dir.path().join("rin.json"), dir.path().join("rex.json"));
    let groom = groom.to_str().unwrap();
    let mut args = vec!["run", groom, "-q"];
    args.extend_from_slice(extra);
    let mut a = args.clone();
    a.extend(["-o", inner.to_str().unwrap(), "--report"]);
    a.push(inner_report.to_str().unwrap());
    let o = run(&a);
    assert!(o.status.success(), "{}", stderr(&o));
    // The server gets the same configuration keys (its material is its own).
    let mut serve = format!("'{}' serve", bin());
    for pair in extra.windows(2).filter(|w| w[0] == "--set") {
        serve.push_str(&format!(" --set '{}'", pair[1]));
    }
    let mut b = args.clone();
    b.extend(["-o", outer.to_str().unwrap(), "--report"]);
    b.push(outer_report.to_str().unwrap());
    b.extend(["--settle-cmd", &serve]);
    let o = run(&b);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read(&inner).unwrap() == std::fs::read(&outer).unwrap(),
        "{groom} {extra:?}: the external run wrote another groom"
    );
    let (ri, ro) = (report(&inner_report), report(&outer_report));
    assert_eq!(strand_reports(&ri), strand_reports(&ro), "{groom}");
    assert_eq!(ri["totals"], ro["totals"]);
    assert_eq!(ri["drive"], "per_strand");
    assert_eq!(ro["drive"], "lock_step");
    assert_eq!(
        ro["backend"],
        format!("external/{}", ri["backend"].as_str().unwrap())
    );
    let busiest = ri["strands"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["settle_calls"].as_u64().unwrap())
        .max()
        .unwrap();
    assert_eq!(ro["rounds"].as_u64().unwrap(), busiest);
}

#[test]
fn serve_gives_the_in_process_result_bit_for_bit_on_the_bundled_example() {
    let example = workspace().join("fixtures/examples/wavy.usda");
    serve_matches_in_process(&example, &[]);
    serve_matches_in_process(
        &example,
        &[
            "--method",
            "paper",
            "--steps",
            "10",
            "--set",
            "material.model=mass-spring",
        ],
    );
}

#[test]
fn serve_gives_the_in_process_result_bit_for_bit_on_sintel() {
    let sintel = workspace().join("fixtures/grooms/sintel/sintel_hair.tfx");
    serve_matches_in_process(&sintel, &["--set", "scene.units_per_meter=100"]);
}

/// Verify and settle through the server agree with in-process too (one batch each).
#[test]
fn verify_and_settle_through_serve_agree_with_in_process() {
    let dir = tempfile::tempdir().unwrap();
    let example = workspace().join("fixtures/examples/wavy.usda");
    let pre = dir.path().join("pre.json");
    let o = run(&[
        "run",
        example.to_str().unwrap(),
        "-o",
        pre.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let serve = format!("'{}' serve", bin());
    for (name, external) in [("in", false), ("ex", true)] {
        let settled = dir.path().join(format!("settled_{name}.json"));
        let verified = dir.path().join(format!("verify_{name}.json"));
        let mut s = vec![
            "settle",
            pre.to_str().unwrap(),
            "-o",
            settled.to_str().unwrap(),
        ];
        let mut v = vec!["verify", pre.to_str().unwrap(), "--report"];
        v.push(verified.to_str().unwrap());
        if external {
            s.extend(["--settle-cmd", &serve]);
            v.extend(["--settle-cmd", &serve]);
        }
        let o = run(&s);
        assert!(o.status.success(), "{}", stderr(&o));
        let o = run(&v);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let read = |p: &str| std::fs::read(dir.path().join(p)).unwrap();
    assert_eq!(read("settled_in.json"), read("settled_ex.json"));
    let (a, b) = (
        report(&dir.path().join("verify_in.json")),
        report(&dir.path().join("verify_ex.json")),
    );
    assert_eq!(a["strands"], b["strands"]);
}

/// A Python with numpy in a venv under the target directory, from the example's pinned
/// requirements; `None` (and the reason printed) only where no `python3` exists.
fn numpy_python() -> Option<PathBuf> {
    // The project's venv helper (reused while the requirements are unchanged, one installer
    // at a time); exit 3 means no python3.
    let out = Command::new("bash")
        .arg(workspace().join(".ci/py-venv"))
        .arg(workspace().join("examples/python-settle/requirements.txt"))
        .arg(Path::new(env!("CARGO_TARGET_TMPDIR")).join("py-venv-settle"))
        .output()
        .unwrap();
    if out.status.code() == Some(3) {
        println!("skipped: {}", stderr(&out).trim());
        return None;
    }
    assert!(out.status.success(), ".ci/py-venv: {}", stderr(&out));
    Some(PathBuf::from(String::from_utf8(out.stdout).unwrap().trim()))
}

/// The independent numpy rod server preloads a generated groom of 20 wavy strands, and verify
/// through it passes at 1e-5 of the strand length; the rest shapes are its own (its model is
/// not this project's).
#[test]
fn the_numpy_server_preloads_and_verifies_a_generated_groom() {
    let Some(python) = numpy_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let groom = dir.path().join("g.json");
    let o = run(&[
        "generate",
        "--style",
        "wavy",
        "--strands",
        "20",
        "--points",
        "12",
        "--length",
        "0.1",
        "--seed",
        "5",
        "-o",
        groom.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let server = workspace().join("examples/python-settle/server.py");
    let command = format!("'{}' '{}'", python.display(), server.display());
    let (pre, rep) = (dir.path().join("pre.json"), dir.path().join("rep.json"));
    let o = run(&[
        "run",
        groom.to_str().unwrap(),
        "-o",
        pre.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
        "--settle-cmd",
        &command,
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = report(&rep);
    assert_eq!(r["backend"], "external/python-numpy/chain");
    assert_eq!(r["totals"]["failed"], 0);
    let verified = dir.path().join("verify.json");
    let o = run(&[
        "verify",
        pre.to_str().unwrap(),
        "--tolerance",
        "1e-5",
        "--report",
        verified.to_str().unwrap(),
        "--settle-cmd",
        &command,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = report(&verified);
    assert_eq!(v["passed"], true);
    assert!(
        v["max_residual"].as_f64().unwrap() <= 1e-5,
        "{}",
        v["max_residual"]
    );
    // Another model: the in-process DER backend does not hold these rest shapes.
    let o = run(&["verify", pre.to_str().unwrap(), "--tolerance", "1e-5", "-q"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
}

/// A server that settles inexactly (the example server stopping after a fixed number of
/// Newton iterations and calling it converged, or at a loose force tolerance) is caught: the
/// run through it fails strands as inconsistent (exit 1), and verify through it of the rest
/// shapes the exact example server found fails them too, saying what was seen and what to do.
#[test]
fn inexact_servers_are_caught_by_run_and_verify() {
    let Some(python) = numpy_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let groom = dir.path().join("g.json");
    let o = run(&[
        "generate",
        "--style",
        "wavy",
        "--strands",
        "6",
        "--points",
        "12",
        "--length",
        "0.1",
        "--seed",
        "5",
        "-o",
        groom.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let exact = format!(
        "'{}' '{}'",
        python.display(),
        workspace()
            .join("examples/python-settle/server.py")
            .display()
    );
    let pre = dir.path().join("pre.json");
    let o = run(&[
        "run",
        groom.to_str().unwrap(),
        "-o",
        pre.to_str().unwrap(),
        "--settle-cmd",
        &exact,
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let inexact_server = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/inexact_server.py");
    for shortcut in [
        ["iterations", "1"],
        ["iterations", "2"],
        ["tolerance", "1e-2"],
    ] {
        let command = format!(
            "'{}' '{}' {} {}",
            python.display(),
            inexact_server.display(),
            shortcut[0],
            shortcut[1]
        );
        let (out, rep) = (dir.path().join("inexact.json"), dir.path().join("rep.json"));
        let o = run(&[
            "run",
            groom.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--report",
            rep.to_str().unwrap(),
            "--settle-cmd",
            &command,
        ]);
        // The run fails (exit 1): as inconsistent where the ramp got through, as pinned at every
        // vertex where the shortcut kept even the fail-safe from converging. Any strand it
        // certified must pass the exact server's verify.
        assert_eq!(o.status.code(), Some(1), "{shortcut:?}: {}", stderr(&o));
        let r = report(&rep);
        let totals = &r["totals"];
        let (inconsistent, fully_pinned) = (
            totals["inconsistent"].as_u64().unwrap(),
            totals["fully_pinned"].as_u64().unwrap(),
        );
        assert!(inconsistent + fully_pinned > 0, "{shortcut:?}: {totals}");
        let stdout = String::from_utf8_lossy(&o.stdout);
        if inconsistent > 0 {
            assert!(
                stdout.contains("inconsistent: the box answered differently"),
                "{stdout}"
            );
        }
        if fully_pinned > 0 {
            assert!(stdout.contains("pinned at every vertex"), "{stdout}");
        }
        let truth = dir.path().join("truth.json");
        run(&[
            "verify",
            out.to_str().unwrap(),
            "--report",
            truth.to_str().unwrap(),
            "--settle-cmd",
            &exact,
            "-q",
        ]);
        let truth = report(&truth);
        for (s, strand) in r["strands"].as_array().unwrap().iter().enumerate() {
            if strand["outcome"] != "failed" {
                assert_eq!(
                    truth["strands"][s]["passed"], true,
                    "{shortcut:?}: strand {s} certified through the inexact server fails the \
                     exact one: {}",
                    truth["strands"][s]
                );
            }
        }
        let verified = dir.path().join("verify.json");
        let o = run(&[
            "verify",
            pre.to_str().unwrap(),
            "--report",
            verified.to_str().unwrap(),
            "--settle-cmd",
            &command,
        ]);
        assert_eq!(o.status.code(), Some(1), "{shortcut:?}: {}", stderr(&o));
        let v = report(&verified);
        assert!(
            v["inconsistent_strands"].as_u64().unwrap() > 0,
            "{shortcut:?}"
        );
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            stdout.contains("more iterations or a tighter force tolerance"),
            "{stdout}"
        );
    }
}

/// Whether process `pid` is gone (or a zombie nobody reaped yet: it runs no more).
fn gone(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(stat) => stat
            .rsplit(')')
            .next()
            .is_some_and(|rest| rest.trim_start().starts_with('Z')),
    }
}

fn wait_gone(pid: u32) -> bool {
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        if gone(pid) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// Every fault of a server: the exit code (2 at the start, 1 during the job), a message that
/// names the command and what went wrong with the server's stderr, no output file, and neither
/// the server nor the helper it started left running.
#[test]
fn every_server_fault_is_a_clear_error_without_output_or_orphans() {
    if Command::new("python3").arg("--version").output().is_err() {
        println!("skipped: no python3 on this machine");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let example = workspace().join("fixtures/examples/wavy.usda");
    let script = workspace().join("crates/cli/tests/servers/faulty.py");
    let cases: [(&str, i32, &str); 15] = [
        (
            "exit_at_start",
            2,
            "exited before answering (exit status: 3)",
        ),
        ("bad_hello", 2, "which is not a hello reply"),
        (
            "wrong_protocol",
            2,
            "speaks protocol 7, this preload speaks 1",
        ),
        (
            "hang_at_hello",
            2,
            "did not answer within 2 s (settle.timeout)",
        ),
        (
            "exit_mid_job",
            1,
            "exited before answering (exit status: 139)",
        ),
        (
            "malformed",
            1,
            "`this is not json`, which is not a settle reply",
        ),
        (
            "truncated",
            1,
            "exited in the middle of a line (40 bytes without a newline",
        ),
        ("wrong_strand_count", 1, "with 23 strands, 24 were asked"),
        (
            "wrong_point_count",
            1,
            "strand 0: 15 positions for a strand of 16 vertices",
        ),
        ("nan", 1, "which is not a settle reply"),
        (
            "null_number",
            1,
            "strand 0: position 1, coordinate 0 is not a finite number",
        ),
        (
            "unknown_status",
            1,
            "strand 0: unknown status `mostly_converged`",
        ),
        ("hang", 1, "did not answer within 2 s (settle.timeout)"),
        (
            "error_beside_reply",
            1,
            "answered request 1 with an error: GPU lost",
        ),
        ("stderr_flood", 1, "| settling "),
    ];
    for ((fault, code, message), command) in
        cases.into_iter().flat_map(|c| [(c, "run"), (c, "settle")])
    {
        // `settle` is one request: the handshake faults and the first-request faults alike.
        let out = dir.path().join(format!("{fault}_{command}.usda"));
        let pids = dir.path().join(format!("{fault}_{command}.pids"));
        let subcommand = command;
        let command = format!(
            "python3 '{}' {fault} '{}'",
            script.display(),
            pids.display()
        );
        let started = Instant::now();
        let o = run(&[
            subcommand,
            example.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--settle-cmd",
            &command,
            "--set",
            "settle.timeout=2",
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(code), "{fault} {subcommand}: {err}");
        // The stderr tail is cut: a line of 3 MB shows as 500 bytes.
        assert!(
            err.len() < 20_000,
            "{fault}: {} bytes of message",
            err.len()
        );
        assert!(err.contains(message), "{fault}: {err}");
        assert!(
            err.contains(&format!("settle server `{command}`")),
            "{fault}: {err}"
        );
        // Its first stderr line, unless a flood of later ones pushed it out of the tail.
        assert!(
            fault == "stderr_flood" || err.contains(&format!("| faulty server: fault {fault}")),
            "{fault}: {err}"
        );
        assert!(!out.exists(), "{fault}: an output was written");
        let leftovers: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{fault}: {leftovers:?}");
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "{fault}: took {:?}",
            started.elapsed()
        );
        let text = std::fs::read_to_string(&pids).unwrap();
        for pid in text.split_whitespace() {
            let pid: u32 = pid.parse().unwrap();
            assert!(wait_gone(pid), "{fault}: process {pid} is still running");
        }
    }
}

#[test]
fn a_server_that_cannot_start_or_a_bad_command_is_bad_usage() {
    let dir = tempfile::tempdir().unwrap();
    let example = workspace().join("fixtures/examples/wavy.usda");
    let out = dir.path().join("o.usda");
    for (command, message) in [
        (
            "/nonexistent/settle-server --fast",
            "settle server `/nonexistent/settle-server --fast`: cannot start `/nonexistent/settle-server`",
        ),
        (
            "server 'unclosed",
            "settle.command `server 'unclosed` has an unclosed quote",
        ),
        ("", "settle.command is empty"),
    ] {
        let o = run(&[
            "run",
            example.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--settle-cmd",
            command,
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(message), "{}", stderr(&o));
        assert!(!out.exists());
    }
    // A timeout beyond what a deadline holds, and a backend that contradicts --settle-cmd.
    for (args, message) in [
        (
            vec!["--settle-cmd", "x", "--set", "settle.timeout=1e20"],
            "settle.timeout must be a number of seconds above 0 and at most 1e7",
        ),
        (
            vec!["--settle-cmd", "x", "--backend", "qp"],
            "--settle-cmd is the external backend's server, but --backend is qp",
        ),
    ] {
        let mut a = vec![
            "run",
            example.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ];
        a.extend(args);
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(message), "{}", stderr(&o));
    }
    // Colliders need qp; serve does not serve itself.
    let o = run(&[
        "run",
        example.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--settle-cmd",
        "x",
        "--colliders",
        workspace()
            .join("fixtures/colliders/head_sphere.toml")
            .to_str()
            .unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("colliders need the qp backend"),
        "{}",
        stderr(&o)
    );
    // Time stepping has no external backend: refused, not ignored.
    let o = run(&[
        "simulate",
        example.to_str().unwrap(),
        "-o",
        dir.path().join("anim.json").to_str().unwrap(),
        "--settle-cmd",
        "x",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("answers static settles only"),
        "{}",
        stderr(&o)
    );
    let o = run(&["serve", "--backend", "external"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not `external`"), "{}", stderr(&o));
}

/// SIGTERM to a run whose server hangs: exit 143, and the server and its helper end with it.
#[test]
fn an_interrupted_run_ends_its_server() {
    if Command::new("python3").arg("--version").output().is_err() {
        println!("skipped: no python3 on this machine");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let example = workspace().join("fixtures/examples/wavy.usda");
    let script = workspace().join("crates/cli/tests/servers/faulty.py");
    let pids = dir.path().join("hang.pids");
    let out = dir.path().join("o.usda");
    let command = format!("python3 '{}' hang '{}'", script.display(), pids.display());
    let mut child = Command::new(bin())
        .args([
            "run",
            example.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--settle-cmd",
            &command,
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let until = Instant::now() + Duration::from_secs(20);
    while !std::fs::read_to_string(&pids).is_ok_and(|t| t.ends_with('\n')) {
        assert!(Instant::now() < until, "the server did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    // The handshake and the first request are under way once the server is up.
    std::thread::sleep(Duration::from_millis(300));
    let o = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .output()
        .unwrap();
    assert!(o.status.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143));
    for pid in std::fs::read_to_string(&pids).unwrap().split_whitespace() {
        let pid: u32 = pid.parse().unwrap();
        assert!(wait_gone(pid), "process {pid} is still running");
    }
    assert!(!out.exists());
}
