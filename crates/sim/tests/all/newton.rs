//! Newton settle behaviour: rest equilibrium, saddles, warm starts, symbolic reuse, pins,
//! units, input validation.

use crate::common::{Rng, Table, curly, problem, straight};
use preload_groom::Groom;
use preload_settle::{
    Load, Pin, Pins, Settle, SettleError, SettleStatus, StrandProblem, StrandState,
};
use preload_sim::{
    Der, MassSpring, Material, ModelKind, NewtonSettings, NewtonSettle, settle_backend,
};

const LENGTH: f64 = 0.1;

fn gravity_for(beta: f64, length: f64) -> f64 {
    Material::default().gravity_for_load_parameter(length, beta)
}

fn der() -> NewtonSettle<Der> {
    NewtonSettle::new(Der::new(Material::default()), NewtonSettings::default())
}

fn mass_spring() -> NewtonSettle<MassSpring> {
    NewtonSettle::new(
        MassSpring::new(Material::default()),
        NewtonSettings::default(),
    )
}

/// The Newton backend over DER and over mass-spring, with `settings`.
fn both_models(settings: NewtonSettings) -> [Box<dyn Settle + Send + Sync>; 2] {
    [ModelKind::Der, ModelKind::MassSpring]
        .map(|k| settle_backend(k, Material::default(), settings))
}

/// `settle`'s equilibrium of `p` from its rest shape, which must have converged.
fn settle_converged(settle: &dyn Settle, p: &StrandProblem<'_>) -> preload_settle::StrandSettled {
    let out = settle.settle_strand(p, None).unwrap();
    assert!(
        out.report.status.is_converged(),
        "{}: {:?}",
        settle.name(),
        out.report
    );
    out
}

fn max_distance(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    preload_math::vec3::largest_distance(a, b)
}

#[test]
fn a_strand_at_rest_without_load_stays_put() {
    for settle in both_models(NewtonSettings::default()) {
        let settle = settle.as_ref();
        let mut rng = Rng::new(21);
        // A curl in centimetres with the root far from the origin, and a straight strand.
        let curl: Vec<[f64; 3]> = curly(30, 0.4, 0.6, 2.0, 0.1, &mut rng)
            .iter()
            .map(|p| [p[0] + 5.0, p[1] + 170.0, p[2] - 3.0])
            .collect();
        let line = straight(25, 10.0, [1.0, 150.0, 2.0], [0.0, 0.6, 0.8]);
        for rest in [curl, line] {
            let length = preload_groom::polyline_length(&rest);
            for load in [
                Load::NONE,
                Load::gravity_down([0.0, 1.0, 0.0], 9.81).scaled(0.0),
            ] {
                let p = StrandProblem {
                    units_per_meter: 100.0,
                    ..problem(&rest, load, &[])
                };
                let out = settle.settle_strand(&p, None).unwrap();
                let r = &out.report;
                assert_eq!(r.status, SettleStatus::Converged, "{r:?}");
                assert!(r.solver_iterations <= 1, "{r:?}");
                let moved = max_distance(&out.state.positions, &rest);
                assert!(moved < 1e-10 * length, "moved {moved}");
            }
        }
    }
}

/// [`settle_column`], which must have converged.
fn converged_column(settle: &dyn Settle, beta: f64) -> preload_settle::StrandSettled {
    let out = settle_column(settle, beta);
    let r = &out.report;
    assert_eq!(
        r.status,
        SettleStatus::Converged,
        "{} beta {beta}: {r:?}",
        settle.name()
    );
    out
}

fn settle_column(settle: &dyn Settle, beta: f64) -> preload_settle::StrandSettled {
    let rest = straight(101, LENGTH, [0.0; 3], [0.0, 1.0, 0.0]);
    let load = Load::gravity_down([0.0, 1.0, 0.0], gravity_for(beta, LENGTH));
    settle
        .settle_strand(&problem(&rest, load, &[]), None)
        .unwrap()
}

