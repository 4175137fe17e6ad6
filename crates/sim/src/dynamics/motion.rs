//! Rigid scalp motion: keyframes of a rigid transform, interpolated smoothly, and presets.

use nalgebra::{Rotation3, Unit, UnitQuaternion, Vector3};

/// A rigid transform of the groom's space, `x ↦ R (x − pivot) + pivot + t` (groom units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform {
    /// The rotation.
    pub rotation: UnitQuaternion<f64>,
    /// The pivot the rotation turns about, groom units.
    pub pivot: [f64; 3],
    /// The translation after the rotation, groom units.
    pub translation: [f64; 3],
}

impl RigidTransform {
    /// The identity.
    pub fn identity() -> RigidTransform {
        RigidTransform {
            rotation: UnitQuaternion::identity(),
            pivot: [0.0; 3],
            translation: [0.0; 3],
        }
    }

    /// The image of the point `p`.
    pub fn apply(&self, p: &[f64; 3]) -> [f64; 3] {
        let v = Vector3::from(*p) - Vector3::from(self.pivot);
        let r = self.rotation * v + Vector3::from(self.pivot) + Vector3::from(self.translation);
        [r.x, r.y, r.z]
    }

    /// The point whose image is `p`.
    pub fn apply_inverse(&self, p: &[f64; 3]) -> [f64; 3] {
        let v = Vector3::from(*p) - Vector3::from(self.translation) - Vector3::from(self.pivot);
        let r = self.rotation.inverse() * v + Vector3::from(self.pivot);
        [r.x, r.y, r.z]
    }

    /// The rotation applied to the vector `v`.
    pub fn rotate(&self, v: &[f64; 3]) -> [f64; 3] {
        let r = self.rotation * Vector3::from(*v);
        [r.x, r.y, r.z]
    }

    /// The inverse rotation applied to the vector `v`.
    pub fn rotate_inverse(&self, v: &[f64; 3]) -> [f64; 3] {
        let r = self.rotation.inverse() * Vector3::from(*v);
        [r.x, r.y, r.z]
    }
}

/// One keyframe of a [`Motion`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    /// Time, s (keys strictly increasing, the first at 0 or later).
    pub time: f64,
    /// Translation, groom units. Default `[0, 0, 0]`.
    #[serde(default)]
    pub translation: [f64; 3],
    /// Rotation axis (any non-zero length; ignored when `angle` is 0). Default: the groom's up
    /// axis.
    #[serde(default)]
    pub axis: Option<[f64; 3]>,
    /// Rotation angle about `axis` through the motion's pivot, degrees. Default 0.
    #[serde(default)]
    pub angle: f64,
}

/// Why a motion is invalid: the key (`key[2].time`, `pivot`, ...) and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {message}")]
pub struct MotionError {
    /// The offending key, in the motion file's spelling.
    pub key: String,
    /// What is wrong with it.
    pub message: String,
}

/// Rigid motion of the scalp over time: keyframes of a rigid transform about a pivot.
///
/// Between two keys the transform moves along the shortest path (rotation slerped, translation
/// interpolated linearly) with the smoothstep ease `s = 3u² − 2u³`: the motion is C¹ (velocity
/// continuous) and at rest at every key. Before the first key it holds the first key's
/// transform, after the last one the last key's. The transform at `t = 0` does not have to be
/// the identity, but the simulation starts from the groom as given in the first frame's pose.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motion {
    /// The pivot of every key's rotation, groom units. Default: the centroid of the groom's
    /// roots (filled in by the caller, see [`Motion::with_default_pivot`]).
    #[serde(default)]
    pub pivot: Option<[f64; 3]>,
    /// The keyframes, in increasing time (at least one).
    #[serde(rename = "key")]
    pub keys: Vec<Keyframe>,
}

/// The names of the built-in presets (see [`Motion::preset`]).
pub const PRESETS: [&str; 4] = ["still", "turn", "nod", "shake"];

