//! Arithmetic on 3-vectors stored as `[f64; 3]`.
//!
//! Every function evaluates its components in the order written (x, then y, then z, summed left
//! to right), so results are bitwise reproducible.

/// A 3-vector.
pub type Vec3 = [f64; 3];

/// `a + b`.
#[inline]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a - b`.
#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `s a`.
#[inline]
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// `a / s`, component by component (exactly rounded, unlike `scale(a, 1.0 / s)`).
#[inline]
pub fn div(a: Vec3, s: f64) -> Vec3 {
    [a[0] / s, a[1] / s, a[2] / s]
}

/// `a + s b`.
#[inline]
pub fn axpy(a: Vec3, s: f64, b: Vec3) -> Vec3 {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}

/// The dot product `a · b`.
#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The cross product `a × b`.
#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The Euclidean norm `|a|`.
#[inline]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// The Euclidean norm `|a|` without overflow or underflow of the squares: scaled by the largest
/// component first (`norm` of `[1e200, 0, 0]` is infinite, this one is 1e200). For checks on
/// input of any magnitude; the solvers' hot loops use [`norm`].
pub fn norm_scaled(a: Vec3) -> f64 {
    let largest = a.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    if largest == 0.0 || !largest.is_finite() {
        return largest;
    }
    if largest < f64::MIN_POSITIVE {
        // Subnormal: the reciprocal overflows, the quotients do not.
        return largest * norm(a.map(|c| c / largest));
    }
    largest * norm(scale(a, 1.0 / largest))
}

/// The distance `|a - b|` (symmetric, bitwise: negating a vector does not change its norm).
#[inline]
pub fn distance(a: Vec3, b: Vec3) -> f64 {
    norm(sub(a, b))
}

/// The largest distance between corresponding points of `a` and `b` (0 for empty lists; a NaN
/// distance is passed over, as `f64::max` does).
pub fn largest_distance(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| distance(*p, *q))
        .fold(0.0, f64::max)
}

/// `a / |a|` (as `scale(a, 1 / |a|)`), or `None` for a zero or non-finite vector.
#[inline]
pub fn normalized(a: Vec3) -> Option<Vec3> {
    let n = norm(a);
    (n > 0.0 && n.is_finite()).then(|| scale(a, 1.0 / n))
}

/// Whether every component is finite.
#[inline]
pub fn is_finite(a: Vec3) -> bool {
    a.iter().all(|c| c.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_follow_the_right_hand_rule() {
        let (x, y, z) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
        assert_eq!(cross(x, y), z);
        assert_eq!(cross(y, z), x);
        assert_eq!(cross(z, x), y);
        assert_eq!(dot([1.0, 2.0, 3.0], [4.0, -5.0, 6.0]), 12.0);
    }

    #[test]
    fn sums_and_scalings() {
        let (a, b) = ([1.0, 2.0, 3.0], [0.5, -1.0, 4.0]);
        assert_eq!(add(a, b), [1.5, 1.0, 7.0]);
        assert_eq!(sub(a, b), [0.5, 3.0, -1.0]);
        assert_eq!(scale(a, 2.0), [2.0, 4.0, 6.0]);
        assert_eq!(div(a, 2.0), [0.5, 1.0, 1.5]);
        assert_eq!(axpy(a, 2.0, b), [2.0, 0.0, 11.0]);
    }

    #[test]
    fn norms_and_normalisation() {
        assert_eq!(norm([3.0, 4.0, 12.0]), 13.0);
        assert_eq!(distance([1.0, 1.0, 1.0], [4.0, 5.0, 13.0]), 13.0);
        assert_eq!(normalized([0.0, 0.0, 2.0]), Some([0.0, 0.0, 1.0]));
        assert_eq!(normalized([0.0; 3]), None);
        assert_eq!(normalized([f64::INFINITY, 0.0, 0.0]), None);
        assert_eq!(normalized([f64::NAN, 0.0, 0.0]), None);
        assert!(is_finite([1.0, -2.0, 0.0]));
        assert!(!is_finite([1.0, f64::NAN, 0.0]));
    }

    #[test]
    fn scaled_norms_hold_at_both_ends_of_the_range() {
        assert_eq!(norm_scaled([3e300, 4e300, 0.0]), 5e300);
        let tiny = f64::from_bits(1); // the smallest subnormal
        assert_eq!(norm_scaled([tiny, 0.0, 0.0]), tiny);
        let n = norm_scaled([3e-310, 4e-310, 0.0]);
        assert!((n / 5e-310 - 1.0).abs() < 1e-9, "{n:e}");
    }
}
