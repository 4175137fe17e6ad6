//! The `--quick` comparison table is a snapshot: a change to any method's quality or cost shows
//! up in review. Wall time is left out (it is the one column that varies between runs).

use xtask::compare::MethodKind;

#[test]
fn quick_comparison_table() {
    let cases = xtask::compare::quick_cases().unwrap();
    let rows = xtask::compare::run_all(&cases, &xtask::compare::MODELS, &|_| {}).unwrap();
    for row in &rows {
        // Every method reaches the goal (the closed-box ones with fail-safe pins where needed),
        // except DER inverse statics verified by rest positions alone, which lose the rest
        // twist on the non-planar wavy groom.
        let must_pass = !(row.model == "der"
            && row.method == MethodKind::InversePositions
            && row.groom == "wavy-8");
        if must_pass {
            assert!(row.max_residual <= 1e-5, "{row:?}");
        }
    }
    insta::assert_snapshot!(xtask::compare::format_table(&rows, false));
}

/// The snapshot catches a quality change: with the fast method's tolerance tightened from
/// 5e-6 to 1e-6 the table no longer matches the stored one, in the fast (and adjoint, which
/// stops at the same tolerance) rows only.
#[test]
fn a_changed_tolerance_fails_the_snapshot() {
    let stored = include_str!("snapshots/quick_compare__quick_comparison_table.snap");
    // The stored table follows insta's `---` metadata header.
    let stored_table = stored.splitn(3, "---\n").nth(2).expect("insta header");
    let cases = xtask::compare::quick_cases().unwrap();
    let mut settings = xtask::compare::CompareSettings::default();
    settings.fast.tolerance = 1e-6;
    let rows =
        xtask::compare::run_all_with(&cases, &xtask::compare::MODELS, &settings, &|_| {}).unwrap();
    let table = xtask::compare::format_table(&rows, false);
    assert_ne!(table.trim_end(), stored_table.trim_end());
    let changed: Vec<&str> = table
        .lines()
        .zip(stored_table.lines())
        .filter(|(new, old)| new != old)
        .map(|(new, _)| new)
        .collect();
    assert!(!changed.is_empty());
    eprintln!(
        "rows changed by fast.tolerance = 1e-6:\n{}",
        changed.join("\n")
    );
    for line in &changed {
        let method = line.split_whitespace().nth(2).unwrap();
        assert!(
            method == "fast" || method == "adjoint",
            "a fast-tolerance change moved another row: {line}"
        );
    }
    assert!(
        changed
            .iter()
            .any(|l| l.split_whitespace().nth(2) == Some("fast"))
    );
}
