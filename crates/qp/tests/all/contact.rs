//! Contact: strands resting on a sphere, a floor, a capsule and the Sintel bust — feasible,
//! with non-negative contact forces, at a KKT point and a local minimum; statuses and options.

use crate::common::{
    LENGTH, Rng, fixture, max_difference, problem, sintel, straight, total_energy, weight,
};
use preload_qp::{Collider, QpSettings, QpSettle, Scene};
use preload_settle::{Pins, Settle, SettleError, SettleStatus, StrandSettled};
use preload_sim::{Der, MassSpring, Material, NewtonSettings, NewtonSettle, RodModel};

/// A sphere under the drooping cantilever, big enough (λ/R below the strand's sideways
/// stiffness) for the contact to be stable.
/// The QP settle over DER with default settings and the colliders of `scene`.
fn der_qp(scene: Scene) -> QpSettle<Der> {
    QpSettle::new(Der::new(Material::default()), QpSettings::default(), scene)
}

fn sphere() -> Collider {
    Collider::sphere([0.07, -0.21, 0.0], 0.2).unwrap()
}

/// Smallest signed distance of the vertices after the root, over the strand length.
fn deepest(scene: &Scene, settled: &StrandSettled, length: f64) -> f64 {
    settled
        .state
        .positions
        .iter()
        .skip(1)
        .flat_map(|p| {
            scene
                .colliders
                .iter()
                .map(|c| c.signed_distance(*p).distance)
        })
        .fold(f64::INFINITY, f64::min)
        / length
}

/// The KKT conditions recomputed from the model: every free vertex is in force balance, the
/// force `−∇E` on a vertex in contact is pushed back along the outward normal with λ ≥ 0.
/// Returns the total normal force, N.
fn check_kkt<M: RodModel>(
    model: &M,
    scene: &Scene,
    rest: &[[f64; 3]],
    beta: f64,
    out: &StrandSettled,
) -> f64 {
    let p = problem(rest, beta, &[]);
    let w = weight(model, &p);
    let (_, grad) = total_energy(model, &p, out, &out.state.positions);
    let mut total = 0.0;
    for (i, x) in out.state.positions.iter().enumerate().skip(1) {
        let k = model.vertex_dof(i);
        let g = [grad[k], grad[k + 1], grad[k + 2]];
        let touching: Vec<_> = scene
            .colliders
            .iter()
            .map(|c| c.signed_distance(*x))
            .filter(|d| d.distance <= 1e-7 * LENGTH)
            .collect();
        let residual = match touching.as_slice() {
            [] => g,
            [d] => {
                // ∇E = λ n: λ = ∇E·n ≥ 0, nothing tangential.
                let n = d.gradient;
                let lambda = g[0] * n[0] + g[1] * n[1] + g[2] * n[2];
                assert!(
                    lambda >= -1e-8 * w,
                    "vertex {i} pulled onto the collider: λ = {lambda:e}"
                );
                total += lambda;
                [
                    g[0] - lambda * n[0],
                    g[1] - lambda * n[1],
                    g[2] - lambda * n[2],
                ]
            }
            _ => panic!("vertex {i} touches several colliders"),
        };
        let r = residual.iter().fold(0.0f64, |m, v| m.max(v.abs())) / w;
        assert!(r < 1e-7, "vertex {i}: unbalanced force {r:.2e} W");
    }
    total
}

