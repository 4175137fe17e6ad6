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
//! - `draped`: shoulder-length hair that lies on the head and hangs (default length 0.3 m, see
//!   [`GenerateParams::for_style`]). Every strand is a curve in the vertical plane through its
//!   root and the sphere's Y axis (`r` the scalp radius), with `n` the root normal and `t` the unit tangent of the great
//!   circle from the root towards the bottom of the sphere (towards −Y; `b` at the pole), in
//!   four pieces joined with continuous tangents, offset `δ` = [`GenerateParams::drape_offset`]:
//!   1. it leaves the scalp along `n` (a straight piece of length `√(r (r + δ)) − r`, about
//!      `δ / 2`),
//!   2. turns towards `t` on a fillet circle of radius `δ / 2`, tangent to the normal line and
//!      to the circle of radius `r + δ`: every fillet point lies at least as far from the
//!      centre as the end of the straight piece,
//!   3. follows the great circle at radius `r + δ` (2.5 mm above the scalp by default) down to
//!      the sphere's equator (`y = 0`), where its tangent is −Y,
//!   4. leaves it tangentially and hangs straight down (−Y), with a little waviness across the
//!      plane (horizontal, so it never nears the head): a lateral offset
//!      `a (1 − cos(2π y / λ))` after a drop `y`, zero slope at the equator, with a seeded
//!      amplitude `a` ∈ [½, 1] · [`GenerateParams::drape_wave_amplitude`], wave length
//!      `λ` ∈ [¾, 5⁄4] · [`GenerateParams::drape_wave_length`] and side. These three numbers
//!      come from a second ChaCha8 stream of the seed, so the roots are the other scalp
//!      styles' roots.
//!
//!   The points are placed along this curve by a chord walk: each is the first point of the
//!   curve beyond the previous one at the straight-line distance `length / (points - 1)`
//!   (found by stepping along the curve and bisecting), so the segments are equal and the
//!   polyline length is `length`. No vertex lies inside the head sphere: the root is on it, the
//!   straight piece goes out along the normal, the fillet stays beyond its end, the arc is at
//!   `r + δ` and the hanging part at least `r + δ` from the axis. A chord of the arc sags below
//!   it by `h² / 8(r + δ)` (0.19 mm for 25 points over 0.3 m), so the segments stay outside
//!   too while that is below `δ` (segments up to 45 mm with the defaults). Roots must lie
//!   above the equator: `cap_angle` below π/2 (with room for the fillet).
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

use preload_math::vec3::{axpy, cross, distance, div, dot, norm, scale};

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
    /// Long hair lying on the head sphere and hanging down from its equator.
    Draped,
    /// One straight strand from the origin along +X.
    Cantilever,
    /// One straight strand from the origin along +Y.
    Column,
}

impl Style {
    /// Every style, in the order of the CLI help.
    pub const ALL: [Style; 6] = [
        Style::Straight,
        Style::Wavy,
        Style::Curly,
        Style::Draped,
        Style::Cantilever,
        Style::Column,
    ];

    /// The lower-case name (`straight`, `wavy`, `curly`, `draped`, `cantilever`, `column`).
    pub fn name(self) -> &'static str {
        match self {
            Style::Straight => "straight",
            Style::Wavy => "wavy",
            Style::Curly => "curly",
            Style::Draped => "draped",
            Style::Cantilever => "cantilever",
            Style::Column => "column",
        }
    }

    /// Whether the style grows strands from the scalp sphere (else: one test strand).
    pub fn on_scalp(self) -> bool {
        matches!(
            self,
            Style::Straight | Style::Wavy | Style::Curly | Style::Draped
        )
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

/// The most vertices a generated groom may have (100 million: 2.4 GB of points, ten times
/// a studio's largest groom).
pub const MAX_GENERATED_VERTICES: usize = 100_000_000;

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
    /// Polyline length of every strand, m, finite and positive. Default 0.2
    /// ([`GenerateParams::for_style`] gives 0.3 for `draped`: shoulder length).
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
    /// `draped`: height of the strand above the scalp where it follows the sphere, m, finite,
    /// positive and below `scalp_radius`. Default 0.0025 (2.5 mm).
    pub drape_offset: f64,
    /// `draped`: largest lateral offset of the hanging part's waviness, m, finite and
    /// non-negative (0: straight down); each strand draws its own in [½, 1] times it.
    /// Default 0.004.
    pub drape_wave_amplitude: f64,
    /// `draped`: wave length of the hanging part's waviness along the drop, m, positive; each
    /// strand draws its own in [¾, 5⁄4] times it. Default 0.08.
    pub drape_wave_length: f64,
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
            drape_offset: 0.0025,
            drape_wave_amplitude: 0.004,
            drape_wave_length: 0.08,
        }
    }
}

