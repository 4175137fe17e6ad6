//! The paper and fast methods on mock settle boxes whose inverse is known.

use crate::common::*;
use preload_optimizer::{
    COMPENSATION_PRIMVAR, Method, PinKind, PreloadError, PreloadResult, PreloadSettings, Progress,
    StrandOutcome, VerifySettings, preload, verify, verify_with,
};
use preload_settle::{Load, Settle};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

fn run(
    groom: &preload_model::Groom,
    settle: &dyn Settle,
    settings: &PreloadSettings,
    map: Option<&[f64]>,
) -> PreloadResult {
    let result = preload(groom, settle, gravity(), settings, map, &|_| {}).unwrap();
    assert_failures_named(&result);
    result
}

/// The paper and the fast method on `groom` with `settle`, each with the settle calls `calls`
/// counted during its run.
fn paper_and_fast(
    groom: &preload_model::Groom,
    settle: &dyn Settle,
    calls: &AtomicU64,
) -> [(PreloadResult, u64); 2] {
    [PreloadSettings::paper(), PreloadSettings::fast()].map(|settings| {
        let result = run(groom, settle, &settings, None);
        (result, calls.swap(0, Ordering::Relaxed))
    })
}

/// The fast method takes at most a tenth of the paper's settles.
fn assert_fast_saves_settles(name: &str, paper_calls: u64, fast_calls: u64) {
    eprintln!("{name}: paper {paper_calls} settles, fast {fast_calls}");
    assert!(
        paper_calls >= 10 * fast_calls,
        "paper {paper_calls} vs fast {fast_calls}"
    );
}

fn sag_groom() -> preload_model::Groom {
    groom_of(&[
        horizontal([0.0, 0.0, 0.0], 10, 0.1),
        wavy([0.0, 0.0, 0.5], 12, 0.08, 0.3),
        horizontal([0.0, 1.0, 0.0], 3, 0.2),
    ])
}

fn bend_groom() -> preload_model::Groom {
    groom_of(&[
        horizontal([0.0, 0.0, 0.0], 10, 0.1),
        wavy([0.0, 0.0, 0.5], 12, 0.08, 0.3),
        wavy([0.3, 0.0, -0.5], 8, 0.1, 2.0),
    ])
}

/// Sag box: `S` moves every vertex by a constant, so `|X_j − X*_j| = |x_j − x_goal_j| ≤ h·L`.
fn check_sag_inverse(
    result: &PreloadResult,
    groom: &preload_model::Groom,
    sag: &SagBox,
    tolerance: f64,
) {
    for (s, range) in groom.strand_ranges().into_iter().enumerate() {
        let goal = &groom.points[range.clone()];
        let rest = &result.rest_points[range];
        let n = goal.len();
        let l = groom.strand_length(s);
        assert_eq!(rest[0], goal[0], "strand {s}: the root moved");
        for j in 1..n {
            let exact = sub(goal[j], sag.sag(&gravity(), n, j));
            let err = dist(rest[j], exact) / l;
            assert!(
                err <= tolerance,
                "strand {s} vertex {j}: rest off the exact inverse by {err:e} L"
            );
        }
    }
}

fn check_converged(result: &PreloadResult, tolerance: f64) {
    for r in &result.report.strands {
        assert_eq!(r.outcome, StrandOutcome::Converged, "strand {}", r.strand);
        assert!(
            r.residual <= tolerance,
            "strand {}: residual {:e}",
            r.strand,
            r.residual
        );
        assert!(r.failsafe_pins.is_empty() && r.map_held.is_empty());
    }
    assert!(result.pinned.iter().all(|p| !p));
}

#[test]
fn paper_and_fast_invert_the_linear_sag() {
    let groom = sag_groom();
    let sag = SagBox::new(2e-4);
    let [(paper, paper_calls), (fast, fast_calls)] = paper_and_fast(&groom, &sag, &sag.calls);
    let h = PreloadSettings::default().tolerance;
    for result in [&paper, &fast] {
        check_converged(result, h);
        check_sag_inverse(result, &groom, &sag, h);
        let check = verify(&result.to_groom(&groom), &sag, gravity(), 1e-5).unwrap();
        assert!(check.passed, "{check:?}");
        assert!(check.max_residual <= h);
    }
    assert_eq!(paper.report.totals.settle_calls, paper_calls);
    assert_eq!(fast.report.totals.settle_calls, fast_calls);
    assert_eq!(paper.report.totals.solver_iterations, 2 * paper_calls);
    assert_eq!(paper.report.totals.factorizations, paper_calls);
    // Every paper step takes at least one settle per strand.
    assert!(paper_calls >= 100 * 3);
    assert_fast_saves_settles("sag", paper_calls, fast_calls);
}

