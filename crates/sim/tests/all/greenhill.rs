//! No unstable strand called stable: an upright clamped-free column under its own
//! weight stays straight below Greenhill's load (qL³/EI = 7.837) and buckles above it, with the
//! same verdict whatever its slenderness L/r (the stretch/bend stiffness ratio grows as
//! (L/r)²), the groom's units and the rod model.
//!
//! Both models have a discrete-elastica bending stiffness EI/ℓ per hinge (the mass-spring
//! model's directional bending springs, see `mass_spring.rs`), so Greenhill applies to both; on
//! a straight column they agree to rounding (their Hessians at the straight column are the
//! same planar elastica).
//!
//! The discrete load of the 31-vertex column is not 7.837 exactly: it is measured here from the
//! sign of the lowest LDLᵀ pivot of the exact Hessian at the straight column (see
//! `the_discrete_greenhill_load_is_within_a_per_mille_of_7_837`): 7.8329 for L/r ≥ 10³ and
//! 7.8336 at L/r = 10² (where the column's axial compression counts), the same for both models,
//! so the grid's points 7.8 and 7.9 are both decided, 0.03 and 0.07 from it: the curvature
//! along the lowest pivot's direction is there some 2·10⁷ and −4·10⁷ times its rounding level
//! (`ε |v|ᵀ|H||v|`) at every L/r, far from undecidable.

use crate::common::{problem, straight};
use preload_settle::{Load, Settle, SettleStatus, StrandProblem, StrandSettled};
use preload_sim::linsolve::{LdltWorkspace, ReducedPattern};
use preload_sim::newton::{Stability, stability_verdict};
use preload_sim::{
    Band, Der, MassSpring, Material, ModelKind, NewtonSettings, NewtonSettle, RodModel,
    StrandSystem, settle_backend,
};

/// Vertices per column.
const N: usize = 31;
/// Column length, m.
const LENGTH: f64 = 0.1;
/// Slenderness L/r: from a thick fibre to real hair and beyond (a 50 µm hair 0.5 m long is
/// 10⁴; the stretch/bend ratio EA L²/EI = 4 (L/r)² goes from 4·10⁴ to 4·10¹⁰).
const SLENDERNESS: [f64; 4] = [1e2, 1e3, 1e4, 1e5];
/// Load parameters qL³/EI; the discrete Greenhill load of the column is 7.8329.
const BETAS: [f64; 7] = [7.5, 7.7, 7.8, 7.9, 8.0, 8.5, 9.0];
/// The discrete Greenhill load of the 31-vertex column, rounded down to the grid's precision
/// (measured: 7.8329–7.8336 for both models, see the module documentation).
const DISCRETE_GREENHILL: f64 = 7.83;
/// Groom units per metre: m, cm, mm.
const UNITS: [f64; 3] = [1.0, 100.0, 1000.0];

/// The material of slenderness `ratio` (default hair material, radius L / ratio).
fn material(ratio: f64) -> Material {
    Material {
        radius: LENGTH / ratio,
        ..Material::default()
    }
}

/// Unit vector of `v`.
fn unit(v: [f64; 3]) -> [f64; 3] {
    preload_math::vec3::normalized(v).expect("a non-zero direction")
}

/// The straight column along `up` in groom units (`units` per metre) and its load at `beta`.
fn column(ratio: f64, beta: f64, units: f64, up: [f64; 3]) -> (Vec<[f64; 3]>, Load) {
    let g = material(ratio).gravity_for_load_parameter(LENGTH, beta);
    (
        straight(N, LENGTH * units, [0.0; 3], up),
        Load::gravity_down(up, g),
    )
}

/// The settle of the column from its straight rest shape.
fn settle_column(settle: &dyn Settle, rest: &[[f64; 3]], load: Load, units: f64) -> StrandSettled {
    let p = StrandProblem {
        units_per_meter: units,
        ..problem(rest, load, &[])
    };
    settle.settle_strand(&p, None).unwrap()
}

/// The largest distance of a vertex from the column's axis, in strand lengths.
fn off_axis(positions: &[[f64; 3]], up: [f64; 3], units: f64) -> f64 {
    positions
        .iter()
        .map(|p| {
            let along = p[0] * up[0] + p[1] * up[1] + p[2] * up[2];
            let sq = p[0] * p[0] + p[1] * p[1] + p[2] * p[2] - along * along;
            sq.max(0.0).sqrt() / (LENGTH * units)
        })
        .fold(0.0, f64::max)
}

