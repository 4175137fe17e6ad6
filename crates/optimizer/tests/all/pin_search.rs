//! The fast method's pin search: strands that need more fail-safe pins the
//! heavier the load get the minimal count at full load for a few dozen settles, where raising
//! the count step by step with the load cost hundreds.

use crate::common::*;
use preload_optimizer::{
    PreloadError, PreloadResult, PreloadSettings, StrandFailure, StrandOutcome, VerifyFailure,
    preload, verify,
};
use preload_settle::{Settle, SettleStatus};
use std::sync::atomic::Ordering;

fn run(
    groom: &preload_model::Groom,
    settle: &dyn Settle,
    settings: &PreloadSettings,
) -> PreloadResult {
    let result = preload(groom, settle, gravity(), settings, None, &|_| {}).unwrap();
    assert_failures_named(&result);
    result
}

/// Strands of 32, 25 and 12 vertices.
fn three_lengths() -> preload_model::Groom {
    groom_of(&[
        horizontal([0.0; 3], 32, 0.05),
        wavy([0.0, 0.0, 1.0], 25, 0.05, 0.5),
        horizontal([0.0, 0.0, 2.0], 12, 0.1),
    ])
}

fn rising(full_support: usize, status: Option<SettleStatus>) -> RisingSupportBox {
    RisingSupportBox {
        inner: BendBox::new(0.004, 0.0),
        onset: 0.05,
        full_support,
        status,
    }
}

/// Settles per strand the pin search may take on the rising-support box (measured: 9 to 40;
/// the paper method's step-by-step fail-safe takes over 100, one settle a ramp step at least).
const SETTLES_PER_PINNED_STRAND: u64 = 60;

/// Runs `settings` on `groom` with `settle` and checks every strand converged with exactly the
/// pins `1..=support`, its residual and verify; returns the settles per strand.
fn check_minimal_pins(
    groom: &preload_model::Groom,
    settle: &RisingSupportBox,
    settings: &PreloadSettings,
    support: usize,
) -> Vec<u64> {
    settle.inner.calls.store(0, Ordering::Relaxed);
    let result = run(groom, settle, settings);
    let mut calls = Vec::new();
    for r in &result.report.strands {
        assert_eq!(r.outcome, StrandOutcome::ConvergedWithPins, "{r:?}");
        assert_eq!(
            r.failsafe_pins,
            (1..=support).collect::<Vec<_>>(),
            "strand {}: {:?} is not the minimal pin count",
            r.strand,
            settings.method
        );
        assert!(r.residual <= settings.tolerance, "{r:?}");
        calls.push(r.settle_calls);
    }
    // The report counts every settle the box saw.
    assert_eq!(
        calls.iter().sum::<u64>(),
        settle.inner.calls.load(Ordering::Relaxed)
    );
    let check = verify(&result.to_groom(groom), settle, gravity(), 1e-5).unwrap();
    assert!(check.passed, "{check:?}");
    calls
}

/// The fast method searching the pin count at the first failed attempt at a stop (the
/// mechanism these tests examine); the default first halves the ramp step twice
/// (`search_after_rejections`), see `the_default_ramps_before_it_searches`.
fn search_first() -> PreloadSettings {
    let mut settings = PreloadSettings::fast();
    settings.fast.search_after_rejections = 0;
    settings
}

/// `settings` without the extended preload ([`preload_optimizer::StudySwitches`]). The bend box turns every edge by an angle that
/// grows towards the root, not each hinge by the load's moment on it, so the compliance the
/// extension reads off the first free edge mispredicts the freed ones there (the rods' models
/// respond to the moment): tests of the search's mechanism on that box turn it off, and
/// `the_extension_on_a_box_it_mispredicts_still_verifies` shows what it does there.
fn without_extension(mut settings: PreloadSettings) -> PreloadSettings {
    settings.study.extend_preload = false;
    settings
}

