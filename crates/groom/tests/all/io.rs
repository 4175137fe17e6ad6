//! Format dispatch, errors naming the file, and atomic writes.

use crate::common;
use std::path::Path;

use preload_groom::{Format, Groom, GroomError, ReadOptions, read, read_with, write};

#[test]
fn format_from_the_extension_case_insensitive() {
    let cases = [
        ("a.usda", Format::Usda),
        ("dir.x/A.USDA", Format::Usda),
        ("a.Hair", Format::Hair),
        ("a.TFX", Format::Tfx),
        ("a.obj", Format::Obj),
        ("a.Json", Format::Json),
        ("a.usdc", Format::Usdc),
        ("A.USD", Format::Usd),
        ("a.usdz", Format::Usdz),
        ("a.ABC", Format::Abc),
    ];
    for (path, format) in cases {
        assert_eq!(
            Format::from_path(Path::new(path)).unwrap(),
            format,
            "{path}"
        );
        assert_eq!(Format::from_extension(format.extension()), Some(format));
    }
    for path in ["a.fbx", "noextension", "a.usdx"] {
        let e = Format::from_path(Path::new(path)).unwrap_err();
        assert!(matches!(e, GroomError::UnsupportedFormat { .. }));
        let text = e.to_string();
        assert!(
            text.starts_with(path)
                && text.contains(
                    "read and written: .usda, .usdc, .usd, .usdz, .hair, .obj, .json; read \
                     only: .abc, .tfx"
                ),
            "{text}"
        );
    }
    assert!(Format::ALL.iter().all(|f| f.can_read()));
    let writable: Vec<Format> = Format::ALL.into_iter().filter(|f| f.can_write()).collect();
    assert_eq!(
        writable,
        [
            Format::Usda,
            Format::Usdc,
            Format::Usd,
            Format::Usdz,
            Format::Hair,
            Format::Obj,
            Format::Json
        ]
    );
}

#[test]
fn every_writable_format_round_trips_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let g = common::small_full_groom();
    for format in Format::ALL.into_iter().filter(|f| f.can_write()) {
        let path = dir
            .path()
            .join(format!("groom.{}", format.extension().to_uppercase()));
        write(&g, &path).unwrap();
        let back = read(&path).unwrap();
        common::assert_same_geometry(&g, &back);
    }
    // Nothing but the seven outputs: no temporary files left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 7);
}

#[test]
fn read_errors_name_the_file() {
    let missing = Path::new("/nonexistent/dir/groom.json");
    let e = read(missing).unwrap_err();
    assert!(matches!(e, GroomError::Io { .. }));
    assert!(
        e.to_string().starts_with("/nonexistent/dir/groom.json: "),
        "{e}"
    );

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.obj");
    std::fs::write(&path, "v 0 0 0\nv 0 1 0\nv 0 1 0\nl 1 2 3\n").unwrap();
    let e = read(&path).unwrap_err();
    assert!(
        matches!(&e, GroomError::Invalid { path: p, strand: Some(0), vertex: Some(2), .. } if p == &path),
        "{e}"
    );
    assert!(
        e.to_string()
            .starts_with(&format!("{}: strand 0, vertex 2: ", path.display())),
        "{e}"
    );

    let bad = ReadOptions {
        min_strand_length: -1.0,
        ..ReadOptions::default()
    };
    let e = read_with(&path, &bad).unwrap_err();
    assert!(e.to_string().contains("min_strand_length"), "{e}");
}

#[test]
fn a_failed_write_leaves_no_file_and_keeps_an_existing_one() {
    let dir = tempfile::tempdir().unwrap();
    let mut bad = common::small_full_groom();
    bad.points[4][0] = f64::NAN;
    for ext in ["usda", "hair", "obj", "json"] {
        let path = dir.path().join(format!("new.{ext}"));
        let e = write(&bad, &path).unwrap_err();
        assert!(
            matches!(&e, GroomError::Invalid { path: p, strand: Some(1), vertex: Some(1), .. } if p == &path),
            "{e}"
        );
        assert!(!path.exists());
    }
    // An existing output survives a failed rewrite untouched.
    let path = dir.path().join("keep.json");
    write(&common::small_full_groom(), &path).unwrap();
    let before = std::fs::read(&path).unwrap();
    write(&bad, &path).unwrap_err();
    assert_eq!(std::fs::read(&path).unwrap(), before);
    // Only keep.json: no temporary files.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["keep.json"]);
}

#[test]
fn write_errors_name_the_file() {
    let g = common::small_full_groom();
    let e = write(&g, Path::new("/nonexistent/dir/out.json")).unwrap_err();
    assert!(matches!(e, GroomError::Io { .. }));
    assert!(
        e.to_string().starts_with("/nonexistent/dir/out.json: "),
        "{e}"
    );
    let dir = tempfile::tempdir().unwrap();
    let e = write(&g, &dir.path().join("out.tfx")).unwrap_err();
    assert!(
        matches!(e, GroomError::UnsupportedFormat { .. })
            && e.to_string().contains("cannot be written"),
        "{e}"
    );
    let empty = Groom::from_curves(Vec::new(), Vec::new());
    let e = write(&empty, &dir.path().join("empty.json")).unwrap_err();
    assert!(e.to_string().contains("no strands"), "{e}");
    // A directory in the way of the target: the rename fails, nothing is left behind.
    let target = dir.path().join("taken.json");
    std::fs::create_dir(&target).unwrap();
    let e = write(&g, &target).unwrap_err();
    assert!(matches!(e, GroomError::Io { .. }), "{e}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[cfg(unix)]
#[test]
fn written_files_get_ordinary_permissions() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let ours = dir.path().join("ours.json");
    write(&common::small_full_groom(), &ours).unwrap();
    // A file created the ordinary way gets 0666 less the umask; ours must match it, not the
    // private 0600 of a temporary file.
    let plain = dir.path().join("plain.txt");
    std::fs::write(&plain, "x").unwrap();
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&ours), mode(&plain));
}