/// Settle every column of the grid along `up`, pushing each failed case onto `failures`;
/// returns, for every buckled case that passed, (L/r, β, units, tip distance from the axis in L).
fn sweep(
    kind: ModelKind,
    ratios: &[f64],
    up: [f64; 3],
    failures: &mut Vec<String>,
) -> Vec<(f64, f64, f64, f64)> {
    let mut tips = Vec::new();
    for &ratio in ratios {
        let settle = settle_backend(kind, material(ratio), NewtonSettings::default());
        for beta in BETAS {
            for units in UNITS {
                let (rest, load) = column(ratio, beta, units, up);
                let out = settle_column(settle.as_ref(), &rest, load, units);
                let r = &out.report;
                let lateral = off_axis(&out.state.positions, up, units);
                let case = format!(
                    "{} L/r {ratio:e} beta {beta} units/m {units}: {:?}, {} escapes, off axis \
                     {lateral:.3e} L",
                    kind.label(),
                    r.status,
                    r.saddle_escapes
                );
                let ok = if beta < DISCRETE_GREENHILL {
                    // Straight and stable: nothing to escape.
                    r.status == SettleStatus::Converged && r.saddle_escapes == 0 && lateral < 1e-7
                } else {
                    // Started exactly straight, on the saddle: it must be escaped, and the
                    // settled column must be clearly buckled (at 7.9 the tip is 0.19 L off).
                    r.status == SettleStatus::Converged && r.saddle_escapes >= 1 && lateral > 0.1
                };
                if !ok {
                    failures.push(case);
                } else if beta > DISCRETE_GREENHILL {
                    let tip = out.state.positions[N - 1];
                    tips.push((ratio, beta, units, off_axis(&[tip], up, units)));
                }
            }
        }
    }
    tips
}

/// The buckled tips must not depend on the units (where the settle resolves the shape: up to
/// L/r = 10⁴; at 10⁵ the converged residual is at its rounding floor, up to 7e-4 of the
/// weight, which leaves the shape a few per cent of L uncertain — the verdict is what is tested
/// there).
fn check_units_invariance(kind: ModelKind, tips: &[(f64, f64, f64, f64)], out: &mut Vec<String>) {
    for &(ratio, beta, units, tip) in tips.iter().filter(|t| t.0 <= 1e4) {
        let metres = tips
            .iter()
            .find(|t| t.0 == ratio && t.1 == beta && t.2 == 1.0)
            .map(|t| t.3);
        if let Some(m) = metres
            && (tip - m).abs() > 1e-4
        {
            out.push(format!(
                "{} L/r {ratio:e} beta {beta}: tip {tip} L in units/m {units} vs {m} L in m",
                kind.label()
            ));
        }
    }
}

#[test]
fn upright_columns_buckle_above_greenhill_whatever_the_slenderness_and_units() {
    let mut failures = Vec::new();
    for kind in [ModelKind::Der, ModelKind::MassSpring] {
        let tips = sweep(kind, &SLENDERNESS, [0.0, 1.0, 0.0], &mut failures);
        check_units_invariance(kind, &tips, &mut failures);
    }
    assert_none(&failures);
}

#[test]
fn a_column_off_every_axis_gets_the_same_verdict() {
    // In world coordinates the stretch entries of a tilted strand's Hessian carry rounding that
    // does not cancel along a bending mode, so the curvature is resolved only to about ε times
    // the stretch scale (at L/r = 10⁴ a saddle's curvature is ~1000 times its rounding level,
    // at 10⁵ ~10: qL³/EI ≤ 8 is there below what f64 resolves, see `newton/stability.rs`).
    // Tested: DER up to L/r = 10⁴; mass-spring up to 10³ (at 10⁴ its verdicts are right too,
    // but 2 of its 21 settles hit the 200-iteration cap after the escape).
    let up = unit([0.3, 0.9, 0.3]);
    let mut failures = Vec::new();
    for (kind, ratios) in [
        (ModelKind::Der, &[1e2, 1e3, 1e4][..]),
        (ModelKind::MassSpring, &[1e2, 1e3][..]),
    ] {
        let tips = sweep(kind, ratios, up, &mut failures);
        check_units_invariance(kind, &tips, &mut failures);
    }
    assert_none(&failures);
}

/// The exact Hessian of `model` at the straight equilibrium of the upright column of
/// slenderness `ratio` under the load `beta` (axially compressed: the Hessian's load term is
/// the compression's geometric stiffness, so the rest shape itself would not do), and the held
/// DOFs. The equilibrium is the settle's with no saddle escape allowed.
fn straight_hessian<M: RodModel>(
    make: &impl Fn(Material) -> M,
    ratio: f64,
    beta: f64,
) -> (Band, Vec<usize>) {
    let model = &make(material(ratio));
    let (rest, load) = column(ratio, beta, 1.0, [0.0, 1.0, 0.0]);
    let p = problem(&rest, load, &[]);
    let settings = NewtonSettings {
        max_saddle_escapes: 0,
        ..NewtonSettings::default()
    };
    let settled = NewtonSettle::new(make(material(ratio)), settings)
        .settle_strand(&p, None)
        .unwrap();
    assert!(off_axis(&settled.state.positions, [0.0, 1.0, 0.0], 1.0) < 1e-9);
    let sys = StrandSystem::new(model, &p, false).unwrap();
    let q = sys.start(Some(&settled.state), |_, _| true).unwrap();
    let frames = model.initial_frames(&sys.rest, &q);
    let mut band = Band::zeros(q.len(), model.bandwidth());
    model.hessian(&sys.rest, &frames, &q, false, &mut band);
    (band, sys.fixed_list.clone())
}

