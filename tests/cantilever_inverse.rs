//! The exact inverse of a straight horizontal cantilever under self-weight: the bending moment
//! at arc length s is q(L−s)²/2, so the rest curvature that holds the rod straight is
//! κ̄(s) = (β/2L)(1 − s/L)² with β = qL³/EI, and the rest tangent angle is
//! θ(s) = (β/6)(1 − (1 − s/L)³). The closed-box optimizer never sees that formula; it must find
//! the rest shape through the settle alone, with both methods, and `verify` must give the
//! groom back.

use preload_groom::Style;
use preload_optimizer::{Method, PreloadSettings, StrandOutcome, verify};
use preload_sim::{MassSpring, Material, NewtonSettings, RodModel, der::Der, newton::NewtonSettle};
use preload_tests::{gravity_for, preload_with, single_strand};

const LENGTH: f64 = 0.05;
const BETA: f64 = 3.0;

/// Tip of the analytic inverse rest shape, in strand lengths (Simpson's rule, 2,000 panels).
fn analytic_rest_tip(beta: f64) -> (f64, f64) {
    let n = 2000;
    let theta = |s: f64| beta / 6.0 * (1.0 - (1.0 - s).powi(3));
    let (mut x, mut y) = (0.0, 0.0);
    for k in 0..=n {
        let s = k as f64 / n as f64;
        let w = if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        x += w * theta(s).cos();
        y += w * theta(s).sin();
    }
    (x / (3.0 * n as f64), y / (3.0 * n as f64))
}

fn run<M: RodModel + 'static>(method: Method, model: M) {
    let material = Material::default();
    let goal = single_strand(Style::Cantilever, 41, LENGTH);
    let load = gravity_for(&material, LENGTH, BETA);
    let name = model.name();
    let backend = NewtonSettle::new(model, NewtonSettings::default());
    let settings = match method {
        Method::Paper => PreloadSettings::paper(),
        Method::Fast => PreloadSettings::fast(),
    };
    let result = preload_with(&goal, &backend, load, &settings);
    let strand = &result.report.strands[0];
    assert_eq!(
        strand.outcome,
        StrandOutcome::Converged,
        "{name}: {strand:?}"
    );
    assert!(strand.failsafe_pins.is_empty(), "{name}: {strand:?}");

    let tip = result.rest_points.last().unwrap();
    let (ex, ey) = analytic_rest_tip(BETA);
    let (tx, ty) = (tip[0] / LENGTH, tip[1] / LENGTH);
    assert!(
        (tx - ex).abs() < 1e-3 && (ty - ey).abs() < 1e-3,
        "{name} {method:?}: rest tip ({tx:.6}, {ty:.6}) L, analytic ({ex:.6}, {ey:.6}) L"
    );
    // The rest shape curls upward in the plane of gravity and the strand.
    assert!(
        result
            .rest_points
            .iter()
            .all(|p| p[2].abs() < 1e-9 * LENGTH)
    );

    // Discrete rest curvature at interior vertices against κ̄(s): turning angle over the
    // Voronoi length, within 2 % of the peak curvature β/(2L).
    let rest = &result.rest_points;
    let h = LENGTH / 40.0;
    for i in 1..40 {
        let a = [rest[i][0] - rest[i - 1][0], rest[i][1] - rest[i - 1][1]];
        let b = [rest[i + 1][0] - rest[i][0], rest[i + 1][1] - rest[i][1]];
        let turn = (a[0] * b[1] - a[1] * b[0]).atan2(a[0] * b[0] + a[1] * b[1]);
        let s = i as f64 / 40.0;
        let expected = BETA / (2.0 * LENGTH) * (1.0 - s).powi(2);
        let measured = turn / h;
        assert!(
            (measured - expected).abs() < 0.02 * BETA / (2.0 * LENGTH),
            "{name} {method:?}: vertex {i}: κ̄ {measured:.4} /m, analytic {expected:.4} /m"
        );
    }

    let check = verify(&result.to_groom(&goal), &backend, load, 1e-5).unwrap();
    assert!(check.passed, "{check:?}");
    assert!(check.max_residual <= 1e-5);
}

#[test]
fn paper_method_finds_the_exact_inverse_cantilever() {
    run(Method::Paper, Der::new(Material::default()));
}

#[test]
fn fast_method_finds_the_exact_inverse_cantilever() {
    run(Method::Fast, Der::new(Material::default()));
}

/// The mass-spring model's direction springs let a rest shape hold the loaded goal (its former
/// magnitude-only bending could not: every strand ended fully pinned).
#[test]
fn fast_method_finds_the_exact_inverse_cantilever_with_mass_spring() {
    run(Method::Fast, MassSpring::new(Material::default()));
}

#[test]
fn fast_method_uses_at_least_ten_times_fewer_settles_on_the_cantilever() {
    let material = Material::default();
    let goal = single_strand(Style::Cantilever, 41, LENGTH);
    let load = gravity_for(&material, LENGTH, BETA);
    let backend = NewtonSettle::new(Der::new(material), NewtonSettings::default());
    let paper = preload_with(&goal, &backend, load, &PreloadSettings::paper());
    let fast = preload_with(&goal, &backend, load, &PreloadSettings::fast());
    let (p, f) = (
        paper.report.totals.settle_calls,
        fast.report.totals.settle_calls,
    );
    assert!(f * 10 <= p, "paper {p} settles, fast {f}");
}
