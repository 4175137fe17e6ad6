//! The artist map compensates part of gravity; it does not pin the hair. On the real rod models:
//! a constant map `c` is the preload at `c` times gravity (paper: exactly the same loads), its
//! result stands under `c` times gravity with no pins, map 0 is the groom itself, map 1 no map.

use preload_groom::{Groom, Style};
use preload_optimizer::{
    COMPENSATION_PRIMVAR, PreloadResult, PreloadSettings, VerifySettings, preload, verify_with,
};
use preload_settle::{Load, Settle};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};
use preload_tests::{gravity_for, max_distance_over, single_strand};

fn bundled_example() -> Groom {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fixtures/examples/wavy.usda"
    );
    preload_groom::read(std::path::Path::new(path)).expect("the bundled example")
}

fn cantilever() -> (Groom, Load) {
    // β = qL³/EI = 3: a visible sag that a rest shape can hold without pins.
    let goal = single_strand(Style::Cantilever, 21, 0.1);
    (goal, gravity_for(&Material::default(), 0.1, 3.0))
}

fn run(
    goal: &Groom,
    backend: &dyn Settle,
    load: Load,
    settings: &PreloadSettings,
    map: Option<&[f64]>,
) -> PreloadResult {
    preload(goal, backend, load, settings, map, &|_| {}).expect("valid preload input")
}

/// Largest vertex distance between two flat point lists over the groom's shortest strand.
fn max_distance_over_length(goal: &Groom, a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let shortest = (0..goal.strand_count())
        .map(|s| goal.strand_length(s))
        .fold(f64::INFINITY, f64::min);
    max_distance_over(a, b, shortest)
}

/// Settle the result's rest shape under `load` with no pins, from the groom; the largest
/// residual over strand length.
fn sag_without_pins(goal: &Groom, result: &PreloadResult, backend: &dyn Settle, load: Load) -> f64 {
    let mut rest = result.to_groom(goal);
    rest.primvars.remove(COMPENSATION_PRIMVAR);
    assert!(rest.pinned.as_ref().unwrap().iter().all(|p| !p));
    let check = verify_with(&rest, backend, load, &VerifySettings::default()).unwrap();
    assert_eq!(check.partial_strands, 0);
    assert!(
        check.strands.iter().all(|s| s.status.is_converged()),
        "{check:?}"
    );
    check.max_residual
}

fn constant_map(goal: &Groom, c: f64) -> Vec<f64> {
    vec![c; goal.vertex_count()]
}

/// A constant map at `c`: nothing pinned; the paper's rest shape is the preload at `c` times
/// gravity over `c·n` steps (the same loads); both methods' results stand under `c` times
/// gravity with no pins within 1e-5 L of the groom.
fn check_constant_map(goal: &Groom, load: Load, kind: ModelKind, c: f64) {
    let backend = settle_backend(kind, Material::default(), NewtonSettings::default());
    let map = constant_map(goal, c);
    let paper = PreloadSettings::paper();
    let partial_load = load.scaled(c * load.factor);
    for settings in [paper.clone(), PreloadSettings::fast()] {
        let result = run(goal, backend.as_ref(), load, &settings, Some(&map));
        let method = settings.method;
        assert!(
            result.pinned.iter().all(|p| !p),
            "{kind:?} {method:?}: pinned"
        );
        assert!(
            result
                .report
                .strands
                .iter()
                .all(|s| s.failsafe_pins.is_empty()),
            "{kind:?} {method:?}: fail-safe pins"
        );
        // Every vertex but the roots froze at the ramp fraction c.
        for (s, range) in goal.strand_ranges().into_iter().enumerate() {
            for (v, i) in range.enumerate() {
                let expected = if v == 0 { 1.0 } else { c };
                assert_eq!(result.compensation[i], expected, "strand {s} vertex {v}");
            }
        }
        let sag = sag_without_pins(goal, &result, backend.as_ref(), partial_load);
        assert!(
            sag <= 1e-5,
            "{kind:?} {method:?}: settled under {c} g: {sag:e} L"
        );
        // Released under full gravity, the strands sag: verify reports them partial.
        let full = verify_with(
            &result.to_groom(goal),
            backend.as_ref(),
            load,
            &VerifySettings::default(),
        )
        .unwrap();
        assert!(
            full.passed,
            "{kind:?} {method:?}: partial strands are not failures"
        );
        assert_eq!(full.partial_strands, goal.strand_count());
        assert!(
            full.max_partial_sag > 1e-4,
            "{kind:?} {method:?}: {}",
            full.max_partial_sag
        );
        if method == preload_optimizer::Method::Paper {
            let steps = (c * paper.steps as f64).round() as usize;
            let scaled = PreloadSettings {
                steps,
                ..paper.clone()
            };
            let reference = run(goal, backend.as_ref(), partial_load, &scaled, None);
            let d = max_distance_over_length(goal, &result.rest_points, &reference.rest_points);
            assert!(
                d <= 1e-12,
                "{kind:?}: paper with map {c} vs preload at {c} g: {d:e} L"
            );
        }
    }
}

