//! Upright curls, the hardest grooms: a settle from positions alone must not cost Newton a
//! detour through the twist, and a rest shape with a second equilibrium gets a pin instead of
//! failing.

use preload_groom::{GenerateParams, Style, generate};
use preload_optimizer::{PreloadSettings, StrandOutcome, VerifySettings, verify};
use preload_pipeline::{Config, PreloadOverrides, SimContext};
use preload_settle::{Clamp, Load, Pin, SettleStatus, StrandProblem, StrandState};
use preload_sim::{Material, ModelKind, NewtonSettings, settle_backend};
use preload_tests::{max_distance_over, preload_with};

/// A settle from positions alone (the groom, as `verify` and the optimizer's settles at full
/// load start) on curled hair: the start's twist must not cost Newton a detour.
///
/// The rest shape of a preloaded upright curl differs from its groom, so the twist the rest
/// shape carries, measured in the groom's own frames, is far from the twist the groom's
/// centreline wants. Started with that twist, DER's Newton spent up to 25 iterations, most of them
/// on an indefinite Hessian, to settle a strand it ends within 1e-5 of its length from; with
/// the twist relaxed at the held positions first, the whole settle takes a handful.
#[test]
fn a_preloaded_curl_settles_from_its_groom_in_a_few_newton_iterations() {
    let params = GenerateParams {
        strands: 6,
        points: 25,
        ..GenerateParams::for_style(Style::Curly)
    };
    let mut goal = generate(&params).expect("valid generator parameters");
    // The material radius for every strand (the settle below passes no radii either).
    goal.widths = None;
    let load = Load::gravity_down(goal.up_axis.vector(), 9.81);
    let backend = settle_backend(
        ModelKind::Der,
        Material::default(),
        NewtonSettings::default(),
    );
    let result = preload_with(&goal, backend.as_ref(), load, &PreloadSettings::default());
    let preloaded = result.to_groom(&goal);
    assert!(
        verify(&preloaded, backend.as_ref(), load, 1e-5)
            .unwrap()
            .passed
    );

    let mut iterations = Vec::new();
    for (s, range) in goal.strand_ranges().into_iter().enumerate() {
        let report = &result.report.strands[s];
        assert_ne!(report.outcome, StrandOutcome::Failed, "{report:?}");
        let groom = goal.strand_points(s);
        let rest = &result.rest_points[range.clone()];
        let pins: Vec<Pin> = (1..groom.len())
            .filter(|&j| result.pinned[range.start + j])
            .map(|j| Pin {
                vertex: j,
                position: groom[j],
            })
            .collect();
        let problem = StrandProblem {
            strand: s,
            rest,
            radii: None,
            units_per_meter: goal.units_per_meter,
            load,
            clamp: Clamp::of_polyline(groom).expect("a strand has a root tangent"),
            pins: &pins,
        };
        let start = StrandState {
            positions: groom.to_vec(),
            internal: Vec::new(),
        };
        let settled = backend.settle_strand(&problem, Some(&start)).unwrap();
        assert_eq!(settled.report.status, SettleStatus::Converged);
        let length: f64 = groom
            .windows(2)
            .map(|e| preload_math::vec3::distance(e[0], e[1]))
            .sum();
        assert!(max_distance_over(&settled.state.positions, groom, length) <= 1e-5);
        iterations.push(settled.report.solver_iterations);
    }
    // Every Newton iteration counted, the twist relaxation's included. Measured: 12, 5, 6, 5,
    // 5, 5 (started with the rest twist instead: 11, 25, 6, 11, 24, 8).
    let mut sorted = iterations.clone();
    sorted.sort_unstable();
    assert!(
        sorted[sorted.len() / 2] <= 6 && sorted.iter().all(|&n| n <= 15),
        "Newton iterations per strand from the groom: {iterations:?}"
    );
}

/// A curl whose rest shape at the pin count the search found has a second equilibrium: the
/// box settles back onto the groom from the groom, and 0.45 L away from the certificate's
/// second start. The fail-safe pins one more vertex and certifies again, instead of failing the
/// strand (strands 3195 and 3437 of the 100k-vertex curly scale groom, run as the CLI runs them:
/// 5 pins and `inconsistent` before, 6 pins and certified now).
#[test]
fn a_bistable_curl_gets_one_more_pin_instead_of_failing() {
    let params = GenerateParams {
        strands: 4000,
        points: 25,
        seed: 11,
        ..GenerateParams::for_style(Style::Curly)
    };
    let whole = generate(&params).expect("valid generator parameters");
    for strand in [3195, 3437] {
        let mut goal = whole.strand_subset(strand..strand + 1);
        let config = Config::load(None, &[]).unwrap();
        let ctx = SimContext::new(config, None, &mut goal).unwrap();
        let settings = ctx
            .config
            .preload_settings(&PreloadOverrides::default())
            .unwrap();
        let result = ctx.preload(&goal, &settings, None, &|_| {}).unwrap();
        let report = &result.report.strands[0];
        assert_eq!(
            report.outcome,
            StrandOutcome::ConvergedWithPins,
            "strand {strand}: {report:?}"
        );
        assert_eq!(
            report.failsafe_pins,
            vec![1, 2, 3, 4, 5, 6],
            "strand {strand}"
        );
        let check = ctx
            .verify(&result.to_groom(&goal), &VerifySettings::default())
            .unwrap();
        assert!(check.passed, "strand {strand}: {:?}", check.strands[0]);
    }
}
