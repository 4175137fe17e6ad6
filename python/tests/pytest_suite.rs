//! Runs the Python module's pytest suite (`python/tests/`) from `cargo test`: builds the module
//! with maturin into a venv under the target directory (packages pinned in
//! `python/requirements-test.txt`), then runs pytest. Skips, saying why, only where no `python3`
//! exists.

use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn check(what: &str, output: std::process::Output) {
    assert!(
        output.status.success(),
        "{what} failed:\n{}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn pytest_suite_of_the_python_module() {
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
    // The project's venv helper (reused while the requirements are unchanged, one installer
    // at a time); exit 3 means no python3.
    let venv = Command::new("bash")
        .arg(workspace().join(".ci/py-venv"))
        .arg(workspace().join("python/requirements-test.txt"))
        .arg(tmp.join("py-venv-module"))
        .output()
        .unwrap();
    if venv.status.code() == Some(3) {
        println!("skipped: {}", String::from_utf8_lossy(&venv.stderr).trim());
        return;
    }
    let python = PathBuf::from(String::from_utf8(venv.stdout.clone()).unwrap().trim());
    check(".ci/py-venv python/requirements-test.txt", venv);
    let bin = python.parent().unwrap().to_path_buf();
    // maturin runs cargo in this workspace (the target directory of this test run, so the
    // dependencies built for it are reused); its executable must be on PATH.
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    check(
        "pip install ./python",
        Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "--no-build-isolation",
                "--no-deps",
                "--force-reinstall",
            ])
            .arg(workspace().join("python"))
            .env("PATH", &path)
            .output()
            .unwrap(),
    );
    // The CLI the tests compare with: this run's own build of it.
    let cli = tmp.join("../debug/preload");
    if !cli.exists() {
        check(
            "cargo build -p preload-cli",
            Command::new(env!("CARGO"))
                .args(["build", "-p", "preload-cli"])
                .current_dir(workspace())
                .output()
                .unwrap(),
        );
    }
    // Not from python/: `python -m` puts the working directory first on sys.path, where the
    // source tree's `preload/` (without its compiled part) would shadow the installed module.
    let output = Command::new(&python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(workspace().join("python/tests"))
        .current_dir(tmp)
        .env("PRELOAD_CLI", &cli)
        .env("PRELOAD_WORKSPACE", workspace())
        .env("PATH", &path)
        .output()
        .unwrap();
    println!("{}", String::from_utf8_lossy(&output.stdout));
    check("pytest python/tests", output);
}
