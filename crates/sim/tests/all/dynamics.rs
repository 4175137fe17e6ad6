//! Backward-Euler time stepping: the first cantilever mode, energy decay without damping, and
//! a preloaded cantilever held still.

use preload_settle::{Clamp, Load, Settle, StrandProblem, StrandState};
use preload_sim::dynamics::{
    Dynamics, Motion, RigidTransform, StepSettings, StepStart, StrandDynamics,
};
use preload_sim::{Der, MassSpring, Material, NewtonSettings, NewtonSettle, RodModel};

const LENGTH: f64 = 0.1;

/// A horizontal cantilever along x of `n` vertices, clamped at the origin along x.
fn cantilever(n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| [LENGTH * i as f64 / (n - 1) as f64, 0.0, 0.0])
        .collect()
}

fn problem<'a>(rest: &'a [[f64; 3]], clamp_on: &[[f64; 3]], gravity: f64) -> StrandProblem<'a> {
    StrandProblem {
        strand: 0,
        rest,
        radii: None,
        units_per_meter: 1.0,
        load: Load {
            gravity: [0.0, -gravity, 0.0],
            factor: 1.0,
        },
        clamp: Clamp::of_polyline(clamp_on).unwrap(),
        pins: &[],
    }
}

/// The scalp held still.
fn still() -> Motion {
    Motion::preset("still", [0.0; 3], [0.0, 1.0, 0.0]).unwrap()
}

/// The state at `positions` with the internal DOFs at rest.
/// The stepper of `problem`'s strand on `backend`, from `start` with the scalp at `pose`.
fn stepper<'s>(
    backend: &'s dyn Dynamics,
    problem: &StrandProblem<'_>,
    start: &StrandState,
    pose: &RigidTransform,
    settings: StepSettings,
) -> Box<dyn StrandDynamics + 's> {
    let at = StepStart {
        problem,
        start,
        pose,
        settings,
    };
    backend.strand(&at).expect("a valid strand and start")
}

fn at_rest(positions: &[[f64; 3]]) -> StrandState {
    StrandState {
        positions: positions.to_vec(),
        internal: Vec::new(),
    }
}

/// Times of the local maxima of `y` (parabola through each discrete maximum), s.
fn maxima(y: &[f64], h: f64) -> Vec<f64> {
    (1..y.len() - 1)
        .filter(|&i| y[i] > y[i - 1] && y[i] >= y[i + 1])
        .map(|i| {
            let (a, b, c) = (y[i - 1], y[i], y[i + 1]);
            let denom = a - 2.0 * b + c;
            let shift = if denom != 0.0 {
                0.5 * (a - c) / denom
            } else {
                0.0
            };
            (i as f64 + shift) * h
        })
        .collect()
}

/// The first-mode angular frequency of a cantilever oscillating about its small static
/// deflection, from the period between the tip's maxima after the first one (higher modes are
/// damped out by then), over `periods` periods.
fn measured_frequency(dynamics: &dyn Dynamics, n: usize, steps_per_period: f64) -> (f64, f64) {
    let material = Material::default();
    let section = material.section(material.radius);
    let omega =
        1.875f64.powi(2) * (section.bend / (section.mass_per_length * LENGTH.powi(4))).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let h = period / steps_per_period;
    // qL³/EI = 0.01: a tip deflection of about L/800, the linear regime.
    let g = material.gravity_for_load_parameter(LENGTH, 0.01);
    let rest = cantilever(n);
    let p = problem(&rest, &rest, g);
    let settings = StepSettings {
        fps: 1.0 / h,
        ..Default::default()
    };
    let pose = RigidTransform::identity();
    let mut strand = stepper(dynamics, &p, &at_rest(&rest), &pose, settings);
    let steps = (4.5 * steps_per_period) as usize;
    let mut tip = Vec::with_capacity(steps);
    let still = still();
    for step in 0..steps {
        let report = strand.advance(&still, step as f64 * h, h);
        assert!(report.is_converged() && report.splits == 0, "{report:?}");
        tip.push(strand.positions()[n - 1][1]);
    }
    let peaks = maxima(&tip, h);
    assert!(peaks.len() >= 4, "{peaks:?}");
    let measured_period = (peaks[peaks.len() - 1] - peaks[1]) / (peaks.len() - 2) as f64;
    (2.0 * std::f64::consts::PI / measured_period, omega)
}

