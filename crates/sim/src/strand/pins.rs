//! Pins: their validation, the DOFs they hold, and the start shape that meets them.

use nalgebra::{Rotation3, Unit, Vector3};
use preload_settle::{SettleError, StrandProblem};

use super::SiFrame;
use super::rest::{finite3, invalid};

/// Every vertex's pin position in SI (`None` where it is free), with the pins validated: in
/// `1..n_vertices` (the root is the clamp's), each vertex at most once, finite positions.
pub(crate) fn pin_targets(
    problem: &StrandProblem<'_>,
    frame: &SiFrame,
    n_vertices: usize,
) -> Result<Vec<Option<[f64; 3]>>, SettleError> {
    let s = problem.strand;
    let mut targets = vec![None; n_vertices];
    for pin in problem.pins {
        let v = pin.vertex;
        if v == 0 || v >= n_vertices {
            return Err(invalid(
                s,
                Some(v),
                format!("pin vertex {v} out of range 1..{n_vertices}"),
            ));
        }
        if targets[v].is_some() {
            return Err(invalid(s, Some(v), "vertex pinned twice"));
        }
        if !finite3(&pin.position) {
            return Err(invalid(s, Some(v), "non-finite pin position"));
        }
        targets[v] = Some(frame.to_si(&pin.position));
    }
    Ok(targets)
}

/// A starting shape that meets the pins: every span between two held vertices (the root, the
/// pins) is turned rigidly about its first vertex so that its chord points at its end's pin;
/// a span that must get shorter is bowed by a half sine (towards the load, else sideways) of
/// the amplitude that keeps its arc length, one that must get longer is stretched uniformly
/// along the chord; the part after the last pin is turned with the last span.
///
/// Every backend starts this way (decided once for all of them): snapping only the pinned
/// vertices would begin the iteration with one wildly stretched segment next to a pin far
/// from the start, and stretching is ~1e7 times stiffer than bending.
pub(crate) fn place_pinned(
    start: &[[f64; 3]],
    pin_of: &[Option<[f64; 3]>],
    accel: [f64; 3],
) -> Vec<[f64; 3]> {
    let v = |p: [f64; 3]| Vector3::new(p[0], p[1], p[2]);
    let n = start.len();
    let mut out: Vec<Vector3<f64>> = start.iter().map(|p| v(*p)).collect();
    let arc: Vec<f64> = std::iter::once(0.0)
        .chain(start.windows(2).scan(0.0, |acc, w| {
            *acc += (v(w[1]) - v(w[0])).norm();
            Some(*acc)
        }))
        .collect();
    let rotation = |from: Vector3<f64>, to: Vector3<f64>| {
        Rotation3::rotation_between(&from, &to).unwrap_or_else(|| {
            // Opposite directions: a half turn about any perpendicular axis.
            let axis = from
                .cross(&Vector3::x())
                .try_normalize(1e-12)
                .unwrap_or_else(Vector3::y);
            Rotation3::from_axis_angle(&Unit::new_normalize(axis), std::f64::consts::PI)
        })
    };
    let mut a = 0;
    let mut turn = Rotation3::identity();
    for p in 1..n {
        let Some(target) = pin_of[p] else { continue };
        let a0 = v(start[a]);
        let c0 = v(start[p]) - a0;
        let c = v(target) - out[a];
        let (l0, l) = (c0.norm(), c.norm());
        if l0 > 0.0 && l > 0.0 {
            turn = rotation(c0, c);
            let dir = c / l;
            let g = v(accel);
            let side = (g - dir * g.dot(&dir))
                .try_normalize(1e-12)
                .or_else(|| dir.cross(&Vector3::x()).try_normalize(1e-12))
                .unwrap_or_else(|| dir.cross(&Vector3::y()).normalize());
            let span = (arc[p] - arc[a]).max(f64::MIN_POSITIVE);
            let amplitude = if l < l0 {
                2.0 / std::f64::consts::PI * (span * (l0 - l)).sqrt()
            } else {
                0.0
            };
            for u in a + 1..p {
                let w = (arc[u] - arc[a]) / span;
                out[u] = out[a]
                    + turn * (v(start[u]) - a0)
                    + dir * (w * (l - l0))
                    + side * (amplitude * (std::f64::consts::PI * w).sin());
            }
        }
        out[p] = v(target);
        a = p;
    }
    if a > 0 {
        let a0 = v(start[a]);
        for u in a + 1..n {
            out[u] = out[a] + turn * (v(start[u]) - a0);
        }
    }
    out.iter().map(|p| [p.x, p.y, p.z]).collect()
}