#[test]
fn upright_column_stays_straight_below_greenhill_and_buckles_above() {
    for settle in both_models(NewtonSettings::default()) {
        let settle = settle.as_ref();
        let name = settle.name();
        // Greenhill: qL³/EI = 7.837 (the discrete half-clamp rods at N = 100 buckle at 7.837 too).
        for beta in [5.0, 7.7] {
            let out = converged_column(settle, beta);
            let r = &out.report;
            assert_eq!(r.saddle_escapes, 0, "{name} beta {beta}: {r:?}");
            let lateral = out
                .state
                .positions
                .iter()
                .map(|p| p[0].hypot(p[2]))
                .fold(0.0, f64::max);
            assert!(
                lateral < 1e-9 * LENGTH,
                "{name} beta {beta}: lateral {lateral}"
            );
        }
        let table = Table::read("vertical_selfweight_postbuckling.csv");
        for row in 0..table.rows.len() {
            if !table.rows[row][table.col("branch")].starts_with("buckled") {
                continue;
            }
            let beta = table.num(row, "alpha");
            let out = converged_column(settle, beta);
            let r = &out.report;
            assert!(
                r.saddle_escapes >= 1,
                "{name} beta {beta}: started straight, so it must escape: {r:?}"
            );
            let tip = out.state.positions[100];
            let (x, y) = (tip[0].hypot(tip[2]) / LENGTH, tip[1] / LENGTH);
            let (ex, ey) = (table.num(row, "X_tip"), table.num(row, "Y_tip"));
            // Near the bifurcation the N = 100 discretisation error is amplified (observed ≤ 6e-4).
            assert!(
                (x - ex).abs() < 2e-3 && (y - ey).abs() < 2e-3,
                "{name} beta {beta}: tip ({x}, {y}) vs ({ex}, {ey})"
            );
        }
    }
}

#[test]
fn the_pivot_direction_escapes_a_saddle_too() {
    // Without the dense eigenvector (used up to `dense_eigen_limit` DOFs), the escape direction
    // comes from the negative LDLᵀ pivot.
    let settings = NewtonSettings {
        dense_eigen_limit: 0,
        ..NewtonSettings::default()
    };
    for settle in both_models(settings) {
        let rest = straight(101, LENGTH, [0.0; 3], [0.0, 1.0, 0.0]);
        let load = Load::gravity_down([0.0, 1.0, 0.0], gravity_for(10.0, LENGTH));
        let out = settle
            .settle_strand(&problem(&rest, load, &[]), None)
            .unwrap();
        let r = &out.report;
        assert_eq!(
            r.status,
            SettleStatus::Converged,
            "{}: {r:?}",
            settle.name()
        );
        assert!(r.saddle_escapes >= 1, "{}: {r:?}", settle.name());
        let tip = out.state.positions[100];
        // Table: qL³/EI = 10 buckles to the tip (0.793, 0.456) L.
        assert!(
            (tip[0].hypot(tip[2]) / LENGTH - 0.793).abs() < 2e-3,
            "{}: {tip:?}",
            settle.name()
        );
    }
}

#[test]
fn a_saddle_is_not_returned_as_converged() {
    let settings = NewtonSettings {
        max_saddle_escapes: 0,
        ..NewtonSettings::default()
    };
    let settle = NewtonSettle::new(Der::new(Material::default()), settings);
    let out = settle_column(&settle, 9.0);
    assert_eq!(
        out.report.status,
        SettleStatus::Unstable,
        "{:?}",
        out.report
    );
}

/// A horizontal cantilever of `n` vertices and its load of parameter `beta = qL³/EI` (-y).
fn loaded_cantilever(n: usize, beta: f64) -> (Vec<[f64; 3]>, Load) {
    let load = Load::gravity_down([0.0, 1.0, 0.0], gravity_for(beta, LENGTH));
    (cantilever(n), load)
}

fn cantilever(n: usize) -> Vec<[f64; 3]> {
    straight(n, LENGTH, [0.0; 3], [1.0, 0.0, 0.0])
}