#[test]
fn paper_and_fast_invert_the_nonlinear_bend() {
    let groom = bend_groom();
    let bend = BendBox::new(0.006, 0.002);
    let [(paper, paper_calls), (fast, fast_calls)] = paper_and_fast(&groom, &bend, &bend.calls);
    let h = PreloadSettings::default().tolerance;
    for result in [&paper, &fast] {
        check_converged(result, h);
        for (s, range) in groom.strand_ranges().into_iter().enumerate() {
            let goal = &groom.points[range.clone()];
            let exact = bend.inverse(goal, &gravity());
            let l = groom.strand_length(s);
            // The box's tip edge turns by θ ≈ 0.5 rad: a real bend, not a perturbation.
            let tip_turn = dist(exact[goal.len() - 1], goal[goal.len() - 1]) / l;
            assert!(
                tip_turn > 0.05,
                "strand {s}: the mock barely bends ({tip_turn})"
            );
            // e_k = A_k ē_k with |A_k⁻¹| ≤ 1 and |δe_k| ≤ 2hL, so |δX_j| ≤ 2 j h L.
            for (j, exact_j) in exact.iter().enumerate() {
                let err = dist(result.rest_points[range.start + j], *exact_j) / l;
                assert!(err <= 2.0 * j as f64 * h, "strand {s} vertex {j}: {err:e}");
            }
        }
        let check = verify(&result.to_groom(&groom), &bend, gravity(), 1e-5).unwrap();
        assert!(check.passed, "{check:?}");
    }
    assert_fast_saves_settles("bend", paper_calls, fast_calls);
}

#[test]
fn fail_safe_pins_a_strand_that_a_rest_shape_cannot_hold() {
    let groom = straight_and_wavy(8);
    let buckling = buckling();
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        let result = run(&groom, &buckling, &settings, None);
        let h = settings.tolerance;
        for r in &result.report.strands {
            assert_eq!(
                r.outcome,
                StrandOutcome::ConvergedWithPins,
                "{:?}: {r:?}",
                settings.method
            );
            assert_eq!(r.failsafe_pins, vec![1, 2, 3], "{:?}", settings.method);
            assert!(r.map_held.is_empty());
            assert!(r.residual <= h);
            // The box says "converged": the residual test caught it (an attempt that grew,
            // stalled or reached its cap, or, fast, one the load turned over).
            assert!(
                r.inner_failures.stalled
                    + r.inner_failures.growing
                    + r.inner_failures.iteration_cap
                    + r.inner_failures.fell
                    >= 3,
                "{r:?}"
            );
            assert_eq!(r.settle_failures.total(), 0);
        }
        assert_eq!(result.report.totals.converged_with_pins, 2);
        assert_eq!(result.report.totals.failsafe_pins, 6);
        for (s, range) in groom.strand_ranges().into_iter().enumerate() {
            let flags = &result.pinned[range.clone()];
            assert_eq!(
                flags,
                &[false, true, true, true, false, false, false, false],
                "strand {s}"
            );
            assert_eq!(result.pin_kinds[range.start + 1], PinKind::FailSafe);
        }
        // Verify with the written pins reproduces the goal; without them the strand buckles.
        let with_rest = result.to_groom(&groom);
        let check = verify(&with_rest, &buckling, gravity(), 1e-5).unwrap();
        assert!(check.passed, "{check:?}");
        assert_eq!(check.pinned_vertices, 6);
        let mut unpinned = with_rest.clone();
        unpinned.pinned = None;
        assert!(
            !verify(&unpinned, &buckling, gravity(), 1e-5)
                .unwrap()
                .passed
        );
    }
}

