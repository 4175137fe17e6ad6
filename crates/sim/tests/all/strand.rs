//! The shared strand problem (`preload_sim::strand`): the decisions taken once for every
//! backend, and the typed settings errors.

use crate::common::{Rng, curly, problem, straight};
use preload_settle::{Load, Pin, Settle, SettleError};
use preload_sim::strand::StrandSystem;
use preload_sim::{
    Der, MassSpring, Material, NewtonSettings, NewtonSettle, Requirement, RodModel, SettingsError,
};

fn edge_lengths(q: &[f64], model: &impl RodModel, n: usize) -> Vec<f64> {
    (0..n - 1)
        .map(|i| {
            let (a, b) = (model.vertex_dof(i), model.vertex_dof(i + 1));
            (0..3)
                .map(|c| (q[b + c] - q[a + c]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

#[test]
fn pins_far_from_the_start_move_the_free_vertices_with_them() {
    // A straight strand along +x whose tip is pinned where the strand turned by 90° about the
    // root would put it: the start must be that rigid turn (every edge keeps its rest length),
    // not a snap of the tip alone (one edge stretched to the whole strand's chord).
    let n = 11;
    let rest = straight(n, 0.1, [0.0; 3], [1.0, 0.0, 0.0]);
    let pins = [Pin {
        vertex: n - 1,
        position: [0.0, 0.1, 0.0],
    }];
    let model = MassSpring::new(Material::default());
    let p = problem(&rest, Load::gravity_down([0.0, 1.0, 0.0], 9.81), &pins);
    let sys = StrandSystem::new(&model, &p, true).unwrap();
    let q = sys.start(None, |_, _| true).unwrap();
    let k = model.vertex_dof(n - 1);
    assert_eq!(&q[k..k + 3], &[0.0, 0.1, 0.0]);
    for (i, l) in edge_lengths(&q, &model, n).iter().enumerate() {
        assert!((l - 0.01).abs() <= 1e-15, "edge {i}: {l}");
    }
    // The middle vertex turned with the span.
    let m = model.vertex_dof(5);
    let moved = [q[m], q[m + 1] - 0.05, q[m + 2]];
    assert!(moved.iter().all(|c| c.abs() < 1e-15), "{:?}", &q[m..m + 3]);
}

#[test]
fn trial_points_keep_a_held_prefix_bitwise_and_follow_the_arc_length_curve() {
    // Vertices on coordinates that are not sums of their edges in binary: a curve rebuilt from
    // the root would move held vertices by rounding. It starts at the end of the held prefix.
    let n = 20;
    let rest = curly(n, 0.013, 0.017, 1.3, 0.2, &mut Rng::new(7));
    let pins: Vec<Pin> = (1..=4)
        .map(|v| Pin {
            vertex: v,
            position: rest[v],
        })
        .collect();
    let model = Der::new(Material::default());
    let p = problem(&rest, Load::gravity_down([0.0, 1.0, 0.0], 9.81), &pins);
    let sys = StrandSystem::new(&model, &p, true).unwrap();
    assert_eq!(sys.held_prefix, Some(4));
    assert!(sys.arc_length);
    let q = sys.start(None, |_, _| true).unwrap();
    let mut rng = Rng::new(3);
    let d: Vec<f64> = (0..q.len())
        .map(|j| if sys.fixed[j] { 0.0 } else { rng.uniform() })
        .collect();
    let mut out = vec![0.0; q.len()];
    sys.trial_point(&q, &d, 0.01, &mut out);
    for v in 0..=4 {
        let k = model.vertex_dof(v);
        assert_eq!(&out[k..k + 3], &q[k..k + 3], "held vertex {v} moved");
    }
    // Edge lengths change only to first order along the curve (not along the straight line).
    let straight_line: Vec<f64> = q.iter().zip(&d).map(|(a, b)| a + 0.01 * b).collect();
    let rest_edges = edge_lengths(&q, &model, n);
    let worst = |x: &[f64]| {
        edge_lengths(x, &model, n)
            .iter()
            .zip(&rest_edges)
            .map(|(a, b)| (a - b).abs() / b)
            .fold(0.0, f64::max)
    };
    assert!(worst(&out) < 0.5 * worst(&straight_line));
    // Without a held prefix (a pin further out) the trial point is the straight line.
    let far = [Pin {
        vertex: 9,
        position: rest[9],
    }];
    let p = problem(&rest, Load::gravity_down([0.0, 1.0, 0.0], 9.81), &far);
    let sys = StrandSystem::new(&model, &p, true).unwrap();
    assert!(!sys.arc_length);
    sys.trial_point(&q, &d, 0.01, &mut out);
    assert_eq!(out, straight_line);
}

#[test]
fn a_strand_without_a_finite_positive_weight_is_rejected_by_every_backend() {
    // Radii so large that the mass overflows: the residual is relative to the weight, so no
    // tolerance would mean anything.
    let rest = straight(6, 0.1, [0.0; 3], [1.0, 0.0, 0.0]);
    let radii = vec![1e160; rest.len()];
    let mut p = problem(&rest, Load::gravity_down([0.0, 1.0, 0.0], 9.81), &[]);
    p.radii = Some(&radii);
    let model = MassSpring::new(Material::default());
    let expect_weight_error = |e: SettleError| match e {
        SettleError::InvalidInput { message, .. } => {
            assert!(message.contains("weight"), "{message}")
        }
        other => panic!("{other:?}"),
    };
    expect_weight_error(StrandSystem::new(&model, &p, true).err().expect("rejected"));
    let newton = NewtonSettle::new(model, NewtonSettings::default());
    expect_weight_error(newton.settle_strand(&p, None).expect_err("rejected"));
}

#[test]
fn settings_errors_name_the_setting_and_keep_their_messages() {
    let error = |change: fn(&mut NewtonSettings)| {
        let mut settings = NewtonSettings::default();
        change(&mut settings);
        settings.validate().unwrap_err()
    };
    let e = error(|s| s.armijo = 1.5);
    assert_eq!(e.setting, "newton.armijo");
    assert_eq!(
        e.requirement,
        Requirement::OpenInterval {
            low: 0.0,
            high: 1.0
        }
    );
    assert_eq!(e.to_string(), "newton.armijo must lie in (0, 1), got 1.5");
    assert_eq!(
        error(|s| s.tolerance = f64::NAN).to_string(),
        "newton.tolerance must be finite and positive, got NaN"
    );
    assert_eq!(
        error(|s| s.max_iterations = 0).to_string(),
        "newton.max_iterations must be at least 1"
    );
    let bad = Material {
        density: -1.0,
        ..Material::default()
    };
    assert_eq!(
        bad.validate().unwrap_err(),
        SettingsError::new("material.density", -1.0, Requirement::FinitePositive)
    );
    assert_eq!(
        bad.validate().unwrap_err().to_string(),
        "material.density must be finite and positive, got -1"
    );
    assert!(Material::default().validate().is_ok());
    // The settle reports invalid settings as unsupported, with the same message.
    let newton = NewtonSettle::new(
        Der::new(Material::default()),
        NewtonSettings {
            backtrack: 0.0,
            ..NewtonSettings::default()
        },
    );
    let rest = straight(6, 0.1, [0.0; 3], [1.0, 0.0, 0.0]);
    let p = problem(&rest, Load::gravity_down([0.0, 1.0, 0.0], 9.81), &[]);
    match newton.settle_strand(&p, None) {
        Err(SettleError::Unsupported(m)) => {
            assert_eq!(m, "newton.backtrack must lie in (0, 1), got 0")
        }
        other => panic!("{other:?}"),
    }
}