#[test]
fn warm_starts_reduce_iterations() {
    for settle in both_models(NewtonSettings::default()) {
        let settle = settle.as_ref();
        let name = settle.name();
        let (rest, load) = loaded_cantilever(51, 5.0);
        let cold = settle
            .settle_strand(&problem(&rest, load, &[]), None)
            .unwrap();
        assert!(cold.report.status.is_converged());
        // The same load from its own equilibrium: nothing to do.
        let again = settle
            .settle_strand(&problem(&rest, load, &[]), Some(&cold.state))
            .unwrap();
        assert!(again.report.status.is_converged());
        assert!(
            again.report.solver_iterations <= 1,
            "{name}: {:?}",
            again.report
        );
        // A 5 % load step from the previous equilibrium is cheaper than from the rest shape.
        let lighter = settle
            .settle_strand(&problem(&rest, load.scaled(0.95), &[]), None)
            .unwrap();
        let warm = settle
            .settle_strand(&problem(&rest, load, &[]), Some(&lighter.state))
            .unwrap();
        assert!(warm.report.status.is_converged());
        assert!(
            warm.report.solver_iterations < cold.report.solver_iterations,
            "{name}: warm {} vs cold {}",
            warm.report.solver_iterations,
            cold.report.solver_iterations
        );
        let d = max_distance(&warm.state.positions, &cold.state.positions);
        assert!(d < 1e-7 * LENGTH, "{name}: warm and cold differ by {d}");
    }
}

#[test]
fn symbolic_analysis_is_shared_by_strands_of_one_pattern_and_by_settles() {
    let settle = der();
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let a = cantilever(25);
    let b = straight(25, 0.05, [0.0; 3], [0.0, 0.0, 1.0]);
    let c = cantilever(30);
    for rest in [&a, &b, &c] {
        let out = settle
            .settle_strand(&problem(rest, load, &[]), None)
            .unwrap();
        assert!(out.report.status.is_converged());
        assert!(out.report.factorizations >= 2);
    }
    assert_eq!(settle.symbolic_analyses(), 2);
    for rest in [&a, &b, &c] {
        settle
            .settle_strand(&problem(rest, load, &[]), None)
            .unwrap();
    }
    assert_eq!(settle.symbolic_analyses(), 2);
    let pin = [Pin {
        vertex: 24,
        position: a[24],
    }];
    settle
        .settle_strand(&problem(&a, load, &pin), None)
        .unwrap();
    assert_eq!(settle.symbolic_analyses(), 3);
}

#[test]
fn pins_hold_their_vertices() {
    for settle in both_models(NewtonSettings::default()) {
        let (rest, load) = loaded_cantilever(41, 5.0);
        // Held at rest at the middle and the tip: both spans sag between their supports.
        let pins = [
            Pin {
                vertex: 20,
                position: rest[20],
            },
            Pin {
                vertex: 40,
                position: rest[40],
            },
        ];
        let out = settle_converged(settle.as_ref(), &problem(&rest, load, &pins));
        assert_eq!(out.state.positions[20], rest[20]);
        assert_eq!(out.state.positions[40], rest[40]);
        assert!(out.state.positions[10][1] < -1e-6 * LENGTH);
        assert!(out.state.positions[30][1] < -1e-6 * LENGTH);
        // A tip pulled down and in.
        let target = [0.098, -0.01, 0.0];
        let pins = [Pin {
            vertex: 40,
            position: target,
        }];
        let out = settle_converged(settle.as_ref(), &problem(&rest, load, &pins));
        assert_eq!(out.state.positions[40], target);
    }
}

