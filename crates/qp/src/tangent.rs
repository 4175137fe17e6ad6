//! Exact solves of the equality-constrained QP on an active set, by a null-space method that
//! keeps the band structure.
//!
//! With the active contact rows `n_k · Δx_v = −φ_k` of a vertex `v` (one to three independent
//! normals), its displacement is written in a local orthonormal basis `Q_v = [normals | tangents]`:
//! the normal coordinates are fixed by the constraints and only the tangent ones stay free.
//! `Q` is block diagonal over vertices, so `Qᵀ H Q` is banded with the half-bandwidth grown by at
//! most 4, and the reduced system is solved by a banded Cholesky factorisation — the accuracy of
//! the Newton backend's direct solve, which an interior-point method does not reach on a
//! stiff rod. The multipliers then follow from the normal part of the stationarity condition.

use preload_sim::Band;

use crate::band_cholesky::BandFactor;

/// An active constraint: `normal · Δx_vertex = target`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ActiveRow {
    /// The vertex.
    pub vertex: usize,
    /// Unit outward normal `∇φ`.
    pub normal: [f64; 3],
    /// Required normal displacement `−φ`, m.
    pub target: f64,
}

/// The local basis of one constrained vertex.
struct Block {
    /// First DOF of the vertex.
    dof: usize,
    /// Basis columns `q_m` (unit, orthogonal); the first `normals` span the active normals.
    basis: [[f64; 3]; 3],
    normals: usize,
    /// `G[l][m] = n_l · q_m`, lower triangular (Gram–Schmidt).
    g: [[f64; 3]; 3],
    /// Indices into the active rows of this vertex's constraints, in order.
    rows: Vec<usize>,
}

/// The null-space coordinates of an active set.
pub(crate) struct TangentSpace {
    blocks: Vec<Block>,
    /// For each DOF: the block and the basis column it stands for.
    block_of: Vec<Option<(usize, usize)>>,
    /// The DOFs (reduced coordinates) left free: free DOFs minus the normal coordinates.
    free: Vec<usize>,
}

/// The solution of an equality-constrained QP.
pub(crate) struct Polished {
    /// The step, SI.
    pub dq: Vec<f64>,
    /// One multiplier per active row, N (positive pushes outward).
    pub multipliers: Vec<f64>,
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `v` less its projections on the orthonormal `columns` (one Gram–Schmidt step), and the
/// length of what is left.
fn orthogonal_part(mut v: [f64; 3], columns: &[[f64; 3]]) -> ([f64; 3], f64) {
    for q in columns {
        let p = dot(v, *q);
        for a in 0..3 {
            v[a] -= p * q[a];
        }
    }
    (v, dot(v, v).sqrt())
}

impl TangentSpace {
    /// The reduced coordinates for `free` DOFs (sorted) and the active rows, with vertex `i`'s
    /// coordinates at `vertex_dof(i)..+3`. `None` when a vertex's normals are (nearly)
    /// dependent or more than three.
    pub(crate) fn new(
        n_dofs: usize,
        free: &[usize],
        rows: &[ActiveRow],
        vertex_dof: impl Fn(usize) -> usize,
    ) -> Option<TangentSpace> {
        let mut blocks: Vec<Block> = Vec::new();
        let mut block_of_vertex = std::collections::BTreeMap::new();
        for (r, row) in rows.iter().enumerate() {
            let b = *block_of_vertex.entry(row.vertex).or_insert_with(|| {
                blocks.push(Block {
                    dof: vertex_dof(row.vertex),
                    basis: [[0.0; 3]; 3],
                    normals: 0,
                    g: [[0.0; 3]; 3],
                    rows: Vec::new(),
                });
                blocks.len() - 1
            });
            blocks[b].rows.push(r);
        }
        for block in &mut blocks {
            if block.rows.len() > 3 {
                return None;
            }
            // Gram–Schmidt on the normals, then complete the basis.
            let mut columns: Vec<[f64; 3]> = Vec::with_capacity(3);
            for &r in &block.rows {
                let n = rows[r].normal;
                let (v, len) = orthogonal_part(n, &columns);
                if !(len > 1e-6 * dot(n, n).sqrt()) {
                    return None;
                }
                columns.push([v[0] / len, v[1] / len, v[2] / len]);
            }
            block.normals = columns.len();
            for e in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                if columns.len() == 3 {
                    break;
                }
                let (v, len) = orthogonal_part(e, &columns);
                if len > 0.5 {
                    columns.push([v[0] / len, v[1] / len, v[2] / len]);
                }
            }
            if columns.len() != 3 {
                return None;
            }
            for (m, q) in columns.iter().enumerate() {
                block.basis[m] = *q;
            }
            for (l, &r) in block.rows.iter().enumerate() {
                for m in 0..block.normals {
                    block.g[l][m] = dot(rows[r].normal, block.basis[m]);
                }
            }
        }
        let mut block_of = vec![None; n_dofs];
        for (b, block) in blocks.iter().enumerate() {
            for m in 0..3 {
                block_of[block.dof + m] = Some((b, m));
            }
        }
        let reduced_free = free
            .iter()
            .copied()
            .filter(|&d| match block_of[d] {
                Some((b, m)) => m >= blocks[b].normals,
                None => true,
            })
            .collect();
        Some(TangentSpace {
            blocks,
            block_of,
            free: reduced_free,
        })
    }