impl Motion {
    /// Check every key; the error names it (`key[i].time`, ...).
    pub fn validate(&self) -> Result<(), MotionError> {
        let err = |key: String, message: String| Err(MotionError { key, message });
        if self.keys.is_empty() {
            return err("key".into(), "at least one [[key]] is required".into());
        }
        if let Some(p) = self.pivot
            && !p.iter().all(|v| v.is_finite())
        {
            return err("pivot".into(), format!("must be finite, got {p:?}"));
        }
        let mut previous = f64::NEG_INFINITY;
        for (i, k) in self.keys.iter().enumerate() {
            if !(k.time.is_finite() && k.time >= 0.0) {
                return err(
                    format!("key[{i}].time"),
                    format!("must be finite and ≥ 0 s, got {}", k.time),
                );
            }
            if k.time <= previous {
                return err(
                    format!("key[{i}].time"),
                    format!(
                        "keys must be in strictly increasing time: {} s after {previous} s",
                        k.time
                    ),
                );
            }
            previous = k.time;
            if !k.translation.iter().all(|v| v.is_finite()) {
                return err(
                    format!("key[{i}].translation"),
                    format!("must be finite, got {:?}", k.translation),
                );
            }
            if k.angle.is_nan() || k.angle.abs() > 360.0 {
                return err(
                    format!("key[{i}].angle"),
                    format!(
                        "must be between -360 and 360 degrees (a key's orientation; between keys \
                         the scalp turns the shortest way, so a longer turn needs keys in \
                         between), got {}",
                        k.angle
                    ),
                );
            }
            if let Some(a) = k.axis {
                let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                if !(n.is_finite() && (n > 0.0 || k.angle == 0.0)) {
                    return err(
                        format!("key[{i}].axis"),
                        format!("must be finite and non-zero, got {a:?}"),
                    );
                }
            }
        }
        Ok(())
    }

    /// The motion with `pivot` where it has none, and `up` as the axis of keys that give none.
    pub fn with_default_pivot(mut self, pivot: [f64; 3], up: [f64; 3]) -> Motion {
        self.pivot.get_or_insert(pivot);
        for k in &mut self.keys {
            k.axis.get_or_insert(up);
        }
        self
    }

    /// A built-in motion (`still`, `turn`, `nod`, `shake`, see [`PRESETS`]) about `pivot` with
    /// the groom's `up` axis; `None` for another name. Every preset lasts 1.5 s of motion and
    /// then holds still (`still` holds from the start):
    ///
    /// * `turn`: a head turn of 60° about `up`, from 0.25 s to 0.75 s, then held;
    /// * `nod`: 25° about the horizontal axis `side` (the groom's x axis, or z when `up` is x)
    ///   down and back, 0.25 s to 0.65 s to 1.05 s;
    /// * `shake`: ±30° about `up`, 0.2 s per swing, from 0.2 s to 1.2 s, back to 0.
    pub fn preset(name: &str, pivot: [f64; 3], up: [f64; 3]) -> Option<Motion> {
        let side = if up[0].abs() > 0.5 {
            [0.0, 0.0, 1.0]
        } else {
            [1.0, 0.0, 0.0]
        };
        let key = |time: f64, axis: [f64; 3], angle: f64| Keyframe {
            time,
            translation: [0.0; 3],
            axis: Some(axis),
            angle,
        };
        let keys = match name {
            "still" => vec![key(0.0, up, 0.0)],
            "turn" => vec![key(0.0, up, 0.0), key(0.25, up, 0.0), key(0.75, up, 60.0)],
            "nod" => vec![
                key(0.0, side, 0.0),
                key(0.25, side, 0.0),
                key(0.65, side, 25.0),
                key(1.05, side, 0.0),
            ],
            "shake" => vec![
                key(0.0, up, 0.0),
                key(0.2, up, 0.0),
                key(0.4, up, 30.0),
                key(0.6, up, -30.0),
                key(0.8, up, 30.0),
                key(1.0, up, -30.0),
                key(1.2, up, 0.0),
            ],
            _ => return None,
        };
        Some(Motion {
            pivot: Some(pivot),
            keys,
        })
    }

