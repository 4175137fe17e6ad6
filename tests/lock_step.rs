//! The two drives of the optimizer on the real rod models: strands in lock-step rounds (one
//! `settle_batch` per round, as an external server is driven) give the per-strand result bit
//! for bit — rest shapes, pins and every strand's counts — on the bundled example and on Sintel.

use preload_groom::Groom;
use preload_optimizer::{PreloadResult, PreloadSettings, preload};
use preload_settle::{BatchEntry, Drive, Load, Settle, SettleError, StrandProblem};
use preload_settle::{StrandSettled, StrandState};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// An in-process backend driven in lock-step, counting its batches.
struct LockStep {
    inner: Box<dyn Settle + Send + Sync>,
    batches: AtomicU64,
}

impl Settle for LockStep {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn settle_strand(
        &self,
        problem: &StrandProblem<'_>,
        warm: Option<&StrandState>,
    ) -> Result<StrandSettled, SettleError> {
        self.inner.settle_strand(problem, warm)
    }
    fn settle_batch(&self, batch: &[BatchEntry<'_>]) -> Vec<Result<StrandSettled, SettleError>> {
        self.batches.fetch_add(1, Ordering::Relaxed);
        self.inner.settle_batch(batch)
    }
    fn drive(&self) -> Drive {
        Drive::LockStep
    }
}

fn groom(rel: &str, units_per_meter: Option<f64>) -> Groom {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel);
    let mut groom = preload_groom::read(&path).unwrap();
    if let Some(u) = units_per_meter {
        groom.units_per_meter = u;
    }
    groom
}

fn both_drives(groom: &Groom, model: ModelKind, settings: &PreloadSettings) {
    let backend = || settle_backend(model, Material::default(), NewtonSettings::default());
    let gravity = Load::gravity_down(groom.up_axis.vector(), 9.81);
    let run = |settle: &dyn Settle| -> PreloadResult {
        preload(groom, settle, gravity, settings, None, &|_| {}).unwrap()
    };
    let per_strand = run(backend().as_ref());
    let lock_step = LockStep {
        inner: backend(),
        batches: AtomicU64::new(0),
    };
    let rounds = run(&lock_step);
    let what = format!("{model:?} {:?}", settings.method);
    assert_eq!(rounds.report.drive, Drive::LockStep);
    assert_eq!(rounds.rest_points, per_strand.rest_points, "{what}");
    assert_eq!(rounds.pin_kinds, per_strand.pin_kinds, "{what}");
    assert_eq!(rounds.report.strands, per_strand.report.strands, "{what}");
    let busiest = per_strand
        .report
        .strands
        .iter()
        .map(|s| s.settle_calls)
        .max()
        .unwrap();
    assert_eq!(lock_step.batches.load(Ordering::Relaxed), busiest, "{what}");
    assert_eq!(rounds.report.rounds, busiest);
}

#[test]
fn lock_step_equals_per_strand_on_the_bundled_example() {
    let g = groom("fixtures/examples/wavy.usda", None);
    both_drives(&g, ModelKind::Der, &PreloadSettings::fast());
    both_drives(&g, ModelKind::MassSpring, &PreloadSettings::fast());
    let paper = PreloadSettings {
        steps: 10,
        ..PreloadSettings::paper()
    };
    both_drives(&g, ModelKind::Der, &paper);
}

#[test]
fn lock_step_equals_per_strand_on_sintel() {
    let g = groom("fixtures/grooms/sintel/sintel_hair.tfx", Some(100.0));
    both_drives(&g, ModelKind::Der, &PreloadSettings::fast());
    both_drives(&g, ModelKind::MassSpring, &PreloadSettings::fast());
}