#[test]
fn results_do_not_depend_on_units_or_placement() {
    let settle = der();
    let (rest_m, load) = loaded_cantilever(31, 2.0);
    let a = settle_converged(&settle, &problem(&rest_m, load, &[]));
    let offset = [12.0, 160.0, -4.0];
    let rest_cm: Vec<[f64; 3]> = rest_m
        .iter()
        .map(|p| {
            [
                p[0] * 100.0 + offset[0],
                p[1] * 100.0 + offset[1],
                p[2] * 100.0 + offset[2],
            ]
        })
        .collect();
    let b = settle
        .settle_strand(
            &StrandProblem {
                units_per_meter: 100.0,
                ..problem(&rest_cm, load, &[])
            },
            None,
        )
        .unwrap();
    let back: Vec<[f64; 3]> = b
        .state
        .positions
        .iter()
        .map(|p| {
            [
                (p[0] - offset[0]) / 100.0,
                (p[1] - offset[1]) / 100.0,
                (p[2] - offset[2]) / 100.0,
            ]
        })
        .collect();
    let d = max_distance(&back, &a.state.positions);
    assert!(d < 1e-9 * LENGTH, "metres vs centimetres differ by {d}");
    assert!(a.state.positions[30][1] < -0.01 * LENGTH);
}

#[test]
fn thicker_strands_sag_less_and_masses_follow_the_radius() {
    let settle = mass_spring();
    let (rest, load) = loaded_cantilever(21, 2.0);
    let thin = settle_converged(&settle, &problem(&rest, load, &[]));
    let radii = vec![2.0 * Material::default().radius; 21];
    let p = StrandProblem {
        radii: Some(&radii),
        ..problem(&rest, load, &[])
    };
    let thick = settle.settle_strand(&p, None).unwrap();
    // qL³/EI scales as 1/r²: four times less load parameter, about four times less sag.
    let ratio = thin.state.positions[20][1] / thick.state.positions[20][1];
    assert!(ratio > 3.0 && ratio < 4.5, "sag ratio {ratio}");
    let m = Material::default();
    let masses = settle.vertex_masses(&p).unwrap();
    let total: f64 = masses.iter().sum();
    let expected = m.density * std::f64::consts::PI * (2.0 * m.radius).powi(2) * LENGTH;
    assert!((total - expected).abs() < 1e-12 * expected);
}

#[test]
fn a_groom_settles_in_parallel_like_strand_by_strand() {
    let dirs = [
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.6, 0.0, -0.8],
        [0.0, 1.0, 0.0],
        [0.3, -0.9, 0.3],
    ];
    let mut points = Vec::new();
    let mut counts = Vec::new();
    for (k, d) in dirs.iter().enumerate() {
        let n = norm3(*d);
        let dir = [d[0] / n, d[1] / n, d[2] / n];
        let s = straight(20 + k, 0.08, [0.01 * k as f64, 0.0, 0.0], dir);
        counts.push(s.len());
        points.extend(s);
    }
    let groom = Groom::from_curves(counts, points);
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    for kind in [ModelKind::Der, ModelKind::MassSpring] {
        let settle = settle_backend(kind, Material::default(), NewtonSettings::default());
        let all = settle
            .settle(&groom, &load, &Pins::none(dirs.len()), None)
            .unwrap();
        assert_eq!(all.totals().converged, dirs.len(), "{:?}", all.totals());
        for (s, range) in groom.strand_ranges().into_iter().enumerate() {
            let rest = &groom.points[range];
            let p = StrandProblem {
                strand: s,
                ..problem(rest, load, &[])
            };
            let one = settle.settle_strand(&p, None).unwrap();
            assert_eq!(one.state, all.strands[s].state, "strand {s} differs");
        }
        let warm = settle
            .settle(&groom, &load, &Pins::none(dirs.len()), Some(&all))
            .unwrap();
        assert!(
            warm.totals().solver_iterations <= dirs.len() as u64,
            "{:?}",
            warm.totals()
        );
    }
}