#[test]
fn fail_safe_reacts_to_settle_status_and_reports_it() {
    let groom = groom_of(&[horizontal([0.0; 3], 7, 0.1)]);
    let status = status_box(2);
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        let result = run(&groom, &status, &settings, None);
        let r = &result.report.strands[0];
        assert_eq!(
            r.outcome,
            StrandOutcome::ConvergedWithPins,
            "{:?}",
            settings.method
        );
        assert_eq!(r.failsafe_pins, vec![1, 2]);
        assert!(r.settle_failures.iteration_cap >= 2, "{r:?}");
        assert!(r.inner_failures.settle_status >= 2, "{r:?}");
        assert_eq!(
            result.report.totals.settle_failures.iteration_cap,
            r.settle_failures.iteration_cap
        );
        assert!(r.residual <= settings.tolerance);
        let summary = preload_optimizer::format_summary(&result.report, 10);
        assert!(summary.contains("iteration_cap="), "{summary}");
    }
}

#[test]
fn a_strand_that_fails_even_fully_pinned_is_reported_failed() {
    let groom = two_straight(5, 5);
    let hopeless = status_box(usize::MAX);
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        let result = run(&groom, &hopeless, &settings, None);
        assert!(result.any_failed());
        assert_eq!(result.report.totals.failed, 2);
        for r in &result.report.strands {
            assert_eq!(r.outcome, StrandOutcome::Failed);
            assert!(!r.converged);
            assert_eq!(
                r.failsafe_pins,
                vec![1, 2, 3, 4],
                "every free vertex was tried"
            );
        }
    }
}

#[test]
fn map_holds_vertices_and_they_compensate_their_fraction() {
    let groom = two_straight(8, 6);
    // Strand 0: vertices 1-3 partially compensated; strand 1: no map effect except vertex 1 at 0.
    let map = [
        0.0, 0.255, 0.3, 0.6, 1.0, 1.0, 1.0, 1.0, //
        0.0, 0.0, 1.0, 1.0, 1.0, 1.0,
    ];
    let sag = SagBox::new(2e-4);
    let h = PreloadSettings::default().tolerance;
    let mut rests = Vec::new();
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        let result = run(&groom, &sag, &settings, Some(&map));
        let held: Vec<bool> = map
            .iter()
            .enumerate()
            .map(|(i, &m)| m < 1.0 && i != 0 && i != 8)
            .collect();
        // The map does not pin: `pinned` is the fail-safe's alone (none here) ...
        assert!(result.pinned.iter().all(|p| !p), "{:?}", settings.method);
        for (i, kind) in result.pin_kinds.iter().enumerate() {
            assert_eq!(*kind == PinKind::Map, held[i], "vertex {i}");
            // ... and each held vertex records the ramp fraction at which it froze.
            let expected = if held[i] {
                (map[i] * 100.0).floor() / 100.0
            } else {
                1.0
            };
            assert_eq!(result.compensation[i], expected, "vertex {i}");
        }
        assert_eq!(result.report.strands[0].map_held, vec![1, 2, 3]);
        assert_eq!(result.report.strands[1].map_held, vec![1]);
        assert!(
            result
                .report
                .strands
                .iter()
                .all(|r| r.outcome == StrandOutcome::Converged)
        );
        // Vertex j with value m is free up to step floor(m·n) and compensates that fraction.
        for (s, range) in groom.strand_ranges().into_iter().enumerate() {
            let goal = &groom.points[range.clone()];
            let n = goal.len();
            let l = groom.strand_length(s);
            for j in 1..n {
                let fraction = (map[range.start + j] * 100.0).floor() / 100.0;
                let exact = sub(goal[j], scale(sag.sag(&gravity(), n, j), fraction));
                let err = dist(result.rest_points[range.start + j], exact) / l;
                assert!(
                    err <= h,
                    "{:?} strand {s} vertex {j}: {err:e}",
                    settings.method
                );
            }
        }
        // Verify holding the map vertices reproduces the optimizer's configuration ...
        let with_rest = result.to_groom(&groom);
        assert_eq!(
            with_rest.primvars[COMPENSATION_PRIMVAR],
            result.compensation
        );
        let held_check = verify_with(
            &with_rest,
            &sag,
            gravity(),
            &VerifySettings {
                hold_map: true,
                ..VerifySettings::default()
            },
        )
        .unwrap();
        assert!(held_check.passed && held_check.partial_strands == 2);
        assert!(held_check.max_residual <= h && held_check.pinned_vertices == 4);
        // ... and the default verify releases them, as a simulation does: the artist's partial
        // sag, reported, not failed. In strand 0, vertex j with value m sags by the
        // uncompensated fraction 1 − floor(100 m)/100 of its full sag (the sag box moves
        // vertices independently); vertex 2 (0.3) sags most.
        let check = verify(&with_rest, &sag, gravity(), 1e-5).unwrap();
        assert!(check.passed, "partial strands are not failures");
        assert_eq!(check.partial_strands, 2);
        assert!(check.strands.iter().all(|s| s.partial && s.pinned == 0));
        assert!(check.strands[0].residual > 1e-5);
        assert_eq!(check.max_partial_sag, check.strands[0].residual);
        let expected = (1..8)
            .map(|j| (1.0 - (map[j] * 100.0).floor() / 100.0) * norm(sag.sag(&gravity(), 8, j)))
            .fold(0.0, f64::max)
            / groom.strand_length(0);
        assert_eq!(
            expected,
            0.7 * norm(sag.sag(&gravity(), 8, 2)) / groom.strand_length(0)
        );
        assert!(
            (check.strands[0].residual - expected).abs() <= h,
            "{} vs {expected}",
            check.strands[0].residual
        );
        rests.push(result.rest_points);
    }
    for (a, b) in rests[0].iter().zip(&rests[1]) {
        assert!(
            dist(*a, *b) <= 2.0 * h * 0.7,
            "paper and fast disagree: {a:?} vs {b:?}"
        );
    }
}