#[test]
fn der_cantilever_rests_on_a_sphere() {
    let rest = straight(51);
    let beta = 10.0;
    let scene = Scene::new(vec![sphere()]);
    let model = Der::new(Material::default());
    let free = NewtonSettle::new(model, NewtonSettings::default())
        .settle_strand(&problem(&rest, beta, &[]), None)
        .unwrap();
    // Without the sphere the strand would sag into it.
    assert!(
        deepest(&scene, &free, LENGTH) < -1e-3,
        "{}",
        deepest(&scene, &free, LENGTH)
    );

    let qp = QpSettle::new(model, QpSettings::default(), scene.clone());
    let out = qp.settle_strand(&problem(&rest, beta, &[]), None).unwrap();
    let r = &out.report;
    assert!(r.status.is_converged(), "{r:?}");
    assert!(
        deepest(&scene, &out, LENGTH) >= -1e-6,
        "{}",
        deepest(&scene, &out, LENGTH)
    );
    let w = weight(&model, &problem(&rest, beta, &[]));
    assert!(r.contacts >= 1, "{r:?}");
    assert!(
        r.max_contact_force > 1e-3 * w && r.min_contact_force >= 0.0,
        "{r:?}"
    );
    assert!(r.residual <= 1e-6, "{r:?}");
    let normal_force = check_kkt(&model, &scene, &rest, beta, &out);
    // The reported forces are those of the model's force balance.
    assert!(
        (normal_force - r.max_contact_force).abs() <= 1e-6 * w || r.contacts > 1,
        "{normal_force:e} vs {r:?}"
    );

    // A local minimum: no nearby feasible configuration has less energy. And the test can
    // tell: the same state lifted by 1e-4 L (feasible, not in equilibrium) fails it.
    let p = problem(&rest, beta, &[]);
    let (accepted, drop) = largest_energy_drop(&model, &p, &out, &out.state.positions, &scene);
    assert!(accepted >= 20, "only {accepted} feasible perturbations");
    assert!(
        drop <= 1e-12 * w * LENGTH,
        "a feasible perturbation lowers the energy by {drop:e} J"
    );
    let lifted: Vec<[f64; 3]> = out
        .state
        .positions
        .iter()
        .enumerate()
        .map(|(i, x)| [x[0], x[1] + 1e-4 * LENGTH * i as f64 / 50.0, x[2]])
        .collect();
    let (_, drop) = largest_energy_drop(&model, &p, &out, &lifted, &scene);
    assert!(
        drop > 1e-9 * w * LENGTH,
        "the lifted state passed: {drop:e}"
    );
}

/// The largest energy decrease over random inextensible perturbations of `positions` (every
/// edge rotated by up to 1e-4 rad about a random axis, the chain rebuilt from the root) that
/// keep every vertex outside the colliders; and how many such perturbations were tried.
fn largest_energy_drop<M: RodModel>(
    model: &M,
    p: &preload_settle::StrandProblem<'_>,
    out: &StrandSettled,
    positions: &[[f64; 3]],
    scene: &Scene,
) -> (usize, f64) {
    let (e0, _) = total_energy(model, p, out, positions);
    let mut rng = Rng(17);
    let mut accepted = 0;
    let mut drop: f64 = f64::NEG_INFINITY;
    for _ in 0..400 {
        let mut moved = vec![positions[0]];
        for w in positions.windows(2) {
            let e = [w[1][0] - w[0][0], w[1][1] - w[0][1], w[1][2] - w[0][2]];
            let axis = [rng.uniform(), rng.uniform(), rng.uniform()];
            let len = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
            let k = axis.map(|v| v / len);
            let angle = 1e-4 * rng.uniform();
            let (sin, cos) = angle.sin_cos();
            // Rodrigues: e cos + (k × e) sin + k (k·e)(1 − cos).
            let kxe = [
                k[1] * e[2] - k[2] * e[1],
                k[2] * e[0] - k[0] * e[2],
                k[0] * e[1] - k[1] * e[0],
            ];
            let ke = k[0] * e[0] + k[1] * e[1] + k[2] * e[2];
            let last = *moved.last().unwrap();
            moved.push(std::array::from_fn(|c| {
                last[c] + e[c] * cos + kxe[c] * sin + k[c] * ke * (1.0 - cos)
            }));
        }
        let feasible = moved.iter().skip(1).all(|x| {
            scene
                .colliders
                .iter()
                .all(|c| c.signed_distance(*x).distance >= 0.0)
        });
        if !feasible {
            continue;
        }
        accepted += 1;
        let (e, _) = total_energy(model, p, out, &moved);
        drop = drop.max(e0 - e);
    }
    (accepted, drop)
}

#[test]
fn mass_spring_cantilever_rests_on_a_sphere() {
    let rest = straight(41);
    let scene = Scene::new(vec![sphere()]);
    let model = MassSpring::new(Material::default());
    let qp = QpSettle::new(model, QpSettings::default(), scene.clone());
    let out = qp.settle_strand(&problem(&rest, 10.0, &[]), None).unwrap();
    assert!(out.report.status.is_converged(), "{:?}", out.report);
    assert!(out.report.contacts >= 1 && out.report.min_contact_force >= 0.0);
    assert!(deepest(&scene, &out, LENGTH) >= -1e-6);
    check_kkt(&model, &scene, &rest, 10.0, &out);
}

