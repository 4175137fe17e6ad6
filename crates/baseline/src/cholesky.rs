//! The banded Cholesky of `preload-math` on a strand Hessian restricted to its free DOFs.
//!
//! Strand Hessians are banded in the models' DOF orderings (half-bandwidth 10 for DER, 11 for
//! mass-spring), so the factorisation costs `O(n b²)` and a solve `O(n b)`: the adjoint solves
//! one right-hand side per rest coordinate, and a dense factorisation would dominate its cost.

use preload_math::band_cholesky::BandCholesky;
use preload_sim::Band;

/// Factor `band` restricted to the sorted DOFs `free` (the reduced matrix keeps the band:
/// removing rows and columns only brings entries closer to the diagonal). `None` when a pivot
/// is not positive (relative to the largest diagonal entry), i.e. the matrix is not positive
/// definite, or on non-finite values.
pub(crate) fn factor_free(band: &Band, free: &[usize]) -> Option<BandCholesky> {
    let max_diag = free
        .iter()
        .map(|&d| band.get(d, d).abs())
        .fold(0.0, f64::max);
    let floor = 1e-14 * max_diag;
    // `Band::get` is zero beyond the band of the full matrix.
    BandCholesky::factor(
        free.len(),
        band.bandwidth(),
        |i, j| band.get(free[i], free[j]),
        |_| floor,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_reduced_band_system() {
        let n = 12;
        let bw = 3;
        let mut band = Band::zeros(n, bw);
        for i in 0..n {
            band.add(i, i, 10.0 + i as f64);
            for d in 1..=bw {
                if i + d < n {
                    band.add(i, i + d, 1.0 / (d as f64 + i as f64 * 0.1));
                }
            }
        }
        let free: Vec<usize> = (0..n).filter(|i| i % 5 != 0).collect();
        let f = factor_free(&band, &free).unwrap();
        let x: Vec<f64> = (0..free.len()).map(|i| (i as f64).sin()).collect();
        let mut b = vec![0.0; free.len()];
        for (a, &da) in free.iter().enumerate() {
            for (c, &dc) in free.iter().enumerate() {
                b[a] += band.get(da, dc) * x[c];
            }
        }
        f.solve_in_place(&mut b);
        for (u, v) in b.iter().zip(&x) {
            assert!((u - v).abs() < 1e-13, "{u} {v}");
        }
    }

    #[test]
    fn rejects_an_indefinite_matrix() {
        let mut band = Band::zeros(3, 1);
        band.add(0, 0, 1.0);
        band.add(1, 1, 1.0);
        band.add(2, 2, 1.0);
        band.add(0, 1, 2.0);
        assert!(factor_free(&band, &[0, 1, 2]).is_none());
    }
}
