//! Statics against the elastica tables of `fixtures/reference` (see its README).

use crate::common::{Table, problem, straight};
use preload_settle::{Load, Settle, StrandSettled};
use preload_sim::{Der, MassSpring, Material, NewtonSettings, NewtonSettle, RodModel};

const LENGTH: f64 = 0.1;
const POINTS: usize = 101;

/// The gravity (m/s²) that gives load parameter `beta = q L³ / EI` to a strand of the default
/// material and length `LENGTH`: q = ρ A g.
fn gravity_for(beta: f64) -> f64 {
    Material::default().gravity_for_load_parameter(LENGTH, beta)
}

fn settle_cantilever<M: RodModel>(settle: &NewtonSettle<M>, beta: f64) -> StrandSettled {
    let rest = straight(POINTS, LENGTH, [0.0; 3], [1.0, 0.0, 0.0]);
    let load = Load::gravity_down([0.0, 1.0, 0.0], gravity_for(beta));
    settle
        .settle_strand(&problem(&rest, load, &[]), None)
        .unwrap()
}

/// Settle the cantilever of every tabulated load up to qL³/EI = 50 and check both tip
/// coordinates against the elastica within `tolerance` strand lengths; returns the largest error.
fn check_cantilever<M: RodModel>(settle: &NewtonSettle<M>, tolerance: f64) -> f64 {
    let table = Table::read("cantilever_udl_horizontal.csv");
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for row in 0..table.rows.len() {
        let beta = table.num(row, "qL3_over_EI");
        if beta > 50.0 {
            continue;
        }
        let out = settle_cantilever(settle, beta);
        let r = &out.report;
        assert!(r.status.is_converged(), "beta {beta}: {r:?}");
        let tip = out.state.positions[POINTS - 1];
        let (x, y) = (tip[0] / LENGTH, tip[1] / LENGTH);
        let (ex, ey) = (
            table.num(row, "tip_x_over_L"),
            table.num(row, "tip_y_over_L"),
        );
        let err = (x - ex).abs().max((y - ey).abs());
        assert!(
            err < tolerance,
            "beta {beta}: tip ({x}, {y}) vs elastica ({ex}, {ey}), error {err:.2e} L"
        );
        assert!(
            tip[2].abs() < 1e-12,
            "the cantilever left its plane: {tip:?}"
        );
        worst = worst.max(err);
        checked += 1;
    }
    assert!(checked >= 7, "only {checked} loads checked");
    worst
}

#[test]
fn der_cantilever_matches_the_elastica_within_2e4_of_the_length() {
    let settle = NewtonSettle::new(Der::new(Material::default()), NewtonSettings::default());
    let worst = check_cantilever(&settle, 2e-4);
    println!("der: largest tip error {worst:.2e} L");
}

/// The mass-spring model reproduces the elastica on a straight rest shape through its direction
/// springs (on a straight rest shape, exactly the DER's planar bending energy) and its
/// half-segment root spring: it is
/// held to the same 2e-4 L as the DER (both leave about 1.4e-4 L at qL³/EI = 50, the
/// discretisation error of N = 100 segments).
#[test]
fn mass_spring_cantilever_matches_the_elastica_within_2e4_of_the_length() {
    let settle = NewtonSettle::new(
        MassSpring::new(Material::default()),
        NewtonSettings::default(),
    );
    let worst = check_cantilever(&settle, 2e-4);
    println!("mass-spring: largest tip error {worst:.2e} L");
}
