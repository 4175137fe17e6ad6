//! A banded Cholesky factorisation `A = L Lᵀ` with exact solves.
//!
//! Strand Hessians are banded in the rod models' DOF orderings, so the factorisation costs
//! `O(n b²)` and a solve `O(n b)` for half-bandwidth `b`. The matrix is given by a function of
//! its lower-triangle entries, so a caller can factor a band matrix restricted to a DOF subset
//! (restriction keeps the band: removing rows and columns only brings entries closer to the
//! diagonal), a transformed matrix or a sum of matrices without assembling it.
//!
//! The order of operations is fixed (each entry `L(i, j)` is `A(i, j)` minus the products
//! `L(i, k) L(j, k)` for increasing `k`, the forward solve subtracts one sum, the backward solve
//! subtracts term by term): the baselines' snapshot tests depend on it bitwise.

/// The Cholesky factor `L` of a symmetric positive definite band matrix, `A = L Lᵀ`.
#[derive(Debug, Clone)]
pub struct BandCholesky {
    n: usize,
    bandwidth: usize,
    /// `l[i * (bandwidth + 1) + (i - k)] = L(i, k)` for `i - bandwidth <= k <= i`.
    l: Vec<f64>,
}

impl BandCholesky {
    /// Factor the `n × n` matrix of half-bandwidth `bandwidth` whose entry `(i, j)`,
    /// `i >= j`, `i - j <= bandwidth`, is `entry(i, j)`.
    ///
    /// Returns `None` unless every pivot `d_i` (the square of `L(i, i)`) is finite and exceeds
    /// `min_pivot(i)`: the matrix is then positive definite, as far as f64 can tell. Callers
    /// choose the rule (relative to the pivot's own diagonal entry, or to the largest one).
    pub fn factor(
        n: usize,
        bandwidth: usize,
        entry: impl Fn(usize, usize) -> f64,
        min_pivot: impl Fn(usize) -> f64,
    ) -> Option<BandCholesky> {
        let w = bandwidth + 1;
        let mut l = vec![0.0; n * w];
        for i in 0..n {
            let lo = i.saturating_sub(bandwidth);
            for j in lo..=i {
                let mut s = entry(i, j);
                for k in lo..j {
                    s -= l[i * w + (i - k)] * l[j * w + (j - k)];
                }
                if j == i {
                    if !(s > min_pivot(i) && s.is_finite()) {
                        return None;
                    }
                    l[i * w] = s.sqrt();
                } else {
                    l[i * w + (i - j)] = s / l[j * w];
                }
            }
        }
        Some(BandCholesky { n, bandwidth, l })
    }

    /// The dimension `n`.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Solve `A x = b` in place (`b` has length [`BandCholesky::dim`]).
    pub fn solve_in_place(&self, b: &mut [f64]) {
        let (n, bw, w) = (self.n, self.bandwidth, self.bandwidth + 1);
        debug_assert_eq!(b.len(), n);
        // L y = b.
        for i in 0..n {
            let lo = i.saturating_sub(bw);
            let s: f64 = (lo..i).map(|k| self.l[i * w + (i - k)] * b[k]).sum();
            b[i] = (b[i] - s) / self.l[i * w];
        }
        // Lᵀ x = y.
        for i in (0..n).rev() {
            let hi = (i + bw).min(n - 1);
            let mut s = b[i];
            for (k, x) in b.iter().enumerate().take(hi + 1).skip(i + 1) {
                s -= self.l[k * w + (k - i)] * x;
            }
            b[i] = s / self.l[i * w];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric band matrix as a function, with `A(i, j) = A(j, i)`.
    fn symmetric(f: impl Fn(usize, usize) -> f64) -> impl Fn(usize, usize) -> f64 {
        move |i, j| if i >= j { f(i, j) } else { f(j, i) }
    }

    #[test]
    fn detects_definiteness_of_a_tridiagonal_matrix() {
        // Eigenvalues of tridiag(-1, d, -1) of size n are d - 2 cos(kπ/(n+1)).
        let n = 10;
        let lowest = 2.0 * (std::f64::consts::PI / (n as f64 + 1.0)).cos();
        let tridiagonal = |d: f64| move |i: usize, j: usize| if i == j { d } else { -1.0 };
        let relative = |d: f64| move |_: usize| 1e-12 * d;
        assert!(BandCholesky::factor(n, 1, tridiagonal(lowest + 1e-6), relative(lowest)).is_some());
        assert!(BandCholesky::factor(n, 1, tridiagonal(lowest - 1e-6), relative(lowest)).is_none());
    }

    #[test]
    fn rejects_non_finite_entries_and_small_pivots() {
        let nan = |i: usize, j: usize| if i == 1 && j == 1 { f64::NAN } else { 1.0 };
        assert!(BandCholesky::factor(3, 0, nan, |_| 0.0).is_none());
        let inf = |i: usize, j: usize| if i == j { f64::INFINITY } else { 0.0 };
        assert!(BandCholesky::factor(3, 0, inf, |_| 0.0).is_none());
        // [[1, 2], [2, 1]] is indefinite: the second pivot is 1 - 4 = -3.
        let indefinite = |i: usize, j: usize| if i == j { 1.0 } else { 2.0 };
        assert!(BandCholesky::factor(2, 1, indefinite, |_| 0.0).is_none());
        // The identity passes a floor below 1 and fails one at 1.
        let identity = |i: usize, j: usize| if i == j { 1.0 } else { 0.0 };
        assert!(BandCholesky::factor(4, 2, identity, |_| 0.999).is_some());
        assert!(BandCholesky::factor(4, 2, identity, |_| 1.0).is_none());
    }

    #[test]
    fn solves_a_band_system_exactly() {
        // A pentadiagonal SPD matrix.
        let n = 12;
        let a = symmetric(|i, j| match i - j {
            0 => 6.0 + i as f64 * 0.1,
            1 => -1.5,
            2 => 0.7,
            _ => 0.0,
        });
        let f = BandCholesky::factor(n, 2, &a, |_| 0.0).expect("SPD");
        assert_eq!(f.dim(), n);
        let x_true: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
        let mut b: Vec<f64> = (0..n)
            .map(|r| (0..n).map(|c| a(r, c) * x_true[c]).sum())
            .collect();
        f.solve_in_place(&mut b);
        for (x, t) in b.iter().zip(&x_true) {
            assert!((x - t).abs() < 1e-13, "{x} vs {t}");
        }
    }

    #[test]
    fn a_diagonal_matrix_solves_by_division() {
        let f = BandCholesky::factor(3, 1, |i, j| if i == j { 4.0 } else { 0.0 }, |_| 0.0).unwrap();
        let mut b = [2.0, -4.0, 8.0];
        f.solve_in_place(&mut b);
        assert_eq!(b, [0.5, -1.0, 2.0]);
    }
}
