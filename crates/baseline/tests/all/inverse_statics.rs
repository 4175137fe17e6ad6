//! Inverse statics on the straight cantilever (against the analytic inverse), on a settled
//! elastica used as goal (gives back the straight rest shape), on 3D grooms (exact with the
//! override; what rest positions alone give), and the mass-spring model (exact from positions).

use crate::support::*;
use preload_baseline::{
    BaselineOutcome, InverseResult, InverseSettings, StrandStrains, inverse_statics,
};
use preload_groom::Groom;
use preload_settle::{Load, Pins, Settle};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};
use preload_tests::gravity_for;

const LENGTH: f64 = 0.05;
const BETA: f64 = 3.0;

/// Per strand: the largest vertex distance between the settle of `rest` (from a cold start,
/// under `load`, clamped at `goal`) and `goal`, over the strand length; panics if a settle does
/// not converge.
fn verify(settle: &dyn Settle, goal: &Groom, rest: &[[f64; 3]], load: Load) -> Vec<f64> {
    let mut g = goal.clone();
    g.rest_points = Some(rest.to_vec());
    let settled = settle
        .settle(&g, &load, &Pins::none(g.strand_count()), None)
        .unwrap();
    settled
        .strands
        .iter()
        .zip(g.strand_ranges())
        .enumerate()
        .map(|(s, (st, range))| {
            assert!(
                st.report.status.is_converged(),
                "strand {s}: {:?}",
                st.report
            );
            let goal = &g.points[range];
            let d = st
                .state
                .positions
                .iter()
                .zip(goal)
                .map(|(a, b)| {
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
                })
                .fold(0.0, f64::max);
            d / preload_groom::polyline_length(goal)
        })
        .collect()
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

/// Inverse statics of `goal` with the default settings (panics on an error).
fn inverse(goal: &Groom, kind: ModelKind, material: Material, load: Load) -> InverseResult {
    inverse_statics(goal, kind, material, load, &InverseSettings::default()).unwrap()
}

/// The largest verify residuals (over L) of `r`'s rest strains (the override settle) and of
/// its rest positions alone (the plain backend), in that order.
fn verify_strains_and_positions(
    r: &InverseResult,
    kind: ModelKind,
    material: Material,
    goal: &Groom,
    load: Load,
) -> (f64, f64) {
    let over = r.override_settle(material, NewtonSettings::default());
    let plain = settle_backend(kind, material, NewtonSettings::default());
    (
        max(&verify(&over, goal, &r.rest_points, load)),
        max(&verify(plain.as_ref(), goal, &r.rest_points, load)),
    )
}

#[test]
fn cantilever_rest_curvature_is_the_analytic_inverse() {
    let material = Material::default();
    let n = 41;
    let goal = cantilever(n, LENGTH);
    let load = gravity_for(&material, LENGTH, BETA);
    let r = inverse(&goal, ModelKind::Der, material, load);
    let report = &r.report.strands[0];
    assert_eq!(report.outcome, BaselineOutcome::Converged, "{report:?}");
    let StrandStrains::Der(strains) = &r.strains[0] else {
        panic!("DER strains expected")
    };
    // Discrete curvature of hinge i: |κb| over its Voronoi length (half a segment at the
    // clamp), against κ̄(s) = (β/2L)(1 - s/L)² at the vertex. The lumped masses give the exact
    // moment q(L - s)²/2 at every vertex, and for a straight goal the DER moment is linear in
    // κb, so this holds to rounding, not only to discretisation.
    let h = LENGTH / (n - 1) as f64;
    let peak = BETA / (2.0 * LENGTH);
    let mut worst: f64 = 0.0;
    for (i, c) in strains.curvatures.iter().enumerate() {
        let voronoi = if i == 0 { 0.5 * h } else { h };
        let expected = peak * (1.0 - i as f64 * h / LENGTH).powi(2);
        for frame in c {
            // Curling up in the vertical plane: one material component only.
            let magnitude = (frame[0].powi(2) + frame[1].powi(2)).sqrt();
            assert!(
                frame[0].abs().min(frame[1].abs()) < 1e-15,
                "hinge {i}: {c:?}"
            );
            worst = worst.max((magnitude / voronoi - expected).abs() / peak);
        }
        // Horizontal edges carry no tension: rest lengths stay.
        assert!((strains.lengths[i] - h).abs() < 1e-13 * h);
        assert_eq!(strains.twists[i], 0.0);
    }
    println!("κ̄(s): largest error {worst:.2e} of the peak β/2L");
    assert!(worst < 1e-12, "{worst:e}");

    // Planar goal in a vertical plane: no twist needed, so the rest positions are exact too.
    assert!(report.positions_strain_error < 1e-13, "{report:?}");
    assert_eq!(report.rest_twist, 0.0);
    let (by_strains, by_positions) =
        verify_strains_and_positions(&r, ModelKind::Der, material, &goal, load);
    println!("verify: rest positions {by_positions:.1e} L, override {by_strains:.1e} L");
    assert!(by_positions < 1e-9 && by_strains < 1e-9);
}

#[test]
fn a_settled_elastica_as_goal_gives_back_the_straight_rest_shape() {
    let material = Material::default();
    let n = 21;
    let straight = cantilever(n, LENGTH);
    let load = gravity_for(&material, LENGTH, BETA);
    let tight = NewtonSettings {
        tolerance: 1e-13,
        ..NewtonSettings::default()
    };
    let settled = settle_backend(ModelKind::Der, material, tight)
        .settle(&straight, &load, &Pins::none(1), None)
        .unwrap();
    assert!(settled.strands[0].report.status.is_converged());
    let mut goal = straight.clone();
    goal.points = settled.positions();
    let tip_sag = -goal.points[n - 1][1] / LENGTH;
    assert!(tip_sag > 0.2, "the elastica sags {tip_sag} L");

    let r = inverse(&goal, ModelKind::Der, material, load);
    assert_eq!(r.report.strands[0].outcome, BaselineOutcome::Converged);
    let StrandStrains::Der(strains) = &r.strains[0] else {
        panic!("DER strains expected")
    };
    let h = LENGTH / (n - 1) as f64;
    // The goal's clamp is its own first segment, which the load tilted down by δ at the
    // (finitely stiff) clamp hinge: the rest shape answers with a rest bend of the clamp hinge
    // and no curvature anywhere else. That bend holds the moment the original clamp hinge
    // held: there the energy was ∝ (2 tan(φ/2))² in the edge's angle φ from the horizontal, at
    // φ = δ; here it is ∝ |κ(φ') - κ̄₀|² in the angle φ' from the tilted clamp, at φ' = 0, with
    // dκ/dφ' = 1. Equal moments give |κ̄₀| = 2 tan(δ/2) sec²(δ/2): the rest line is horizontal
    // up to the O(δ²) difference of the two discrete measures.
    let e0 = [
        goal.points[1][0] - goal.points[0][0],
        goal.points[1][1] - goal.points[0][1],
    ];
    let delta = (-e0[1]).atan2(e0[0]);
    let root = strains.curvatures[0][1];
    let root_bend = (root[0].powi(2) + root[1].powi(2)).sqrt();
    let curvature = strains.curvatures[1..]
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let length = strains
        .lengths
        .iter()
        .fold(0.0f64, |m, l| m.max((l - h).abs() / h));
    let twist = strains.twists.iter().fold(0.0f64, |m, t| m.max(t.abs()));
    // Against the bending of the goal itself (its largest turning angle, at the root).
    let goal_curvature = {
        let p = &goal.points;
        (1..n - 1)
            .map(|i| {
                let a = [p[i][0] - p[i - 1][0], p[i][1] - p[i - 1][1]];
                let b = [p[i + 1][0] - p[i][0], p[i + 1][1] - p[i][1]];
                (a[0] * b[1] - a[1] * b[0])
                    .atan2(a[0] * b[0] + a[1] * b[1])
                    .abs()
            })
            .fold(0.0, f64::max)
    };
    println!(
        "rest |κ̄| ≤ {curvature:.1e} past the clamp (goal's own turning up to {goal_curvature:.1e}), \
         clamp hinge {root_bend:.6e} for δ = {delta:.6e}, |l̄ - h|/h ≤ {length:.1e}, \
         |m̄| ≤ {twist:.1e}, tip sag {tip_sag:.3} L"
    );
    assert!(curvature < 1e-7 * goal_curvature, "{curvature:e}");
    let expected = 2.0 * (0.5 * delta).tan() / (0.5 * delta).cos().powi(2);
    assert!(
        (root_bend - expected).abs() < 1e-9 * delta,
        "{root_bend:e} {expected:e}"
    );
    assert!(length < 1e-12, "{length:e}");
    assert!(twist < 1e-12, "{twist:e}");
    // Straight and as long as the original.
    let rest = &r.rest_points;
    let (a, b) = (rest[0], rest[n - 1]);
    let chord = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let chord_length = (chord[0].powi(2) + chord[1].powi(2) + chord[2].powi(2)).sqrt();
    let off_line = rest
        .iter()
        .map(|p| {
            let d = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
            let c = [
                d[1] * chord[2] - d[2] * chord[1],
                d[2] * chord[0] - d[0] * chord[2],
                d[0] * chord[1] - d[1] * chord[0],
            ];
            (c[0].powi(2) + c[1].powi(2) + c[2].powi(2)).sqrt() / chord_length
        })
        .fold(0.0, f64::max);
    let tilt = chord[1].atan2(chord[0]);
    println!(
        "rest positions: {off_line:.1e} L off a straight line of length {:.12} L, tilted {tilt:.1e}",
        chord_length / LENGTH
    );
    assert!(off_line < 1e-12 * LENGTH, "{off_line:e}");
    assert!((chord_length / LENGTH - 1.0).abs() < 1e-12);
    assert!(tilt.abs() < delta * delta, "{tilt:e}");
}

#[test]
fn a_3d_der_goal_is_exact_with_the_override_but_not_with_positions_alone() {
    let material = Material::default();
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    for (name, goal) in [
        ("wavy", wavy(4, 16, 0.08, 7)),
        ("curly", curly_groom(3, 24, 0.06, 3)),
    ] {
        let r = inverse(&goal, ModelKind::Der, material, load);
        let (by_strains, by_positions) =
            verify_strains_and_positions(&r, ModelKind::Der, material, &goal, load);
        let twist = r
            .report
            .strands
            .iter()
            .map(|s| s.rest_twist)
            .fold(0.0, f64::max);
        let strain_error = r
            .report
            .strands
            .iter()
            .map(|s| s.positions_strain_error)
            .fold(0.0, f64::max);
        println!(
            "{name}: equilibrium residual {:.1e} W; verify override {by_strains:.1e} L, rest \
             positions {by_positions:.1e} L (rest twist up to {twist:.1e} rad, other strains \
             carried to {strain_error:.1e})",
            r.report.totals.max_residual
        );
        assert_eq!(r.report.totals.converged, goal.strand_count());
        assert!(by_strains < 1e-9, "{name}: {by_strains:e}");
        assert!(strain_error < 1e-12, "{name}: {strain_error:e}");
        // Gravity twists these strands: the rest twist is what positions cannot carry.
        assert!(
            twist > 1e-3 && by_positions > 1e-4,
            "{name}: {twist:e} {by_positions:e}"
        );
    }
}

#[test]
fn mass_spring_inverse_is_exact_on_the_cantilever_and_on_3d_goals() {
    // The rest positions are the mass-spring rest strains: the plain settle of them, and the
    // override settle (the same thing), give back the goal.
    let material = Material::default();
    let cases = [
        (
            "cantilever",
            cantilever(21, LENGTH),
            gravity_for(&material, LENGTH, BETA),
        ),
        (
            "wavy",
            wavy(4, 16, 0.08, 7),
            Load::gravity_down([0.0, 1.0, 0.0], 9.81),
        ),
        (
            "curly",
            curly_groom(3, 24, 0.06, 3),
            Load::gravity_down([0.0, 1.0, 0.0], 9.81),
        ),
    ];
    for (name, goal, load) in cases {
        let r = inverse(&goal, ModelKind::MassSpring, material, load);
        let (by_strains, by_positions) =
            verify_strains_and_positions(&r, ModelKind::MassSpring, material, &goal, load);
        let iterations = r
            .report
            .strands
            .iter()
            .map(|s| s.iterations)
            .max()
            .unwrap_or(0);
        println!(
            "{name}: equilibrium residual {:.1e} W in up to {iterations} Newton iterations; \
             verify {by_positions:.1e} L (override {by_strains:.1e} L)",
            r.report.totals.max_residual
        );
        assert_eq!(r.report.totals.converged, goal.strand_count(), "{name}");
        assert!(by_positions < 1e-8, "{name}: {by_positions:e}");
        assert!(by_strains < 1e-8, "{name}: {by_strains:e}");
        let StrandStrains::MassSpring(strains) = &r.strains[0] else {
            panic!("mass-spring strains expected")
        };
        assert_eq!(strains.rest_positions.len(), goal.strand_ranges()[0].len());
    }
    // Zero load: the goal itself is the answer, with no iteration.
    let goal = cantilever(21, LENGTH);
    let none = inverse(&goal, ModelKind::MassSpring, material, Load::NONE);
    assert_eq!(none.report.strands[0].outcome, BaselineOutcome::Converged);
    assert_eq!(none.report.strands[0].iterations, 0);
}

#[test]
fn bad_input_is_an_error() {
    let material = Material::default();
    let goal = cantilever(5, LENGTH);
    let bad_load = Load {
        gravity: [0.0, f64::NAN, 0.0],
        factor: 1.0,
    };
    assert!(
        inverse_statics(
            &goal,
            ModelKind::Der,
            material,
            bad_load,
            &InverseSettings::default()
        )
        .is_err()
    );
    let settings = InverseSettings {
        equilibrium_tolerance: 0.0,
        ..InverseSettings::default()
    };
    assert!(inverse_statics(&goal, ModelKind::Der, material, Load::NONE, &settings).is_err());
    let mut broken = goal.clone();
    broken.points[3] = [f64::INFINITY, 0.0, 0.0];
    assert!(
        inverse_statics(
            &broken,
            ModelKind::Der,
            material,
            Load::NONE,
            &InverseSettings::default()
        )
        .is_err()
    );
}
