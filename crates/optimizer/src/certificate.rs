//! The consistency check behind every certificate: the box must answer the same from a second
//! start.
//!
//! A production settle is often inexact: it stops after a fixed number of iterations, at a loose
//! force tolerance, or after damped steps, and still says `converged`. Started from the groom, such
//! a box can return the groom for a rest shape whose true equilibrium lies well away from it, and
//! nothing in one answer tells. Two answers do: an exact box lands on the same equilibrium from
//! any start inside its basin, an inexact one stops wherever its iteration count or tolerance
//! left it, which depends on where it began. So `run` (at the end of every strand) and `verify`
//! (for every strand) settle once more from a second, deterministic start and require both answers
//! to agree within the tolerance: if they are farther apart than the tolerance, at least one of
//! them is more than half the tolerance from any equilibrium they could share, and the verdict
//! of the first cannot stand.
//!
//! The second start is the groom turned part of the way back towards its rest shape, in the
//! strand's intrinsic coordinates (each edge's length and turn from its parent, see
//! [`crate::deformation::local_edges`]): a shape the load path from the rest shape passes near,
//! so it lies in the basin of the groom's equilibrium whenever the ramp reached it, its edges keep
//! their lengths (a chord between the two curves would shorten them and start with huge stretch
//! forces), and the held prefix of the strand stays on the goal bit for bit. It is positions
//! only: the check stays closed-box.

use crate::deformation::{curve_from_local_edges, local_edges};
use preload_math::vec3::{add, distance, norm, scale, sub};

/// How far the second start turns the groom back towards the rest shape: 0 is the groom, 1 the
/// rest shape. A quarter is about where the ramp's equilibrium at three quarters of the load
/// lies, so an exact box starting there comes back to the groom's equilibrium (halfway, a
/// floppy mass-spring strand of the bundled example falls into another equilibrium 0.93 L
/// away), while a box that stops after a fixed number of iterations or at a loose force
/// tolerance lands visibly elsewhere (4e-2 to 0.2 L on the bundled example).
pub const SECOND_START_BLEND: f64 = 0.25;

/// The turn, radians, every free edge of the second start gets from its parent on top of the
/// blend, towards the parent's normal: where the rest shape is (nearly) the groom the blend
/// alone would start the box where it started the first time, and a box that answers its
/// start unchanged would agree with itself. A turn of 1e-3 per edge moves a strand's tip by
/// about 1e-3 of its length per two edges, far above any tolerance and well inside the basin
/// of a stable equilibrium.
pub const SECOND_START_TURN: f64 = 1e-3;

/// The second start of one strand: `goal` with the edges after vertex `held` turned
/// [`SECOND_START_BLEND`] of the way towards `rest`'s, in intrinsic coordinates about
/// `root_tangent`, and each by [`SECOND_START_TURN`] more; vertices `0..=held` are the goal's,
/// bit for bit. Falls back to the goal when
/// the strands differ in length or the tangent is unusable (inputs the callers have validated).
pub fn second_start(
    goal: &[[f64; 3]],
    rest: &[[f64; 3]],
    held: usize,
    root_tangent: [f64; 3],
) -> Vec<[f64; 3]> {
    let fallback = || goal.to_vec();
    if goal.len() != rest.len() || goal.len() < 2 || held >= goal.len() {
        return fallback();
    }
    let (Some(goal_edges), Some(rest_edges)) = (
        local_edges(goal, root_tangent),
        local_edges(rest, root_tangent),
    ) else {
        return fallback();
    };
    let blended: Vec<_> = goal_edges
        .iter()
        .zip(&rest_edges)
        .enumerate()
        .map(|(e, (g, r))| {
            if e < held {
                *g
            } else {
                // The blend's direction at the goal edge's length: a blend of two vectors is
                // shorter than either, and a shortened edge would start with stretch forces.
                let blend = add(
                    scale(*g, 1.0 - SECOND_START_BLEND),
                    scale(*r, SECOND_START_BLEND),
                );
                let (length, blended) = (norm(*g), norm(blend));
                let edge = if blended > 0.0 && blended.is_finite() {
                    scale(blend, length / blended)
                } else {
                    *g
                };
                // [along the parent's tangent, normal, binormal]: turned in the first two.
                let (sin, cos) = SECOND_START_TURN.sin_cos();
                [
                    edge[0] * cos - edge[1] * sin,
                    edge[0] * sin + edge[1] * cos,
                    edge[2],
                ]
            }
        })
        .collect();
    let Some(curve) = curve_from_local_edges(goal[0], root_tangent, &blended) else {
        return fallback();
    };
    // The rebuilt prefix equals the goal's up to rounding: keep the goal's exactly and carry
    // the rest of the curve with it.
    let shift = sub(goal[held], curve[held]);
    goal[..=held]
        .iter()
        .copied()
        .chain(curve[held + 1..].iter().map(|p| add(*p, shift)))
        .collect()
}