#[test]
fn strand_lies_on_a_floor_and_over_a_capsule() {
    let rest = straight(41);
    let beta = 20.0;
    let floor = Collider::plane([0.0, -0.03, 0.0], [0.0, 1.0, 0.0]).unwrap();
    let bar = Collider::capsule([0.05, -0.02, -0.05], [0.05, -0.02, 0.05], 0.005)
        .unwrap()
        .with_offset(0.001)
        .unwrap();
    let scene = Scene::new(vec![floor, bar]);
    let model = Der::new(Material::default());
    let qp = QpSettle::new(model, QpSettings::default(), scene.clone());
    let out = qp.settle_strand(&problem(&rest, beta, &[]), None).unwrap();
    assert!(out.report.status.is_converged(), "{:?}", out.report);
    assert!(out.report.contacts >= 2, "{:?}", out.report);
    assert!(deepest(&scene, &out, LENGTH) >= -1e-6);
    // The tip lies on the floor.
    assert!(
        (out.state.positions[40][1] + 0.03).abs() <= 1e-6 * LENGTH,
        "{:?}",
        out.state.positions[40]
    );
}

#[test]
fn options_change_the_work_not_the_answer() {
    let rest = straight(41);
    let scene = Scene::new(vec![sphere()]);
    let model = Der::new(Material::default());
    let run = |settings: QpSettings| {
        let qp = QpSettle::new(model, settings, scene.clone());
        let out = qp.settle_strand(&problem(&rest, 10.0, &[]), None).unwrap();
        assert!(
            out.report.status.is_converged(),
            "{settings:?}: {:?}",
            out.report
        );
        (out, qp.qp_setups(), qp.qp_updates(), qp.qp_warm_solves())
    };
    let (base, setups, _, warm) = run(QpSettings::default());
    assert!(warm > 0 && setups >= 1, "setups {setups}, warm {warm}");
    let (cold, setups, updates, warm) = run(QpSettings {
        warm_active_set: false,
        ..QpSettings::default()
    });
    assert_eq!(warm, 0);
    assert!(
        updates > 0,
        "clarabel was never updated in place ({setups} setups)"
    );
    assert!(max_difference(&base, &cold) <= 1e-10 * LENGTH);
    let (fresh, setups_fresh, updates, _) = run(QpSettings {
        warm_active_set: false,
        reuse_setup: false,
        ..QpSettings::default()
    });
    assert_eq!(updates, 0);
    assert!(setups_fresh > setups);
    assert!(max_difference(&base, &fresh) <= 1e-10 * LENGTH);
}

#[test]
fn a_settled_state_is_a_converged_warm_start() {
    let rest = straight(41);
    let qp = der_qp(Scene::new(vec![sphere()]));
    let p = problem(&rest, 10.0, &[]);
    let first = qp.settle_strand(&p, None).unwrap();
    let again = qp.settle_strand(&p, Some(&first.state)).unwrap();
    assert!(again.report.status.is_converged(), "{:?}", again.report);
    assert!(again.report.solver_iterations <= 1, "{:?}", again.report);
    assert!(max_difference(&first, &again) <= 1e-9 * LENGTH);
}

#[test]
fn a_warm_start_from_another_rest_shape_reaches_the_cold_result() {
    // A preload update changes the rest lengths: warm-start the settle of a 3 % longer strand
    // from the equilibrium of the shorter one (its edges are re-chained to the new lengths).
    let short = straight(41);
    let long: Vec<[f64; 3]> = short.iter().map(|p| [1.03 * p[0], p[1], p[2]]).collect();
    let qp = der_qp(Scene::new(vec![sphere()]));
    let first = qp.settle_strand(&problem(&short, 10.0, &[]), None).unwrap();
    let warm = qp
        .settle_strand(&problem(&long, 10.0, &[]), Some(&first.state))
        .unwrap();
    let cold = qp.settle_strand(&problem(&long, 10.0, &[]), None).unwrap();
    assert!(warm.report.status.is_converged(), "{:?}", warm.report);
    assert!(cold.report.status.is_converged(), "{:?}", cold.report);
    assert!(warm.report.contacts >= 1);
    assert!(
        max_difference(&warm, &cold) <= 1e-8 * LENGTH,
        "{:e}",
        max_difference(&warm, &cold) / LENGTH
    );
}