fn bad(message: String) -> GroomError {
    GroomError::invalid(None, None, format!("generate: {message}"))
}

impl GenerateParams {
    /// The defaults for `style`: 100 strands for the scalp styles, 1 for `cantilever` and
    /// `column`; length 0.3 m for `draped` (0.2 m for the others).
    pub fn for_style(style: Style) -> Self {
        GenerateParams {
            style,
            strands: if style.on_scalp() { 100 } else { 1 },
            length: if style == Style::Draped { 0.3 } else { 0.2 },
            ..GenerateParams::default()
        }
    }

    /// Check every setting (see the field documentation); for `curly`, also that the helix
    /// gets at least 4 points per turn; for `draped`, that the roots lie above the equator
    /// with room for the fillet.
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
        // Refused before anything is allocated (a groom of 10¹² strands aborted the process).
        if self.strands.saturating_mul(self.points) > MAX_GENERATED_VERTICES {
            return Err(bad(format!(
                "strands × points must be at most {MAX_GENERATED_VERTICES} vertices, got {} × {}",
                self.strands, self.points
            )));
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
        if !(self.drape_offset.is_finite()
            && self.drape_offset > 0.0
            && self.drape_offset < self.scalp_radius)
        {
            return Err(bad(format!(
                "drape_offset must be finite, positive and below scalp_radius {}, got {}",
                self.scalp_radius, self.drape_offset
            )));
        }
        if !(self.drape_wave_amplitude.is_finite() && self.drape_wave_amplitude >= 0.0) {
            return Err(bad(format!(
                "drape_wave_amplitude must be finite and non-negative, got {}",
                self.drape_wave_amplitude
            )));
        }
        positive("drape_wave_length", self.drape_wave_length)?;
        if self.style == Style::Draped {
            let fillet_end = Drape::fillet(self.scalp_radius, self.drape_offset).2;
            if self.cap_angle + fillet_end >= FRAC_PI_2 {
                return Err(bad(format!(
                    "draped: cap_angle must be below π/2 − {fillet_end} radians (roots above \
                     the equator, with room for the fillet), got {}",
                    self.cap_angle
                )));
            }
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

/// The `draped` curve of one strand (see the module documentation), parametrised by `σ`:
/// arc length over the lift, the fillet and the arc, then the drop below the equator.
struct Drape {
    /// Root normal (unit).
    n: [f64; 3],
    /// Unit tangent of the great circle from the root towards the bottom.
    t: [f64; 3],
    /// Unit normal of the strand's plane (horizontal): the waviness direction.
    side: [f64; 3],
    /// Scalp radius.
    r: f64,
    /// Fillet radius `δ / 2`.
    c: f64,
    /// Distance from the centre where the straight lift ends and the fillet starts.
    x_c: f64,
    /// Angle along the great circle where the fillet meets the arc.
    phi1: f64,
    /// Angle along the great circle of the equator (the tangent is −Y there).
    phi_eq: f64,
    /// Radius of the arc, `r + δ`.
    big: f64,
    /// Signed waviness amplitude, m.
    amplitude: f64,
    /// Waviness wave number `2π / λ`, 1/m.
    wave_number: f64,
}

impl Drape {
    /// Fillet radius, lift end and the great-circle angle where the fillet meets the arc, for
    /// scalp radius `r` and offset `delta`.
    fn fillet(r: f64, delta: f64) -> (f64, f64, f64) {
        let big = r + delta;
        let c = 0.5 * delta;
        let x_c = (big * (big - 2.0 * c)).sqrt();
        (c, x_c, c.atan2(x_c))
    }

    /// Lengths of the lift, the fillet and the arc.
    fn pieces(&self) -> (f64, f64, f64) {
        (
            self.x_c - self.r,
            self.c * (FRAC_PI_2 + self.phi1),
            self.big * (self.phi_eq - self.phi1),
        )
    }

    /// Unit vector at angle `phi` along the great circle from the root.
    fn circle(&self, phi: f64) -> [f64; 3] {
        axpy(scale(self.n, phi.cos()), phi.sin(), self.t)
    }

    /// The curve point at parameter `sigma ≥ 0`.
    fn point(&self, sigma: f64) -> [f64; 3] {
        let (lift, fillet, arc) = self.pieces();
        if sigma <= lift {
            return scale(self.n, self.r + sigma);
        }
        let s = sigma - lift;
        if s <= fillet {
            // The fillet circle's centre is x_c n + c t; it starts at x_c n heading along n.
            let g = s / self.c;
            let centre = axpy(scale(self.n, self.x_c), self.c, self.t);
            return axpy(
                axpy(centre, -self.c * g.cos(), self.t),
                self.c * g.sin(),
                self.n,
            );
        }
        let s = s - fillet;
        if s <= arc {
            return scale(self.circle(self.phi1 + s / self.big), self.big);
        }
        let y = s - arc;
        let equator = scale(self.circle(self.phi_eq), self.big);
        let lateral = self.amplitude * (1.0 - (self.wave_number * y).cos());
        axpy(axpy(equator, -y, [0.0, 1.0, 0.0]), lateral, self.side)
    }

    /// `count` points along the curve from its root, consecutive ones `h` apart (chord walk).
    fn walk(&self, count: usize, h: f64, out: &mut Vec<[f64; 3]>) {
        // Steps short against the segment and against the fillet, so that the first crossing
        // of the distance h is bracketed.
        let step = 0.25 * h.min(self.c);
        let mut sigma = 0.0;
        let mut q = self.point(0.0);
        out.push(q);
        for _ in 1..count {
            let mut lo = sigma;
            let mut hi = sigma + step;
            while distance(q, self.point(hi)) < h {
                lo = hi;
                hi += step;
            }
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if distance(q, self.point(mid)) < h {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            // The end whose chord is nearer h.
            let (a, b) = (self.point(lo), self.point(hi));
            let (next, at) = if (distance(q, a) - h).abs() <= (distance(q, b) - h).abs() {
                (a, lo)
            } else {
                (b, hi)
            };
            q = next;
            sigma = at;
            out.push(q);
        }
    }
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
        Style::Straight | Style::Wavy | Style::Curly | Style::Draped => {
            let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
            // The drape's waviness draws from its own stream: the roots stay the same.
            let mut wave_rng = ChaCha8Rng::seed_from_u64(p.seed);
            wave_rng.set_stream(1);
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
                if p.style == Style::Draped {
                    let (ra, rl, rs): (f64, f64, f64) =
                        (wave_rng.random(), wave_rng.random(), wave_rng.random());
                    let down = [0.0, -1.0, 0.0];
                    let along = axpy(down, -dot(down, n), n);
                    // At the pole the great circle towards the bottom is any: take b.
                    let t = if norm(along) > 1e-9 {
                        div(along, norm(along))
                    } else {
                        b
                    };
                    let theta0 = n[1].clamp(-1.0, 1.0).acos();
                    let (c, x_c, phi1) = Drape::fillet(p.scalp_radius, p.drape_offset);
                    let side = cross(n, t);
                    let drape = Drape {
                        n,
                        t,
                        side: div(side, norm(side)),
                        r: p.scalp_radius,
                        c,
                        x_c,
                        phi1,
                        phi_eq: FRAC_PI_2 - theta0,
                        big: p.scalp_radius + p.drape_offset,
                        amplitude: p.drape_wave_amplitude
                            * (0.5 + 0.5 * ra)
                            * if rs < 0.5 { -1.0 } else { 1.0 },
                        wave_number: 2.0 * PI / (p.drape_wave_length * (0.75 + 0.5 * rl)),
                    };
                    drape.walk(p.points, h, &mut points);
                    continue;
                }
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
