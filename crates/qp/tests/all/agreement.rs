//! Without colliders (or with colliders out of reach) the QP backend reaches the Newton
//! backend's equilibrium within 1e-8 of the strand length.

use crate::common::{LENGTH, max_difference, problem, sintel, straight};
use preload_qp::{Collider, QpSettings, QpSettle, Scene};
use preload_settle::{Pin, Pins, Settle, StrandSettled};
use preload_sim::{Der, MassSpring, Material, NewtonSettings, NewtonSettle, RodModel};

fn both<M: RodModel + Clone>(
    model: M,
    settings: QpSettings,
    scene: Scene,
    rest: &[[f64; 3]],
    beta: f64,
    pins: &[Pin],
) -> (StrandSettled, StrandSettled) {
    let p = problem(rest, beta, pins);
    let newton = NewtonSettle::new(model.clone(), NewtonSettings::default());
    let qp = QpSettle::new(model, settings, scene);
    let a = newton.settle_strand(&p, None).unwrap();
    let b = qp.settle_strand(&p, None).unwrap();
    assert!(a.report.status.is_converged(), "newton: {:?}", a.report);
    assert!(b.report.status.is_converged(), "qp: {:?}", b.report);
    (a, b)
}

fn cantilever_agrees_with_newton<M: RodModel + Clone>(model: M) {
    let rest = straight(51);
    for beta in [1.0, 10.0, 50.0] {
        let (a, b) = both(
            model.clone(),
            QpSettings::default(),
            Scene::empty(),
            &rest,
            beta,
            &[],
        );
        let d = max_difference(&a, &b) / LENGTH;
        assert!(d <= 1e-8, "{} beta {beta}: {d:.3e} L", model.name());
        assert_eq!(b.report.contacts, 0);
        // Visibly deflected (so agreement is not trivial).
        assert!(b.state.positions[50][1] < -0.01 * LENGTH * beta.min(10.0));
    }
}

#[test]
fn der_cantilever_agrees_with_newton() {
    cantilever_agrees_with_newton(Der::new(Material::default()));
}

#[test]
fn mass_spring_cantilever_agrees_with_newton() {
    cantilever_agrees_with_newton(MassSpring::new(Material::default()));
}

#[test]
fn colliders_within_the_margin_but_never_touched_change_nothing() {
    // A floor far below the strand, with a margin that puts every vertex in its reach: every
    // step goes through clarabel with inactive rows.
    let rest = straight(31);
    let floor = Collider::plane([0.0, -0.5, 0.0], [0.0, 1.0, 0.0]).unwrap();
    let settings = QpSettings {
        contact_margin: 10.0,
        warm_active_set: false,
        ..QpSettings::default()
    };
    let (a, b) = both(
        Der::new(Material::default()),
        settings,
        Scene::new(vec![floor]),
        &rest,
        10.0,
        &[],
    );
    let d = max_difference(&a, &b) / LENGTH;
    assert!(d <= 1e-8, "{d:.3e} L");
    assert_eq!(b.report.contacts, 0);
    assert!(
        b.report.factorizations > 2 * b.report.solver_iterations,
        "clarabel was not used: {:?}",
        b.report
    );
}

#[test]
fn pinned_cantilever_agrees_with_newton_and_holds_its_pins() {
    let rest = straight(31);
    // Pins near the unpinned equilibrium, lifted by 2 mm: a strand held up by two pins.
    let free = NewtonSettle::new(Der::new(Material::default()), NewtonSettings::default())
        .settle_strand(&problem(&rest, 10.0, &[]), None)
        .unwrap();
    let lifted = |v: usize| {
        let p = free.state.positions[v];
        Pin {
            vertex: v,
            position: [p[0], p[1] + 0.002, p[2] + 0.001],
        }
    };
    let pins = [lifted(15), lifted(30)];
    pinned_agrees_with_newton(Der::new(Material::default()), &rest, &pins);
    pinned_agrees_with_newton(MassSpring::new(Material::default()), &rest, &pins);
}

fn pinned_agrees_with_newton<M: RodModel + Clone>(model: M, rest: &[[f64; 3]], pins: &[Pin]) {
    let name = model.name();
    let (a, b) = both(
        model,
        QpSettings::default(),
        Scene::empty(),
        rest,
        10.0,
        pins,
    );
    let d = max_difference(&a, &b) / LENGTH;
    assert!(d <= 1e-8, "{name}: {d:.3e} L");
    for pin in pins {
        assert_eq!(b.state.positions[pin.vertex], pin.position, "{name}");
    }
}

#[test]
fn sintel_agrees_with_newton_without_colliders() {
    let groom = sintel();
    let load = preload_settle::Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let pins = Pins::from_groom_flags(&groom);
    let newton = NewtonSettle::new(Der::new(Material::default()), NewtonSettings::default());
    let qp = QpSettle::new(
        Der::new(Material::default()),
        QpSettings::default(),
        Scene::empty(),
    );
    let a = newton.settle(&groom, &load, &pins, None).unwrap();
    let b = qp.settle(&groom, &load, &pins, None).unwrap();
    assert_eq!(a.totals().converged, groom.strand_count());
    assert_eq!(b.totals().converged, groom.strand_count());
    let mut worst: f64 = 0.0;
    for (s, (x, y)) in a.strands.iter().zip(&b.strands).enumerate() {
        worst = worst.max(max_difference(x, y) / groom.strand_length(s));
    }
    assert!(worst <= 1e-8, "{worst:.3e} L");
}

#[test]
fn a_pin_far_from_the_start_is_met_as_the_newton_backend_meets_it() {
    // Both backends start from the shared strand problem's start (free vertices moved with the
    // pins, `preload_sim::strand`). The tip pinned where the unpinned strand settles under a
    // large load (far from the straight rest shape) carries no force: both reach the unpinned
    // equilibrium.
    let rest = straight(31);
    let beta = 50.0;
    let free = NewtonSettle::new(Der::new(Material::default()), NewtonSettings::default())
        .settle_strand(&problem(&rest, beta, &[]), None)
        .unwrap();
    let tip = free.state.positions[30];
    assert!(tip[1] < -0.3 * LENGTH, "not far from the start: {tip:?}");
    let pins = [Pin {
        vertex: 30,
        position: tip,
    }];
    let (a, b) = both(
        Der::new(Material::default()),
        QpSettings::default(),
        Scene::empty(),
        &rest,
        beta,
        &pins,
    );
    assert!(max_difference(&a, &b) / LENGTH <= 1e-8);
    assert!(max_difference(&free, &b) / LENGTH <= 1e-8);
    assert_eq!(b.state.positions[30], tip);
}

#[test]
fn a_strand_without_a_finite_positive_weight_is_rejected_by_both_backends() {
    let rest = straight(6);
    let radii = vec![1e160; rest.len()];
    let mut p = problem(&rest, 1.0, &[]);
    p.radii = Some(&radii);
    let newton = NewtonSettle::new(Der::new(Material::default()), NewtonSettings::default());
    let qp = QpSettle::new(
        Der::new(Material::default()),
        QpSettings::default(),
        Scene::empty(),
    );
    for result in [newton.settle_strand(&p, None), qp.settle_strand(&p, None)] {
        match result {
            Err(preload_settle::SettleError::InvalidInput { message, .. }) => {
                assert!(message.contains("weight"), "{message}")
            }
            other => panic!("{other:?}"),
        }
    }
}