#[test]
fn pin_search_finds_the_minimal_count_at_full_load_for_few_settles() {
    let groom = three_lengths();
    for status in [None, Some(SettleStatus::IterationCap)] {
        let settle = rising(9, status);
        let searched = check_minimal_pins(&groom, &settle, &without_extension(search_first()), 9);
        let default = check_minimal_pins(
            &groom,
            &settle,
            &without_extension(PreloadSettings::fast()),
            9,
        );
        // The paper method ends with the same pins (it raises them to ceil(9 i / n) at step i).
        let stepwise = check_minimal_pins(&groom, &settle, &PreloadSettings::paper(), 9);
        eprintln!(
            "status {status:?}: pin search {searched:?}, default {default:?}, step by step \
             {stepwise:?}"
        );
        for ((&new, &old), &default) in searched.iter().zip(&stepwise).zip(&default) {
            assert!(new <= SETTLES_PER_PINNED_STRAND, "{searched:?}");
            assert!(default <= SETTLES_PER_PINNED_STRAND, "{default:?}");
            // The bound is one the step-by-step fail-safe does not meet: the test tells them
            // apart.
            assert!(old > SETTLES_PER_PINNED_STRAND, "{stepwise:?}");
        }
    }
}

#[test]
fn the_extension_on_a_box_it_mispredicts_still_verifies() {
    // The bend box's freed edges need less preload than the extension gives them, so tests
    // at counts that converge without it fail with it: more pins, every strand still accepted
    // only by a settle to the tolerance from the groom.
    let groom = three_lengths();
    let settle = rising(9, None);
    let result = run(&groom, &settle, &PreloadSettings::fast());
    for r in &result.report.strands {
        assert_eq!(r.outcome, StrandOutcome::ConvergedWithPins, "{r:?}");
        assert!(r.failsafe_pins.len() >= 9, "{r:?}");
        assert!(r.residual <= PreloadSettings::fast().tolerance, "{r:?}");
    }
    assert!(
        result
            .report
            .strands
            .iter()
            .any(|r| r.failsafe_pins.len() > 9),
        "the extension no longer mispredicts the bend box: {:?}",
        result.report.strands
    );
    let check = verify(&result.to_groom(&groom), &settle, gravity(), 1e-5).unwrap();
    assert!(check.passed, "{check:?}");
}

#[test]
fn pin_search_reports_its_searches_and_tests() {
    let groom = three_lengths();
    let result = run(&groom, &rising(9, None), &search_first());
    for r in &result.report.strands {
        // One search, at full load: the count found there holds at every lower load too.
        assert_eq!(r.pin_searches, 1, "{r:?}");
        // Bisection: about log2(vertices) tests, plus the polish.
        let vertices = groom.strand_ranges()[r.strand].len() as f64;
        assert!(r.search_tests >= 2, "{r:?}");
        assert!(
            r.search_tests as f64 <= vertices.log2().ceil() + 2.0,
            "{r:?}"
        );
        assert_eq!(r.rejected_steps, 0, "no halved ramp steps: {r:?}");
    }
    let old = run(&groom, &rising(9, None), &PreloadSettings::paper());
    for r in &old.report.strands {
        assert_eq!((r.pin_searches, r.search_tests), (0, 0), "{r:?}");
    }
}

#[test]
fn a_strand_that_needs_every_vertex_pinned_stops_after_the_search_and_fails() {
    let groom = groom_of(&[horizontal([0.0; 3], 16, 0.1)]);
    // 15 pins: every vertex after the root (the settle fails with the tip free too).
    let settle = rising(15, Some(SettleStatus::IterationCap));
    let result = run(&groom, &settle, &search_first());
    let r = &result.report.strands[0];
    // Held at every vertex, the strand was not preloaded: the box did not converge even with
    // one free segment, and that is a failure, named so.
    assert_eq!(r.outcome, StrandOutcome::Failed, "{r:?}");
    assert_eq!(r.failure, Some(StrandFailure::FullyPinned), "{r:?}");
    assert_eq!(result.report.totals.fully_pinned, 1);
    assert_eq!(r.failsafe_pins, (1..=15).collect::<Vec<_>>());
    assert_eq!(r.pin_searches, 1);
    // The first attempt, the bisection's tests (each fails after two rejections) and the one
    // settle of the fully pinned strand: nothing after it (no certificate settle either).
    assert!(r.settle_calls <= 20, "{r:?}");
    let check = verify(&result.to_groom(&groom), &settle, gravity(), 1e-5).unwrap();
    assert!(!check.passed, "{check:?}");
    assert_eq!(check.strands[0].failure, Some(VerifyFailure::FullyPinned));
    assert_eq!(check.fully_pinned_strands, 1);
}