#[test]
fn clarabel_failures_are_statuses_never_ignored() {
    let rest = straight(21);
    let scene = Scene::new(vec![sphere()]);
    // One interior-point iteration: clarabel stops at MaxIterations every time; the settle
    // shifts the diagonal `max_regularizations` times, then gives up.
    let settings = QpSettings {
        qp_max_iterations: 1,
        warm_active_set: false,
        max_regularizations: 3,
        ..QpSettings::default()
    };
    let qp = QpSettle::new(Der::new(Material::default()), settings, scene);
    let out = qp.settle_strand(&problem(&rest, 10.0, &[]), None).unwrap();
    assert_eq!(
        out.report.status,
        SettleStatus::FactorizationFailed,
        "{:?}",
        out.report
    );
    assert!(out.report.regularizations >= 3, "{:?}", out.report);

    // Two floors facing each other with no room between them: the linearised rows contradict
    // each other; the relaxed retry is counted and the strand cannot converge.
    let up = Collider::plane([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]).unwrap();
    let down = Collider::plane([0.0, -0.001, 0.0], [0.0, -1.0, 0.0]).unwrap();
    let qp = der_qp(Scene::new(vec![up, down]));
    let out = qp.settle_strand(&problem(&rest, 10.0, &[]), None).unwrap();
    assert!(!out.report.status.is_converged(), "{:?}", out.report);
    assert!(out.report.regularizations >= 1, "{:?}", out.report);
}

#[test]
fn bad_input_and_settings_are_errors() {
    let rest = straight(11);
    let qp = der_qp(Scene::empty());
    let pins = [preload_settle::Pin {
        vertex: 11,
        position: [0.0; 3],
    }];
    match qp.settle_strand(&problem(&rest, 1.0, &pins), None) {
        Err(SettleError::InvalidInput {
            vertex: Some(11), ..
        }) => {}
        other => panic!("{other:?}"),
    }
    let bad = QpSettings {
        contact_margin: 0.0,
        ..QpSettings::default()
    };
    let crossed = QpSettings {
        penetration_tolerance: 0.2,
        ..QpSettings::default()
    };
    for (settings, message) in [
        (bad, "qp.contact_margin must be finite and positive, got 0"),
        (
            crossed,
            "qp.penetration_tolerance (0.2) must be below qp.contact_margin (0.1)",
        ),
    ] {
        assert_eq!(settings.validate().unwrap_err().to_string(), message);
    }
    let qp = QpSettle::new(Der::new(Material::default()), bad, Scene::empty());
    assert!(matches!(
        qp.settle_strand(&problem(&rest, 1.0, &[]), None),
        Err(SettleError::Unsupported(_))
    ));
    assert!(QpSettings::default().validate().is_ok());
}

/// The settle problem of strand `s` of `groom` (for the mass query).
fn strand_problem(groom: &preload_groom::Groom, s: usize) -> preload_settle::StrandProblem<'_> {
    let points = groom.strand_points(s);
    preload_settle::StrandProblem {
        strand: s,
        rest: points,
        radii: None,
        units_per_meter: groom.units_per_meter,
        load: preload_settle::Load::gravity_down([0.0, 1.0, 0.0], 9.81),
        clamp: preload_settle::Clamp::of_polyline(points).unwrap(),
        pins: &[],
    }
}

#[test]
fn sintel_strands_rest_on_the_bust() {
    let groom = sintel();
    let scene = Scene::load(&fixture("sintel_bust.toml")).unwrap();
    let load = preload_settle::Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let pins = Pins::from_groom_flags(&groom);
    let qp = der_qp(scene.clone());
    let settled = qp.settle(&groom, &load, &pins, None).unwrap();
    let mut touching = 0;
    for (s, strand) in settled.strands.iter().enumerate() {
        let r = &strand.report;
        assert!(r.status.is_converged(), "strand {s}: {r:?}");
        let length = groom.strand_length(s);
        let d = deepest(&scene, strand, length);
        assert!(
            d >= -1e-6,
            "strand {s}: a vertex is {:.2e} L inside the bust",
            -d
        );
        // Multipliers are non-negative up to the contact floor (1e-9 of the weight).
        let w = qp
            .vertex_masses(&strand_problem(&groom, s))
            .unwrap()
            .iter()
            .sum::<f64>()
            * 9.81;
        assert!(r.min_contact_force >= -1e-9 * w, "strand {s}: {r:?}");
        touching += usize::from(r.contacts > 0);
    }
    println!(
        "{touching} of {} Sintel strands rest on the bust",
        groom.strand_count()
    );
    // Many strands start on or inside the scalp (48 vertices of 8 strands are inside at rest)
    // and most hang over the head: a good share must touch.
    assert!(touching >= 20, "{touching}");
}
