//! Inexact boxes are caught: a production settle that stops after a fixed number of Newton
//! iterations and calls its answer converged, or that stops at a loose force tolerance, gives
//! rest shapes only it reproduces. Neither `preload` nor `verify` may certify such a rest shape:
//! every strand they pass through the inexact box must also pass an exact box's verify, and the
//! boxes that are off are caught (strands failed as inconsistent, with the difference seen).
//! Exact boxes (both models) still pass, the second start costing one settle per strand.

use preload_groom::Groom;
use preload_optimizer::{
    PreloadSettings, StrandFailure, StrandOutcome, VERIFY_TOLERANCE, VerifyFailure, preload, verify,
};
use preload_settle::{
    Load, Settle, SettleError, SettleStatus, StrandProblem, StrandSettled, StrandState,
};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};
use std::path::Path;

/// An in-process Newton box with its own settings that reports every iteration cap as
/// converged, as a production solver with a fixed iteration count does.
struct Lying {
    inner: Box<dyn Settle + Send + Sync>,
}

impl Lying {
    fn new(model: ModelKind, newton: NewtonSettings) -> Lying {
        Lying {
            inner: settle_backend(model, Material::default(), newton),
        }
    }
}

impl Settle for Lying {
    fn name(&self) -> String {
        format!("lying {}", self.inner.name())
    }
    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        let mut settled = self.inner.settle_strand(problem, warm)?;
        if settled.report.status == SettleStatus::IterationCap {
            settled.report.status = SettleStatus::Converged;
        }
        Ok(settled)
    }
}

/// A box that does nothing: it answers its start (the warm positions, else the rest shape)
/// and calls it converged.
struct Lazy;

impl Settle for Lazy {
    fn name(&self) -> String {
        "lazy".into()
    }
    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        let positions = warm.map_or_else(|| problem.rest.to_vec(), |w| w.positions.clone());
        Ok(StrandSettled {
            state: StrandState {
                positions,
                internal: Vec::new(),
            },
            report: Default::default(),
        })
    }
}

fn wavy() -> Groom {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/examples/wavy.usda");
    preload_groom::read(&path).unwrap()
}

fn gravity(groom: &Groom) -> Load {
    Load::gravity_down(groom.up_axis.vector(), 9.81)
}

fn exact(model: ModelKind) -> Box<dyn Settle + Send + Sync> {
    settle_backend(model, Material::default(), NewtonSettings::default())
}

/// Preload the wavy example through `inexact` and verify the result through it; every strand
/// that both certified must pass an exact box's verify. Returns (strands the run failed as
/// inconsistent, strands its verify failed as inconsistent, strands certified).
fn certified_only_if_true(inexact: &dyn Settle, model: ModelKind) -> (usize, usize, usize) {
    let groom = wavy();
    let load = gravity(&groom);
    let result = preload(
        &groom,
        inexact,
        load,
        &PreloadSettings::default(),
        None,
        &|_| {},
    )
    .expect("the optimizer runs");
    let rested = result.to_groom(&groom);
    let own = verify(&rested, inexact, load, VERIFY_TOLERANCE).unwrap();
    let truth = verify(&rested, exact(model).as_ref(), load, VERIFY_TOLERANCE).unwrap();
    let mut certified = 0;
    for (s, report) in result.report.strands.iter().enumerate() {
        if report.outcome != StrandOutcome::Failed && own.strands[s].passed {
            certified += 1;
            assert!(
                truth.strands[s].passed,
                "{}: strand {s} certified by run and verify but off by {:.2e} L in an exact box \
                 (run's second-start difference {:?}, verify's {:?})",
                inexact.name(),
                truth.strands[s].residual,
                report.consistency,
                own.strands[s].consistency
            );
        }
    }
    let run_inconsistent = result
        .report
        .strands
        .iter()
        .filter(|s| s.failure == Some(StrandFailure::Inconsistent))
        .count();
    assert_eq!(run_inconsistent, result.report.totals.inconsistent);
    let verify_inconsistent = own
        .strands
        .iter()
        .filter(|s| s.failure == Some(VerifyFailure::Inconsistent))
        .count();
    assert_eq!(verify_inconsistent, own.inconsistent_strands);
    eprintln!(
        "{}: run inconsistent {run_inconsistent}, verify inconsistent {verify_inconsistent}, \
         certified {certified} of {}, largest run difference {:e}",
        inexact.name(),
        result.report.strands.len(),
        result.report.totals.max_consistency
    );
    (run_inconsistent, verify_inconsistent, certified)
}

#[test]
fn a_box_stopping_after_one_newton_iteration_is_caught() {
    let one = NewtonSettings {
        max_iterations: 1,
        ..NewtonSettings::default()
    };
    let inexact = Lying::new(ModelKind::Der, one);
    let (run, verified, certified) = certified_only_if_true(&inexact, ModelKind::Der);
    assert!(run > 0, "the run failed no strand as inconsistent");
    assert!(verified > 0, "verify failed no strand as inconsistent");
    assert!(
        certified < 24,
        "every strand certified by a one-iteration box"
    );
}

#[test]
fn a_box_stopping_after_two_newton_iterations_is_caught() {
    let two = NewtonSettings {
        max_iterations: 2,
        ..NewtonSettings::default()
    };
    let inexact = Lying::new(ModelKind::MassSpring, two);
    let (run, _, _) = certified_only_if_true(&inexact, ModelKind::MassSpring);
    assert!(run > 0, "the run failed no strand as inconsistent");
}