#[test]
fn settles_are_warm_started_from_the_strands_previous_state_and_from_the_groom_at_full_load() {
    let groom = straight_and_wavy(6);
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        let check = WarmCheck::new(BendBox::new(0.004, 0.0), &groom);
        let result = run(&groom, &check, &settings, None);
        // Paper: one cold start per strand (step 1); fast: none, its first step is the full
        // load (`fast.initial_step` 1), started from the groom.
        let cold = match settings.method {
            preload_optimizer::Method::Paper => 2,
            preload_optimizer::Method::Fast => 0,
        };
        assert_eq!(
            check.cold.load(Ordering::Relaxed),
            cold,
            "{:?}: cold starts",
            settings.method
        );
        // The only start that is neither the groom nor a state the box returned is the
        // certificate's second start, one per strand, at full load.
        assert_eq!(
            check.foreign.load(Ordering::Relaxed),
            groom.strand_count() as u64
        );
        // Full load: every other settle starts from the groom, as verify does.
        assert_eq!(
            check.full_load_not_from_goal.load(Ordering::Relaxed),
            groom.strand_count() as u64
        );
        assert!(check.from_goal.load(Ordering::Relaxed) >= 2);
        assert!(result.report.totals.settle_calls > 2);
    }
}

#[test]
fn bad_maps_are_rejected_with_strand_and_vertex() {
    let groom = two_straight(4, 4);
    let sag = SagBox::new(2e-4);
    let settings = PreloadSettings::paper();
    let cases: [(&[f64], Option<usize>, Option<usize>); 4] = [
        (&[0.0, 0.5, 1.0, 1.0, 0.0, 0.5, 1.5, 1.5], Some(1), Some(2)),
        (&[0.0, 0.5, 1.0, 1.0, 0.0, 0.7, -0.1, 1.0], Some(1), Some(2)),
        (
            &[0.0, f64::NAN, 1.0, 1.0, 0.0, 0.5, 1.0, 1.0],
            Some(0),
            Some(1),
        ),
        (&[0.0, 0.5, 1.0], None, None),
    ];
    for (map, strand, vertex) in cases {
        match preload(&groom, &sag, gravity(), &settings, Some(map), &|_| {}) {
            Err(PreloadError::InvalidMap {
                strand: s,
                vertex: v,
                message,
            }) => {
                assert_eq!((s, v), (strand, vertex), "{map:?}: {message}");
            }
            other => panic!("{map:?}: expected InvalidMap, got {other:?}"),
        }
    }
    let err = preload(
        &groom,
        &sag,
        gravity(),
        &settings,
        Some(cases[1].0),
        &|_| {},
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "artist map: strand 1, vertex 2: value -0.1 is not in [0, 1]"
    );
}

#[test]
fn map_values_read_through_f32_keep_their_ramp_step() {
    // USD stores maps as float[]: 0.7 reads back as 0.69999998, which must still freeze at
    // step 70 of 100, not 69.
    let groom = groom_of(&[horizontal([0.0; 3], 4, 0.1)]);
    let through_f32 = f64::from(0.7f32);
    assert!(through_f32 < 0.7);
    let map = [1.0, through_f32, through_f32, through_f32];
    let result = run(
        &groom,
        &SagBox::new(2e-4),
        &PreloadSettings::paper(),
        Some(&map),
    );
    assert_eq!(result.compensation, vec![1.0, 0.7, 0.7, 0.7]);
}