#[test]
fn der_cantilever_first_mode_within_two_percent() {
    let newton = NewtonSettle::new(Der::new(Material::default()), NewtonSettings::default());
    let (measured, expected) = measured_frequency(&newton, 41, 400.0);
    let error = (measured / expected - 1.0).abs();
    println!("DER: ω = {measured:.5} rad/s, Euler–Bernoulli {expected:.5}, error {error:.2e}");
    assert!(error < 0.02, "ω = {measured}, expected {expected}");
}

#[test]
fn mass_spring_cantilever_first_mode_within_two_percent() {
    let newton = NewtonSettle::new(
        MassSpring::new(Material::default()),
        NewtonSettings::default(),
    );
    let (measured, expected) = measured_frequency(&newton, 41, 400.0);
    let error = (measured / expected - 1.0).abs();
    println!(
        "mass-spring: ω = {measured:.5} rad/s, Euler–Bernoulli {expected:.5}, error {error:.2e}"
    );
    assert!(error < 0.02, "ω = {measured}, expected {expected}");
}

/// A cantilever released straight under a large load (qL³/EI = 5) swings down; without damping
/// backward Euler never lets the total energy grow, and it does lose some.
fn energy_never_grows<M: RodModel>(model: M) {
    let newton = NewtonSettle::new(model, NewtonSettings::default());
    let g = Material::default().gravity_for_load_parameter(LENGTH, 5.0);
    let rest = cantilever(21);
    let p = problem(&rest, &rest, g);
    let settings = StepSettings::default();
    let h = settings.step();
    let pose = RigidTransform::identity();
    let mut strand = stepper(&newton, &p, &at_rest(&rest), &pose, settings);
    let start = strand.energies().total();
    let mut previous = start;
    let mut scale: f64 = 0.0;
    let still = still();
    for step in 0..96 {
        let report = strand.advance(&still, step as f64 * h, h);
        assert!(
            report.is_converged() && report.splits == 0,
            "step {step}: {report:?}"
        );
        let e = strand.energies();
        scale = scale.max(e.kinetic.abs() + e.elastic.abs() + e.gravity.abs());
        // Rounding of the sums and the settle tolerance only.
        assert!(
            e.total() <= previous + 1e-9 * scale,
            "step {step}: energy grew from {previous} to {}",
            e.total()
        );
        previous = e.total();
    }
    assert!(
        previous < start - 1e-3 * scale,
        "no dissipation: {start} → {previous}"
    );
}

#[test]
fn der_energy_never_grows_without_damping() {
    energy_never_grows(Der::new(Material::default()));
}

#[test]
fn mass_spring_energy_never_grows_without_damping() {
    energy_never_grows(MassSpring::new(Material::default()));
}

/// The largest vertex distance between two shapes, over the strand length.
fn max_distance(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    preload_math::vec3::largest_distance(a, b) / LENGTH
}