#[test]
fn a_box_stopping_at_a_loose_force_tolerance_is_caught() {
    let loose = NewtonSettings {
        tolerance: 1e-2,
        ..NewtonSettings::default()
    };
    let inexact = Lying::new(ModelKind::Der, loose);
    let (run, _, _) = certified_only_if_true(&inexact, ModelKind::Der);
    assert!(run > 0, "the run failed no strand as inconsistent");
}

#[test]
fn a_box_that_answers_its_start_unchanged_is_caught() {
    // From the groom it answers the groom: the first settle "converges" with the rest shape
    // the groom itself, and only the second start's turn tells.
    let (run, verified, certified) = certified_only_if_true(&Lazy, ModelKind::Der);
    assert_eq!((run, verified, certified), (24, 24, 0));
}

#[test]
fn exact_boxes_pass_their_certificate_at_one_settle_per_strand() {
    let groom = wavy();
    let load = gravity(&groom);
    for model in [ModelKind::Der, ModelKind::MassSpring] {
        let backend = exact(model);
        let result = preload(
            &groom,
            backend.as_ref(),
            load,
            &PreloadSettings::default(),
            None,
            &|_| {},
        )
        .unwrap();
        let failed: Vec<_> = result
            .report
            .strands
            .iter()
            .filter(|s| s.outcome == StrandOutcome::Failed)
            .map(|s| {
                (
                    s.strand,
                    s.failure,
                    s.consistency,
                    s.failsafe_pins.len(),
                    s.residual,
                )
            })
            .collect();
        assert!(failed.is_empty(), "{model:?}: failed strands {failed:?}");
        for s in &result.report.strands {
            let difference = s.consistency.expect("every strand certified");
            assert!(
                difference < 1e-8,
                "{model:?} strand {}: {difference:e}",
                s.strand
            );
        }
        let check = verify(
            &result.to_groom(&groom),
            backend.as_ref(),
            load,
            VERIFY_TOLERANCE,
        )
        .unwrap();
        assert!(check.passed, "{model:?}");
        assert_eq!(
            check.settles, 2,
            "{model:?}: the main settle and the second start's"
        );
        assert!(
            check.max_consistency < 1e-8,
            "{model:?}: {:e}",
            check.max_consistency
        );
    }
}

#[test]
fn a_box_that_never_converges_fails_every_strand_as_pinned_at_every_vertex() {
    // An iteration cap reported honestly: every settle fails, the fail-safe pins every vertex.
    let capped = settle_backend(
        ModelKind::Der,
        Material::default(),
        NewtonSettings {
            max_iterations: 1,
            ..NewtonSettings::default()
        },
    );
    let groom = wavy();
    let load = gravity(&groom);
    let result = preload(
        &groom,
        capped.as_ref(),
        load,
        &PreloadSettings::default(),
        None,
        &|_| {},
    )
    .unwrap();
    assert!(result.any_failed());
    let t = &result.report.totals;
    assert_eq!(t.failed, t.strands);
    assert_eq!(t.fully_pinned, t.strands);
    assert!(
        result
            .report
            .strands
            .iter()
            .all(|s| s.failure == Some(StrandFailure::FullyPinned))
    );
    let summary = preload_optimizer::format_summary(&result.report, 3);
    assert!(summary.contains("pinned at every vertex"), "{summary}");
    assert!(summary.contains("WARNING"), "{summary}");
    assert!(summary.contains("iteration_cap="), "{summary}");
    // verify of that result names the strands as pinned at every vertex, not passed.
    let check = verify(
        &result.to_groom(&groom),
        exact(ModelKind::Der).as_ref(),
        load,
        VERIFY_TOLERANCE,
    )
    .unwrap();
    assert!(!check.passed);
    assert_eq!(check.fully_pinned_strands, t.strands);
}

/// An exact box that gives up (honestly, `iteration_cap`) on any full-load settle that does
/// not start from the groom.
struct OnlyFromTheGroom {
    inner: Box<dyn Settle + Send + Sync>,
    goals: Vec<Vec<[f64; 3]>>,
}

impl Settle for OnlyFromTheGroom {
    fn name(&self) -> String {
        "only-from-the-groom".into()
    }
    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        let mut settled = self.inner.settle_strand(problem, warm)?;
        let from_groom = warm.is_some_and(|w| w.positions == self.goals[problem.strand]);
        if problem.load.factor == 1.0 && !from_groom {
            settled.report.status = SettleStatus::IterationCap;
        }
        Ok(settled)
    }
}

#[test]
fn a_box_that_does_not_settle_from_the_second_start_fails_saying_so() {
    let groom = wavy();
    let load = gravity(&groom);
    let fussy = OnlyFromTheGroom {
        inner: exact(ModelKind::Der),
        goals: (0..groom.strand_count())
            .map(|s| groom.strand_points(s).to_vec())
            .collect(),
    };
    let result = preload(
        &groom,
        &fussy,
        load,
        &PreloadSettings::default(),
        None,
        &|_| {},
    )
    .unwrap();
    let t = &result.report.totals;
    assert_eq!((t.inconsistent, t.failed), (t.strands, t.strands));
    assert!(
        result
            .report
            .strands
            .iter()
            .all(|s| s.certificate_status == Some(SettleStatus::IterationCap))
    );
    let summary = preload_optimizer::format_summary(&result.report, 3);
    assert!(
        summary.contains("did not settle 24 strand(s) from a second start")
            && summary.contains("iteration_cap=24"),
        "{summary}"
    );
    assert!(!summary.contains("L apart"), "{summary}");
}