#[test]
fn a_map_that_falls_towards_the_tip_holds_the_tip_and_compensates_its_fraction() {
    // The artist's usual map: full compensation near the root, less towards the tip.
    let groom = groom_of(&[horizontal([0.0; 3], 8, 0.1)]);
    let map = [1.0, 1.0, 1.0, 0.8, 0.8, 0.555, 0.5, 0.3];
    let sag = SagBox::new(2e-4);
    let h = PreloadSettings::default().tolerance;
    let l = groom.strand_length(0);
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        let method = settings.method;
        let result = run(&groom, &sag, &settings, Some(&map));
        assert!(result.pinned.iter().all(|p| !p), "{method:?}");
        assert_eq!(result.report.strands[0].map_held, vec![3, 4, 5, 6, 7]);
        assert_eq!(result.report.strands[0].outcome, StrandOutcome::Converged);
        for (j, &m) in map.iter().enumerate().skip(1) {
            let fraction = (m * 100.0).floor() / 100.0;
            assert_eq!(result.compensation[j], fraction, "{method:?} vertex {j}");
            let exact = sub(groom.points[j], scale(sag.sag(&gravity(), 8, j), fraction));
            let err = dist(result.rest_points[j], exact) / l;
            assert!(err <= h, "{method:?} vertex {j}: {err:e}");
        }
        let written = result.to_groom(&groom);
        let released = verify(&written, &sag, gravity(), 1e-5).unwrap();
        assert!(released.passed && released.partial_strands == 1);
        // The tip (0.3) sags by the uncompensated 70 % of its full sag.
        let expected = 0.7 * norm(sag.sag(&gravity(), 8, 7)) / l;
        assert!(
            (released.max_partial_sag - expected).abs() <= h,
            "{method:?}: {} vs {expected}",
            released.max_partial_sag
        );
        let held = VerifySettings {
            hold_map: true,
            ..VerifySettings::default()
        };
        // The fully compensated vertices 1 and 2 sit on the goal with the tip hanging: judged.
        let tip = &released.strands[0];
        assert!(
            tip.free_residual.is_some_and(|r| r <= h),
            "{method:?}: {tip:?}"
        );
        // The optimizer let the frozen tip hang (nothing before vertex 2 is frozen), so holding
        // the map holds nothing, and the strand is judged up to vertex 2 as before.
        let check = verify_with(&written, &sag, gravity(), &held).unwrap();
        assert!(check.passed && check.pinned_vertices == 0 && check.partial_strands == 1);
        assert!(check.max_residual <= h);
    }
}

