//! Warm starts: the state layout every backend shares, and the re-chained start.

use preload_settle::{SettleError, StrandState};

use super::rest::{finite3, invalid};
use crate::model::RodModel;

/// Re-chain a warm start from the root with the current rest edge lengths, keeping the warm
/// edge directions.
///
/// Why: a warm start is the equilibrium of the previous rest shape. When the caller changed the
/// rest lengths (a preload update stretches edges by `F⁻¹`), the old positions strain every edge
/// against the new rest lengths, and stretching is stiffer than bending by `EA L²/EI ~ 1e7`: the
/// Newton iteration then spends hundreds of iterations unwinding that strain through the
/// arc-length preserving line search (measured: 600 iterations against 4 from the rebuilt start,
/// on a wavy strand during the fast preload). Keeping directions and taking lengths from the rest
/// shape removes the stretch error and keeps the bending state. Only when the pins are a prefix
/// from the root (the chain starts after them): re-chaining moves every later vertex, and a
/// pinned vertex must stay where it is pinned.
pub fn rebuild_with_rest_lengths<M: RodModel>(
    model: &M,
    rest_q: &[f64],
    q: &mut [f64],
    n_vertices: usize,
    prefix: usize,
) {
    for i in prefix..n_vertices.saturating_sub(1) {
        let (a, b) = (model.vertex_dof(i), model.vertex_dof(i + 1));
        let rest_edge: f64 = (0..3)
            .map(|c| (rest_q[b + c] - rest_q[a + c]).powi(2))
            .sum::<f64>()
            .sqrt();
        let d = [q[b] - q[a], q[b + 1] - q[a + 1], q[b + 2] - q[a + 2]];
        let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            // A collapsed warm edge has no direction to keep: leave the rest of the chain as it was.
            return;
        }
        for c in 0..3 {
            q[b + c] = q[a + c] + d[c] / norm * rest_edge;
        }
    }
}

/// When the pins hold exactly the vertices `1..=k` (a prefix from the root, as the preload
/// fail-safe and the artist map produce), `Some(k)` (`Some(0)` without pins); else `None`.
pub fn held_prefix(pins: &[preload_settle::Pin]) -> Option<usize> {
    pins.iter()
        .enumerate()
        .all(|(i, p)| p.vertex == i + 1)
        .then_some(pins.len())
}

/// Copy a warm state into the DOF vector `q`: positions through `to_si`, then the internal DOFs
/// (all non-position DOFs, in DOF order; an empty `internal` keeps their rest values). Shared by
/// every backend that settles a [`RodModel`], so warm states mean the same thing to all of them.
pub fn load_warm_start<M: RodModel>(
    model: &M,
    strand: usize,
    warm: &StrandState,
    to_si: &dyn Fn(&[f64; 3]) -> [f64; 3],
    is_position: &[bool],
    q: &mut [f64],
) -> Result<(), SettleError> {
    let s = strand;
    let n_vertices = is_position.iter().filter(|&&p| p).count() / 3;
    if warm.positions.len() != n_vertices {
        return Err(invalid(
            s,
            None,
            format!(
                "warm start has {} positions for {n_vertices} vertices",
                warm.positions.len()
            ),
        ));
    }
    for (i, p) in warm.positions.iter().enumerate() {
        if !finite3(p) {
            return Err(invalid(s, Some(i), "non-finite warm-start position"));
        }
        let k = model.vertex_dof(i);
        q[k..k + 3].copy_from_slice(&to_si(p));
    }
    if !warm.internal.is_empty() {
        let internal: Vec<usize> = (0..q.len()).filter(|&d| !is_position[d]).collect();
        if warm.internal.len() != internal.len() {
            return Err(invalid(
                s,
                None,
                format!(
                    "warm start has {} internal DOFs, the model has {}",
                    warm.internal.len(),
                    internal.len()
                ),
            ));
        }
        for (&d, &v) in internal.iter().zip(&warm.internal) {
            if !v.is_finite() {
                return Err(invalid(s, None, "non-finite warm-start internal DOF"));
            }
            q[d] = v;
        }
    }
    Ok(())
}
