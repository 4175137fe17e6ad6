//! Input checks: the groom's shape and the artist map.

use crate::PreloadError;
use preload_math::vec3::{distance, is_finite};
use preload_model::Groom;

fn groom_error(
    strand: Option<usize>,
    vertex: Option<usize>,
    message: impl Into<String>,
) -> PreloadError {
    PreloadError::InvalidGroom {
        strand,
        vertex,
        message: message.into(),
    }
}

/// Check the parts of the groom the optimizer relies on: counts against data, at least 2 points
/// per strand, finite points, no zero-length segment in `points` (and in `rest_points` when
/// `check_rest`), per-vertex arrays of the right length.
pub(crate) fn validate_groom(groom: &Groom, check_rest: bool) -> Result<(), PreloadError> {
    let total: usize = groom.curve_vertex_counts.iter().sum();
    if total != groom.points.len() {
        return Err(groom_error(
            None,
            None,
            format!(
                "curve vertex counts add up to {total} but there are {} points",
                groom.points.len()
            ),
        ));
    }
    if !(groom.units_per_meter > 0.0 && groom.units_per_meter.is_finite()) {
        return Err(groom_error(
            None,
            None,
            "units_per_meter must be positive and finite",
        ));
    }
    let lengths = [
        ("widths", groom.widths.as_ref().map(Vec::len)),
        ("rest_points", groom.rest_points.as_ref().map(Vec::len)),
        ("pinned", groom.pinned.as_ref().map(Vec::len)),
    ];
    for (name, len) in lengths {
        if let Some(len) = len
            && len != total
        {
            return Err(groom_error(
                None,
                None,
                format!("{name} has {len} entries but there are {total} points"),
            ));
        }
    }
    if let Some(widths) = &groom.widths {
        for (s, range) in groom.strand_ranges().into_iter().enumerate() {
            for (v, w) in widths[range].iter().enumerate() {
                if !(*w > 0.0 && w.is_finite()) {
                    return Err(groom_error(
                        Some(s),
                        Some(v),
                        format!("width {w} is not positive and finite"),
                    ));
                }
            }
        }
    }
    let mut arrays: Vec<(&str, &[[f64; 3]])> = vec![("points", &groom.points)];
    if check_rest && let Some(rest) = &groom.rest_points {
        arrays.push(("rest_points", rest));
    }
    for (s, range) in groom.strand_ranges().into_iter().enumerate() {
        if range.len() < 2 {
            return Err(groom_error(
                Some(s),
                None,
                format!("has {} point(s); a strand needs at least 2", range.len()),
            ));
        }
        for (name, data) in &arrays {
            let strand = &data[range.clone()];
            for (v, p) in strand.iter().enumerate() {
                if !is_finite(*p) {
                    return Err(groom_error(
                        Some(s),
                        Some(v),
                        format!("{name} coordinate is not finite"),
                    ));
                }
            }
            for (v, w) in strand.windows(2).enumerate() {
                let d = distance(w[1], w[0]);
                if d.is_nan() || d <= 0.0 {
                    return Err(groom_error(
                        Some(s),
                        Some(v + 1),
                        format!(
                            "{name}: zero-length segment (vertex {} coincides with vertex {v})",
                            v + 1
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Check an artist map (one value per vertex, finite, in [0, 1]; it may rise or fall along a
/// strand) and turn it into, per vertex, the last ramp step at which the vertex is free.
///
/// At ramp step `i` of `steps` the paper holds a vertex whose value `m` is below `i / steps`;
/// the returned `last_free` is the largest `i` with `i / steps <= m` (computed with the same
/// floating-point division, so both tests agree exactly; `m` read up to single-precision
/// rounding), `steps` without a map.
pub(crate) fn last_free_steps(
    groom: &Groom,
    map: Option<&[f64]>,
    steps: usize,
) -> Result<Vec<usize>, PreloadError> {
    let Some(map) = map else {
        return Ok(vec![steps; groom.vertex_count()]);
    };
    if map.len() != groom.vertex_count() {
        return Err(PreloadError::InvalidMap {
            strand: None,
            vertex: None,
            message: format!(
                "has {} values but the groom has {} vertices",
                map.len(),
                groom.vertex_count()
            ),
        });
    }
    let n = steps as f64;
    let mut out = Vec::with_capacity(map.len());
    for (s, range) in groom.strand_ranges().into_iter().enumerate() {
        let values = &map[range];
        for (v, &m) in values.iter().enumerate() {
            if !(m.is_finite() && (0.0..=1.0).contains(&m)) {
                return Err(PreloadError::InvalidMap {
                    strand: Some(s),
                    vertex: Some(v),
                    message: format!("value {m} is not in [0, 1]"),
                });
            }
            // A value within single-precision rounding below a step boundary reaches it: maps
            // often come through f32 (USD `float[]`, Cem Yuksel's `.hair`), where 0.7 reads as
            // 0.69999998 and would otherwise lose a whole ramp step.
            let m = m + m * f64::from(f32::EPSILON);
            let mut i = ((m * n).floor().max(0.0) as usize).min(steps);
            while i < steps && ((i + 1) as f64) / n <= m {
                i += 1;
            }
            while i > 0 && (i as f64) / n > m {
                i -= 1;
            }
            out.push(i);
        }
    }
    Ok(out)
}
