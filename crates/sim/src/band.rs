//! A symmetric banded matrix: the Hessian of one strand in a DOF ordering along the strand.

/// Symmetric matrix with entries only within `bandwidth` of the diagonal (`|i - j| <= bandwidth`).
///
/// Stores the upper band column by column: entry `(i, j)` with `i <= j` lives at
/// `data[j * (bandwidth + 1) + (bandwidth - (j - i))]`. Models add element Hessians with
/// [`Band::add`]; the Newton solver copies the band into a fixed faer sparsity pattern.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    n: usize,
    bandwidth: usize,
    data: Vec<f64>,
}

impl Band {
    /// A zero `n × n` band matrix of the given half-bandwidth.
    pub fn zeros(n: usize, bandwidth: usize) -> Band {
        Band {
            n,
            bandwidth,
            data: vec![0.0; n * (bandwidth + 1)],
        }
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Half-bandwidth.
    pub fn bandwidth(&self) -> usize {
        self.bandwidth
    }

    /// Multiply every entry by `f`.
    pub fn scale(&mut self, f: f64) {
        self.data.iter_mut().for_each(|v| *v *= f);
    }

    /// Set every entry to zero, keeping the shape.
    pub fn clear(&mut self) {
        self.data.iter_mut().for_each(|v| *v = 0.0);
    }

    #[inline]
    fn slot(&self, i: usize, j: usize) -> usize {
        let (i, j) = if i <= j { (i, j) } else { (j, i) };
        debug_assert!(
            j - i <= self.bandwidth,
            "entry ({i}, {j}) outside the band {}",
            self.bandwidth
        );
        j * (self.bandwidth + 1) + (self.bandwidth - (j - i))
    }

    /// Entry `(i, j)` (symmetric: `(j, i)` is the same entry).
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (lo, hi) = if i <= j { (i, j) } else { (j, i) };
        if hi - lo > self.bandwidth {
            return 0.0;
        }
        self.data[self.slot(i, j)]
    }

    /// Add `v` to the symmetric pair `(i, j)` and `(j, i)` (once, since they are one entry).
    #[inline]
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let s = self.slot(i, j);
        self.data[s] += v;
    }

    /// Add a dense symmetric element matrix `m` (row-major, `dofs.len()²` entries) at the global
    /// DOFs `dofs`. Only the upper triangle of the global matrix is touched, so an element entry
    /// `(a, b)` with `dofs[a] <= dofs[b]` is added once.
    pub fn add_element(&mut self, dofs: &[usize], m: &[f64]) {
        let k = dofs.len();
        debug_assert_eq!(m.len(), k * k);
        for a in 0..k {
            for b in 0..k {
                if dofs[a] < dofs[b] || (dofs[a] == dofs[b] && a == b) {
                    self.add(dofs[a], dofs[b], m[a * k + b]);
                } else if dofs[a] == dofs[b] && a < b {
                    // Two element DOFs mapped to one global DOF: both off-diagonal terms land on
                    // the diagonal.
                    self.add(dofs[a], dofs[b], m[a * k + b] + m[b * k + a]);
                }
            }
        }
    }

    /// Add the upper triangle of a dense symmetric `k × k` element matrix `m` (row-major) at the
    /// consecutive DOFs `base..base + k` (`k - 1` must not exceed the bandwidth). The fast path
    /// of [`Band::add_element`] for stencils of consecutive DOFs: each column is one run of the
    /// storage.
    #[inline]
    pub fn add_block(&mut self, base: usize, k: usize, m: &[f64]) {
        assert!(
            k == 0 || k - 1 <= self.bandwidth,
            "block of {k} wider than the band"
        );
        assert!(
            m.len() >= k * k && base + k <= self.n,
            "block outside the matrix"
        );
        for q in 0..k {
            let j = base + q;
            // Entry (i, j), i <= j, lives at j (bw + 1) + bw - j + i.
            let col = j * (self.bandwidth + 1) + self.bandwidth - j;
            let run = &mut self.data[col + base..=col + j];
            for (p, slot) in run.iter_mut().enumerate() {
                *slot += m[p * k + q];
            }
        }
    }

    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.n {
            let lo = j.saturating_sub(self.bandwidth);
            for i in lo..=j {
                let v = self.data[self.slot(i, j)];
                y[i] += v * x[j];
                if i != j {
                    y[j] += v * x[i];
                }
            }
        }
    }

    /// The quadratic form `xᵀ A x` and its rounding scale `|x|ᵀ |A| |x|` (entrywise absolute
    /// values): the computed `xᵀ A x` is within a small multiple of `ε |x|ᵀ|A||x|` of the exact
    /// one, so a curvature is numerically signed only beyond that (see
    /// `newton::stability`). Both are exactly zero for `x = 0`.
    pub fn quadratic_form(&self, x: &[f64]) -> (f64, f64) {
        let mut form = 0.0;
        let mut scale = 0.0;
        for j in 0..self.n {
            let lo = j.saturating_sub(self.bandwidth);
            for i in lo..=j {
                let v = self.data[self.slot(i, j)];
                let w = if i == j { 1.0 } else { 2.0 };
                form += w * v * x[i] * x[j];
                scale += w * (v * x[i] * x[j]).abs();
            }
        }
        (form, scale)
    }

    /// The raw upper-band storage (see the type's documentation for the layout).
    pub fn raw(&self) -> &[f64] {
        &self.data
    }
}
