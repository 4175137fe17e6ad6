//! An upright strand above Greenhill's load (qL³/EI ≈ 7.837) cannot be held straight by any rest
//! shape: gravity along the tangent exerts no bending moment, so the only rest shape with the
//! goal as equilibrium is the straight one, and that equilibrium is unstable. The fail-safe must
//! pin vertices from the root until the free part is short enough to stand, and say so.

use preload_groom::Style;
use preload_optimizer::{PreloadSettings, StrandOutcome, verify};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};
use preload_tests::{gravity_for, preload_with, single_strand};

const LENGTH: f64 = 0.05;

fn column_preload(beta: f64, kind: ModelKind) -> (preload_optimizer::PreloadResult, bool) {
    let material = Material::default();
    let goal = single_strand(Style::Column, 31, LENGTH);
    let load = gravity_for(&material, LENGTH, beta);
    let backend = settle_backend(kind, material, NewtonSettings::default());
    let result = preload_with(&goal, backend.as_ref(), load, &PreloadSettings::fast());
    let check = verify(&result.to_groom(&goal), backend.as_ref(), load, 1e-5).unwrap();
    (result, check.passed)
}

#[test]
fn a_column_below_greenhill_needs_no_pins() {
    let (result, passed) = column_preload(5.0, ModelKind::Der);
    let strand = &result.report.strands[0];
    assert_eq!(strand.outcome, StrandOutcome::Converged, "{strand:?}");
    assert!(strand.failsafe_pins.is_empty());
    assert!(passed);
}

#[test]
fn a_column_above_greenhill_is_held_by_failsafe_pins() {
    let beta = 12.0;
    let (result, passed) = column_preload(beta, ModelKind::Der);
    let strand = &result.report.strands[0];
    assert_eq!(
        strand.outcome,
        StrandOutcome::ConvergedWithPins,
        "{strand:?}"
    );
    assert!(!strand.failsafe_pins.is_empty());
    // The free part must be below the critical length: (1 - pinned fraction)³ β < 7.837, so at
    // least 1 - (7.837/β)^(1/3) of the strand (13 % at β = 12) is pinned. The pins are a
    // prefix from the root.
    let pinned_to = *strand.failsafe_pins.iter().max().unwrap() as f64 / 30.0;
    assert!(
        pinned_to >= 1.0 - (7.837f64 / beta).cbrt(),
        "pinned up to {pinned_to} L"
    );
    assert!(
        pinned_to < 0.6,
        "pinned up to {pinned_to} L: far more than needed"
    );
    assert!(result.pinned.iter().filter(|&&p| p).count() == strand.failsafe_pins.len());
    assert!(passed, "the pinned column must verify");
}

#[test]
fn the_mass_spring_column_above_greenhill_is_pinned_too() {
    let (result, passed) = column_preload(12.0, ModelKind::MassSpring);
    let strand = &result.report.strands[0];
    assert_eq!(
        strand.outcome,
        StrandOutcome::ConvergedWithPins,
        "{strand:?}"
    );
    assert!(passed);
}
