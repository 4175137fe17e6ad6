//! Finite-difference checks of the mixed derivatives and of the settle's Jacobian.
//!
//! - DER: the analytic `∂(∇_q E)/∂X` and `∂m/∂X` of the model against central differences of
//!   its analytic gradient and masses with the model re-prepared at `X ± h e_k` (frames depend
//!   on `q` and the clamp only, so they are held); and the moment map against the gradient.
//! - Both models: `dS/dX` from `settle_jacobian` against central differences of settles.

use crate::support::*;
use preload_baseline::{MixedDerivatives, settle_jacobian};
use preload_settle::{Clamp, Load, Settle, StrandProblem, StrandState};
use preload_sim::der::DerStrains;
use preload_sim::{ClampSi, Der, MassSpring, NewtonSettings, NewtonSettle, RodModel};

/// A tilted clamp (a rest bend at the root) for the curly test shape.
fn tilted_clamp(points: &[[f64; 3]]) -> ClampSi {
    let t = [0.9f64, 0.3, -0.3];
    ClampSi {
        root: points[0],
        tangent: preload_math::vec3::div(t, preload_math::vec3::norm(t)),
    }
}

/// A configuration near `rest`: positions and twists perturbed.
fn deformed(rest: &[f64], rng: &mut Rng, amplitude: f64, seg: f64) -> Vec<f64> {
    let mut q = rest.to_vec();
    for (d, v) in q.iter_mut().enumerate().skip(3) {
        if d % 4 == 3 {
            *v += amplitude * rng.symmetric();
        } else {
            *v += amplitude * seg * rng.symmetric();
        }
    }
    q
}

#[test]
fn moment_map_reproduces_the_der_gradient() {
    let seg = 0.1;
    let points = curly(9, seg);
    let clamp = tilted_clamp(&points);
    let der = Der::new(balanced_material());
    let base = der.prepare(&points, &clamp, None).unwrap();
    // Rest twists and unequal frame curvatures, so that every moment column is exercised.
    let mut strains = base.strains();
    let mut rng = Rng::new(3);
    for (c, t) in strains.curvatures.iter_mut().zip(strains.twists.iter_mut()) {
        c[0][0] += 0.1 * rng.symmetric();
        c[1][1] += 0.1 * rng.symmetric();
        *t += 0.2 * rng.symmetric();
    }
    let rest = base.with_strains(&strains).unwrap();
    let q = deformed(&der.rest_dofs(&rest), &mut rng, 0.3, seg);
    let frames = der.initial_frames(&rest, &q);
    let mut expected = vec![0.0; q.len()];
    der.gradient(&rest, &frames, &q, &mut expected);
    let mut got = vec![0.0; q.len()];
    for h in 0..rest.edge_count() {
        let map = der.hinge_moment_map(&rest, &frames, &q, h).unwrap();
        for (m, w) in map.moments(&rest).iter().enumerate() {
            map.add_column(m, *w, &mut got);
        }
        let t = Der::edge_tangent(&q, h);
        let e: f64 = (0..3)
            .map(|c| (q[4 * h + 4 + c] - q[4 * h + c]).powi(2))
            .sum::<f64>()
            .sqrt();
        let f = rest.stretch_stiffness(h) * (e / rest.rest_length(h) - 1.0);
        for c in 0..3 {
            got[4 * h + c] -= f * t[c];
            got[4 * h + 4 + c] += f * t[c];
        }
    }
    let err = relative_error(&got, &expected);
    println!("moment map gradient: relative error {err:.2e}");
    assert!(err < 1e-13, "{err:e}");
}

#[test]
fn with_strains_of_its_own_strains_is_the_identity() {
    let points = curly(9, 0.1);
    let der = Der::new(balanced_material());
    let rest = der.prepare(&points, &tilted_clamp(&points), None).unwrap();
    assert_eq!(rest.with_strains(&rest.strains()).unwrap(), rest);
    let bad = DerStrains {
        lengths: vec![1.0; 3],
        ..rest.strains()
    };
    assert!(rest.with_strains(&bad).is_err());
}

#[test]
fn der_mixed_derivative_matches_central_differences() {
    let seg = 0.1;
    let der = Der::new(balanced_material());
    let mut rng = Rng::new(11);
    let mut worst: f64 = 0.0;
    for (name, points, clamp) in [
        (
            "curly, tilted clamp",
            curly(9, seg),
            tilted_clamp(&curly(9, seg)),
        ),
        ("curly", curly(7, seg), clamp_of(&curly(7, seg))),
    ] {
        let rest = der.prepare(&points, &clamp, None).unwrap();
        let q = deformed(&der.rest_dofs(&rest), &mut rng, 0.3, seg);
        let frames = der.initial_frames(&rest, &q);
        let (m, mass) = der
            .mixed_derivatives(&points, &clamp, None, &rest, &frames, &q, 0.0)
            .unwrap();
        let n = points.len();
        let h = 1e-6 * seg;
        let mut fd = vec![0.0; q.len() * 3 * n];
        let mut fd_mass = vec![0.0; n * 3 * n];
        let mut an = vec![0.0; q.len() * 3 * n];
        let mut an_mass = vec![0.0; n * 3 * n];
        for k in 0..n {
            for c in 0..3 {
                let col = 3 * k + c;
                let mut xp = points.clone();
                xp[k][c] += h;
                let mut xm = points.clone();
                xm[k][c] -= h;
                let rp = der.prepare(&xp, &clamp, None).unwrap();
                let rm = der.prepare(&xm, &clamp, None).unwrap();
                let (mut gp, mut gm) = (vec![0.0; q.len()], vec![0.0; q.len()]);
                der.gradient(&rp, &frames, &q, &mut gp);
                der.gradient(&rm, &frames, &q, &mut gm);
                for d in 0..q.len() {
                    fd[col * q.len() + d] = (gp[d] - gm[d]) / (2.0 * h);
                    an[col * q.len() + d] = m[(d, col)];
                }
                let (mp, mm) = (der.vertex_masses(&rp), der.vertex_masses(&rm));
                for i in 0..n {
                    fd_mass[col * n + i] = (mp[i] - mm[i]) / (2.0 * h);
                    an_mass[col * n + i] = mass[(i, col)];
                }
            }
        }
        let err = relative_error(&an, &fd);
        let err_mass = relative_error(&an_mass, &fd_mass);
        println!("{name}: ∂²E/∂q∂X rel. error {err:.2e}, ∂m/∂X {err_mass:.2e}");
        assert!(
            err < 1e-7 && err_mass < 1e-8,
            "{name}: {err:e} {err_mass:e}"
        );
        worst = worst.max(err);
    }
    println!("worst {worst:.2e}");
}

