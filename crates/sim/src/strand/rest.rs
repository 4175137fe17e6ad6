//! Validation of a strand's rest data and its preparation for a model, in SI.

use preload_settle::{SettleError, StrandProblem};

use super::SiFrame;
use crate::model::{ClampSi, RodModel};

/// An [`SettleError::InvalidInput`] naming the strand and, where it applies, the vertex.
pub fn invalid(strand: usize, vertex: Option<usize>, message: impl Into<String>) -> SettleError {
    SettleError::InvalidInput {
        strand,
        vertex,
        message: message.into(),
    }
}

/// Whether every coordinate is finite.
pub(crate) fn finite3(p: &[f64; 3]) -> bool {
    p.iter().all(|v| v.is_finite())
}

/// The rest data of a strand (SI, root on the origin) and its length in metres, with the
/// problem's rest positions, radii, units and clamp validated (errors name the strand and
/// vertex). Shared by every backend that settles through a [`RodModel`].
pub fn prepare_strand_rest<M: RodModel>(
    model: &M,
    problem: &StrandProblem<'_>,
) -> Result<(M::Rest, f64), SettleError> {
    let s = problem.strand;
    let n = problem.rest.len();
    if n < 2 {
        return Err(invalid(
            s,
            None,
            format!("a strand needs at least 2 vertices, got {n}"),
        ));
    }
    let upm = problem.units_per_meter;
    if !(upm.is_finite() && upm > 0.0) {
        return Err(invalid(
            s,
            None,
            format!("units_per_meter must be finite and positive, got {upm}"),
        ));
    }
    if !finite3(&problem.clamp.root) || !finite3(&problem.clamp.tangent) {
        return Err(invalid(s, Some(0), "non-finite clamp"));
    }
    let t = problem.clamp.tangent;
    let tn = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
    if tn.is_nan() || tn <= 0.0 {
        return Err(invalid(s, Some(0), "zero clamp tangent"));
    }
    for (i, p) in problem.rest.iter().enumerate() {
        if !finite3(p) {
            return Err(invalid(s, Some(i), "non-finite rest position"));
        }
    }
    // The rest shape's own root is its origin (the internal energy is translation invariant).
    let rest_frame = SiFrame {
        root: problem.rest[0],
        units_per_meter: upm,
    };
    let rest_si: Vec<[f64; 3]> = problem.rest.iter().map(|p| rest_frame.to_si(p)).collect();
    let radii_si: Option<Vec<f64>> = match problem.radii {
        Some(r) => {
            if r.len() != n {
                return Err(invalid(
                    s,
                    None,
                    format!("{} radii for {n} vertices", r.len()),
                ));
            }
            Some(r.iter().map(|v| v / upm).collect())
        }
        None => None,
    };
    let clamp = ClampSi {
        root: [0.0; 3],
        tangent: [t[0] / tn, t[1] / tn, t[2] / tn],
    };
    let rest = model
        .prepare(&rest_si, &clamp, radii_si.as_deref())
        .map_err(|e| invalid(s, Some(e.vertex), e.message))?;
    let length: f64 = rest_si
        .windows(2)
        .map(|w| {
            let d = [w[1][0] - w[0][0], w[1][1] - w[0][1], w[1][2] - w[0][2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        })
        .sum();
    Ok((rest, length))
}

/// The lumped vertex masses (kg) of `problem`'s strand for `model`; `None` when its rest data
/// is invalid (the settle reports why). What every backend answers to
/// [`preload_settle::Settle::vertex_masses`].
pub fn vertex_masses<M: RodModel>(model: &M, problem: &StrandProblem<'_>) -> Option<Vec<f64>> {
    let (rest, _) = prepare_strand_rest(model, problem).ok()?;
    Some(model.vertex_masses(&rest))
}