/// The smallest LDLᵀ pivot ratio `D_k / |A_kk|` of [`straight_hessian`].
fn lowest_pivot<M: RodModel>(make: &impl Fn(Material) -> M, ratio: f64, beta: f64) -> f64 {
    let (band, fixed) = straight_hessian(make, ratio, beta);
    let pattern = ReducedPattern::new(band.dim(), band.bandwidth(), &fixed).unwrap();
    let mut ws = LdltWorkspace::new(&pattern);
    ws.load(&pattern, &band, 0.0);
    ws.factor(&pattern, NewtonSettings::default().pivot_tolerance)
        .unwrap()
        .min_ratio
}

/// The load parameter where the lowest pivot changes sign, by bisection in [7, 9].
fn discrete_greenhill<M: RodModel>(model: impl Fn(Material) -> M, ratio: f64) -> f64 {
    let model = &model;
    let (mut lo, mut hi) = (7.0, 9.0);
    assert!(lowest_pivot(model, ratio, lo) > 0.0 && lowest_pivot(model, ratio, hi) < 0.0);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if lowest_pivot(model, ratio, mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn the_discrete_greenhill_load_is_within_a_per_mille_of_7_837() {
    for ratio in SLENDERNESS {
        let der = discrete_greenhill(Der::new, ratio);
        let ms = discrete_greenhill(MassSpring::new, ratio);
        for (name, b) in [("der", der), ("mass-spring", ms)] {
            eprintln!("{name} L/r {ratio:e}: discrete Greenhill load {b:.5}");
            assert!(
                (b - 7.837).abs() < 7.837e-3 && b > DISCRETE_GREENHILL && b < 7.9,
                "{name} L/r {ratio:e}: discrete Greenhill load {b}"
            );
        }
    }
}

/// `band` times `s`.
fn scaled(band: &Band, s: f64) -> Band {
    let mut out = Band::zeros(band.dim(), band.bandwidth());
    for j in 0..band.dim() {
        for i in j.saturating_sub(band.bandwidth())..=j {
            out.add(i, j, s * band.get(i, j));
        }
    }
    out
}

#[test]
fn the_verdict_does_not_depend_on_the_scale_of_the_hessian() {
    // A change of units or of the material's moduli scales the Hessian; powers of two keep the
    // entries exact, so the verdict (and its direction) must be the same bit for bit.
    fn check<M: RodModel>(make: impl Fn(Material) -> M) {
        let settings = NewtonSettings::default();
        for ratio in SLENDERNESS {
            for (beta, saddle) in [(7.8, false), (7.9, true)] {
                let (band, fixed) = straight_hessian(&make, ratio, beta);
                let mut factorizations = 0;
                let reference = stability_verdict(&band, &fixed, &settings, &mut factorizations);
                let is_saddle = matches!(reference, Some(Stability::Indefinite { .. }));
                assert_eq!(
                    is_saddle, saddle,
                    "L/r {ratio:e} beta {beta}: {reference:?}"
                );
                // One factorisation: the matrix is not singular.
                assert_eq!(factorizations, 1);
                for s in [
                    0.5f64.powi(60),
                    0.5f64.powi(30),
                    2f64.powi(30),
                    2f64.powi(60),
                ] {
                    let other = stability_verdict(&scaled(&band, s), &fixed, &settings, &mut 0);
                    let same = match (&reference, &other) {
                        (Some(Stability::Stable), Some(Stability::Stable)) => true,
                        (
                            Some(Stability::Indefinite { direction: a, .. }),
                            Some(Stability::Indefinite { direction: b, .. }),
                        ) => a == b,
                        _ => false,
                    };
                    assert!(same, "L/r {ratio:e} beta {beta} scale {s:e}: {other:?}");
                }
            }
        }
    }
    check(Der::new);
    check(MassSpring::new);
}

/// Fail with every case in `failures`, one a line.
fn assert_none(failures: &[String]) {
    if !failures.is_empty() {
        panic!("{} failed cases:\n{}", failures.len(), failures.join("\n"));
    }
}