#[test]
fn a_strand_the_search_cannot_hold_fails_as_before() {
    let groom = two_straight(5, 5);
    let hopeless = status_box(usize::MAX);
    let result = run(&groom, &hopeless, &search_first());
    for r in &result.report.strands {
        assert_eq!(r.outcome, StrandOutcome::Failed);
        assert_eq!(r.failsafe_pins, vec![1, 2, 3, 4]);
        assert_eq!(r.pin_searches, 1);
    }
}

#[test]
fn search_rejections_must_be_positive() {
    let mut settings = search_first();
    settings.fast.search_rejections = 0;
    let err = settings.validate().unwrap_err();
    assert!(
        matches!(
            err,
            PreloadError::InvalidSettings {
                field: "fast.search_rejections",
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn a_strand_that_needs_a_ramp_but_no_pins_is_not_pinned() {
    let groom = groom_of(&[horizontal([0.0; 3], 10, 0.1)]);
    let settle = RampNeedingBox {
        inner: BendBox::new(0.004, 0.0),
        max_jump: 0.6,
    };
    // The paper's ramp takes it without pins.
    let paper = run(&groom, &settle, &PreloadSettings::paper());
    assert_eq!(paper.report.strands[0].outcome, StrandOutcome::Converged);
    // The fast method's full-load attempt fails. Without `extend_preload` the pin search finds
    // 1 pin (the continuation never preloads the pinned first edge) and the ramp check carries
    // it without; with it (the default), the test without pins starts with the first edge
    // preloaded, and the search itself finds none.
    for (settings, checks) in [(without_extension(search_first()), 1), (search_first(), 0)] {
        let fast = run(&groom, &settle, &settings);
        let r = &fast.report.strands[0];
        assert_eq!(r.outcome, StrandOutcome::Converged, "{r:?}");
        assert!(r.failsafe_pins.is_empty());
        assert_eq!((r.pin_searches, r.ramp_checks), (1, checks), "{r:?}");
        assert!(r.residual <= settings.tolerance);
        let check = verify(&fast.to_groom(&groom), &settle, gravity(), 1e-5).unwrap();
        assert!(check.passed, "{check:?}");
    }
    // Without either the search's pin stays.
    let mut unchecked = without_extension(search_first());
    unchecked.fast.ramp_check_fraction = None;
    let pinned = run(&groom, &settle, &unchecked);
    assert_eq!(pinned.report.strands[0].failsafe_pins, vec![1]);
}

#[test]
fn ramp_check_fraction_must_be_a_fraction() {
    // 0 would be a second way to say "off".
    for bad in [-0.1, 0.0, 1.5, f64::NAN] {
        assert_refused("fast.ramp_check_fraction", |f| {
            f.ramp_check_fraction = Some(bad)
        });
    }
}

#[test]
fn a_map_stop_gets_its_own_search_and_pins_only_grow() {
    // The last four vertices compensate half of gravity: a mandatory stop at 50 of 100 steps.
    let groom = groom_of(&[horizontal([0.0; 3], 16, 0.1)]);
    let mut map = vec![1.0; 16];
    for m in &mut map[12..] {
        *m = 0.5;
    }
    // 8 pins at full load, ceil(8 · 0.5) = 4 at the map stop.
    let settle = rising(8, None);
    for settings in [PreloadSettings::paper(), search_first()] {
        let method = settings.method;
        let result = preload(&groom, &settle, gravity(), &settings, Some(&map), &|_| {}).unwrap();
        let r = &result.report.strands[0];
        assert_eq!(
            r.outcome,
            StrandOutcome::ConvergedWithPins,
            "{method:?}: {r:?}"
        );
        assert_eq!(r.failsafe_pins, (1..=8).collect::<Vec<_>>(), "{method:?}");
        assert_eq!(r.map_held, vec![12, 13, 14, 15], "{method:?}");
        assert!(r.residual <= settings.tolerance, "{method:?}: {r:?}");
        if method == preload_optimizer::Method::Fast {
            // One search at the map stop (4 pins), one at full load (4 more).
            assert_eq!(r.pin_searches, 2, "{r:?}");
            assert!(r.settle_calls <= SETTLES_PER_PINNED_STRAND, "{r:?}");
        }
        let check = verify(&result.to_groom(&groom), &settle, gravity(), 1e-5).unwrap();
        assert!(check.passed, "{method:?}: {check:?}");
    }
}

#[test]
fn the_default_ramps_before_it_searches() {
    // A strand that stands with a load ramp: the default halves the step once (two failed
    // attempts in a row are allowed) and takes the ramp without searching or pinning;
    // searching at once gives it a pin the ramp check must take back.
    let groom = groom_of(&[horizontal([0.0; 3], 10, 0.1)]);
    let settle = RampNeedingBox {
        inner: BendBox::new(0.004, 0.0),
        max_jump: 0.6,
    };
    let fast = run(&groom, &settle, &PreloadSettings::fast());
    let r = &fast.report.strands[0];
    assert_eq!(r.outcome, StrandOutcome::Converged, "{r:?}");
    assert_eq!((r.pin_searches, r.ramp_checks), (0, 0), "{r:?}");
    assert!(r.rejected_steps >= 1, "{r:?}");
    let at_once = run(&groom, &settle, &search_first());
    assert_eq!(at_once.report.strands[0].pin_searches, 1);
    // A strand that needs pins still gets exactly the minimal count.
    let result = run(
        &groom_of(&[horizontal([0.0; 3], 16, 0.1)]),
        &rising(9, None),
        &PreloadSettings::fast(),
    );
    assert_eq!(
        result.report.strands[0].failsafe_pins,
        (1..=9).collect::<Vec<_>>()
    );
}

#[test]
fn a_ramp_check_that_fails_searches_again_and_keeps_the_fewer_pins() {
    // Two pins of 15 (within `ramp_check_fraction`) from onset on: the ramp check cannot carry
    // the strand without them, searches at the stop from where its ramp got to, and the strand
    // ends with the minimal count either way. That second search only tries counts below the
    // first search's, the only ones that could win: once the check has begun, no settle has
    // two pins or more.
    let groom = groom_of(&[horizontal([0.0; 3], 16, 0.1)]);
    for settings in [search_first(), PreloadSettings::fast()].map(without_extension) {
        let settle = Recording {
            inner: rising(2, None),
            requests: std::sync::Mutex::new(Vec::new()),
        };
        let result = run(&groom, &settle, &settings);
        let r = &result.report.strands[0];
        assert_eq!(r.outcome, StrandOutcome::ConvergedWithPins, "{r:?}");
        assert_eq!(r.failsafe_pins, vec![1, 2], "{r:?}");
        assert_eq!((r.pin_searches, r.ramp_checks), (2, 1), "{r:?}");
        assert!(r.residual <= settings.tolerance, "{r:?}");
        // Pin counts asked in order: the ramp, the first search (never below one pin here),
        // the ramp check (unpinned) and its own search.
        let pins: Vec<usize> = settle
            .requests
            .into_inner()
            .unwrap()
            .iter()
            .map(|request| request.2.len())
            .collect();
        // The last settle is the certificate's, with the pins found.
        let (certificate, pins) = pins.split_last().unwrap();
        assert_eq!(*certificate, 2, "{pins:?}");
        let first_search = pins.iter().position(|&p| p > 0).unwrap();
        let check_start = first_search + pins[first_search..].iter().position(|&p| p == 0).unwrap();
        assert!(
            pins[first_search..check_start].iter().all(|&p| p >= 1),
            "{pins:?}"
        );
        assert!(pins[check_start..].contains(&1), "{pins:?}");
        assert!(pins[check_start..].iter().all(|&p| p < 2), "{pins:?}");
        let check = verify(&result.to_groom(&groom), &settle.inner, gravity(), 1e-5).unwrap();
        assert!(check.passed, "{check:?}");
    }
}

/// A strand whose settles with fewer than `support` pins creep towards a sag they never get
/// below, whatever the rest shape (vertex `j` of `n` sits `0.3 m · (0.1 + 0.9^k) j / n` below
/// the goal at the box's `k`-th such settle of the strand): every iterate improves, none
/// converges.
struct CreepingBox {
    inner: BendBox,
    goal: Vec<V3>,
    support: usize,
    creeping: std::sync::Mutex<Vec<i32>>,
}

impl Settle for CreepingBox {
    fn name(&self) -> String {
        "mock/creeping".into()
    }

    fn settle_strand(
        &self,
        problem: &preload_settle::StrandProblem<'_>,
        warm: Option<&preload_settle::StrandState>,
    ) -> Result<preload_settle::StrandSettled, preload_settle::SettleError> {
        let mut out = self.inner.settle_strand(problem, warm)?;
        let pinned = pinned_prefix(problem);
        if problem.load.factor > 0.05 && pinned < self.support {
            let k = {
                let mut creeping = self.creeping.lock().unwrap();
                creeping[problem.strand] += 1;
                creeping[problem.strand]
            };
            let x = &mut out.state.positions;
            let n = x.len() as f64;
            for (j, p) in x.iter_mut().enumerate().skip(pinned + 1) {
                *p = self.goal[j];
                p[1] -= 0.3 * (0.1 + 0.9_f64.powi(k)) * j as f64 / n;
            }
        }
        Ok(out)
    }
}

#[test]
fn an_attempt_that_creeps_fails_within_the_stall_window() {
    let goal = horizontal([0.0; 3], 16, 0.1);
    let groom = groom_of(std::slice::from_ref(&goal));
    let settle = || CreepingBox {
        inner: BendBox::new(0.004, 0.0),
        goal: goal.clone(),
        support: 6,
        creeping: std::sync::Mutex::new(vec![0; 1]),
    };
    let mut results = Vec::new();
    for window in [None, Some(6)] {
        let mut settings = PreloadSettings::fast();
        settings.fast.stall_window = window;
        let settle = settle();
        let result = run(&groom, &settle, &settings);
        let r = result.report.strands[0].clone();
        assert_eq!(r.failsafe_pins, (1..=6).collect::<Vec<_>>(), "{r:?}");
        let check = verify(&result.to_groom(&groom), &settle, gravity(), 1e-5).unwrap();
        assert!(check.passed, "{check:?}");
        results.push(r);
    }
    let (capped, windowed) = (&results[0], &results[1]);
    // Without the window the full step and the halved step each run to the attempt cap.
    assert_eq!(capped.inner_failures.stalled, 0, "{capped:?}");
    assert!(capped.settle_calls >= 80, "{capped:?}");
    // With it each fails after its window (a residual down by at most 0.9⁶ = 0.53 has not
    // halved), and so do the search's tests with too few pins.
    assert!(windowed.inner_failures.stalled >= 2, "{windowed:?}");
    assert!(
        windowed.settle_calls + 60 <= capped.settle_calls,
        "{windowed:?} against {capped:?}"
    );
}

#[test]
fn a_strand_that_the_load_turns_over_searches_without_halving_first() {
    // Without its pins the rising-support strand hangs straight down from its first free
    // vertex: its tip lands farther than its length from the goal, so the default searches at
    // the first failed attempt; the ramp-needing strand only bends, and halves first.
    let groom = groom_of(&[horizontal([0.0; 3], 16, 0.1)]);
    let fallen = run(&groom, &rising(9, None), &PreloadSettings::fast());
    let r = &fallen.report.strands[0];
    assert_eq!(r.failsafe_pins, (1..=9).collect::<Vec<_>>(), "{r:?}");
    assert_eq!((r.pin_searches, r.rejected_steps), (1, 0), "{r:?}");
    // Its full-load attempt ended at its first settle (and so did the search's tests whose
    // free part toppled).
    assert!(r.inner_failures.fell >= 1, "{r:?}");
    // Without the abandon limit the attempt runs until it fails; its first settle toppled, so
    // the search still comes at once.
    let mut toppling = PreloadSettings::fast();
    toppling.fast.topple_abandon_limit = None;
    let toppled = run(&groom, &rising(9, None), &toppling);
    let t = &toppled.report.strands[0];
    assert_eq!(t.failsafe_pins, r.failsafe_pins, "{t:?}");
    assert_eq!((t.pin_searches, t.rejected_steps), (1, 0), "{t:?}");
    assert!(r.settle_calls < t.settle_calls, "{r:?} against {t:?}");
    // Without either, it halves first, and every test runs until it fails.
    let mut halving = toppling.clone();
    halving.fast.topple_limit = None;
    let halved = run(&groom, &rising(9, None), &halving);
    let h = &halved.report.strands[0];
    assert_eq!(h.failsafe_pins, r.failsafe_pins, "{h:?}");
    assert_eq!((h.pin_searches, h.rejected_steps), (1, 1), "{h:?}");
    assert_eq!(h.inner_failures.fell, 0, "{h:?}");
    assert!(r.settle_calls < h.settle_calls, "{r:?} against {h:?}");
    let bent = run(
        &groom_of(&[horizontal([0.0; 3], 10, 0.1)]),
        &RampNeedingBox {
            inner: BendBox::new(0.004, 0.0),
            max_jump: 0.6,
        },
        &PreloadSettings::fast(),
    );
    let b = &bent.report.strands[0];
    assert_eq!(
        (b.pin_searches, b.outcome),
        (0, StrandOutcome::Converged),
        "{b:?}"
    );
    for bad in [0.0, -1.0, f64::INFINITY, f64::NAN] {
        assert_refused("fast.topple_abandon_limit", |f| {
            f.topple_abandon_limit = Some(bad)
        });
        assert_refused("fast.topple_limit", |f| f.topple_limit = Some(bad));
    }
    for bad in [-1e-9, f64::INFINITY, f64::NAN] {
        assert_refused("fast.intrinsic_above", |f| f.intrinsic_above = Some(bad));
    }
    assert_refused("fast.stall_window", |f| f.stall_window = Some(0));
    assert_refused("fast.ramp_check_failures", |f| f.ramp_check_failures = 0);
}

/// The fast settings with `change` applied fail validation, naming `field`.
fn assert_refused(field: &str, change: impl Fn(&mut preload_optimizer::FastSettings)) {
    let mut settings = PreloadSettings::fast();
    change(&mut settings.fast);
    let result = settings.validate();
    assert!(
        matches!(&result, Err(PreloadError::InvalidSettings { field: f, .. }) if *f == field),
        "{field}: {result:?}"
    );
}

/// One request: strand, rest shape, pinned vertices and load factor.
type Request = (usize, Vec<[f64; 3]>, Vec<usize>, f64);

/// Every request a box is asked, in order.
struct Recording<S> {
    inner: S,
    requests: std::sync::Mutex<Vec<Request>>,
}

impl<S: Settle> Settle for Recording<S> {
    fn name(&self) -> String {
        self.inner.name()
    }

    fn settle_strand(
        &self,
        problem: &preload_settle::StrandProblem<'_>,
        warm: Option<&preload_settle::StrandState>,
    ) -> Result<preload_settle::StrandSettled, preload_settle::SettleError> {
        self.requests.lock().unwrap().push((
            problem.strand,
            problem.rest.to_vec(),
            problem.pins.iter().map(|p| p.vertex).collect(),
            problem.load.factor,
        ));
        self.inner.settle_strand(problem, warm)
    }
}

#[test]
fn the_polish_does_not_repeat_the_last_tests_settle() {
    // Full-load settles all start from the groom, so the same rest shape, pins and load give
    // the same answer: a polish that began by asking it again would waste a settle a strand.
    let groom = three_lengths();
    let settle = Recording {
        inner: rising(9, None),
        requests: std::sync::Mutex::new(Vec::new()),
    };
    let result = run(&groom, &settle, &PreloadSettings::fast());
    let requests = settle.requests.into_inner().unwrap();
    let mut polished = 0;
    for strand in 0..3 {
        let mine: Vec<_> = requests.iter().filter(|r| r.0 == strand).collect();
        assert_eq!(
            mine.len() as u64,
            result.report.strands[strand].settle_calls,
            "strand {strand}"
        );
        // The last is the certificate's: the final problem asked again, from a second start
        // (which the recording does not see).
        let (certificate, run) = mine.split_last().unwrap();
        assert_eq!(Some(certificate), run.last(), "strand {strand}");
        for pair in run.windows(2) {
            assert!(
                pair[0] != pair[1],
                "strand {strand} asked the same settle twice"
            );
        }
        polished +=
            u64::from(result.report.strands[strand].outcome == StrandOutcome::ConvergedWithPins);
    }
    assert!(
        polished >= 2,
        "the mock pins too few strands to test this: {polished}"
    );
    let check = verify(&result.to_groom(&groom), &settle.inner, gravity(), 1e-5).unwrap();
    assert!(check.passed, "{check:?}");
}

/// A strand that needs the pins of [`RisingSupportBox`] (without status), but whose free part
/// only droops at the first settle of a run of settles with one pin count and load (each free
/// vertex 0.3 of its distance from the first free vertex below its goal: not toppled), and
/// hangs straight down from the first free vertex from the second on (toppled).
struct LateToppleBox {
    support: RisingSupportBox,
    /// Per strand: the pin count and load factor of the last settle, and how many settles in
    /// a row had them.
    runs: std::sync::Mutex<Vec<(usize, u64, u32)>>,
}

impl LateToppleBox {
    fn new(full_support: usize, strands: usize) -> LateToppleBox {
        LateToppleBox {
            support: rising(full_support, None),
            runs: std::sync::Mutex::new(vec![(usize::MAX, 0, 0); strands]),
        }
    }
}

impl Settle for LateToppleBox {
    fn name(&self) -> String {
        "mock/late-topple".into()
    }

    fn settle_strand(
        &self,
        problem: &preload_settle::StrandProblem<'_>,
        warm: Option<&preload_settle::StrandState>,
    ) -> Result<preload_settle::StrandSettled, preload_settle::SettleError> {
        let p = pinned_prefix(problem);
        if p >= self.support.support(problem.load.factor) {
            return self.support.inner.settle_strand(problem, warm);
        }
        let in_run = {
            let mut runs = self.runs.lock().unwrap();
            let run = &mut runs[problem.strand];
            let key = (p, problem.load.factor.to_bits());
            run.2 = if (run.0, run.1) == key { run.2 + 1 } else { 1 };
            (run.0, run.1) = key;
            run.2
        };
        if in_run >= 2 {
            return self.support.settle_strand(problem, warm);
        }
        let mut out = self.support.inner.settle_strand(problem, warm)?;
        let x = &mut out.state.positions;
        let first_free = p + 1;
        for j in first_free + 1..x.len() {
            let along = dist(x[j], x[first_free]);
            x[j][1] -= 0.3 * along;
        }
        Ok(out)
    }
}

#[test]
fn a_test_or_a_ramp_check_that_topples_at_a_later_settle_ends_there() {
    let groom = groom_of(&[horizontal([0.0; 3], 16, 0.1)]);
    let run_with = |support: usize, settings: &PreloadSettings| {
        let settle = LateToppleBox::new(support, 1);
        let result = run(&groom, &settle, settings);
        let check = verify(&result.to_groom(&groom), &settle, gravity(), 1e-5).unwrap();
        assert!(check.passed, "{check:?}");
        result.report.strands[0].clone()
    };
    // Nine pins of 15 (no ramp check): the search's tests with fewer droop at their first
    // settle and topple at their second, where they fail (`topple_limit`); without the limit
    // each goes on to its second rejection.
    // (Without the extension, which mispredicts the bend box: see
    // `the_extension_on_a_box_it_mispredicts_still_verifies`.)
    let fast = without_extension(PreloadSettings::fast());
    let ending = run_with(9, &fast);
    let mut untested = fast.clone();
    untested.fast.topple_limit = None;
    let going_on = run_with(9, &untested);
    for r in [&ending, &going_on] {
        assert_eq!(r.failsafe_pins, (1..=9).collect::<Vec<_>>(), "{r:?}");
        assert_eq!(r.ramp_checks, 0, "{r:?}");
    }
    assert!(ending.inner_failures.fell >= 2, "{ending:?}");
    assert_eq!(going_on.inner_failures.fell, 0, "{going_on:?}");
    assert!(
        ending.settle_calls < going_on.settle_calls,
        "{ending:?} against {going_on:?}"
    );
    // Two pins of 15: the search's two pins send the strand to the ramp check, whose unpinned
    // attempts droop and then topple, and end there (`topple_abandon_limit`); without the limit each
    // runs to its rejection limit. The check fails either way and the strand keeps its pins.
    let ending = run_with(2, &fast);
    let mut unlimited = fast.clone();
    unlimited.fast.topple_abandon_limit = None;
    let going_on = run_with(2, &unlimited);
    for r in [&ending, &going_on] {
        assert_eq!(r.failsafe_pins, vec![1, 2], "{r:?}");
        assert_eq!(r.ramp_checks, 1, "{r:?}");
    }
    assert!(
        ending.inner_failures.fell > going_on.inner_failures.fell,
        "{ending:?} against {going_on:?}"
    );
    assert!(
        ending.settle_calls < going_on.settle_calls,
        "{ending:?} against {going_on:?}"
    );
}

#[test]
fn a_ramp_checks_step_does_not_grow_again() {
    // A strand that stands without pins once its rest shape was preloaded for loads at most
    // 0.3 of the full load below the one it settles at: the full-load attempt fails, the
    // search pins its first edge, and the ramp check from no load fails at half the load and
    // halves its step to a quarter. It then climbs in quarters. (Doubled after each accepted
    // step, it would go from 0.25 to 0.75, which the secant predictor makes this box take; on
    // real strands near the load they stop standing at such a step fails again, see
    // `run::StrandRun::fast_ramp`.)
    let groom = groom_of(&[horizontal([0.0; 3], 10, 0.1)]);
    let settle = Recording {
        inner: RampNeedingBox {
            inner: BendBox::new(0.004, 0.0),
            max_jump: 0.3,
        },
        requests: std::sync::Mutex::new(Vec::new()),
    };
    let settings = without_extension(search_first());
    let result = run(&groom, &settle, &settings);
    let r = &result.report.strands[0];
    assert_eq!(r.outcome, StrandOutcome::Converged, "{r:?}");
    assert_eq!((r.pin_searches, r.ramp_checks), (1, 1), "{r:?}");
    let requests = settle.requests.into_inner().unwrap();
    // The load of each run of settles after the search's last pinned one (its polish): the
    // check's attempts, in order.
    let polish = requests.iter().rposition(|q| !q.2.is_empty()).unwrap();
    let mut loads: Vec<f64> = Vec::new();
    for q in &requests[polish + 1..] {
        if loads.last() != Some(&q.3) {
            loads.push(q.3);
        }
    }
    assert_eq!(loads, vec![0.5, 0.25, 0.5, 0.75, 1.0], "{r:?}");
    let check = verify(&result.to_groom(&groom), &settle.inner, gravity(), 1e-5).unwrap();
    assert!(check.passed, "{check:?}");
}

#[test]
fn the_cost_by_attempt_kind_accounts_for_every_settle() {
    let groom = three_lengths();
    for settings in [PreloadSettings::paper(), search_first()] {
        let result = run(&groom, &rising(9, None), &settings);
        let sum = |c: &preload_optimizer::CostByAttempt| {
            let kinds = [
                c.paper,
                c.ramp,
                c.ramp_check,
                c.search_test,
                c.polish,
                c.certificate,
            ];
            (
                kinds.iter().map(|k| k.settles).sum::<u64>(),
                kinds.iter().map(|k| k.solver_iterations).sum::<u64>(),
            )
        };
        for r in &result.report.strands {
            let c = &r.cost_by_attempt;
            assert_eq!(sum(c), (r.settle_calls, r.solver_iterations), "{r:?}");
            // One certificate settle per strand that reached it.
            assert_eq!(c.certificate.settles, 1, "{r:?}");
            if settings.method == preload_optimizer::Method::Paper {
                assert_eq!(c.paper.settles + 1, r.settle_calls, "{r:?}");
            } else {
                assert_eq!(c.paper.settles, 0, "{r:?}");
                assert!(c.search_test.settles > 0 && c.ramp.settles > 0, "{r:?}");
            }
        }
        let t = &result.report.totals;
        assert_eq!(
            sum(&t.cost_by_attempt),
            (t.settle_calls, t.solver_iterations)
        );
    }
}
