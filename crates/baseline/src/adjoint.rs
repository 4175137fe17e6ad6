//! The adjoint baseline: minimise `½|S(X) - x_goal|²` over the rest positions `X` of each strand
//! by Gauss–Newton, with the settle's Jacobian `dS/dX = -H⁻¹ ∂²E/∂q∂X` from the model's mixed
//! derivatives ([`crate::settle_jacobian`]).
//!
//! The free vertices' settled positions and rest positions have the same count (the root is the
//! goal's and is held), so the Jacobian is square and the Gauss–Newton step is Newton's step for
//! `S(X) = x_goal`: `J ΔX = x_goal - S(X)`, solved by LU (by damped normal equations when `J` is
//! singular). A backtracking line search on `|S(X) - x_goal|²` accepts a step when it decreases
//! by the Armijo fraction; if none does, damped Levenberg–Marquardt steps (descent directions of
//! the least-squares problem, for goals no rest shape reaches) are tried. Every trial is a
//! settle, warm-started from the last equilibrium. The iteration starts at `X = x_goal` and stops
//! when the largest vertex distance is at most [`AdjointSettings::tolerance`] strand lengths
//! ([`BaselineOutcome::Converged`]), at the iteration cap or when no step decreases the residual
//! ([`BaselineOutcome::Inexact`]), or when a settle or the Jacobian fails
//! ([`BaselineOutcome::Failed`]).
//!
//! S is the same Newton settle the closed-box methods call ([`NewtonSettle`]), through
//! [`Settle::settle_strand`]; only the Jacobian looks inside the model.

use nalgebra::{DMatrix, DVector};
use preload_groom::Groom;
use preload_settle::{Load, Settle, StrandProblem, StrandSettled};
use preload_sim::{Der, MassSpring, Material, ModelKind, NewtonSettings, NewtonSettle};
use rayon::prelude::*;
use std::time::Instant;

use crate::mixed::{MixedDerivatives, settle_jacobian};
use crate::strand::{GoalStrand, goal_strands, max_distance};
use crate::{
    BaselineError, BaselineMethod, BaselineOutcome, BaselineReport, BaselineTotals,
    StrandBaselineReport,
};

/// Settings of the adjoint baseline. Plain data; [`AdjointSettings::validate`] checks them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdjointSettings {
    /// Stop when the largest vertex distance between the settle and the goal is at most this
    /// many strand lengths. Default 1e-8 (Gauss–Newton converges quadratically, so a tight
    /// tolerance costs about one more step than a loose one).
    pub tolerance: f64,
    /// Gauss–Newton iteration cap. Default 30.
    pub max_iterations: u32,
    /// Stop as stalled ([`BaselineOutcome::Inexact`]) when the residual fell by less than half
    /// over this many iterations (a goal no rest shape reaches: Newton on a reachable goal
    /// converges quadratically). Default 4.
    pub stall_iterations: u32,
    /// Step halvings of the line search along the Gauss–Newton step before the damped
    /// (Levenberg–Marquardt) fallback steps are tried. Default 4 (each trial is a settle; on a
    /// reachable goal the full step is almost always taken).
    pub max_line_search_steps: u32,
    /// Armijo fraction of the predicted decrease of `|r|²` a step must achieve, in (0, 1).
    /// Default 1e-4.
    pub armijo: f64,
    /// Relative step of the mass-spring mixed derivatives' central differences (times the mean
    /// rest segment length). Default 1e-6. DER's are analytic.
    pub fd_step: f64,
    /// The Newton settle.
    pub newton: NewtonSettings,
}

impl Default for AdjointSettings {
    fn default() -> Self {
        AdjointSettings {
            tolerance: 1e-8,
            max_iterations: 30,
            stall_iterations: 4,
            max_line_search_steps: 4,
            armijo: 1e-4,
            fd_step: 1e-6,
            newton: NewtonSettings::default(),
        }
    }
}

impl AdjointSettings {
    /// Check every field; the message names the field.
    pub fn validate(&self) -> Result<(), BaselineError> {
        for (name, v) in [
            ("adjoint.tolerance", self.tolerance),
            ("adjoint.fd_step", self.fd_step),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(BaselineError::InvalidSettings(format!(
                    "{name} must be finite and positive, got {v}"
                )));
            }
        }
        if !(self.armijo > 0.0 && self.armijo < 1.0) {
            return Err(BaselineError::InvalidSettings(format!(
                "adjoint.armijo must lie in (0, 1), got {}",
                self.armijo
            )));
        }
        if self.max_iterations == 0 || self.stall_iterations == 0 {
            return Err(BaselineError::InvalidSettings(
                "adjoint.max_iterations and adjoint.stall_iterations must be at least 1".into(),
            ));
        }
        self.newton
            .validate()
            .map_err(|e| BaselineError::InvalidSettings(e.to_string()))
    }
}

/// The result of the adjoint baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct AdjointResult {
    /// Rest positions, strand after strand, groom units (roots are the goal's).
    pub rest_points: Vec<[f64; 3]>,
    /// The report.
    pub report: BaselineReport,
}