/// A preloaded cantilever (the groom is the static equilibrium of its rest shape) held still
/// for 2 s at 24 fps stays on the groom; the groom as its own rest shape sags.
fn preloaded_cantilever_held_still<M: RodModel>(model: M) {
    let newton = NewtonSettle::new(model, NewtonSettings::default());
    let g = Material::default().gravity_for_load_parameter(LENGTH, 3.0);
    let rest = cantilever(21);
    // The groom: the rest shape's equilibrium, clamped along x at the origin.
    let straight = problem(&rest, &rest, g);
    let settled = newton.settle_strand(&straight, None).unwrap();
    assert!(settled.report.status.is_converged());
    let groom = settled.state.positions.clone();
    let sag = max_distance(&groom, &rest);
    assert!(
        sag > 0.1,
        "the load parameter should bend the strand: {sag}"
    );
    let pose = RigidTransform::identity();
    let settings = StepSettings::default();
    let h = settings.step();
    // The clamp the equilibrium was settled with (the root along x; the groom's first segment
    // bends a little away from it, the clamp holds the tangent over half a segment).
    let preloaded = problem(&rest, &rest, g);
    let naive = problem(&groom, &groom, g);
    // The settled state with its internal DOFs (DER twists): the equilibrium itself.
    let mut held = stepper(&newton, &preloaded, &settled.state, &pose, settings);
    let mut own_rest = stepper(&newton, &naive, &at_rest(&groom), &pose, settings);
    let (mut held_max, mut own_max) = (0.0f64, 0.0f64);
    let still = still();
    for step in 0..48 {
        let t0 = step as f64 * h;
        assert!(held.advance(&still, t0, h).is_converged());
        assert!(own_rest.advance(&still, t0, h).is_converged());
        held_max = held_max.max(max_distance(&held.local_positions(), &groom));
        own_max = own_max.max(max_distance(&own_rest.local_positions(), &groom));
    }
    println!("held still: preloaded {held_max:.2e} L, groom as rest {own_max:.2e} L");
    assert!(
        held_max <= 1e-6,
        "the preloaded cantilever moved by {held_max} L"
    );
    assert!(
        own_max > 0.05,
        "the groom as its own rest shape should sag: {own_max} L"
    );
}

#[test]
fn der_preloaded_cantilever_held_still_does_not_move() {
    preloaded_cantilever_held_still(Der::new(Material::default()));
}

#[test]
fn mass_spring_preloaded_cantilever_held_still_does_not_move() {
    preloaded_cantilever_held_still(MassSpring::new(Material::default()));
}

/// A turning scalp carries the clamp: the root follows the pose exactly.
#[test]
fn clamp_moves_with_the_scalp() {
    let newton = NewtonSettle::new(Der::new(Material::default()), NewtonSettings::default());
    let g = Material::default().gravity_for_load_parameter(LENGTH, 1.0);
    let rest = cantilever(11);
    let p = problem(&rest, &rest, g);
    let motion = Motion::preset("turn", [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]).unwrap();
    let settings = StepSettings::default();
    let h = settings.step();
    let mut strand = stepper(&newton, &p, &at_rest(&rest), &motion.at(0.0), settings);
    for frame in 1..=24 {
        let pose = motion.at(frame as f64 * h);
        assert!(
            strand
                .advance(&motion, (frame - 1) as f64 * h, h)
                .is_converged()
        );
        let root = pose.apply(&rest[0]);
        let second_expected = pose.rotate(&[1.0, 0.0, 0.0]);
        let p = strand.positions();
        assert!(max_distance(&p[..1], &[root]) < 1e-12);
        // The root tangent turns with the scalp (the clamp holds it elastically, over half a
        // segment: the first edge bends by about 1e-2 rad under this load, as it does at rest).
        let t = [p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]];
        let n = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        let dot: f64 = (0..3).map(|c| t[c] / n * second_expected[c]).sum();
        assert!(dot > 1.0 - 1e-3, "frame {frame}: root tangent {t:?}");
    }
    // After the turn (60° about y), the strand points along the rotated x axis.
    let tip = strand.positions()[10];
    let e = strand.energies();
    assert!(tip[2] < -0.05, "{tip:?} {e:?}");
}

/// The tip's vertical position of the linear cantilever of [`measured_frequency`] at every
/// step over `periods` first-mode periods with `settings` (its `fps` replaced by 400 steps a
/// period), the step and the Euler–Bernoulli ω.
fn tip_series(settings: StepSettings, periods: f64) -> (Vec<f64>, f64, f64) {
    let newton = NewtonSettle::new(Der::new(Material::default()), NewtonSettings::default());
    let material = Material::default();
    let section = material.section(material.radius);
    let omega =
        1.875f64.powi(2) * (section.bend / (section.mass_per_length * LENGTH.powi(4))).sqrt();
    let h = 2.0 * std::f64::consts::PI / omega / 400.0;
    let g = material.gravity_for_load_parameter(LENGTH, 0.01);
    let rest = cantilever(41);
    let p = problem(&rest, &rest, g);
    let settings = StepSettings {
        fps: 1.0 / h,
        ..settings
    };
    let pose = RigidTransform::identity();
    let mut strand = stepper(&newton, &p, &at_rest(&rest), &pose, settings);
    let still = still();
    let steps = (periods * 400.0) as usize;
    let tip = (0..steps)
        .map(|step| {
            assert!(strand.advance(&still, step as f64 * h, h).is_converged());
            strand.positions()[40][1]
        })
        .collect();
    (tip, h, omega)
}