/// The largest distance between two answers `a` and `b` of one strand, vertex by vertex, over
/// `length`; NaN when either holds a NaN (it must not hide behind `max`).
pub fn largest_difference(a: &[[f64; 3]], b: &[[f64; 3]], length: f64) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| distance(*p, *q) / length)
        .fold(0.0, |worst: f64, d| {
            if d.is_nan() || worst.is_nan() {
                f64::NAN
            } else {
                worst.max(d)
            }
        })
}

/// Whether a consistency `difference` (over the strand length) passes `tolerance`.
pub fn consistent(difference: f64, tolerance: f64) -> bool {
    difference <= tolerance
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arc(n: usize, bend: f64) -> Vec<[f64; 3]> {
        let mut p = vec![[0.0, 0.0, 0.0]];
        let mut angle: f64 = 0.0;
        for _ in 1..n {
            let last = *p.last().unwrap();
            p.push([
                last[0] + angle.cos() * 0.01,
                last[1] + angle.sin() * 0.01,
                0.0,
            ]);
            angle += bend;
        }
        p
    }

    #[test]
    fn the_second_start_keeps_the_held_prefix_and_the_edge_lengths() {
        let goal = arc(12, -0.05);
        let rest = arc(12, 0.08);
        let start = second_start(&goal, &rest, 3, [1.0, 0.0, 0.0]);
        assert_eq!(&start[..=3], &goal[..=3]);
        for e in 0..11 {
            let length = distance(start[e], start[e + 1]);
            // Both curves have edges of 1 cm, and so has the start.
            assert!((length / 0.01 - 1.0).abs() < 1e-12, "edge {e}: {length}");
        }
        // The start lies between the two curves: the tip moved towards the rest shape's.
        let tip = start[11];
        assert!(distance(tip, rest[11]) < distance(goal[11], rest[11]));
        assert!(distance(tip, goal[11]) > 0.1 * distance(goal[11], rest[11]));
    }

    #[test]
    fn the_second_start_of_a_rest_shape_equal_to_the_goal_differs_from_the_goal() {
        // A box that answers its start unchanged must not agree with itself: the turn alone
        // moves the tip of 7 edges by about 7 · 8 / 2 · 1e-3 edge lengths.
        let goal = arc(8, 0.03);
        let start = second_start(&goal, &goal, 0, [1.0, 0.0, 0.0]);
        let moved = largest_difference(&start, &goal, 0.07);
        assert!(moved > 2e-3 && moved < 1e-2, "{moved:e}");
        for e in 0..7 {
            let length = distance(start[e], start[e + 1]);
            assert!((length / 0.01 - 1.0).abs() < 1e-12, "edge {e}: {length}");
        }
    }

    #[test]
    fn a_nan_difference_is_not_consistent() {
        let a = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let b = [[0.0, 0.0, 0.0], [f64::NAN, 0.0, 0.0]];
        let d = largest_difference(&a, &b, 1.0);
        assert!(d.is_nan());
        assert!(!consistent(d, 1e-5));
    }
}
