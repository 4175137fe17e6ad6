//! Stability at a stationary point, and the escape from a saddle.
//!
//! # The verdict, and why it does not depend on units or on the stretch/bend ratio
//!
//! A stationary point is a saddle when the exact Hessian has a direction `v` of negative
//! curvature `vᵀHv < 0`. A strand is far stiffer in stretch than in bending (`EA L²/EI =
//! 4 (L/r)²`: 4·10⁴ to 4·10¹⁰ for L/r from 10² to 10⁵, real hair about 10⁷–10⁹), so every *matrix-wide* scale (`‖H‖`, the largest diagonal entry) is a
//! stretch scale, while the curvature of a buckling mode is a bending scale: a tolerance
//! relative to such a scale (the former test `λ_min ≥ −1e3 ε ‖H‖` on the dense eigenvalue)
//! called an upright column a few percent above Greenhill's load stable from `L/r ≈ 10⁴` on.
//! Instead every candidate direction is judged against **its own** rounding level: the computed
//! `vᵀHv` differs from the exact one by a small multiple of `ε |v|ᵀ|H||v|` (entrywise absolute
//! values), and that scale contains only the entries the mode touches — a transverse mode of an
//! upright column touches bending entries, not the stretch ones along the column. The ratio
//! `vᵀHv / (ε |v|ᵀ|H||v|)` is dimensionless, invariant under a change of units and under
//! scaling `v`, and along a bending mode independent of the stretch stiffness: a negative
//! curvature counts when it is below `−CURVATURE_NOISE` (a *certificate*: the direction exists;
//! an inaccurate candidate can only miss a saddle, never invent one).
//!
//! Candidates: the LDLᵀ pivot direction `L⁻ᵀ e_k` of the most negative pivot (`vᵀHv = D_k`; by
//! Sylvester a negative eigenvalue shows as a negative pivot), also when that pivot is within
//! the pivot tolerance of zero (relative to `|A_kk|`, which for a strand that is not along an
//! axis is a stretch scale too), and, up to [`super::NewtonSettings::dense_eigen_limit`] free
//! DOFs, the dense eigenvector of the smallest eigenvalue. Neither needs a factorisation beyond
//! the iteration's own (the pivot modification of the Newton step changes `D`, not `L`).
//!
//! The limit is f64 itself: the Hessian is assembled in world coordinates, so for a strand
//! *not* along an axis each stretch entry carries a rounding error `ε EA/l` that does not cancel
//! along a transverse mode; its curvature is then resolved only to about `ε` times the stretch
//! scale (measured: a column tilted off every axis at `L/r = 10⁵` and qL³/EI = 7.9 has
//! `vᵀHv ≈ −10 ε |v|ᵀ|H||v|`, the same size as the rounding noise of a symmetry's zero mode;
//! at `L/r = 10⁴` it is `−1000`, and it falls as `(L/r)⁻²`). Such a saddle is not certified and
//! the point counts as stable: the check misses what f64 cannot resolve, it invents nothing.
//! Strands along an axis (the vertical columns of the tests) have no such rounding, and their
//! ratio is the same at every L/r. The QP backend without active contacts uses this verdict
//! too ([`stability_verdict`]), so the backends agree.

use preload_settle::StrandReport;

use super::iterate::Strand;
use super::{NewtonSettings, NewtonSettle};
use crate::band::Band;
use crate::linsolve::{FactorError, Inertia, LdltWorkspace, ReducedPattern};
use crate::model::RodModel;
use crate::strand::Iterate;

/// Inverse iterations refining the LDLᵀ pivot direction of a saddle escape.
const INVERSE_ITERATIONS: usize = 8;

/// A curvature `vᵀHv` is negative when below `−CURVATURE_NOISE · ε |v|ᵀ|H||v|` (see the module
/// documentation). Measured: the zero modes of symmetries (the spin of a buckled column about
/// its clamp axis) come out within ±10 of zero at the buckled equilibria of both models, and
/// the saddles of upright columns within 0.07 of Greenhill's load (N = 31) at about −4·10⁷ for
/// every L/r from 10² to 10⁵; 100 leaves a factor 10 over that noise.
const CURVATURE_NOISE: f64 = 100.0;