/// Settle `rest` (m, root at the origin, clamp at the origin along `tangent`) under `load`;
/// panics (naming the case `name`) unless it converges.
fn settle<S: Settle>(
    name: &str,
    backend: &S,
    rest: &[[f64; 3]],
    clamp: &ClampSi,
    load: Load,
) -> StrandState {
    let problem = StrandProblem {
        strand: 0,
        rest,
        radii: None,
        units_per_meter: 1.0,
        load,
        clamp: Clamp {
            root: clamp.root,
            tangent: clamp.tangent,
        },
        pins: &[],
    };
    let s = backend.settle_strand(&problem, None).unwrap();
    assert!(s.report.status.is_converged(), "{name}: {:?}", s.report);
    s.state
}

/// `dS/dX` from the model against central differences of settles (relative to its largest
/// entry), with a tight settle so that its own error does not decide.
fn check_settle_jacobian<M: MixedDerivatives>(
    name: &str,
    model: M,
    points: &[[f64; 3]],
    load: Load,
    h: f64,
    bound: f64,
) {
    let clamp = clamp_of(points);
    let settings = NewtonSettings {
        tolerance: 1e-12,
        // Generous: the 1e-12 tolerance is below what some strands reach quickly.
        max_iterations: 5000,
        ..NewtonSettings::default()
    };
    let backend = NewtonSettle::new(model, settings);
    let n = points.len();
    let state = settle(name, &backend, points, &clamp, load);
    let sag = support_max_distance(&state.positions, points);
    let jac = settle_jacobian(
        backend.model(),
        points,
        &clamp,
        None,
        &state.positions,
        &state.internal,
        load.acceleration(),
        1e-6,
    )
    .unwrap();
    let m = 3 * (n - 1);
    let mut an = Vec::with_capacity(m * m);
    let mut fd = Vec::with_capacity(m * m);
    for k in 1..n {
        for c in 0..3 {
            let mut xp = points.to_vec();
            xp[k][c] += h;
            let mut xm = points.to_vec();
            xm[k][c] -= h;
            let sp = settle(name, &backend, &xp, &clamp, load).positions;
            let sm = settle(name, &backend, &xm, &clamp, load).positions;
            for i in 1..n {
                for e in 0..3 {
                    fd.push((sp[i][e] - sm[i][e]) / (2.0 * h));
                    an.push(jac.jacobian[(3 * (i - 1) + e, 3 * (k - 1) + c)]);
                }
            }
        }
    }
    let err = relative_error(&an, &fd);
    println!("{name}: sag {sag:.3} m, dS/dX rel. error {err:.2e}");
    assert!(err < bound, "{name}: {err:e}");
    // Not the identity: the load matters.
    let id_err = (0..m)
        .flat_map(|r| (0..m).map(move |c| (r, c)))
        .map(|(r, c)| (jac.jacobian[(r, c)] - if r == c { 1.0 } else { 0.0 }).abs())
        .fold(0.0, f64::max);
    assert!(id_err > 1e-2, "{name}: Jacobian is the identity");
}

fn support_max_distance(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    preload_math::vec3::largest_distance(a, b)
}

#[test]
fn der_settle_jacobian_matches_central_differences_of_settles() {
    let seg = 0.1;
    let points = curly(7, seg);
    let load = Load {
        gravity: [0.0, -0.3, 0.1],
        factor: 1.0,
    };
    check_settle_jacobian(
        "der curly",
        Der::new(balanced_material()),
        &points,
        load,
        1e-5 * seg,
        1e-5,
    );
}

#[test]
fn mass_spring_settle_jacobian_matches_central_differences_of_settles() {
    // A hair-like arc (3 cm radius, curved above the reference curvature so that every hinge
    // has a bending spring) in a tilted plane, so that gravity breaks every symmetry (in a
    // vertical plane the settle sits at a bifurcation and differences jump between branches).
    let (n, radius, turn) = (10, 0.03, 0.17f64);
    let points: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let a = turn * i as f64;
            [
                radius * a.sin(),
                0.3 * radius * (1.0 - a.cos()),
                radius * (1.0 - a.cos()),
            ]
        })
        .collect();
    let load = Load::gravity_down([0.0, 1.0, 0.0], 9.81);
    let model = MassSpring::new(preload_sim::Material::default());
    // The settles' own convergence noise limits the differences to about 1e-5 here (a step of
    // 1e-6 segments gives 6e-5, 1e-4 gives 2e-4 from truncation).
    check_settle_jacobian(
        "mass-spring arc",
        model,
        &points,
        load,
        1e-5 * radius * turn,
        2e-5,
    );
}