#[test]
fn a_write_removes_the_temporary_files_of_killed_writers_of_its_target() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out.json");
    // `.out.json.PID.HOST.`: this host's tag is the fifth field.
    let ours = preload_groom::temporary_file_prefix("out.json");
    let host = ours.split('.').nth(4).unwrap().to_string();
    let name = |pid: &str, host: &str| {
        dir.path()
            .join(format!(".out.json.{pid}.{host}.a1B2c3.tmp"))
    };
    // PIDs above the kernel's limit (2^22) never run; our own PID runs.
    let dead = name("4194999", &host);
    let running = name(&std::process::id().to_string(), &host);
    let leading_zero = name("04194999", &host);
    let other_host = name("4194999", "0badc0de");
    let other_target = dir
        .path()
        .join(format!(".other.json.4194999.{host}.a1B2c3.tmp"));
    let not_ours = dir.path().join(".out.json.notapid.tmp");
    for p in [
        &dead,
        &running,
        &leading_zero,
        &other_host,
        &other_target,
        &not_ours,
    ] {
        std::fs::write(p, "partial").unwrap();
    }
    write(&common::small_full_groom(), &target).unwrap();
    assert!(!dead.exists(), "a dead writer's temporary file stays");
    for kept in [
        &running,
        &leading_zero,
        &other_host,
        &other_target,
        &not_ours,
    ] {
        assert!(kept.exists(), "{} was removed", kept.display());
    }
    assert_eq!(
        preload_groom::remove_stale_temporary_files(dir.path(), "out.json"),
        0
    );
}

#[test]
fn output_paths_are_checked_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let check = |p: &Path| preload_groom::check_output_path(p).map_err(|e| e.to_string());
    check(&dir.path().join("fine.json")).unwrap();
    let missing = dir.path().join("nodir/out.json");
    let e = check(&missing).unwrap_err();
    assert!(e.contains("does not exist") && e.contains("nodir"), "{e}");
    let e = check(dir.path()).unwrap_err();
    assert!(e.contains("is a folder"), "{e}");
    let file = dir.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let e = check(&file.join("out.json")).unwrap_err();
    assert!(e.contains("it is a file"), "{e}");
    // The check leaves nothing behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    let e = check(&dir.path().join("new.json/")).unwrap_err();
    assert!(e.contains("ends with a separator"), "{e}");
    let long = dir.path().join(format!("{}.json", "c".repeat(240)));
    let e = check(&long).unwrap_err();
    assert!(e.contains("cannot create files"), "{e}");
    #[cfg(unix)]
    {
        let link = dir.path().join("link.json");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        let e = check(&link).unwrap_err();
        assert!(e.contains("symbolic link"), "{e}");
        std::fs::remove_file(&link).unwrap();
        let e = check(Path::new("/dev/null")).unwrap_err();
        assert!(e.contains("not a regular file"), "{e}");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let locked = dir.path().join("locked");
        std::fs::create_dir(&locked).unwrap();
        std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o500)).unwrap();
        // root can write anywhere: only an ordinary user sees the refusal.
        if std::fs::write(locked.join("probe"), "x").is_err() {
            let e = check(&locked.join("out.json")).unwrap_err();
            assert!(e.contains("cannot create files"), "{e}");
        }
        std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
}

#[test]
fn f32_formats_refuse_points_that_would_collapse_into_a_zero_length_segment() {
    // Distinct in f64 (1e-9 apart at 1 m), the same point in f32 (whose step there is 6e-8).
    let points = vec![
        [0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 2.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 1.0 + 1e-9, 0.0],
    ];
    let g = Groom::from_curves(vec![3, 3], points);
    g.validate().unwrap();
    let dir = tempfile::tempdir().unwrap();
    for ext in ["usda", "hair"] {
        let path = dir.path().join(format!("g.{ext}"));
        let e = write(&g, &path).unwrap_err();
        assert!(
            matches!(
                &e,
                GroomError::Invalid {
                    strand: Some(1),
                    vertex: Some(2),
                    ..
                }
            ),
            "{ext}: {e}"
        );
        assert!(e.to_string().contains("f32 precision"), "{ext}: {e}");
        assert!(!path.exists());
    }
    // A strand just above the degenerate length in f64, below it in f32 (far from the
    // origin, where f32 steps are 6e-5).
    let short = Groom::from_curves(
        vec![3],
        vec![
            [1000.0, 0.0, 0.0],
            [1000.0 + 5.0003e-4, 0.0, 0.0],
            [1000.0 + 1.00006e-3, 0.0, 0.0],
        ],
    );
    preload_groom::read_bytes(
        Format::Json,
        &preload_groom::write_bytes(Format::Json, &short).unwrap(),
        &ReadOptions::default(),
    )
    .unwrap();
    for ext in ["usda", "hair"] {
        let path = dir.path().join(format!("short.{ext}"));
        let e = write(&short, &path).unwrap_err();
        assert!(
            matches!(
                &e,
                GroomError::Invalid {
                    strand: Some(0),
                    ..
                }
            ) && e.to_string().contains("degenerate"),
            "{ext}: {e}"
        );
    }
    // f64 formats keep them apart, and read them back.
    for ext in ["json", "obj"] {
        let path = dir.path().join(format!("g.{ext}"));
        write(&g, &path).unwrap();
        assert_eq!(read(&path).unwrap().points, g.points, "{ext}");
    }
}
