//! A taut span: a strand clamped at the root and pinned at the tip exactly its rest length
//! away (a map falling towards the tip holds such a suffix at the goal), which can sag only by
//! stretching. Its tension is tens of times its weight while its energy is tiny, which once
//! hid every Newton step in the energy's rounding: from the straight rest shape, 200
//! iterations, 5,135 step reductions and a residual of 4.8e-7 of the weight (both models,
//! 0.1 m, 21 points, qL³/EI = 3); now 6 iterations and 3 reductions.

use crate::common::{problem, straight};
use preload_settle::{Load, Pin, StrandProblem, StrandState};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};

/// Gravity (m/s², along −y) giving a strand of `length` metres the load parameter qL³/EI = `beta`.
fn gravity_for(beta: f64, length: f64) -> f64 {
    let m = Material::default();
    let s = m.section(m.radius);
    beta * s.bend / (s.mass_per_length * length.powi(3))
}

#[test]
fn a_span_pinned_at_its_rest_length_converges_in_a_few_iterations() {
    // Measured (both models alike): 5 to 7 iterations, 1 to 4 step reductions, residuals
    // 1.6e-9 to 9.8e-8 of the weight (the longer strands end at the rounding floor of their
    // axial forces).
    for kind in [ModelKind::Der, ModelKind::MassSpring] {
        let settle = settle_backend(kind, Material::default(), NewtonSettings::default());
        for length in [0.05, 0.1, 0.25] {
            for units in [1.0, 100.0, 1000.0] {
                // The tip alone, and suffixes of 3 and 6 vertices.
                for first in [20, 18, 15] {
                    let origin = [0.12 * units, 1.6 * units, -0.04 * units];
                    let goal = straight(21, length * units, origin, [1.0, 0.0, 0.0]);
                    let load = Load {
                        gravity: [0.0, -gravity_for(3.0, length), 0.0],
                        factor: 1.0,
                    };
                    let pins: Vec<Pin> = (first..21)
                        .map(|j| Pin {
                            vertex: j,
                            position: goal[j],
                        })
                        .collect();
                    let p = StrandProblem {
                        units_per_meter: units,
                        ..problem(&goal, load, &pins)
                    };
                    let warm = StrandState {
                        positions: goal.clone(),
                        internal: vec![],
                    };
                    let out = settle.settle_strand(&p, Some(&warm)).unwrap();
                    let r = &out.report;
                    let what = format!("{kind:?}, {length} m, {units} units/m, pins {first}..=20");
                    assert!(r.status.is_converged(), "{what}: {r:?}");
                    assert!(r.solver_iterations <= 10, "{what}: {r:?}");
                    assert!(r.line_search_steps <= 8, "{what}: {r:?}");
                    assert!(r.residual < 2e-7, "{what}: {r:?}");
                    for pin in &pins {
                        assert_eq!(out.state.positions[pin.vertex], pin.position, "{what}");
                    }
                    // It sags, a little: a taut string's sag, far below the free cantilever's.
                    let sag = (origin[1] - out.state.positions[first / 2][1]) / units;
                    assert!(sag > 0.0 && sag < 0.01 * length, "{what}: sag {sag} m");
                }
            }
        }
    }
}

/// A settle recorded during a preload with a falling map (0.1 m, 21 points, qL³/EI = 3, DER):
/// rest shape, warm start, pins, load factor and gravity; the clamp is the straight goal's.
/// File layout: `vertices internal pins`, the rest points, the warm points, the warm internal
/// DOFs on one line, one `vertex x y z` line per pin, the factor, the gravity.
fn recorded(text: &str) -> (Vec<[f64; 3]>, StrandState, Vec<Pin>, Load) {
    let mut lines = text.lines();
    let numbers =
        |l: &str| -> Vec<f64> { l.split_whitespace().map(|x| x.parse().unwrap()).collect() };
    let point = |l: &str| -> [f64; 3] {
        let v = numbers(l);
        [v[0], v[1], v[2]]
    };
    let head = numbers(lines.next().unwrap());
    let (n, n_pins) = (head[0] as usize, head[2] as usize);
    let rest: Vec<[f64; 3]> = (0..n).map(|_| point(lines.next().unwrap())).collect();
    let positions: Vec<[f64; 3]> = (0..n).map(|_| point(lines.next().unwrap())).collect();
    let internal = numbers(lines.next().unwrap());
    let pins = (0..n_pins)
        .map(|_| {
            let v = numbers(lines.next().unwrap());
            Pin {
                vertex: v[0] as usize,
                position: [v[1], v[2], v[3]],
            }
        })
        .collect();
    let factor = numbers(lines.next().unwrap())[0];
    let gravity = point(lines.next().unwrap());
    (
        rest,
        StrandState {
            positions,
            internal,
        },
        pins,
        Load { gravity, factor },
    )
}

fn settle_recorded(text: &str) -> preload_settle::StrandReport {
    let (rest, warm, pins, load) = recorded(text);
    let goal = straight(rest.len(), 0.1, [0.0; 3], [1.0, 0.0, 0.0]);
    let settle = settle_backend(
        ModelKind::Der,
        Material::default(),
        NewtonSettings::default(),
    );
    let p = StrandProblem {
        clamp: preload_settle::Clamp::of_polyline(&goal).unwrap(),
        ..problem(&rest, load, &pins)
    };
    settle.settle_strand(&p, Some(&warm)).unwrap().report
}

#[test]
fn a_warm_span_held_at_both_ends_is_rechained_with_the_rest_lengths() {
    // The preload changed the rest lengths by ~0.1 % since the warm start (the tip pinned at
    // the goal, the rest shape 2.5e-4 longer than the span): the warm start carried a
    // residual of 1.2e5 times the weight and took 82 iterations (74 on an indefinite Hessian,
    // 344 step reductions); re-chained and placed on the pin, 35 (95 reductions).
    let r = settle_recorded(include_str!("taut/rechained_warm_start.txt"));
    assert!(r.status.is_converged(), "{r:?}");
    assert!(r.solver_iterations <= 45, "{r:?}");
}

#[test]
fn transverse_forces_above_their_floor_are_not_hidden_by_axial_rounding() {
    // The axial forces of this span sit at their rounding floor (2.9e-8 of the weight, floor
    // 2.8e-6) while four transverse ones are at 1e-9 to 3.4e-9 (floors 4e-10): judged by the
    // plain largest force, every Newton step was cut to nothing (200 iterations, 4,230
    // reductions); judged force by force against tolerance or floor, 3 iterations.
    let r = settle_recorded(include_str!("taut/transverse_floor.txt"));
    assert!(r.status.is_converged(), "{r:?}");
    assert!(r.solver_iterations <= 5, "{r:?}");
    assert!(r.line_search_steps <= 2, "{r:?}");
}
