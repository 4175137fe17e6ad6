//! The banded Cholesky of `preload-math` with the QP's pivot rule: definiteness tests and exact
//! solves on the free DOFs.

use preload_math::band_cholesky::BandCholesky;
use preload_sim::Band;

/// The Cholesky factor `L` of a symmetric positive definite band matrix, `A = L Lᵀ`, of
/// half-bandwidth `bw`, over compressed indices `0..n`.
pub(crate) struct BandFactor(BandCholesky);

impl BandFactor {
    /// Factor the matrix whose entry `(i, j)`, `i >= j`, `i - j <= bw`, is `entry(i, j)`.
    ///
    /// Returns `None` unless every pivot `d_k` exceeds `pivot_tolerance · |A_kk|` (the matrix is
    /// then positive definite, as far as f64 can tell).
    pub(crate) fn new(
        n: usize,
        bw: usize,
        entry: impl Fn(usize, usize) -> f64,
        pivot_tolerance: f64,
    ) -> Option<BandFactor> {
        let min_pivot = |k| pivot_tolerance * entry(k, k).abs();
        BandCholesky::factor(n, bw, &entry, min_pivot).map(BandFactor)
    }

    /// The factor of `band` restricted to the rows and columns `free` (sorted), plus
    /// `extra(a, b)` on compressed indices. Restricting a band matrix to a subset of its indices
    /// keeps it banded with at most the same half-bandwidth.
    pub(crate) fn of_band(
        band: &Band,
        free: &[usize],
        extra: impl Fn(usize, usize) -> f64,
        pivot_tolerance: f64,
    ) -> Option<BandFactor> {
        BandFactor::new(
            free.len(),
            band.bandwidth(),
            |i, j| band.get(free[i], free[j]) + extra(i, j),
            pivot_tolerance,
        )
    }

    /// Solve `A x = b` in place.
    pub(crate) fn solve_in_place(&self, x: &mut [f64]) {
        self.0.solve_in_place(x);
    }
}
/// Whether `band` restricted to `free` is positive definite (see [`BandFactor::new`]).
#[cfg(test)]
pub(crate) fn is_positive_definite(band: &Band, free: &[usize], pivot_tolerance: f64) -> bool {
    BandFactor::of_band(band, free, |_, _| 0.0, pivot_tolerance).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tridiagonal(n: usize, diag: f64, off: f64) -> Band {
        let mut b = Band::zeros(n, 2);
        for i in 0..n {
            b.add(i, i, diag);
            if i + 1 < n {
                b.add(i, i + 1, off);
            }
        }
        b
    }

    #[test]
    fn detects_definiteness_of_a_tridiagonal_matrix() {
        // Eigenvalues of tridiag(-1, d, -1) of size n are d - 2 cos(kπ/(n+1)).
        let n = 10;
        let free: Vec<usize> = (0..n).collect();
        let lowest = 2.0 * (std::f64::consts::PI / (n as f64 + 1.0)).cos();
        assert!(is_positive_definite(
            &tridiagonal(n, lowest + 1e-6, -1.0),
            &free,
            1e-12
        ));
        assert!(!is_positive_definite(
            &tridiagonal(n, lowest - 1e-6, -1.0),
            &free,
            1e-12
        ));
    }

    #[test]
    fn restriction_and_extra_terms_are_honoured() {
        // An indefinite entry on an excluded index does not count; an added diagonal does.
        let mut b = tridiagonal(5, 2.0, -1.0);
        b.add(2, 2, -10.0);
        let all: Vec<usize> = (0..5).collect();
        assert!(!is_positive_definite(&b, &all, 1e-12));
        assert!(is_positive_definite(&b, &[0, 1, 3, 4], 1e-12));
        let extra = |i: usize, j: usize| if i == 2 && j == 2 { 10.0 } else { 0.0 };
        assert!(BandFactor::of_band(&b, &all, extra, 1e-12).is_some());
    }

    #[test]
    fn solves_a_band_system_exactly() {
        // A pentadiagonal SPD matrix with a gap in the free set (fill-in inside the band).
        let n = 12;
        let mut b = Band::zeros(n, 2);
        for i in 0..n {
            b.add(i, i, 6.0 + i as f64 * 0.1);
            if i + 1 < n {
                b.add(i, i + 1, -1.5);
            }
            if i + 2 < n {
                b.add(i, i + 2, 0.7);
            }
        }
        let free: Vec<usize> = (0..n).filter(|&i| i != 4).collect();
        let f = BandFactor::of_band(&b, &free, |_, _| 0.0, 1e-12).expect("SPD");
        let x_true: Vec<f64> = (0..free.len()).map(|i| (i as f64 * 0.7).sin()).collect();
        let mut rhs = vec![0.0; free.len()];
        for (a, r) in rhs.iter_mut().enumerate() {
            *r = (0..free.len())
                .map(|c| b.get(free[a], free[c]) * x_true[c])
                .sum();
        }
        f.solve_in_place(&mut rhs);
        for (x, t) in rhs.iter().zip(&x_true) {
            assert!((x - t).abs() < 1e-13, "{x} vs {t}");
        }
    }
}