fn norm3(d: [f64; 3]) -> f64 {
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

fn expect_invalid(
    result: Result<preload_settle::StrandSettled, SettleError>,
    vertex: Option<usize>,
    what: &str,
) {
    match result {
        Err(SettleError::InvalidInput {
            strand,
            vertex: v,
            message,
        }) => {
            assert_eq!(strand, 7, "{what}: {message}");
            assert_eq!(v, vertex, "{what}: {message}");
        }
        other => panic!("{what}: expected InvalidInput, got {other:?}"),
    }
}

#[test]
fn bad_input_is_an_error_naming_strand_and_vertex() {
    let settle = der();
    let rest = cantilever(10);
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let base = StrandProblem {
        strand: 7,
        ..problem(&rest, load, &[])
    };
    let go = |p: &StrandProblem<'_>, w: Option<&StrandState>| settle.settle_strand(p, w);

    let pin = |vertex: usize, position: [f64; 3]| Pin { vertex, position };
    let (out_of_range, on_root) = ([pin(10, [0.0; 3])], [pin(0, [0.0; 3])]);
    let twice = [pin(3, rest[3]), pin(3, rest[3])];
    let nan_pin = [pin(4, [f64::NAN, 0.0, 0.0])];
    let mut infinite = rest.clone();
    infinite[3][1] = f64::INFINITY;
    let with_pins = |pins| StrandProblem { pins, ..base };
    let with_rest = |rest| StrandProblem { rest, ..base };
    let radii = [1e-5; 9];
    let mut radii_count = base;
    radii_count.radii = Some(&radii);
    let mut units = base;
    units.units_per_meter = 0.0;
    let mut nan_load = base;
    nan_load.load.gravity[1] = f64::NAN;
    let mut zero_tangent = base;
    zero_tangent.clamp.tangent = [0.0; 3];
    let cases = [
        (with_pins(&out_of_range), Some(10), "pin out of range"),
        (with_pins(&on_root), Some(0), "pin on the root"),
        (with_pins(&twice), Some(3), "duplicate pin"),
        (with_pins(&nan_pin), Some(4), "NaN pin"),
        (with_rest(&infinite), Some(3), "non-finite rest"),
        (radii_count, None, "radii count"),
        (units, None, "units"),
        (nan_load, None, "load"),
        (with_rest(&rest[..1]), None, "one vertex"),
        (zero_tangent, Some(0), "zero tangent"),
    ];
    for (p, vertex, what) in &cases {
        expect_invalid(go(p, None), *vertex, what);
    }
    let mut bad = rest.clone();
    bad[6] = bad[5];
    let r = go(&StrandProblem { rest: &bad, ..base }, None);
    assert!(
        matches!(
            r,
            Err(SettleError::InvalidInput {
                strand: 7,
                vertex: Some(5 | 6),
                ..
            })
        ),
        "zero-length segment: {r:?}"
    );

    let warm = StrandState {
        positions: rest[..9].to_vec(),
        internal: Vec::new(),
    };
    expect_invalid(go(&base, Some(&warm)), None, "warm positions");
    let warm = StrandState {
        positions: rest.clone(),
        internal: vec![0.0; 3],
    };
    expect_invalid(go(&base, Some(&warm)), None, "warm internal DOFs");

    let bad_settings = NewtonSettings {
        armijo: 1.5,
        ..NewtonSettings::default()
    };
    assert!(bad_settings.validate().is_err());
    let settle = NewtonSettle::new(Der::new(Material::default()), bad_settings);
    assert!(matches!(
        settle.settle_strand(&base, None),
        Err(SettleError::Unsupported(_))
    ));
    assert!(NewtonSettings::default().validate().is_ok());
}

#[test]
fn backend_names_and_state_layout() {
    let [der, ms] = both_models(NewtonSettings::default());
    assert_eq!(der.name(), "newton/der");
    assert_eq!(ms.name(), "newton/mass-spring");
    let rest = cantilever(12);
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let d = der.settle_strand(&problem(&rest, load, &[]), None).unwrap();
    let m = ms.settle_strand(&problem(&rest, load, &[]), None).unwrap();
    // DER keeps one twist per edge; the mass-spring model has no internal DOFs.
    assert_eq!(d.state.internal.len(), 11);
    assert!(m.state.internal.is_empty());
    assert_eq!(d.state.positions.len(), 12);
}