impl AdjointResult {
    /// `goal` with `rest_points` set (and no pins).
    pub fn to_groom(&self, goal: &Groom) -> Groom {
        let mut g = goal.clone();
        g.rest_points = Some(self.rest_points.clone());
        g.pinned = None;
        g
    }
}

/// The adjoint baseline on every strand of `goal` (its `points`) under `load` for the model
/// `kind` of `material`. Strands run in parallel.
pub fn adjoint(
    goal: &Groom,
    kind: ModelKind,
    material: Material,
    load: Load,
    settings: &AdjointSettings,
) -> Result<AdjointResult, BaselineError> {
    let start = Instant::now();
    settings.validate()?;
    material
        .validate()
        .map_err(|e| BaselineError::InvalidSettings(e.to_string()))?;
    let strands = goal_strands(goal, &load)?;
    let results: Vec<(Vec<[f64; 3]>, StrandBaselineReport)> = match kind {
        ModelKind::Der => {
            let backend = NewtonSettle::new(Der::new(material), settings.newton);
            strands
                .par_iter()
                .map(|g| adjoint_strand(&backend, g, load, settings))
                .collect::<Result<_, _>>()?
        }
        ModelKind::MassSpring => {
            let backend = NewtonSettle::new(MassSpring::new(material), settings.newton);
            strands
                .par_iter()
                .map(|g| adjoint_strand(&backend, g, load, settings))
                .collect::<Result<_, _>>()?
        }
    };
    let mut rest_points = Vec::with_capacity(goal.vertex_count());
    let mut reports = Vec::with_capacity(results.len());
    for (rest, report) in results {
        rest_points.extend(rest);
        reports.push(report);
    }
    let totals = BaselineTotals::of(&reports);
    Ok(AdjointResult {
        rest_points,
        report: BaselineReport {
            method: BaselineMethod::Adjoint,
            model: kind,
            strands: reports,
            totals,
            wall_seconds: start.elapsed().as_secs_f64(),
        },
    })
}

/// Counts of one strand.
#[derive(Default)]
struct Counts {
    settles: u64,
    solver_iterations: u64,
    factorizations: u64,
    back_substitutions: u64,
}

impl Counts {
    fn settled(&mut self, s: &StrandSettled) {
        self.settles += 1;
        self.solver_iterations += u64::from(s.report.solver_iterations);
        self.factorizations += u64::from(s.report.factorizations);
    }
}