#[test]
fn bad_settings_and_grooms_are_rejected() {
    let groom = groom_of(&[horizontal([0.0; 3], 4, 0.1)]);
    let sag = SagBox::new(2e-4);
    let mut cases = Vec::new();
    let mut s = PreloadSettings::paper();
    s.steps = 0;
    cases.push((s, "steps"));
    let mut s = PreloadSettings::paper();
    s.step_size = 0.0;
    cases.push((s, "step_size"));
    let mut s = PreloadSettings::paper();
    s.tolerance = -1.0;
    cases.push((s, "tolerance"));
    let mut s = PreloadSettings::fast();
    s.fast.intermediate_tolerance = 0.0;
    cases.push((s, "fast.intermediate_tolerance"));
    let mut s = PreloadSettings::fast();
    s.fast.memory = 0;
    cases.push((s, "fast.memory"));
    for (settings, field) in cases {
        match preload(&groom, &sag, gravity(), &settings, None, &|_| {}) {
            Err(PreloadError::InvalidSettings { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
    }
    assert!(matches!("fast".parse::<Method>(), Ok(Method::Fast)));
    assert!("slow".parse::<Method>().is_err());

    // The paper method on a groom and a load, with the sag box and no map.
    let paper = |groom: &preload_model::Groom, load: Load| {
        preload(groom, &sag, load, &PreloadSettings::paper(), None, &|_| {})
    };
    let one_point = groom_of(&[horizontal([0.0; 3], 4, 0.1), vec![[0.0; 3]]]);
    match paper(&one_point, gravity()) {
        Err(PreloadError::InvalidGroom { strand, .. }) => assert_eq!(strand, Some(1)),
        other => panic!("{other:?}"),
    }
    let mut nan = groom.clone();
    nan.points[2][1] = f64::NAN;
    match paper(&nan, gravity()) {
        Err(PreloadError::InvalidGroom { strand, vertex, .. }) => {
            assert_eq!((strand, vertex), (Some(0), Some(2)))
        }
        other => panic!("{other:?}"),
    }
    let mut repeated = groom.clone();
    repeated.points[2] = repeated.points[1];
    match paper(&repeated, gravity()) {
        Err(PreloadError::InvalidGroom { strand, vertex, .. }) => {
            assert_eq!((strand, vertex), (Some(0), Some(2)))
        }
        other => panic!("{other:?}"),
    }
    let bad_load = Load {
        gravity: [0.0, f64::INFINITY, 0.0],
        factor: 1.0,
    };
    assert!(matches!(
        paper(&groom, bad_load),
        Err(PreloadError::InvalidLoad(_))
    ));
}

#[test]
fn settle_errors_propagate() {
    let groom = sag_groom();
    let rejecting = RejectingBox {
        inner: SagBox::new(2e-4),
        bad_strand: 1,
    };
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        match preload(&groom, &rejecting, gravity(), &settings, None, &|_| {}) {
            Err(PreloadError::Settle(e)) => assert!(e.to_string().contains("strand 1, vertex 1")),
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let groom = groom_of(&[
        horizontal([0.0; 3], 9, 0.1),
        wavy([0.0, 0.0, 0.5], 12, 0.08, 0.3),
        wavy([0.3, 0.0, -0.5], 8, 0.1, 2.0),
        horizontal([0.0, 0.0, 2.0], 8, 0.1),
        wavy([0.0, 0.0, 3.0], 10, 0.1, 1.0),
    ]);
    let buckling = buckling();
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| run(&groom, &buckling, &settings, None))
        };
        let mut one = on(1);
        let mut two = on(2);
        one.report.wall_seconds = 0.0;
        two.report.wall_seconds = 0.0;
        assert_eq!(one, two, "{:?}", settings.method);
    }
}

#[test]
fn progress_reports_steps_and_strands() {
    let groom = sag_groom();
    let sag = SagBox::new(2e-4);
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        let events: Mutex<Vec<Progress>> = Mutex::new(Vec::new());
        preload(&groom, &sag, gravity(), &settings, None, &|p| {
            events.lock().unwrap().push(*p)
        })
        .unwrap();
        let events: Vec<Progress> = events
            .into_inner()
            .unwrap()
            .into_iter()
            .filter(|e| e.finished)
            .collect();
        let steps = if settings.method == Method::Paper {
            100
        } else {
            1
        };
        assert_eq!(events.len(), 3 * steps);
        let last = events.last().unwrap();
        assert_eq!((last.step, last.steps, last.strands), (steps, steps, 3));
        for step in 1..=steps {
            let mut done: Vec<usize> = events
                .iter()
                .filter(|e| e.step == step)
                .map(|e| e.strands_done)
                .collect();
            done.sort();
            assert_eq!(done, vec![1, 2, 3], "step {step}");
        }
        assert_eq!(events.iter().map(|e| e.fraction()).fold(0.0, f64::max), 1.0);
    }
}

#[test]
fn progress_moves_while_a_single_strand_searches_its_pins() {
    // One strand that needs fail-safe pins: many settles before it finishes, during which the
    // strand counts cannot move (a bar once froze at "step 1/1" for minutes). Every
    // settle is told, with the count so far.
    let groom = groom_of(&[horizontal([0.0; 3], 8, 0.1)]);
    let buckling = buckling();
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        let events: Mutex<Vec<Progress>> = Mutex::new(Vec::new());
        let result = preload(&groom, &buckling, gravity(), &settings, None, &|p| {
            events.lock().unwrap().push(*p)
        })
        .unwrap();
        let events = events.into_inner().unwrap();
        let settles = result.report.totals.settle_calls;
        let between: Vec<&Progress> = events.iter().filter(|e| !e.finished).collect();
        assert_eq!(between.len() as u64, settles, "{:?}", settings.method);
        assert!(settles >= 5, "{:?}: {settles} settles", settings.method);
        assert!(between.windows(2).all(|w| w[1].settles == w[0].settles + 1));
        assert!(
            between
                .iter()
                .all(|e| e.strands_done == 0 || settings.method == Method::Paper)
        );
        let last = events.last().unwrap();
        assert!(last.finished && last.settles == settles, "{last:?}");
    }
}

