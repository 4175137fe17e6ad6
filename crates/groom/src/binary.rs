//! Little-endian byte reading with truncation errors that give the byte offset.

use std::path::PathBuf;

use crate::error::{GroomError, Result};

/// A bounds-checked little-endian reader over a byte slice.
pub(crate) struct ByteReader<'a> {
    data: &'a [u8],
    pos: usize,
}

/// A [`GroomError::Malformed`] without a file (the caller attaches it).
pub(crate) fn malformed(message: impl Into<String>) -> GroomError {
    GroomError::Malformed {
        path: PathBuf::new(),
        message: message.into(),
    }
}

impl<'a> ByteReader<'a> {
    pub(crate) fn new(data: &'a [u8]) -> Self {
        ByteReader { data, pos: 0 }
    }

    /// Move to an absolute byte offset (checked by the next read).
    pub(crate) fn seek(&mut self, pos: usize) {
        self.pos = pos;
    }

    /// Fail unless `len` bytes of `what` are available at the current offset.
    pub(crate) fn require(&self, len: usize, what: &str) -> Result<()> {
        let available = self.data.len().saturating_sub(self.pos);
        if len > available {
            return Err(malformed(format!(
                "truncated: {what} needs {len} bytes at byte offset {}, but the file ends at \
                 byte {} ({available} bytes left)",
                self.pos,
                self.data.len()
            )));
        }
        Ok(())
    }

    fn take<const N: usize>(&mut self, what: &str) -> Result<[u8; N]> {
        self.require(N, what)?;
        let mut out = [0_u8; N];
        out.copy_from_slice(&self.data[self.pos..self.pos + N]);
        self.pos += N;
        Ok(out)
    }

    pub(crate) fn bytes(&mut self, len: usize, what: &str) -> Result<&'a [u8]> {
        self.require(len, what)?;
        let out = &self.data[self.pos..self.pos + len];
        self.pos += len;
        Ok(out)
    }

    pub(crate) fn u16(&mut self, what: &str) -> Result<u16> {
        self.take::<2>(what).map(u16::from_le_bytes)
    }

    pub(crate) fn u32(&mut self, what: &str) -> Result<u32> {
        self.take::<4>(what).map(u32::from_le_bytes)
    }

    pub(crate) fn f32(&mut self, what: &str) -> Result<f32> {
        self.take::<4>(what).map(f32::from_le_bytes)
    }
}

/// `a * b * c` as a byte count, or a malformed-file error when it overflows.
pub(crate) fn byte_count(factors: &[usize], what: &str) -> Result<usize> {
    factors
        .iter()
        .try_fold(1_usize, |acc, &f| acc.checked_mul(f))
        .ok_or_else(|| malformed(format!("{what}: size overflows")))
}

/// The largest move of a point of `groom` by rounding to f32, over its strand's length, with
/// the strand and vertex (0-based within the strand) where it is largest; `None` for a groom
/// without strands of positive length. A format that stores points as f32 moves the goal by
/// this much, which a verify of the written file sees as residual.
pub fn f32_rounding(groom: &crate::Groom) -> Option<(usize, usize, f64)> {
    let mut worst: Option<(usize, usize, f64)> = None;
    for (strand, range) in groom.strand_ranges().into_iter().enumerate() {
        let points = &groom.points[range];
        let length = crate::polyline_length(points);
        if !(length > 0.0 && length.is_finite()) {
            continue;
        }
        for (vertex, p) in points.iter().enumerate() {
            let moved = preload_math::vec3::distance(*p, p.map(|x| f64::from(x as f32))) / length;
            if worst.is_none_or(|w| moved > w.2) {
                worst = Some((strand, vertex, moved));
            }
        }
    }
    worst
}

/// Public form of the f32 checks a writer of `.usda`, `.usdc` and `.hair` makes (see
/// [`check_f32_range`]), so that a command can make them on its input before any work.
pub fn check_f32_writable(groom: &crate::Groom) -> Result<()> {
    check_f32_range(groom, false)
}