    /// The time of the last key, s: the motion is at rest from then on.
    pub fn end_time(&self) -> f64 {
        self.keys.last().map_or(0.0, |k| k.time)
    }

    /// The rotation of key `k` (identity for a zero angle).
    fn key_rotation(k: &Keyframe) -> UnitQuaternion<f64> {
        let axis = k.axis.unwrap_or([0.0, 1.0, 0.0]);
        match Unit::try_new(Vector3::from(axis), 0.0) {
            Some(axis) if k.angle != 0.0 => UnitQuaternion::from_rotation_matrix(
                &Rotation3::from_axis_angle(&axis, k.angle.to_radians()),
            ),
            _ => UnitQuaternion::identity(),
        }
    }

    /// The transform at time `t`, s (see the type's documentation for the interpolation).
    pub fn at(&self, t: f64) -> RigidTransform {
        let pivot = self.pivot.unwrap_or([0.0; 3]);
        let of = |k: &Keyframe, rotation| RigidTransform {
            rotation,
            pivot,
            translation: k.translation,
        };
        let Some(first) = self.keys.first() else {
            return RigidTransform::identity();
        };
        if t <= first.time || self.keys.len() == 1 {
            return of(first, Self::key_rotation(first));
        }
        let Some(i) = self.keys.windows(2).position(|w| t < w[1].time) else {
            let last = &self.keys[self.keys.len() - 1];
            return of(last, Self::key_rotation(last));
        };
        let (a, b) = (&self.keys[i], &self.keys[i + 1]);
        let u = (t - a.time) / (b.time - a.time);
        let s = u * u * (3.0 - 2.0 * u);
        let (ra, rb) = (Self::key_rotation(a), Self::key_rotation(b));
        // Shortest path; antipodal keys (a half turn apart) have no unique one: take either.
        let rotation = ra
            .try_slerp(&rb, s, 1e-12)
            .unwrap_or(if s < 0.5 { ra } else { rb });
        let translation: [f64; 3] =
            std::array::from_fn(|c| a.translation[c] + s * (b.translation[c] - a.translation[c]));
        RigidTransform {
            rotation,
            pivot,
            translation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turn_preset_interpolates_smoothly_and_holds() {
        let m = Motion::preset("turn", [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
        m.validate().unwrap();
        let angle = |t: f64| m.at(t).rotation.angle().to_degrees();
        assert!(angle(0.1).abs() < 1e-12);
        assert!((angle(0.5) - 30.0).abs() < 1e-9);
        assert!((angle(2.0) - 60.0).abs() < 1e-9);
        // Smoothstep: at rest at the keys (finite differences vanish to first order).
        let dt = 1e-5;
        assert!((angle(0.75) - angle(0.75 - dt)).abs() < 1e-6);
        let p = m.at(0.6).apply(&[1.0, 0.0, 0.0]);
        let back = m.at(0.6).apply_inverse(&p);
        assert!((back[0] - 1.0).abs() < 1e-14 && back[1].abs() < 1e-14);
    }

    #[test]
    fn invalid_keys_are_named() {
        let mut m = Motion::preset("nod", [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
        m.keys[2].time = 0.1;
        assert_eq!(m.validate().unwrap_err().key, "key[2].time");
        let mut m = Motion::preset("turn", [0.0; 3], [0.0, 1.0, 0.0]).unwrap();
        m.keys[1].axis = Some([0.0; 3]);
        m.keys[1].angle = 10.0;
        assert_eq!(m.validate().unwrap_err().key, "key[1].axis");
        assert!(Motion::preset("spin", [0.0; 3], [0.0, 1.0, 0.0]).is_none());
    }
}
