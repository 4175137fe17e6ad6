//! The override model (DER): with its own strains it is the plain model; with replaced strains
//! its gradient and Hessian are exact (central differences). Mass-spring strains are rest
//! positions, settled by the plain model.

use crate::support::*;
use preload_baseline::{DerOverride, MassSpringStrains, OverrideSettle, StrandStrains};
use preload_settle::{Load, Pins, Settle};
use preload_sim::{Der, Material, ModelKind, NewtonSettings, RodModel, settle_backend};

#[test]
fn mass_spring_strains_are_rest_positions_settled_by_the_plain_model() {
    // OverrideSettle with mass-spring strains settles the plain model on those rest positions
    // (in the problem's units, on its clamp root), whatever rest points the problem has.
    let material = Material::default();
    let goal = wavy(2, 12, 0.05, 3);
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let upm = goal.units_per_meter;
    let mut strains = Vec::new();
    let mut rest_points = Vec::new();
    let mut rng = Rng::new(9);
    for range in goal.strand_ranges() {
        let pts = &goal.points[range];
        let root = pts[0];
        // A rest shape other than the goal: the goal, perturbed.
        let rest: Vec<[f64; 3]> = pts
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let e = if i == 0 { 0.0 } else { 2e-4 * upm };
                [
                    p[0] + e * rng.symmetric(),
                    p[1] + e * rng.symmetric(),
                    p[2] + e * rng.symmetric(),
                ]
            })
            .collect();
        strains.push(StrandStrains::MassSpring(MassSpringStrains {
            rest_positions: rest
                .iter()
                .map(|p| {
                    [
                        (p[0] - root[0]) / upm,
                        (p[1] - root[1]) / upm,
                        (p[2] - root[2]) / upm,
                    ]
                })
                .collect(),
        }));
        rest_points.extend(rest);
    }
    let over = OverrideSettle::new(material, NewtonSettings::default(), strains.clone());
    assert_eq!(over.model_kind(), ModelKind::MassSpring);
    let pins = Pins::none(goal.strand_count());
    // The problem's own rest points are the goal's; the override replaces them.
    let by_strains = over.settle(&goal, &load, &pins, None).unwrap();
    let mut with_rest = goal.clone();
    with_rest.rest_points = Some(rest_points);
    let plain = settle_backend(ModelKind::MassSpring, material, NewtonSettings::default());
    let by_positions = plain.settle(&with_rest, &load, &pins, None).unwrap();
    for (a, b) in by_strains.strands.iter().zip(&by_positions.strands) {
        assert!(a.report.status.is_converged(), "{:?}", a.report);
        for (p, q) in a.state.positions.iter().zip(&b.state.positions) {
            for c in 0..3 {
                assert!((p[c] - q[c]).abs() <= 1e-12 * upm, "{p:?} vs {q:?}");
            }
        }
    }
    // Strains of the wrong length are an error naming the strand.
    let mut short = strains;
    if let StrandStrains::MassSpring(s) = &mut short[1] {
        s.rest_positions.pop();
    }
    let over = OverrideSettle::new(material, NewtonSettings::default(), short);
    let err = over.settle(&goal, &load, &pins, None).unwrap_err();
    assert!(err.to_string().contains("strand 1"), "{err}");
}

#[test]
fn der_override_carries_the_strains_and_keeps_the_starting_positions() {
    let material = balanced_material();
    let points = curly(8, 0.1);
    let clamp = clamp_of(&points);
    let der = Der::new(material);
    let base = der.prepare(&points, &clamp, None).unwrap();
    let mut strains = base.strains();
    strains.twists.iter_mut().for_each(|t| *t += 0.1);
    strains.lengths.iter_mut().for_each(|l| *l *= 1.01);
    let over = DerOverride {
        der,
        strains: &strains,
    };
    let rest = over.prepare(&points, &clamp, None).unwrap();
    assert_eq!(rest.strains(), strains);
    assert_eq!(over.rest_dofs(&rest), der.rest_dofs(&base));
    let total: f64 = over.vertex_masses(&rest).iter().sum();
    let base_total: f64 = der.vertex_masses(&base).iter().sum();
    assert!((total / base_total - 1.01).abs() < 1e-14);
}