    /// `(Q e_i)`: the DOFs and coefficients of reduced coordinate `i`.
    fn column(&self, i: usize) -> ([usize; 3], [f64; 3], usize) {
        match self.block_of[i] {
            Some((b, m)) => {
                let block = &self.blocks[b];
                let d = block.dof;
                ([d, d + 1, d + 2], block.basis[m], 3)
            }
            None => ([i, 0, 0], [1.0, 0.0, 0.0], 1),
        }
    }

    /// Entry `(i, j)` of `Qᵀ A Q`.
    fn transformed(&self, a: &Band, i: usize, j: usize) -> f64 {
        let (di, ci, ni) = self.column(i);
        let (dj, cj, nj) = self.column(j);
        let mut s = 0.0;
        for x in 0..ni {
            for y in 0..nj {
                s += ci[x] * cj[y] * a.get(di[x], dj[y]);
            }
        }
        s
    }

    /// `(Qᵀ w)_i`.
    fn project(&self, w: &[f64], i: usize) -> f64 {
        let (d, c, k) = self.column(i);
        (0..k).map(|x| c[x] * w[d[x]]).sum()
    }

    /// Factor `Qᵀ A Q` on the reduced free coordinates.
    pub(crate) fn factor(&self, a: &Band, pivot_tolerance: f64) -> Option<BandFactor> {
        // Within a vertex block the basis mixes 3 DOFs, so the band grows by at most 2 per side.
        let bw = a.bandwidth() + 4;
        BandFactor::new(
            self.free.len(),
            bw,
            |i, j| self.transformed(a, self.free[i], self.free[j]),
            pivot_tolerance,
        )
    }