/// The mean logarithmic decrement per period of the tip's oscillation (from the second cycle
/// on: the amplitude of each cycle is half its peak-to-trough height).
fn decrement(tip: &[f64]) -> f64 {
    let cycles: Vec<f64> = tip
        .chunks(400)
        .skip(1)
        .map(|c| {
            let (lo, hi) = c
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            0.5 * (hi - lo)
        })
        .collect();
    (cycles[0] / cycles[cycles.len() - 1]).ln() / (cycles.len() - 1) as f64
}

/// Rayleigh damping has the documented units: mass damping `α` (1/s) adds `α T / 2` to the
/// logarithmic decrement of a mode of period `T`, stiffness damping `β` (s) adds `β ω π`
/// (damping ratio `β ω / 2`); both measured on the first cantilever mode against the undamped
/// run (whose decrement is backward Euler's own), within 10 %.
#[test]
fn rayleigh_damping_has_the_documented_units() {
    let (plain, _, omega) = tip_series(StepSettings::default(), 5.0);
    let period = 2.0 * std::f64::consts::PI / omega;
    let base = decrement(&plain);
    let (mass, _, _) = tip_series(
        StepSettings {
            mass_damping: 1.0,
            ..Default::default()
        },
        5.0,
    );
    let (stiff, _, _) = tip_series(
        StepSettings {
            stiffness_damping: 1e-3,
            ..Default::default()
        },
        5.0,
    );
    let mass_extra = decrement(&mass) - base;
    let stiff_extra = decrement(&stiff) - base;
    let (mass_expected, stiff_expected) = (0.5 * period, 1e-3 * omega * std::f64::consts::PI);
    println!(
        "decrement: backward Euler {base:.4}, +mass {mass_extra:.4} (expected {mass_expected:.4}), \
         +stiffness {stiff_extra:.4} (expected {stiff_expected:.4})"
    );
    assert!(
        (mass_extra / mass_expected - 1.0).abs() < 0.1,
        "{mass_extra} vs {mass_expected}"
    );
    assert!(
        (stiff_extra / stiff_expected - 1.0).abs() < 0.1,
        "{stiff_extra} vs {stiff_expected}"
    );
    let bad = StepSettings {
        mass_damping: -1.0,
        ..Default::default()
    };
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("dynamics.mass_damping")
    );
}

/// A step whose solve fails (here: an iteration cap of 3 against a strand released straight
/// under a large load) is retried as half steps, which converge; without splits the failure
/// is reported.
#[test]
fn a_failed_step_is_split_into_half_steps() {
    let newton = NewtonSettle::new(
        Der::new(Material::default()),
        NewtonSettings {
            max_iterations: 3,
            ..Default::default()
        },
    );
    let g = Material::default().gravity_for_load_parameter(LENGTH, 20.0);
    let rest = cantilever(21);
    let p = problem(&rest, &rest, g);
    let pose = RigidTransform::identity();
    let still = still();
    let first = |max_splits: u32| {
        let settings = StepSettings {
            max_splits,
            ..Default::default()
        };
        let mut strand = stepper(&newton, &p, &at_rest(&rest), &pose, settings);
        strand.advance(&still, 0.0, settings.step())
    };
    let unsplit = first(0);
    assert!(
        !unsplit.is_converged() && unsplit.splits == 0,
        "{unsplit:?}"
    );
    let split = first(6);
    println!("split: {split:?}");
    assert!(split.is_converged() && split.splits > 0, "{split:?}");
}