/// How the exact Hessian at a stationary point looks: the verdict of the Newton backend (see
/// the `newton` module documentation, *Convergence*; the reasoning is at the top of
/// `newton/stability.rs`).
#[derive(Debug, Clone, PartialEq)]
pub enum Stability {
    /// No direction of negative curvature beyond rounding.
    Stable,
    /// A saddle (or a maximum).
    Indefinite {
        /// A direction over the free DOFs whose negative curvature is certified (below
        /// `−CURVATURE_NOISE = −100` in units of its rounding level).
        direction: Vec<f64>,
        /// Whether `direction` is the dense eigenvector of the smallest eigenvalue (else the
        /// most negative pivot's direction `L⁻ᵀ e_k`).
        eigenvector: bool,
    },
}

/// The outcome of a saddle escape.
pub(super) enum Escape {
    /// A step along negative curvature was taken.
    Moved,
    /// No direction or no step was found.
    Failed,
}

/// The free-DOF vector `v_free` scattered into a full DOF vector `v`, and `vᵀ H v` with `H`
/// the matrix in `band`.
fn curvature(band: &Band, free: &[usize], v_free: &[f64]) -> (Vec<f64>, f64) {
    let mut v = vec![0.0; band.dim()];
    for (&d, x) in free.iter().zip(v_free) {
        v[d] = *x;
    }
    let mut hv = vec![0.0; band.dim()];
    band.mul_vec(&v, &mut hv);
    let vhv: f64 = v.iter().zip(&hv).map(|(a, b)| a * b).sum();
    (v, vhv)
}

/// The curvature of the free-DOF direction `v_free` for the matrix in `band`, in units of its
/// own rounding level: `vᵀHv / (ε |v|ᵀ|H||v|)` (NaN for a zero or non-finite direction).
fn relative_curvature(band: &Band, free: &[usize], v_free: &[f64]) -> f64 {
    let mut v = vec![0.0; band.dim()];
    for (&d, x) in free.iter().zip(v_free) {
        v[d] = *x;
    }
    let (form, scale) = band.quadratic_form(&v);
    if scale > 0.0 && scale.is_finite() {
        form / (f64::EPSILON * scale)
    } else {
        f64::NAN
    }
}

/// Whether the free-DOF direction `v_free` has certified negative curvature for `band`.
fn certified_negative(band: &Band, free: &[usize], v_free: &[f64]) -> bool {
    relative_curvature(band, free, v_free) < -CURVATURE_NOISE
}

/// The eigenvector of the smallest eigenvalue of the free-DOF block of `band` (dense, nalgebra),
/// `None` if the eigenvalues are not finite.
fn lowest_eigenvector(band: &Band, free: &[usize]) -> Option<Vec<f64>> {
    let nf = free.len();
    let mut m = nalgebra::DMatrix::<f64>::zeros(nf, nf);
    for (a, &da) in free.iter().enumerate() {
        for (b, &db) in free.iter().enumerate() {
            m[(a, b)] = band.get(da, db);
        }
    }
    let eig = nalgebra::SymmetricEigen::new(m);
    let (k, lambda) =
        eig.eigenvalues
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |b, (i, v)| if v < b.1 { (i, v) } else { b },
            );
    if !lambda.is_finite() {
        return None;
    }
    Some(eig.eigenvectors.column(k).iter().copied().collect())
}