/// Gauss–Newton on one strand.
pub(crate) fn adjoint_strand<M: MixedDerivatives + Clone>(
    backend: &NewtonSettle<M>,
    g: &GoalStrand,
    load: Load,
    settings: &AdjointSettings,
) -> Result<(Vec<[f64; 3]>, StrandBaselineReport), BaselineError> {
    let n = g.goal.len();
    let mut counts = Counts::default();
    let settle = |rest: &[[f64; 3]],
                  warm: Option<&StrandSettled>,
                  counts: &mut Counts|
     -> Result<StrandSettled, BaselineError> {
        let problem = StrandProblem {
            strand: g.strand,
            rest,
            radii: g.radii.as_deref(),
            units_per_meter: g.units_per_meter,
            load,
            clamp: g.clamp,
            pins: &[],
        };
        let s = backend
            .settle_strand(&problem, warm.map(|w| &w.state))
            .inspect_err(|_| counts.settles += 1)?;
        counts.settled(&s);
        Ok(s)
    };
    let residual_of = |s: &StrandSettled| -> (f64, f64) {
        let x = &s.state.positions;
        let sq: f64 = x
            .iter()
            .zip(&g.goal)
            .map(|(a, b)| (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>())
            .sum();
        (max_distance(x, &g.goal) / g.length, sq)
    };

    let mut rest = g.goal.clone();
    let mut current = settle(&rest, None, &mut counts)?;
    let (mut residual, mut squared) = residual_of(&current);
    let mut history = vec![residual];
    let mut iterations = 0u32;
    let mut stalled: Option<String> = None;
    let fail = |message: String| Some(message);
    let mut failure: Option<String> = if current.report.status.is_converged() {
        None
    } else {
        fail(format!(
            "the first settle did not converge ({})",
            current.report.status.label()
        ))
    };
    while failure.is_none() && residual > settings.tolerance {
        if iterations >= settings.max_iterations {
            break;
        }
        iterations += 1;
        let rest_si = g.to_si(&rest);
        let positions_si = g.to_si(&current.state.positions);
        let jac = match settle_jacobian(
            backend.model(),
            &rest_si,
            &g.clamp_si,
            g.radii_si.as_deref(),
            &positions_si,
            &current.state.internal,
            g.acceleration,
            settings.fd_step,
        ) {
            Ok(j) => j,
            Err(e) => {
                failure = fail(e.to_string());
                break;
            }
        };
        counts.factorizations += jac.factorizations + 1;
        counts.back_substitutions += jac.back_substitutions + 1;
        let m = 3 * (n - 1);
        let r = DVector::<f64>::from_iterator(
            m,
            (1..n).flat_map(|i| {
                let (x, y) = (current.state.positions[i], g.goal[i]);
                [y[0] - x[0], y[1] - x[1], y[2] - x[2]]
            }),
        );
        let Some(step) = gauss_newton_step(&jac.jacobian, &r) else {
            failure = fail("singular Jacobian".into());
            break;
        };
        // Line search on |r|²: along the Newton step, |r(α)|² ≈ (1 - α)² |r|².
        let trial_of = |step: &DVector<f64>, alpha: f64| -> Vec<[f64; 3]> {
            (0..n)
                .map(|i| {
                    if i == 0 {
                        rest[0]
                    } else {
                        let k = 3 * (i - 1);
                        [
                            rest[i][0] + alpha * step[k],
                            rest[i][1] + alpha * step[k + 1],
                            rest[i][2] + alpha * step[k + 2],
                        ]
                    }
                })
                .collect()
        };
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..=settings.max_line_search_steps {
            let trial = trial_of(&step, alpha);
            // A trial the settle rejects (a rest segment of zero length, say) is a failed trial.
            if let Ok(s) = settle(&trial, Some(&current), &mut counts)
                && s.report.status.is_converged()
            {
                let (res, sq) = residual_of(&s);
                if sq <= (1.0 - 2.0 * settings.armijo * alpha) * squared {
                    accepted = Some((trial, s, res, sq));
                    break;
                }
            }
            alpha *= 0.5;
        }
        // Where no rest shape reaches the goal (or J is a poor model of S), the Newton step is
        // no descent direction for |r|²: fall back to damped (Levenberg–Marquardt) steps, which
        // are, and which tend to the gradient direction as the damping grows.
        if accepted.is_none() {
            let jt = jac.jacobian.transpose();
            let normal = &jt * &jac.jacobian;
            let gradient = &jt * &r;
            let scale = (0..m).map(|i| normal[(i, i)]).sum::<f64>() / m as f64;
            for damping in [1e-4, 1e-2, 1.0, 1e2] {
                let mut a = normal.clone();
                for i in 0..m {
                    a[(i, i)] += damping * scale;
                }
                counts.factorizations += 1;
                counts.back_substitutions += 1;
                let Some(ch) = a.cholesky() else { continue };
                let step = ch.solve(&gradient);
                let trial = trial_of(&step, 1.0);
                if let Ok(s) = settle(&trial, Some(&current), &mut counts)
                    && s.report.status.is_converged()
                {
                    let (res, sq) = residual_of(&s);
                    if sq < squared {
                        accepted = Some((trial, s, res, sq));
                        break;
                    }
                }
            }
        }
        match accepted {
            Some((trial, s, res, sq)) => {
                rest = trial;
                current = s;
                residual = res;
                squared = sq;
                history.push(res);
                let k = settings.stall_iterations as usize;
                if history.len() > k && res > 0.5 * history[history.len() - 1 - k] {
                    stalled = Some(format!(
                        "stalled at residual {residual:.1e} L: less than halved in {k} \
                         iterations"
                    ));
                    break;
                }
            }
            None => {
                stalled = Some(format!(
                    "stalled at residual {residual:.1e} L: no decrease along the Gauss–Newton \
                     step or damped steps at iteration {iterations}"
                ));
                break;
            }
        }
    }
    let outcome = if failure.is_some() {
        BaselineOutcome::Failed
    } else if residual <= settings.tolerance {
        BaselineOutcome::Converged
    } else {
        failure = Some(stalled.unwrap_or_else(|| {
            format!(
                "iteration cap {} reached at residual {residual:.1e} L",
                settings.max_iterations
            )
        }));
        BaselineOutcome::Inexact
    };
    Ok((
        rest,
        StrandBaselineReport {
            strand: g.strand,
            outcome,
            residual,
            iterations,
            settle_calls: counts.settles,
            solver_iterations: counts.solver_iterations,
            factorizations: counts.factorizations,
            back_substitutions: counts.back_substitutions,
            positions_strain_error: 0.0,
            positions_residual: 0.0,
            rest_twist: 0.0,
            message: failure,
        },
    ))
}

/// `ΔX` with `J ΔX = r`: LU, or damped normal equations when `J` is (numerically) singular.
pub(crate) fn gauss_newton_step(j: &DMatrix<f64>, r: &DVector<f64>) -> Option<DVector<f64>> {
    if let Some(x) = j.clone().lu().solve(r)
        && x.iter().all(|v| v.is_finite())
    {
        return Some(x);
    }
    let jt = j.transpose();
    let mut normal = &jt * j;
    let scale = (0..normal.nrows())
        .map(|i| normal[(i, i)])
        .fold(0.0, f64::max);
    let mut damping = 1e-10 * scale;
    let rhs = &jt * r;
    for _ in 0..8 {
        let mut a = normal.clone();
        for i in 0..a.nrows() {
            a[(i, i)] += damping;
        }
        if let Some(ch) = a.cholesky() {
            let x = ch.solve(&rhs);
            if x.iter().all(|v| v.is_finite()) {
                return Some(x);
            }
        }
        damping *= 100.0;
    }
    normal.fill(0.0);
    None
}