    /// Minimise `½ Δqᵀ H Δq + gᵀ Δq` with the held DOFs at zero and the active rows met, given
    /// `factor` from [`TangentSpace::factor`] of `h`. Returns `None` if the result is not finite.
    pub(crate) fn solve(
        &self,
        h: &Band,
        factor: &BandFactor,
        grad: &[f64],
        rows: &[ActiveRow],
    ) -> Option<Polished> {
        let n = grad.len();
        // The normal coordinates from the constraints: G y_N = target (G lower triangular).
        let mut u0 = vec![0.0; n];
        let mut normal_coords = Vec::with_capacity(self.blocks.len());
        for block in &self.blocks {
            let mut y = [0.0; 3];
            for l in 0..block.normals {
                let mut s = rows[block.rows[l]].target;
                for (m, ym) in y.iter().enumerate().take(l) {
                    s -= block.g[l][m] * ym;
                }
                y[l] = s / block.g[l][l];
            }
            for (m, ym) in y.iter().enumerate().take(block.normals) {
                for a in 0..3 {
                    u0[block.dof + a] += ym * block.basis[m][a];
                }
            }
            normal_coords.push(y);
        }
        // Reduced system: (Qᵀ H Q)_ff y_f = −Qᵀ (g + H u0) on the free coordinates.
        let mut w = vec![0.0; n];
        h.mul_vec(&u0, &mut w);
        for (wi, gi) in w.iter_mut().zip(grad) {
            *wi += gi;
        }
        let mut y: Vec<f64> = self.free.iter().map(|&i| -self.project(&w, i)).collect();
        factor.solve_in_place(&mut y);
        let mut dq = u0;
        for (&i, yi) in self.free.iter().zip(&y) {
            let (d, c, k) = self.column(i);
            for x in 0..k {
                dq[d[x]] += c[x] * yi;
            }
        }
        // Multipliers: Σ λ_l n_l = (H Δq + g)_v, i.e. Gᵀ λ = Q_Nᵀ (H Δq + g)_v.
        let mut r = vec![0.0; n];
        h.mul_vec(&dq, &mut r);
        for (ri, gi) in r.iter_mut().zip(grad) {
            *ri += gi;
        }
        let mut multipliers = vec![0.0; rows.len()];
        for block in &self.blocks {
            let k = block.normals;
            let mut rhs = [0.0; 3];
            for (m, slot) in rhs.iter_mut().enumerate().take(k) {
                let q = block.basis[m];
                *slot = q[0] * r[block.dof] + q[1] * r[block.dof + 1] + q[2] * r[block.dof + 2];
            }
            // Gᵀ is upper triangular: back substitution.
            let mut lambda = [0.0; 3];
            for m in (0..k).rev() {
                let mut s = rhs[m];
                for (l, lam) in lambda.iter().enumerate().take(k).skip(m + 1) {
                    s -= block.g[l][m] * lam;
                }
                lambda[m] = s / block.g[m][m];
            }
            for (l, &row) in block.rows.iter().enumerate() {
                multipliers[row] = lambda[l];
            }
        }
        if dq.iter().chain(&multipliers).all(|v| v.is_finite()) {
            Some(Polished { dq, multipliers })
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-vertex, 6-DOF system with H = diag(1..6), one vertex pushed along (1,1,0)/√2.
    #[test]
    fn reproduces_a_hand_solved_projection() {
        let mut h = Band::zeros(6, 5);
        for i in 0..6 {
            h.add(i, i, (i + 1) as f64);
        }
        let g = [-1.0, -1.0, -1.0, -2.0, 0.5, 0.0];
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let rows = [ActiveRow {
            vertex: 1,
            normal: [s, s, 0.0],
            target: 0.1,
        }];
        let free: Vec<usize> = (0..6).collect();
        let space = TangentSpace::new(6, &free, &rows, |i| 3 * i).unwrap();
        let factor = space.factor(&h, 1e-12).unwrap();
        let p = space.solve(&h, &factor, &g, &rows).unwrap();
        // Vertex 0 is unconstrained: Δq = -g / h.
        for (i, (dq, gi)) in p.dq.iter().zip(&g).take(3).enumerate() {
            assert!((dq + gi / (i + 1) as f64).abs() < 1e-14);
        }
        // Vertex 1 meets its row and the stationarity H Δq + g = λ n holds.
        let (x, y, z) = (p.dq[3], p.dq[4], p.dq[5]);
        assert!((s * x + s * y - 0.1).abs() < 1e-14);
        let lambda = p.multipliers[0];
        assert!((4.0 * x + g[3] - lambda * s).abs() < 1e-13);
        assert!((5.0 * y + g[4] - lambda * s).abs() < 1e-13);
        assert!((6.0 * z + g[5]).abs() < 1e-13);
    }
}