/// Whether the exact Hessian in `band` has a direction of negative curvature, as the module
/// documentation decides it; `ws` holds the factorisation `exact` of its free-DOF block
/// (possibly with modified pivots: the Newton step's modification changes `D`, not `L`).
/// Factorises again only to shift a singular matrix and, with `refactor_for_escape`, to leave
/// the exact factorisation in `ws` for the escape direction; `factorizations` counts them.
fn verdict(
    pattern: &ReducedPattern,
    ws: &mut LdltWorkspace,
    band: &Band,
    exact: Result<Inertia, FactorError>,
    set: &NewtonSettings,
    refactor_for_escape: bool,
    factorizations: &mut u32,
) -> Stability {
    let free = pattern.free_dofs();
    let inertia = match exact {
        // Every pivot positive (beyond rounding or not): by Sylvester no negative eigenvalue.
        Ok(inertia) if inertia.min_ratio >= 0.0 => return Stability::Stable,
        Ok(inertia) => inertia,
        Err(_) => {
            // Singular: decide with a tiny shift whether a negative pivot hides behind the zero
            // one (its direction is then judged on the unshifted matrix).
            ws.load(pattern, band, 0.0);
            let shift = set.pivot_tolerance * ws.max_abs_diagonal(pattern);
            ws.load(pattern, band, shift);
            *factorizations += 1;
            return match ws.factor(pattern, set.pivot_tolerance) {
                Ok(i) if i.min_ratio >= 0.0 => Stability::Stable,
                Ok(i) => match ws.pivot_direction(pattern, i.min_index) {
                    Some(direction) if certified_negative(band, free, &direction) => {
                        Stability::Indefinite {
                            direction,
                            eigenvector: false,
                        }
                    }
                    _ => dense_verdict(band, free, set),
                },
                Err(_) => dense_verdict(band, free, set),
            };
        }
    };
    let pivot = ws
        .pivot_direction(pattern, inertia.min_index)
        .filter(|v| certified_negative(band, free, v));
    let verdict = match pivot {
        Some(direction) => Stability::Indefinite {
            direction,
            eigenvector: false,
        },
        // A clearly negative pivot whose direction is not certified: ask the lowest eigenvector
        // (a near-zero pivot alone is not worth a dense eigensolve).
        None if inertia.negative > 0 => dense_verdict(band, free, set),
        None => Stability::Stable,
    };
    if refactor_for_escape && matches!(verdict, Stability::Indefinite { .. }) {
        ws.load(pattern, band, 0.0);
        *factorizations += 1;
        let _ = ws.factor(pattern, set.pivot_tolerance);
    }
    verdict
}

/// The verdict of the dense eigenvector of the smallest eigenvalue (systems up to
/// `dense_eigen_limit` free DOFs; larger ones count as stable here).
fn dense_verdict(band: &Band, free: &[usize], set: &NewtonSettings) -> Stability {
    if free.len() > set.dense_eigen_limit {
        return Stability::Stable;
    }
    match lowest_eigenvector(band, free) {
        Some(direction) if certified_negative(band, free, &direction) => Stability::Indefinite {
            direction,
            eigenvector: true,
        },
        _ => Stability::Stable,
    }
}

/// The Newton backend's stability verdict on the exact Hessian `band` of a stationary point
/// with the DOFs `fixed` held (see [`Stability`]), for another backend to reach the same
/// verdict: the QP backend without active contacts uses it. Factorises the free-DOF block
/// (counted in `factorizations`: one factorisation, two for an exactly singular matrix).
/// `None` when the sparse symbolic analysis fails.
pub fn stability_verdict(
    band: &Band,
    fixed: &[usize],
    settings: &NewtonSettings,
    factorizations: &mut u32,
) -> Option<Stability> {
    let pattern = ReducedPattern::new(band.dim(), band.bandwidth(), fixed)?;
    let mut ws = LdltWorkspace::new(&pattern);
    ws.load(&pattern, band, 0.0);
    *factorizations += 1;
    let exact = ws.factor(&pattern, settings.pivot_tolerance);
    Some(verdict(
        &pattern,
        &mut ws,
        band,
        exact,
        settings,
        false,
        factorizations,
    ))
}

impl<M: RodModel> NewtonSettle<M> {
    /// Whether the exact Hessian (in `band`, with factorisation result `exact`; `ws` holds that
    /// factorisation, possibly with modified pivots) has a direction of negative curvature, as
    /// the module documentation decides it. Factorises again (counted) only to leave the exact
    /// factorisation in `ws` for the escape and to shift a singular matrix.
    pub(super) fn stability(
        &self,
        pattern: &ReducedPattern,
        ws: &mut LdltWorkspace,
        band: &Band,
        exact: Result<Inertia, FactorError>,
        report: &mut StrandReport,
    ) -> Stability {
        verdict(
            pattern,
            ws,
            band,
            exact,
            &self.settings,
            true,
            &mut report.factorizations,
        )
    }