/// Fail if a point, width or primvar of `groom` lies outside the finite f32 range, which a
/// format storing f32 would turn into infinity, or if two consecutive points of a strand (rest
/// points too, with `rest`) round to the same f32 point: the file would hold a zero-length
/// segment, which its reader (ours included) rejects. `rest` includes the rest points.
pub(crate) fn check_f32_range(groom: &crate::Groom, rest: bool) -> Result<()> {
    let fits = |x: f64| x.abs() <= f64::from(f32::MAX);
    let locate = |i: usize, what: String| {
        let mut start = 0;
        for (s, &n) in groom.curve_vertex_counts.iter().enumerate() {
            if i < start + n {
                return GroomError::invalid(Some(s), Some(i - start), what);
            }
            start += n;
        }
        GroomError::invalid(None, None, what)
    };
    for (i, p) in groom.points.iter().enumerate() {
        if !p.iter().all(|&x| fits(x)) {
            return Err(locate(
                i,
                format!("point {p:?} is outside the f32 range of the format"),
            ));
        }
    }
    if rest && let Some(r) = &groom.rest_points {
        for (i, p) in r.iter().enumerate() {
            if !p.iter().all(|&x| fits(x)) {
                return Err(locate(
                    i,
                    format!("rest point {p:?} is outside the f32 range of the format"),
                ));
            }
        }
    }
    let scalars = groom.widths.iter().map(|w| ("width".to_string(), w)).chain(
        groom
            .primvars
            .iter()
            .map(|(n, v)| (format!("primvar '{n}'"), v)),
    );
    if let Some(widths) = &groom.widths
        && let Some(i) = widths.iter().position(|&w| w != 0.0 && w as f32 == 0.0)
    {
        return Err(locate(
            i,
            format!(
                "width {:e} is below the f32 range of the format: it would be written as 0; \
                 write .json, which keeps f64",
                widths[i]
            ),
        ));
    }
    for (what, values) in scalars {
        if let Some(i) = values.iter().position(|&x| !fits(x)) {
            return Err(locate(
                i,
                format!(
                    "{what} {} is outside the f32 range of the format",
                    values[i]
                ),
            ));
        }
    }
    let f32_point = |p: &[f64; 3]| p.map(|x| f64::from(x as f32));
    let arrays = std::iter::once(("point", &groom.points)).chain(
        groom
            .rest_points
            .iter()
            .filter(|_| rest)
            .map(|r| ("rest point", r)),
    );
    // A strand the reader would keep in f64 but drop as degenerate in f32 (shorter than the
    // default minimum length once rounded).
    let threshold = crate::ReadOptions::default().min_strand_length;
    let length_of = |pts: &[[f64; 3]], round: bool| -> f64 {
        pts.windows(2)
            .map(|w| {
                let (a, b) = if round {
                    (f32_point(&w[0]), f32_point(&w[1]))
                } else {
                    (w[0], w[1])
                };
                preload_math::vec3::distance(b, a)
            })
            .sum()
    };
    for (what, points) in arrays {
        let mut start = 0;
        for (strand, &n) in groom.curve_vertex_counts.iter().enumerate() {
            let strand_points = &points[start..start + n];
            let (exact, rounded) = (
                length_of(strand_points, false),
                length_of(strand_points, true),
            );
            if exact >= threshold && rounded < threshold {
                return Err(GroomError::invalid(
                    Some(strand),
                    None,
                    format!(
                        "its {what}s make a strand of length {exact:e}, {rounded:e} at the f32 \
                         precision of the format: below the {threshold:e} (file units) under \
                         which readers drop a strand as degenerate; write .json, which keeps \
                         f64"
                    ),
                ));
            }
            for v in 1..n {
                let (p, q) = (&points[start + v - 1], &points[start + v]);
                if crate::validate::is_zero_length(&f32_point(p), &f32_point(q))
                    && !crate::validate::is_zero_length(p, q)
                {
                    return Err(GroomError::invalid(
                        Some(strand),
                        Some(v),
                        format!(
                            "{what} {q:?} rounds onto the previous one at the f32 precision of \
                             the format (a zero-length segment its reader rejects); write .json, \
                             which keeps f64"
                        ),
                    ));
                }
            }
            start += n;
        }
    }
    Ok(())
}
