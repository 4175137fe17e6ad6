//! The adjoint baseline converges on the cantilever and on a small wavy groom, and its result
//! passes the same independent verify as the closed-box methods.

use crate::support::*;
use preload_baseline::{
    AdjointSettings, BaselineOutcome, InverseSettings, adjoint, inverse_statics,
};
use preload_groom::Groom;
use preload_settle::{Load, Pins};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};
use preload_tests::{gravity_for, max_distance_over};

/// Largest verify residual (cold-start settle of the rest points under `load`) over strand
/// length; panics if a settle does not converge.
fn verify(kind: ModelKind, material: Material, result: &Groom, load: Load) -> f64 {
    let settle = settle_backend(kind, material, NewtonSettings::default());
    let settled = settle
        .settle(result, &load, &Pins::none(result.strand_count()), None)
        .unwrap();
    let mut worst: f64 = 0.0;
    for (s, (st, range)) in settled
        .strands
        .iter()
        .zip(result.strand_ranges())
        .enumerate()
    {
        assert!(
            st.report.status.is_converged(),
            "strand {s}: {:?}",
            st.report
        );
        let goal = &result.points[range];
        let d = max_distance_over(
            &st.state.positions,
            goal,
            preload_groom::polyline_length(goal),
        );
        worst = worst.max(d);
    }
    worst
}

/// The adjoint on a cantilever (β = 3) of `points` vertices: converged, its rest shape verifies
/// within `verify_tolerance` and equals inverse statics' rest positions within `rest_tolerance`
/// (the planar cantilever needs no rest twist, so those positions are exact, and the rest shape
/// is unique). Returns the strand's Gauss–Newton iterations and settle calls.
fn cantilever_adjoint_matches_inverse_statics(
    model: ModelKind,
    points: usize,
    verify_tolerance: f64,
    rest_tolerance: f64,
) -> (u32, u64) {
    let material = Material::default();
    let length = 0.05;
    let goal = cantilever(points, length);
    let load = gravity_for(&material, length, 3.0);
    let r = adjoint(&goal, model, material, load, &AdjointSettings::default()).unwrap();
    let s = &r.report.strands[0];
    println!("{s:?}");
    assert_eq!(s.outcome, BaselineOutcome::Converged, "{s:?}");
    let check = verify(model, material, &r.to_groom(&goal), load);
    println!("verify {check:.1e} L");
    assert!(check < verify_tolerance, "{check:e}");
    let inv = inverse_statics(&goal, model, material, load, &InverseSettings::default()).unwrap();
    let d = max_distance_over(&r.rest_points, &inv.rest_points, length);
    println!("adjoint vs inverse statics rest shape: {d:.1e} L");
    assert!(d < rest_tolerance, "{d:e}");
    (s.iterations, s.settle_calls)
}

#[test]
fn adjoint_converges_on_the_cantilever_to_the_inverse_statics_rest_shape() {
    let (iterations, settles) =
        cantilever_adjoint_matches_inverse_statics(ModelKind::Der, 21, 1e-9, 1e-9);
    // Newton on S(X) = x_goal: a handful of steps, one settle each.
    assert!(iterations <= 6 && settles <= 8, "{iterations} {settles}");
}

#[test]
fn adjoint_converges_on_a_small_wavy_groom() {
    let material = Material::default();
    let goal = wavy(3, 12, 0.06, 5);
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let r = adjoint(
        &goal,
        ModelKind::Der,
        material,
        load,
        &AdjointSettings::default(),
    )
    .unwrap();
    for s in &r.report.strands {
        println!("{s:?}");
        assert_eq!(s.outcome, BaselineOutcome::Converged, "{s:?}");
    }
    let t = &r.report.totals;
    assert!(t.settle_calls <= 8 * 3, "{t:?}");
    let check = verify(ModelKind::Der, material, &r.to_groom(&goal), load);
    println!(
        "verify {check:.1e} L, {} settles, {} factorisations",
        t.settle_calls, t.factorizations
    );
    assert!(check < 1e-9, "{check:e}");
}

#[test]
fn mass_spring_adjoint_converges_on_the_cantilever_to_the_inverse_statics_rest_shape() {
    // With directional bending a mass-spring rest shape holds the loaded cantilever: the
    // adjoint converges, and to the inverse statics' rest positions.
    cantilever_adjoint_matches_inverse_statics(ModelKind::MassSpring, 11, 1e-8, 1e-6);
}

#[test]
fn settings_are_validated() {
    let goal = cantilever(5, 0.05);
    for settings in [
        AdjointSettings {
            tolerance: 0.0,
            ..AdjointSettings::default()
        },
        AdjointSettings {
            armijo: 1.0,
            ..AdjointSettings::default()
        },
        AdjointSettings {
            max_iterations: 0,
            ..AdjointSettings::default()
        },
    ] {
        assert!(
            adjoint(
                &goal,
                ModelKind::Der,
                Material::default(),
                Load::NONE,
                &settings
            )
            .is_err()
        );
    }
}
