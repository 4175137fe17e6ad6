//! Deterministic synthetic grooms for tests, benches and studies.
//!
//! Scalp styles (`straight`, `wavy`, `curly`) put their roots on a scalp sphere centred at the
//! origin with radius [`GenerateParams::scalp_radius`], on the upper cap within
//! [`GenerateParams::cap_angle`] of +Y, uniformly by area. Each strand has its own random
//! in-plane direction `b` (perpendicular to the outward normal `n` at its root). All random
//! numbers come from ChaCha8 seeded with [`GenerateParams::seed`], three per strand in the same
//! order for every style, so one seed gives the same roots for every scalp style.
//!
//! - `straight`: along the outward normal `n`.
//! - `wavy`: a sine-generated curve in the plane of `n` and `b`: the tangent turns from `n`
//!   towards `b` by the angle `wave_angle · sin(2π s / wave_length)` at arc length `s`. The
//!   first segment is along `n`; the wave drifts to the `b` side by about
//!   `wave_angle · wave_length / 2π` on average (like hair that falls to one side).
//! - `curly`: a helix of radius `curl_radius` and rise `curl_pitch` per turn around the axis
//!   `n` through the root, starting at the root and curling towards `b`; the first segment
//!   leaves the scalp inclined from `n` by the helix angle.
//!
//! Test shapes, one strand each from the origin: `cantilever` along +X (horizontal, so gravity
//! bends it), `column` along +Y (vertical).
//!
//! Every strand has `points` points with all segments of length `length / (points - 1)` (up to
//! rounding), so its polyline length is `length`. Grooms are Y up, in metres
//! (`units_per_meter` 1), with constant `widths` of [`GenerateParams::width`] (none if 0).

use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;
use std::str::FromStr;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use preload_math::vec3::{axpy, cross, div, norm, scale};

use crate::error::{GroomError, Result};
use crate::model::Groom;

/// The shape of generated strands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Style {
    /// Straight strands along the scalp normal.
    Straight,
    /// Planar sine-generated waves.
    Wavy,
    /// Helices around the scalp normal.
    Curly,
    /// One straight strand from the origin along +X.
    Cantilever,
    /// One straight strand from the origin along +Y.
    Column,
}

impl Style {
    /// Every style, in the order of the CLI help.
    pub const ALL: [Style; 5] = [
        Style::Straight,
        Style::Wavy,
        Style::Curly,
        Style::Cantilever,
        Style::Column,
    ];

    /// The lower-case name (`straight`, `wavy`, `curly`, `cantilever`, `column`).
    pub fn name(self) -> &'static str {
        match self {
            Style::Straight => "straight",
            Style::Wavy => "wavy",
            Style::Curly => "curly",
            Style::Cantilever => "cantilever",
            Style::Column => "column",
        }
    }

    /// Whether the style grows strands from the scalp sphere (else: one test strand).
    pub fn on_scalp(self) -> bool {
        matches!(self, Style::Straight | Style::Wavy | Style::Curly)
    }
}

impl fmt::Display for Style {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Style {
    type Err = String;

    /// Parse a style name, case-insensitive.
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        Style::ALL
            .into_iter()
            .find(|st| st.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                format!(
                    "unknown groom style '{s}' (expected one of: {})",
                    Style::ALL.map(Style::name).join(", ")
                )
            })
    }
}

/// Settings of [`generate`]. Lengths in metres (the generated groom's units).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GenerateParams {
    /// Strand shape. Default `straight`.
    pub style: Style,
    /// Number of strands, at least 1; exactly 1 for `cantilever` and `column`. Default 100
    /// ([`GenerateParams::for_style`] gives 1 for the single-strand styles).
    pub strands: usize,
    /// Points per strand, root included, at least 3. Default 32.
    pub points: usize,
    /// Polyline length of every strand, m, finite and positive. Default 0.2.
    pub length: f64,
    /// Seed of the random roots and in-plane directions. Default 0.
    pub seed: u64,
    /// Radius of the scalp sphere centred at the origin, m, positive. Default 0.1.
    pub scalp_radius: f64,
    /// Half-angle of the scalp cap around +Y holding the roots, radians, in (0, π].
    /// Default π/3 (60°).
    pub cap_angle: f64,
    /// Strand width (diameter) written to `widths`, m, finite and non-negative; 0 writes no
    /// widths. Default 8e-5 (80 µm, a typical human hair).
    pub width: f64,
    /// `wavy`: largest angle between the tangent and the scalp normal, radians, in [0, π/2).
    /// Default 0.5.
    pub wave_angle: f64,
    /// `wavy`: arc length of one wave period, m, positive. Default 0.05.
    pub wave_length: f64,
    /// `curly`: helix radius, m, positive. Default 0.008.
    pub curl_radius: f64,
    /// `curly`: helix rise per turn along the normal, m, finite and non-negative. Default 0.02.
    pub curl_pitch: f64,
}

impl Default for GenerateParams {
    fn default() -> Self {
        GenerateParams {
            style: Style::Straight,
            strands: 100,
            points: 32,
            length: 0.2,
            seed: 0,
            scalp_radius: 0.1,
            cap_angle: PI / 3.0,
            width: 8e-5,
            wave_angle: 0.5,
            wave_length: 0.05,
            curl_radius: 0.008,
            curl_pitch: 0.02,
        }
    }
}

fn bad(message: String) -> GroomError {
    GroomError::invalid(None, None, format!("GenerateParams: {message}"))
}

impl GenerateParams {
    /// The defaults for `style`: 100 strands for the scalp styles, 1 for `cantilever` and
    /// `column`.
    pub fn for_style(style: Style) -> Self {
        GenerateParams {
            style,
            strands: if style.on_scalp() { 100 } else { 1 },
            ..GenerateParams::default()
        }
    }