    /// The direction of a saddle escape from the certified direction `certified` of
    /// [`Stability::Indefinite`] (over the free DOFs; `eigenvector` if it is the dense lowest
    /// eigenvector already; the LDLᵀ of `ws` holds the exact factorisation, possibly shifted):
    /// the eigenvector of the smallest eigenvalue for systems up to `dense_eigen_limit` DOFs
    /// when its negative curvature is certified too, else `certified`, refined by inverse
    /// iteration on larger systems. `Err` when no direction was found.
    pub(super) fn escape_direction(
        &self,
        st: &Strand<'_, M>,
        ws: &mut LdltWorkspace,
        band: &Band,
        certified: Vec<f64>,
        eigenvector: bool,
        report: &mut StrandReport,
    ) -> Result<Vec<f64>, Escape> {
        let set = &self.settings;
        let pattern = &*st.pattern;
        let free = pattern.free_dofs();
        let nf = free.len();
        let direction = if eigenvector {
            certified
        } else if nf <= set.dense_eigen_limit {
            match lowest_eigenvector(band, free) {
                Some(v) if certified_negative(band, free, &v) => v,
                _ => certified,
            }
        } else {
            // The factor in `ws` has a negative pivot (that is why we are here).
            let Ok(inertia) = ws.factor(pattern, set.pivot_tolerance) else {
                return Err(Escape::Failed);
            };
            report.factorizations += 1;
            let mut v = match ws.pivot_direction(pattern, inertia.min_index) {
                Some(v) if inertia.min_ratio < 0.0 => v,
                _ => certified,
            };
            // `L⁻ᵀ e_k` has negative curvature but may be far from the lowest mode; refine it
            // by inverse iteration with the shift 2 vᵀHv/vᵀv (below the curvature found, so the
            // iteration is drawn to the most negative eigenvalues).
            let rayleigh =
                |v: &[f64]| curvature(band, free, v).1 / v.iter().map(|x| x * x).sum::<f64>();
            let shift = 2.0 * rayleigh(&v);
            if shift < 0.0 {
                ws.load(pattern, band, -shift);
                report.factorizations += 1;
                if ws.factor(pattern, set.pivot_tolerance).is_ok() {
                    for _ in 0..INVERSE_ITERATIONS {
                        let mut w = v.clone();
                        if !ws.solve_in_place(pattern, &mut w) {
                            break;
                        }
                        let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
                        if !(norm.is_finite() && norm > 0.0) {
                            break;
                        }
                        w.iter_mut().for_each(|x| *x /= norm);
                        if rayleigh(&w) >= 0.0 {
                            break;
                        }
                        v = w;
                    }
                }
            }
            v
        };
        Ok(direction)
    }

    /// Leave a saddle along `direction` (over the free DOFs, of negative curvature for the
    /// exact Hessian in `band`) with a line search on the energy.
    pub(super) fn escape_along(
        &self,
        st: &Strand<'_, M>,
        band: &Band,
        it: &mut Iterate<M::Frames>,
        direction: &[f64],
        report: &mut StrandReport,
    ) -> Escape {
        let set = &self.settings;
        let free = st.pattern.free_dofs();
        let n_dofs = it.q.len();
        let (mut v, curvature) = curvature(band, free, direction);
        if curvature.is_nan() || curvature >= 0.0 {
            return Escape::Failed;
        }
        // Downhill sign; at an exact saddle the gradient is rounding noise, so break the tie by
        // making the largest component positive (deterministic).
        let slope: f64 = v.iter().zip(&it.grad).map(|(a, b)| a * b).sum();
        let largest = v
            .iter()
            .copied()
            .fold(0.0, |b: f64, x| if x.abs() > b.abs() { x } else { b });
        let flip = if slope.abs() > 0.0 && slope.abs() > 1e-12 * curvature.abs() {
            slope > 0.0
        } else {
            largest < 0.0
        };
        if flip {
            v.iter_mut().for_each(|x| *x = -*x);
        }
        let slope = -slope.abs();
        let moved = st.max_displacement(&v);
        if moved.is_nan() || moved <= 0.0 {
            return Escape::Failed;
        }
        let mut alpha = set.escape_step * st.length / moved;
        let model = st.model;
        let mut trial = vec![0.0; n_dofs];
        for _ in 0..=set.max_line_search_steps {
            for ((t, q), d) in trial.iter_mut().zip(&it.q).zip(&v) {
                *t = q + alpha * d;
            }
            let frames = model.transport_frames(&st.rest, &it.frames, &it.q, &trial);
            let e = st.energy(&frames, &trial);
            let predicted = alpha * slope + 0.5 * alpha * alpha * curvature;
            if e.is_finite() && e < it.energy && e <= it.energy + set.armijo * predicted {
                let mut g = vec![0.0; n_dofs];
                st.accept(it, &mut trial, &mut g, frames);
                return Escape::Moved;
            }
            alpha *= set.backtrack;
            report.line_search_steps += 1;
        }
        Escape::Failed
    }
}
