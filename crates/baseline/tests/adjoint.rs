//! The adjoint baseline converges on the cantilever and on a small wavy groom, and its result
//! passes the same independent verify as the closed-box methods.

mod support;

use preload_baseline::{
    AdjointSettings, BaselineOutcome, InverseSettings, adjoint, inverse_statics,
};
use preload_groom::Groom;
use preload_settle::{Load, Pins};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};
use support::*;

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
        let d = st
            .state
            .positions
            .iter()
            .zip(goal)
            .map(|(a, b)| {
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            })
            .fold(0.0, f64::max);
        worst = worst.max(d / preload_groom::polyline_length(goal));
    }
    worst
}

#[test]
fn adjoint_converges_on_the_cantilever_to_the_inverse_statics_rest_shape() {
    let material = Material::default();
    let length = 0.05;
    let goal = cantilever(21, length);
    let load = gravity_for(&material, length, 3.0);
    let r = adjoint(
        &goal,
        ModelKind::Der,
        material,
        load,
        &AdjointSettings::default(),
    )
    .unwrap();
    let s = &r.report.strands[0];
    println!("{s:?}");
    assert_eq!(s.outcome, BaselineOutcome::Converged, "{s:?}");
    // Newton on S(X) = x_goal: a handful of steps, one settle each.
    assert!(s.iterations <= 6 && s.settle_calls <= 8, "{s:?}");
    let check = verify(ModelKind::Der, material, &r.to_groom(&goal), load);
    println!("verify {check:.1e} L");
    assert!(check < 1e-9, "{check:e}");
    // The planar cantilever needs no rest twist: inverse statics' rest positions are exact too,
    // and the rest shape is unique.
    let inv = inverse_statics(
        &goal,
        ModelKind::Der,
        material,
        load,
        &InverseSettings::default(),
    )
    .unwrap();
    let d = max_distance_over(&r.rest_points, &inv.rest_points, length);
    println!("adjoint vs inverse statics rest shape: {d:.1e} L");
    assert!(d < 1e-9, "{d:e}");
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
    let material = Material::default();
    let length = 0.05;
    let goal = cantilever(11, length);
    let load = gravity_for(&material, length, 3.0);
    let r = adjoint(
        &goal,
        ModelKind::MassSpring,
        material,
        load,
        &AdjointSettings::default(),
    )
    .unwrap();
    let s = &r.report.strands[0];
    println!("{s:?}");
    assert_eq!(s.outcome, BaselineOutcome::Converged, "{s:?}");
    let check = verify(ModelKind::MassSpring, material, &r.to_groom(&goal), load);
    println!("verify {check:.1e} L");
    assert!(check < 1e-8, "{check:e}");
    let inv = inverse_statics(
        &goal,
        ModelKind::MassSpring,
        material,
        load,
        &InverseSettings::default(),
    )
    .unwrap();
    let d = max_distance_over(&r.rest_points, &inv.rest_points, length);
    println!("adjoint vs inverse statics rest shape: {d:.1e} L");
    assert!(d < 1e-6, "{d:e}");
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