#[test]
fn verify_measures_the_sag_of_an_unpreloaded_groom() {
    let groom = sag_groom();
    let sag = SagBox::new(2e-4);
    let check = verify(&groom, &sag, gravity(), 1e-5).unwrap();
    assert!(!check.passed && !check.rest_points_present);
    assert_eq!(check.failed_strands, 3);
    let n = 10;
    let expected = norm(sag.sag(&gravity(), n, n - 1)) / groom.strand_length(0);
    assert!((check.strands[0].residual - expected).abs() < 1e-15);
    assert!(matches!(
        verify(&groom, &sag, gravity(), 0.0),
        Err(PreloadError::InvalidSettings { .. })
    ));
}

#[test]
fn reports_serialize_to_json() {
    let groom = groom_of(&[horizontal([0.0; 3], 6, 0.1)]);
    let result = run(&groom, &buckling(), &PreloadSettings::fast(), None);
    let json = serde_json::to_value(&result.report).unwrap();
    assert_eq!(json["method"], "fast");
    assert_eq!(json["strands"][0]["outcome"], "converged_with_pins");
    assert_eq!(
        json["strands"][0]["failsafe_pins"],
        serde_json::json!([1, 2, 3])
    );
    assert_eq!(json["totals"]["strands"], 1);
    assert_eq!(json["settings"]["fast"]["memory"], 5);
    let check = verify(&result.to_groom(&groom), &buckling(), gravity(), 1e-5).unwrap();
    let json = serde_json::to_value(&check).unwrap();
    assert_eq!(json["passed"], true);
    // Settings read back from JSON (the CLI's config files), unknown fields rejected.
    let s: PreloadSettings =
        serde_json::from_str(r#"{"method": "fast", "steps": 50, "fast": {"memory": 3}}"#).unwrap();
    assert_eq!(
        (s.method, s.steps, s.fast.memory, s.step_size),
        (Method::Fast, 50, 3, 0.1)
    );
    assert!(serde_json::from_str::<PreloadSettings>(r#"{"stpes": 50}"#).is_err());
}

/// The lock-step drive (one batch per round, every unfinished strand's next settle in it) gives
/// the per-strand drive's result bit for bit, with as many rounds as the busiest strand has
/// settles and every settle in exactly one batch.
#[test]
fn lock_step_rounds_give_the_per_strand_result() {
    let groom = groom_of(&[
        horizontal([0.0; 3], 9, 0.1),
        wavy([0.0, 0.0, 0.5], 12, 0.08, 0.3),
        wavy([0.3, 0.0, -0.5], 8, 0.1, 2.0),
        horizontal([0.0, 0.0, 2.0], 8, 0.1),
        wavy([0.0, 0.0, 3.0], 10, 0.1, 1.0),
    ]);
    let map: Vec<f64> = (0..groom.vertex_count())
        .map(|i| 1.0 - 0.4 * (i % 7) as f64 / 6.0)
        .collect();
    for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
        for map in [None, Some(map.as_slice())] {
            let per_strand = run(&groom, &buckling(), &settings, map);
            let lock_step = LockStep::new(buckling());
            let rounds = run(&groom, &lock_step, &settings, map);
            let batches = lock_step.batches.into_inner().unwrap();
            let report = &rounds.report;
            assert_eq!(report.drive, preload_settle::Drive::LockStep);
            assert_eq!(per_strand.report.drive, preload_settle::Drive::PerStrand);
            assert_eq!(
                (per_strand.report.rounds, per_strand.report.largest_round),
                (0, 0)
            );
            let busiest = report.strands.iter().map(|s| s.settle_calls).max().unwrap();
            assert_eq!(report.rounds, busiest, "{:?}", settings.method);
            assert_eq!(batches.len() as u64, busiest);
            assert_eq!(report.largest_round, groom.strand_count());
            let settles: u64 = report.strands.iter().map(|s| s.settle_calls).sum();
            assert_eq!(batches.iter().map(Vec::len).sum::<usize>() as u64, settles);
            for batch in &batches {
                assert!(batch.windows(2).all(|w| w[0] < w[1]), "{batch:?}");
            }
            assert!(batches.windows(2).all(|w| w[1].len() <= w[0].len()));
            assert_eq!(rounds.rest_points, per_strand.rest_points);
            assert_eq!(rounds.pin_kinds, per_strand.pin_kinds);
            assert_eq!(rounds.compensation, per_strand.compensation);
            assert_eq!(report.strands, per_strand.report.strands);
            assert_eq!(report.totals, per_strand.report.totals);
        }
    }
}

/// A batch backend that fails as a whole, or answers a batch with the wrong number of
/// results, fails the run with its message (an error, not a status).
#[test]
fn a_failing_batch_backend_is_an_error() {
    struct Broken(bool);
    impl Settle for Broken {
        fn name(&self) -> String {
            "mock/broken".into()
        }
        fn settle_strand(
            &self,
            _: &preload_settle::StrandProblem<'_>,
            _: Option<&preload_settle::StrandState>,
        ) -> Result<preload_settle::StrandSettled, preload_settle::SettleError> {
            Err(preload_settle::SettleError::Backend(
                "the server exited".into(),
            ))
        }
        fn settle_batch(
            &self,
            batch: &[preload_settle::BatchEntry<'_>],
        ) -> Vec<Result<preload_settle::StrandSettled, preload_settle::SettleError>> {
            if self.0 {
                Vec::new()
            } else {
                batch
                    .iter()
                    .map(|e| self.settle_strand(&e.problem, e.warm))
                    .collect()
            }
        }
        fn drive(&self) -> preload_settle::Drive {
            preload_settle::Drive::LockStep
        }
    }
    let groom = sag_groom();
    for (short, message) in [
        (false, "settle: the server exited"),
        (true, "settle: returned 0 results for a batch of 3 strands"),
    ] {
        for settings in [PreloadSettings::paper(), PreloadSettings::fast()] {
            let e =
                preload(&groom, &Broken(short), gravity(), &settings, None, &|_| {}).unwrap_err();
            assert_eq!(e.to_string(), message);
        }
    }
}

#[test]
fn the_intrinsic_update_follows_a_strand_through_a_large_rotation() {
    // Edge k turns by 0.08 (k + 1) rad: the tip edge of the 25-vertex strand by 1.9 rad, of the
    // 31-vertex one by 2.4 rad, while every edge's local shape changes by the same 0.08 rad.
    let groom = groom_of(&[
        horizontal([0.0, 0.0, 0.0], 25, 0.04),
        wavy([0.0, 0.0, 0.5], 31, 0.03, 0.3),
    ]);
    let moment = MomentBox::new(0.08 / norm(gravity().acceleration()));
    let h = PreloadSettings::default().tolerance;
    // A moment that does not depend on the shape curls the 31-vertex strand's first settle
    // farther than `L` from its goal, which a load that turns a strand over does and a
    // preloadable strand under gravity does not: the abandon limit is off here, since it is not
    // what this tests. The default threshold picks the intrinsic update: each first settle
    // leaves the tip far beyond 0.3 L from its goal.
    let mut settings = PreloadSettings::fast();
    settings.fast.topple_abandon_limit = None;
    let intrinsic = run(&groom, &moment, &settings, None);
    moment.calls.store(0, Ordering::Relaxed);
    check_converged(&intrinsic, h);
    let check = verify(&intrinsic.to_groom(&groom), &moment, gravity(), 1e-5).unwrap();
    assert!(check.passed, "{check:?}");
    settings.fast.intrinsic_above = None;
    let position = run(&groom, &moment, &settings, None);
    let total = |r: &PreloadResult| r.report.strands.iter().map(|s| s.settle_calls).sum::<u64>();
    for (i, p) in intrinsic
        .report
        .strands
        .iter()
        .zip(&position.report.strands)
    {
        eprintln!(
            "strand {}: intrinsic {} settles; position {} settles, {} pins",
            i.strand,
            i.settle_calls,
            p.settle_calls,
            p.failsafe_pins.len()
        );
        assert!(
            i.settle_calls < p.settle_calls,
            "strand {}: intrinsic {}, position {}",
            i.strand,
            i.settle_calls,
            p.settle_calls
        );
    }
    // Measured: 9 settles (2 and 7) against 19 (9 and 10).
    assert!(
        3 * total(&intrinsic) <= 2 * total(&position),
        "intrinsic {} vs position {}",
        total(&intrinsic),
        total(&position)
    );
}
