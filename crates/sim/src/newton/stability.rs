//! Stability at a stationary point, and the escape from a saddle.

use preload_settle::StrandReport;

use super::NewtonSettle;
use super::iterate::Strand;
use crate::band::Band;
use crate::linsolve::{FactorError, Inertia, LdltWorkspace, ReducedPattern};
use crate::model::RodModel;
use crate::strand::Iterate;

/// Inverse iterations refining the LDLᵀ pivot direction of a saddle escape.
const INVERSE_ITERATIONS: usize = 8;

/// How the exact Hessian at a stationary point looks.
pub(super) enum Stability {
    /// No negative pivot (positive definite or semi-definite within the pivot tolerance).
    Stable,
    /// A negative pivot: the point is a saddle (or a maximum).
    Indefinite,
}

/// The outcome of a saddle escape.
pub(super) enum Escape {
    /// A step along negative curvature was taken.
    Moved,
    /// The dense eigenvalues show no negative curvature after all.
    Stable,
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

impl<M: RodModel> NewtonSettle<M> {
    /// Whether the exact Hessian (in `band`, with factorisation result `exact`) has a negative
    /// eigenvalue.
    pub(super) fn stability(
        &self,
        pattern: &ReducedPattern,
        ws: &mut LdltWorkspace,
        band: &Band,
        exact: Result<Inertia, FactorError>,
        report: &mut StrandReport,
    ) -> Stability {
        let set = &self.settings;
        match exact {
            Ok(inertia) if inertia.negative == 0 => Stability::Stable,
            Ok(_) => {
                // Leave the exact factorisation in `ws` for the escape direction.
                ws.load(pattern, band, 0.0);
                report.factorizations += 1;
                let _ = ws.factor(pattern, set.pivot_tolerance);
                Stability::Indefinite
            }
            Err(_) => {
                // Singular: decide with a tiny shift whether a negative pivot hides behind the
                // zero one.
                ws.load(pattern, band, 0.0);
                let shift = set.pivot_tolerance * ws.max_abs_diagonal(pattern);
                ws.load(pattern, band, shift);
                report.factorizations += 1;
                match ws.factor(pattern, set.pivot_tolerance) {
                    Ok(i) if i.negative == 0 => Stability::Stable,
                    _ => Stability::Indefinite,
                }
            }
        }
    }

    /// A direction of negative curvature of the exact Hessian in `band`, over the free DOFs
    /// (the LDLᵀ of `ws` holds a factorisation of it, possibly shifted, with a negative pivot);
    /// `Err` with the outcome when there is none ([`Escape::Stable`]) or none was found.
    pub(super) fn escape_direction(
        &self,
        st: &Strand<'_, M>,
        ws: &mut LdltWorkspace,
        band: &Band,
        report: &mut StrandReport,
    ) -> Result<Vec<f64>, Escape> {
        let set = &self.settings;
        let pattern = st.pattern;
        let free = pattern.free_dofs();
        let nf = free.len();
        let direction = if nf <= set.dense_eigen_limit {
            let mut m = nalgebra::DMatrix::<f64>::zeros(nf, nf);
            for (a, &da) in free.iter().enumerate() {
                for (b, &db) in free.iter().enumerate() {
                    m[(a, b)] = band.get(da, db);
                }
            }
            let norm = m.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let eig = nalgebra::SymmetricEigen::new(m);
            let (k, lambda) = eig.eigenvalues.iter().copied().enumerate().fold(
                (0, f64::INFINITY),
                |b, (i, v)| if v < b.1 { (i, v) } else { b },
            );
            // Eigenvalues are accurate to about ε‖H‖: anything above that is not negative.
            if lambda.is_nan() || lambda >= -1e3 * f64::EPSILON * norm {
                return Err(Escape::Stable);
            }
            eig.eigenvectors.column(k).iter().copied().collect()
        } else {
            // The factor in `ws` has a negative pivot (that is why we are here).
            let Ok(inertia) = ws.factor(pattern, set.pivot_tolerance) else {
                return Err(Escape::Failed);
            };
            report.factorizations += 1;
            let Some(mut v) = ws.pivot_direction(pattern, inertia.min_index) else {
                return Err(Escape::Failed);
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
