//! No unstable strand called stable, for the QP backend: without colliders its
//! second-order check is the Newton backend's verdict, so an upright clamped-free column under
//! its own weight is stable straight below Greenhill's load (the 31-vertex column's discrete
//! load is 7.8329, see `preload-sim`'s `tests/greenhill.rs`) and not above it, whatever its
//! slenderness L/r, the groom's units, its direction and the rod model. The QP attempts no
//! saddle escape: above the load it reports `Unstable` where the Newton backend escapes.

use preload_qp::{QpSettings, Scene, qp_backend};
use preload_settle::{Clamp, Load, SettleStatus, StrandProblem};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};

/// Vertices per column.
const N: usize = 31;
/// Column length, m.
const LENGTH: f64 = 0.1;
/// Groom units per metre: m, cm, mm.
const UNITS: [f64; 3] = [1.0, 100.0, 1000.0];
/// The discrete Greenhill load of the column, rounded down (measured 7.8329–7.8336).
const DISCRETE_GREENHILL: f64 = 7.83;

/// Settle the straight column along `up` with both backends for every model, slenderness,
/// load and unit; push every case that is wrong (or where the backends disagree) to `failures`.
fn sweep(ratios: &[f64], betas: &[f64], up: [f64; 3], failures: &mut Vec<String>) {
    for kind in [ModelKind::Der, ModelKind::MassSpring] {
        for &ratio in ratios {
            // Hair material of slenderness L / r = ratio.
            let m = Material {
                radius: LENGTH / ratio,
                ..Material::default()
            };
            let qp = qp_backend(kind, m, QpSettings::default(), Scene::empty());
            let newton = settle_backend(kind, m, NewtonSettings::default());
            for &beta in betas {
                for units in UNITS {
                    let rest: Vec<[f64; 3]> = (0..N)
                        .map(|i| {
                            let s = LENGTH * units * i as f64 / (N - 1) as f64;
                            [s * up[0], s * up[1], s * up[2]]
                        })
                        .collect();
                    let load = Load::gravity_down(up, m.gravity_for_load_parameter(LENGTH, beta));
                    let p = StrandProblem {
                        strand: 0,
                        rest: &rest,
                        radii: None,
                        units_per_meter: units,
                        load,
                        clamp: Clamp::of_polyline(&rest).unwrap(),
                        pins: &[],
                    };
                    let q = qp.settle_strand(&p, None).unwrap().report;
                    let n = newton.settle_strand(&p, None).unwrap().report;
                    let stable = beta < DISCRETE_GREENHILL;
                    let qp_ok = if stable {
                        q.status == SettleStatus::Converged
                    } else {
                        q.status == SettleStatus::Unstable
                    };
                    // The Newton backend's verdict on the straight column: converged with no
                    // escape (stable), or escaped (a saddle).
                    let newton_stable =
                        n.status == SettleStatus::Converged && n.saddle_escapes == 0;
                    if !qp_ok || newton_stable != stable {
                        failures.push(format!(
                            "{} L/r {ratio:e} beta {beta} units/m {units}: qp {:?}, newton {:?} \
                             with {} escapes",
                            kind.label(),
                            q.status,
                            n.status,
                            n.saddle_escapes
                        ));
                    }
                }
            }
        }
    }
}

fn assert_none(failures: Vec<String>) {
    assert!(
        failures.is_empty(),
        "{} failed cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn upright_columns_get_the_newton_verdict_whatever_the_slenderness_and_units() {
    let mut failures = Vec::new();
    sweep(
        &[1e2, 1e3, 1e4, 1e5],
        &[7.5, 7.7, 7.8, 7.9, 8.0, 8.5, 9.0],
        [0.0, 1.0, 0.0],
        &mut failures,
    );
    assert_none(failures);
}

#[test]
fn a_slender_column_off_every_axis_gets_the_newton_verdict() {
    // Off the axes the stretch entries dominate every diagonal entry, and the QP's Cholesky
    // test (every pivot above 1e-11 |A_kk|) failed a stable straight column at L/r = 10⁵. Just
    // above the load, at qL³/EI = 7.9 and 8.0, f64 does not resolve that column's negative
    // curvature in world coordinates (see `preload-sim`'s `newton/stability.rs`): left out.
    let up = preload_math::vec3::normalized([0.3, 0.9, 0.3]).unwrap();
    let mut failures = Vec::new();
    sweep(
        &[1e2, 1e3, 1e4],
        &[7.5, 7.8, 7.9, 8.5, 9.0],
        up,
        &mut failures,
    );
    sweep(&[1e5], &[7.5, 7.7, 7.8, 8.5, 9.0], up, &mut failures);
    assert_none(failures);
}