    /// Check every setting (see the field documentation); for `curly`, also that the helix
    /// gets at least 4 points per turn.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(bad(format!("{name} must be finite and positive, got {x}")))
            }
        };
        if self.strands == 0 {
            return Err(bad("strands must be at least 1".into()));
        }
        if !self.style.on_scalp() && self.strands != 1 {
            return Err(bad(format!(
                "style {} makes exactly one strand, got strands = {}",
                self.style, self.strands
            )));
        }
        if self.points < 3 {
            return Err(bad(format!(
                "points must be at least 3, got {}",
                self.points
            )));
        }
        positive("length", self.length)?;
        positive("scalp_radius", self.scalp_radius)?;
        if !(self.cap_angle > 0.0 && self.cap_angle <= PI) {
            return Err(bad(format!(
                "cap_angle must be in (0, π] radians, got {}",
                self.cap_angle
            )));
        }
        if !(self.width.is_finite() && self.width >= 0.0) {
            return Err(bad(format!(
                "width must be finite and non-negative, got {}",
                self.width
            )));
        }
        if !(self.wave_angle >= 0.0 && self.wave_angle < FRAC_PI_2) {
            return Err(bad(format!(
                "wave_angle must be in [0, π/2) radians, got {}",
                self.wave_angle
            )));
        }
        positive("wave_length", self.wave_length)?;
        positive("curl_radius", self.curl_radius)?;
        if !(self.curl_pitch.is_finite() && self.curl_pitch >= 0.0) {
            return Err(bad(format!(
                "curl_pitch must be finite and non-negative, got {}",
                self.curl_pitch
            )));
        }
        if self.style == Style::Curly {
            let h = self.segment_length();
            let longest = helix_chord(self.curl_radius, self.curl_pitch, FRAC_PI_2);
            if h > longest {
                return Err(bad(format!(
                    "curly: segments of {h} m are too long for curl_radius {} and curl_pitch {} \
                     (fewer than 4 points per turn, longest allowed {longest} m); use more \
                     points, a shorter length or a larger curl",
                    self.curl_radius, self.curl_pitch
                )));
            }
        }
        Ok(())
    }

    /// The length of every segment: `length / (points - 1)`.
    pub fn segment_length(&self) -> f64 {
        self.length / (self.points - 1) as f64
    }
}

/// Chord of a helix of radius `r` and rise `pitch` per turn over the angle `dt`.
fn helix_chord(r: f64, pitch: f64, dt: f64) -> f64 {
    let k = pitch / (2.0 * PI);
    ((2.0 * r * (0.5 * dt).sin()).powi(2) + (k * dt).powi(2)).sqrt()
}

/// The helix angle step whose chord is `h`, in (0, π/2] (the chord grows with the angle there).
fn helix_step(r: f64, pitch: f64, h: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, FRAC_PI_2);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if helix_chord(r, pitch, mid) < h {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Generate a groom (see the module documentation). Deterministic: the same parameters give
/// the same groom, bit for bit.
pub fn generate(params: &GenerateParams) -> Result<Groom> {
    params.validate()?;
    let p = params;
    let h = p.segment_length();
    let mut points = Vec::with_capacity(p.strands * p.points);
    match p.style {
        Style::Cantilever | Style::Column => {
            let axis = if p.style == Style::Cantilever { 0 } else { 1 };
            for i in 0..p.points {
                let mut q = [0.0; 3];
                q[axis] = i as f64 * h;
                points.push(q);
            }
        }
        Style::Straight | Style::Wavy | Style::Curly => {
            let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
            let cos_cap = p.cap_angle.cos();
            let helix_dt =
                (p.style == Style::Curly).then(|| helix_step(p.curl_radius, p.curl_pitch, h));
            for _ in 0..p.strands {
                let (u, v, w): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
                // Uniform by area on the cap: cos(polar angle) uniform in [cos cap, 1].
                let cos_theta = 1.0 - u * (1.0 - cos_cap);
                let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
                let phi = 2.0 * PI * v;
                let n = [sin_theta * phi.cos(), cos_theta, sin_theta * phi.sin()];
                let reference = if n[0].abs() < 0.9 {
                    [1.0, 0.0, 0.0]
                } else {
                    [0.0, 0.0, 1.0]
                };
                let normal = cross(n, reference);
                let e1 = div(normal, norm(normal));
                let e2 = cross(n, e1);
                let psi = 2.0 * PI * w;
                let b = axpy(scale(e1, psi.cos()), psi.sin(), e2);
                let c = cross(n, b);
                let root = scale(n, p.scalp_radius);
                match helix_dt {
                    None => {
                        let mut q = root;
                        points.push(q);
                        for i in 0..p.points - 1 {
                            let alpha = if p.style == Style::Wavy {
                                p.wave_angle * (2.0 * PI * i as f64 * h / p.wave_length).sin()
                            } else {
                                0.0
                            };
                            let dir = axpy(scale(n, alpha.cos()), alpha.sin(), b);
                            q = axpy(q, h, dir);
                            points.push(q);
                        }
                    }
                    Some(dt) => {
                        let k = p.curl_pitch / (2.0 * PI);
                        for i in 0..p.points {
                            let t = i as f64 * dt;
                            let q = axpy(
                                axpy(
                                    axpy(root, p.curl_radius * t.sin(), b),
                                    p.curl_radius * (1.0 - t.cos()),
                                    c,
                                ),
                                k * t,
                                n,
                            );
                            points.push(q);
                        }
                    }
                }
            }
        }
    }
    let mut groom = Groom::from_curves(vec![p.points; p.strands], points);
    if p.width > 0.0 {
        groom.widths = Some(vec![p.width; groom.vertex_count()]);
    }
    Ok(groom)
}