#[test]
fn a_constant_map_is_the_preload_at_that_fraction_of_gravity_on_a_cantilever() {
    let (goal, load) = cantilever();
    for kind in [ModelKind::Der, ModelKind::MassSpring] {
        check_constant_map(&goal, load, kind, 0.5);
    }
}

#[test]
fn a_constant_map_is_the_preload_at_that_fraction_of_gravity_on_the_bundled_example() {
    let goal = bundled_example();
    let load = Load::gravity_down(goal.up_axis.vector(), 9.81);
    check_constant_map(&goal, load, ModelKind::Der, 0.5);
}

#[test]
fn map_zero_is_the_groom_and_map_one_is_no_map() {
    let (goal, load) = cantilever();
    let backend = settle_backend(
        ModelKind::Der,
        Material::default(),
        NewtonSettings::default(),
    );
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        let with_map = |c: f64| {
            let map = constant_map(&goal, c);
            run(&goal, backend.as_ref(), load, &settings, Some(&map))
        };
        let zero = with_map(0.0);
        assert_eq!(zero.rest_points, goal.points, "{:?}", settings.method);
        assert!(zero.pinned.iter().all(|p| !p));
        assert!(zero.compensation[1..].iter().all(|&c| c == 0.0));
        let one = with_map(1.0);
        let none = run(&goal, backend.as_ref(), load, &settings, None);
        assert_eq!(one.rest_points, none.rest_points, "{:?}", settings.method);
        assert_eq!(one.pinned, none.pinned);
        assert_eq!(one.compensation, none.compensation);
        assert!(one.compensation.iter().all(|&c| c == 1.0));
        // A result that compensates everything writes no compensation primvar.
        assert!(
            !one.to_groom(&goal)
                .primvars
                .contains_key(COMPENSATION_PRIMVAR)
        );
    }
}

#[test]
fn verify_holds_map_vertices_only_when_asked() {
    let (goal, load) = cantilever();
    let n = goal.vertex_count();
    let ramp = |from: f64, to: f64| -> Vec<f64> {
        (0..n)
            .map(|i| from + (to - from) * i as f64 / (n - 1) as f64)
            .collect()
    };
    // Rising from 0.5 at the root to 1 at the tip (the cantilever: the map holds a
    // prefix), and falling from 1 to 0.5 (the artist's usual map: it holds a suffix).
    for (map, name) in [(ramp(0.5, 1.0), "rising"), (ramp(1.0, 0.5), "falling")] {
        for kind in [ModelKind::Der, ModelKind::MassSpring] {
            let backend = settle_backend(kind, Material::default(), NewtonSettings::default());
            let result = run(
                &goal,
                backend.as_ref(),
                load,
                &PreloadSettings::fast(),
                Some(&map),
            );
            let what = format!("{name} map, {kind:?}");
            assert!(
                result.pinned.iter().all(|p| !p),
                "{what}: the map pins nothing: {:?}",
                result.report.strands[0]
            );
            assert!(result.report.strands[0].failsafe_pins.is_empty(), "{what}");
            let held = result.report.strands[0].map_held.len();
            assert!(held >= 10, "{what}: the map held {held} vertices");
            let written = result.to_groom(&goal);
            let released =
                verify_with(&written, backend.as_ref(), load, &VerifySettings::default()).unwrap();
            assert!(
                released.passed && released.partial_strands == 1 && released.pinned_vertices == 0,
                "{what}: {released:?}"
            );
            assert!(
                released.strands[0].residual > 1e-3,
                "{what}: {}",
                released.strands[0].residual
            );
            // The fully compensated part is judged, in the optimizer's configuration.
            let judged = released.strands[0].free_residual;
            assert!(judged.is_some_and(|r| r <= 1e-5), "{what}: {judged:?}");
            let held_check = verify_with(
                &written,
                backend.as_ref(),
                load,
                &VerifySettings {
                    hold_map: true,
                    ..VerifySettings::default()
                },
            )
            .unwrap();
            if name == "rising" {
                // The optimizer held the frozen root segment: --hold-map reproduces that.
                assert!(
                    held_check.passed && held_check.partial_strands == 1,
                    "{what}"
                );
                assert_eq!(held_check.pinned_vertices, held, "{what}");
                assert!(
                    held_check.max_residual <= 1e-5,
                    "{what}: {}",
                    held_check.max_residual
                );
            } else {
                // The frozen tip hung from the free part in the optimizer too: nothing to hold,
                // and the released verify judged the strand up to its tip.
                assert_eq!(held_check.pinned_vertices, 0, "{what}");
                assert_eq!(held_check.max_residual, released.max_residual, "{what}");
            }
        }
    }
}
