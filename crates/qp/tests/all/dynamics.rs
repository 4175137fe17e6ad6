//! Time stepping through the SQP: without colliders it steps like the Newton backend; with a
//! plane under the strand, the strand stays above it in every step.

use preload_qp::{Collider, QpSettings, Scene, qp_dynamics};
use preload_settle::{Clamp, Load, StrandProblem, StrandState};
use preload_sim::dynamics::{
    Dynamics, Motion, RigidTransform, StepSettings, StepStart, newton_dynamics,
};
use preload_sim::{Material, ModelKind, NewtonSettings};

const LENGTH: f64 = 0.1;

/// A horizontal strand of `n` evenly spaced vertices along x from the origin.
fn cantilever(n: usize) -> Vec<[f64; 3]> {
    let spacing = LENGTH / (n - 1) as f64;
    (0..n).map(|i| [spacing * i as f64, 0.0, 0.0]).collect()
}

/// The strand's vertices after 24 steps of a cantilever released straight under qL³/EI = 5.
fn run(dynamics: &dyn Dynamics) -> Vec<Vec<[f64; 3]>> {
    let rest = cantilever(16);
    let g = Material::default().gravity_for_load_parameter(LENGTH, 5.0);
    let problem = StrandProblem {
        strand: 0,
        rest: &rest,
        radii: None,
        units_per_meter: 1.0,
        load: Load {
            gravity: [0.0, -g, 0.0],
            factor: 1.0,
        },
        clamp: Clamp::of_polyline(&rest).unwrap(),
        pins: &[],
    };
    let start = StrandState {
        positions: rest.clone(),
        internal: Vec::new(),
    };
    let settings = StepSettings::default();
    let h = settings.step();
    let still = Motion::preset("still", [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
    let mut strand = dynamics
        .strand(&StepStart {
            problem: &problem,
            start: &start,
            pose: &RigidTransform::identity(),
            settings,
        })
        .unwrap();
    (0..24)
        .map(|step| {
            let r = strand.advance(&still, step as f64 * h, h);
            assert!(r.is_converged(), "step {step}: {r:?}");
            strand.positions().to_vec()
        })
        .collect()
}

#[test]
fn without_colliders_the_qp_steps_like_newton_and_a_plane_holds_the_strand() {
    for kind in [ModelKind::Der, ModelKind::MassSpring] {
        let material = Material::default();
        let newton = run(newton_dynamics(kind, material, NewtonSettings::default()).as_ref());
        let qp = run(qp_dynamics(kind, material, QpSettings::default(), Scene::empty()).as_ref());
        let worst = newton
            .iter()
            .flatten()
            .zip(qp.iter().flatten())
            .map(|(a, b)| (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>().sqrt())
            .fold(0.0, f64::max)
            / LENGTH;
        println!("{kind:?}: newton and qp differ by {worst:.2e} L over 24 steps");
        assert!(worst < 1e-6, "{kind:?}: {worst}");
        // The free strand falls below y = -0.02; a plane there stops it.
        assert!(newton.last().unwrap().iter().any(|p| p[1] < -0.03));
        let floor = Scene::new(vec![
            Collider::plane([0.0, -0.02, 0.0], [0.0, 1.0, 0.0]).unwrap(),
        ]);
        let held = run(qp_dynamics(kind, material, QpSettings::default(), floor).as_ref());
        let lowest = held
            .iter()
            .flatten()
            .map(|p| p[1])
            .fold(f64::INFINITY, f64::min);
        assert!(lowest > -0.02 - 1e-6 * LENGTH, "{kind:?}: {lowest}");
    }
}
