//! Settings of the optimizer: plain structs with documented defaults and a `validate()`.

use crate::PreloadError;

/// Which optimizer runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Algorithm 1 of the production talk, faithfully: `steps` ramp steps, damped fixed-point
    /// iteration `X += α F⁻¹ dx` at each, fail-safe pins on failure.
    Paper,
    /// The accelerated closed-box method (the default, as in [`PreloadSettings::default`]):
    /// Anderson-accelerated fixed point, adaptive ramp, loose intermediate tolerances, falling
    /// back to the paper's damped update and fail-safe.
    #[default]
    Fast,
}

impl Method {
    /// A short label: `paper` or `fast`.
    pub fn label(self) -> &'static str {
        match self {
            Method::Paper => "paper",
            Method::Fast => "fast",
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

impl std::str::FromStr for Method {
    type Err = PreloadError;

    fn from_str(s: &str) -> Result<Method, PreloadError> {
        match s {
            "paper" => Ok(Method::Paper),
            "fast" => Ok(Method::Fast),
            other => Err(PreloadError::InvalidSettings {
                field: "method",
                message: format!("unknown method {other:?} (expected \"paper\" or \"fast\")"),
            }),
        }
    }
}

/// Settings of a preload run. All tolerances are relative to the strand's length `L` (the
/// polyline length of the goal).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PreloadSettings {
    /// Which optimizer runs. Default: [`Method::Fast`] (the same verify, pins only where
    /// needed, at a fraction of the settles); [`Method::Paper`] is the faithful Algorithm 1.
    pub method: Method,
    /// Ramp steps `n`: the load grows as `i / n` of the full load. The paper method takes all of
    /// them; the fast method never steps finer than `1 / n` and stops exactly at the fractions
    /// the artist map needs. Default 100.
    pub steps: usize,
    /// Damping `α` of the paper's update `X += α F⁻¹ dx` (dimensionless, in [1e-3, 1]). Default
    /// 0.1.
    pub step_size: f64,
    /// Threshold `h`: an inner loop has converged when the largest distance of a free vertex from
    /// its goal is at most `h · L`. The paper method applies it at every ramp step, the fast
    /// method at map stops and at full load. Default 5e-6: half of the 1e-5 that `verify` is
    /// held to, because verify settles from a cold start and the backend's own force tolerance
    /// moves the equilibrium slightly.
    pub tolerance: f64,
    /// Cap on rest-shape updates per inner-loop attempt of the paper's damped iteration (one
    /// attempt takes at most this many + 1 settles); reaching it fails the attempt and triggers the
    /// fail-safe. Default 1000.
    pub max_inner_iterations: usize,
    /// The inner loop fails when the residual grew for this many consecutive iterations (paper's
    /// "growing residual"); the fast method counts consecutive rejected iterates the same way.
    /// Default 5.
    pub growth_limit: usize,
    /// The damped inner loop also fails when its best residual has not improved by 1 % within
    /// this many iterations (a stalled loop, e.g. a strand whose shape no longer depends on its
    /// rest shape); 0 disables the test. An extension of the paper that only saves settles: a
    /// healthy damped loop improves by about `α` per iteration. Default 100.
    pub stall_iterations: usize,
    /// Settings of the fast method (ignored by the paper method).
    pub fast: FastSettings,
}

impl Default for PreloadSettings {
    fn default() -> Self {
        PreloadSettings {
            method: Method::Fast,
            steps: 100,
            step_size: 0.1,
            tolerance: 5e-6,
            max_inner_iterations: 1000,
            growth_limit: 5,
            stall_iterations: 100,
            fast: FastSettings::default(),
        }
    }
}

/// Settings of the accelerated method.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FastSettings {
    /// Anderson memory: how many past iterates the extrapolation uses (1 to 20). Default 5.
    pub memory: usize,
    /// Mixing `β` of the Anderson update `X + β G(X) - ...` (1 is the undamped fixed-point map;
    /// in (0, 1]). Default 1.
    pub mixing: f64,
    /// First ramp step as a fraction of the full load, in (0, 1]; it doubles after every accepted
    /// step (except in a ramp check, see `ramp_check_fraction`) and halves after a rejected
    /// one. Default 1: most strands converge at full load
    /// straight away, and a rejected step costs only its capped attempt (measured: a third
    /// fewer settles than 0.25 on Sintel and the 10k-vertex groom, the same on Ratboy's
    /// upright strands).
    pub initial_step: f64,
    /// Tolerance (relative to `L`) of the ramp steps that are neither the last nor a map stop; it
    /// only has to give the next step a good start; a value below `tolerance` acts as
    /// `tolerance`. Default 1e-3.
    pub intermediate_tolerance: f64,
    /// Settles per accelerated attempt at one ramp step before it is rejected. Default 40.
    pub max_iterations: usize,
    /// An accelerated attempt fails (as stalled) when its best residual has not halved within
    /// this many settles; 0 disables the test. An attempt that converges gains an order of
    /// magnitude in a few settles; one at a load the strand cannot reach wanders for its whole
    /// cap, each settle a long Newton solve of a strand falling over. Default 6. Measured with
    /// the other defaults (Newton iterations, 0 → 6): the draped 0.3 m groom 443,333 → 380,303
    /// (87 → 90 strands pinned), Ratboy 377,559 → 372,878, Sintel 13,490 → 14,600; the
    /// straight 0.25 m groom (66,797) and the 10k wavy groom (29,615) unchanged.
    pub stall_window: usize,
    /// Extrapolate the rest shape linearly from the last two accepted ramp steps before a new
    /// one (a secant predictor). Default true.
    pub predictor: bool,
    /// When the accelerated loop fails at the paper's resolution (a ramp step of one paper
    /// step), try the paper's damped loop (up to `max_inner_iterations` settles) before the
    /// fail-safe pin search. Default true: fewer pins. Measured on 21 Ratboy strands (10 of
    /// them upright, pinned): true 27,523 settles and 211 pins, false 15,331 and 218. Only
    /// with `pin_search` off: the pin search never falls back to the damped loop.
    pub damped_fallback: bool,
    /// How the fast method finds fail-safe pins. When an accelerated attempt at a mandatory
    /// stop (full load, or a map stop) fails, search the pin count once, at that stop, by
    /// bisection over the pin counts with each test warm-started from the rest shape of the
    /// smallest count that converged so far (a continuation in the pin count instead of the
    /// load; see [`FastSettings::search_rejections`]). With it, an accelerated ramp attempt
    /// also ends at its first settle that does not converge (the search answers it, not a
    /// retry: a strand that falls over under the load runs Newton to its cap settle after
    /// settle). Default true. False: the earlier
    /// behaviour, which halved the ramp step down to the paper's resolution and raised the pin
    /// count there, step after step with the load (each rise a failed accelerated attempt, a
    /// damped attempt and a search: Ratboy's pinned strands cost about 100 times the settles
    /// of a free one).
    pub pin_search: bool,
    /// With `pin_search`: consecutive rejected iterates (residual not lowered) that fail one
    /// test of the pin search (at least 1; the ramp's own attempts use `growth_limit`); a
    /// settle that does not converge fails a test at once. A test only has to tell a pin count
    /// that converges from one that does not, so it gives up sooner. Default 2 (1 took a fifth
    /// fewer settles on 24 pinned Ratboy strands for 0.8 more pins a strand).
    pub search_rejections: usize,
    /// With `pin_search`: when a search added at most this fraction of the strand's vertices
    /// (after the root) as pins, the strand stands nearly on its own, and the pin continuation
    /// (which preloads the part it had pinned only by `extend_preload`'s linear estimate, and
    /// not at all without it) may have missed that a load ramp carries it
    /// with fewer: the ramp check goes on from where the failed step began with the pins from
    /// before the search, halving the step as after a rejection (an accepted step does not
    /// double it again, and an attempt ends at any settle beyond `fall_limit`, not only at its
    /// first: near the load the strand stops standing at, neither comes back); where it
    /// reaches the stop,
    /// the search's pins are dropped; where it fails `ramp_check_failures` times in a row, it
    /// searches the pin count at the stop from where its ramp got to, over the counts below
    /// the first search's (no other count could win: on Ratboy, bounding it so pins 11,778
    /// vertices instead of 11,805 in 230,888 Newton iterations instead of 231,369; on the
    /// draped groom 416 instead of 423 in 406,183 instead of 401,677), and the strand keeps
    /// the first search's pins unless this one found fewer. In [0, 1]; 0 never checks.
    /// Default 0.25. Measured (search at the first failed stop, `search_after_rejections = 0`,
    /// before `fall_limit` and the secants kept by rejected iterates):
    /// 0.25 pins 211 of the draped groom's 400 strands (1,214 vertices) in 430,890 Newton
    /// iterations, 0.5 pins 131 (565) in 522,895, but doubles Ratboy's iterations (414,973 →
    /// 831,247), whose pinned strands need about half their vertices pinned.
    pub ramp_check_fraction: f64,
    /// Failed attempts in a row after which a ramp check searches the pin count at its stop
    /// (0: no ramp check). Default 3.
    pub ramp_check_failures: usize,
    /// With `pin_search`: 0 searches the pin count as soon as an attempt at a stop fails; N > 0
    /// first halves the ramp step N times (N + 1 failed attempts in a row), so that a strand
    /// which stands with a load ramp gets its ramp before any pins. Default 1. Strands that
    /// the load turns over skip the halvings whatever this is (`fall_limit`). Measured with the
    /// other defaults (Newton iterations; strands pinned, vertices pinned):
    ///
    /// | groom | 0 | 1 |
    /// |---|---|---|
    /// | draped 0.3 m, 400 × 25 | 397,740; 156, 880 | 380,303; 90, 420 |
    /// | Ratboy | 304,686; 752, 11,807 | 372,878; 752, 11,803 |
    /// | straight 0.25 m, 400 × 25 | 66,797; 400, 6,719 | 66,797; 400, 6,719 |
    ///
    /// The stepwise fail-safe (`pin_search` off) pins 120 draped strands (521 vertices): 1
    /// pins long hair less than it does, for 22 % more iterations on Ratboy than 0.
    pub search_after_rejections: usize,
    /// With `pin_search`: a ramp attempt whose first settle left the free part of the strand
    /// farther from the goal (at some free vertex) than this many times that part's length
    /// (the part hanging from the last fail-safe pin: the whole strand without pins) ends
    /// there (counted as `fell`), and the pin count is searched at once, without the halvings
    /// of `search_after_rejections`. A ramp check's attempt ends at any of its settles that
    /// went that far; the check then halves its step as after any failed attempt (see
    /// `ramp_check_failures`). A vertex that far from its goal means the load turned
    /// the part over (0.8 is a straight part turned about its base by 47°): it toppled from
    /// an equilibrium its rest shape cannot hold, as an upright strand above its critical
    /// load does, and a smaller load step does not change that; pins do. A strand that fails
    /// after sagging less is one the fixed-point iteration needs a load ramp for. Positive; a
    /// value above 2 turns it off where the settled free part is about as long as the goal's
    /// (a vertex is then at most twice that length from its goal; 10 always does). Default
    /// 0.8. Measured first-settle distances (over `L`, at
    /// full load without pins, with the ramp check): Ratboy's strands that need more than 7
    /// pins 0.78 to 1.75 (a tenth of them below 0.91), the ones a ramp check freed 0.67 to
    /// 0.90, the ones that converged at once up to 0.79; the straight 0.25 m groom 1.5 to
    /// 1.8, the draped groom 0.03 to 0.29, the 10k wavy groom up to 0.63. Where a strand that
    /// stands with a ramp falls this far, the search's few pins send it to the ramp check
    /// (`ramp_check_fraction`), which frees it. Measured with the other defaults of the time,
    /// before `extend_preload` and the ramp check's bounded search (Newton iterations; strands
    /// pinned, vertices pinned):
    ///
    /// | groom | 1 | 0.85 | 0.8 | 0.75 |
    /// |---|---|---|---|---|
    /// | Ratboy | 266,339; 751, 11,805 | 231,729; 751, 11,805 | 231,369; 751, 11,805 | 238,342; 751, 11,805 |
    /// | draped 0.3 m, 400 × 25 | 403,762; 90, 424 | 402,279; 90, 423 | 401,677; 90, 423 | – |
    /// | draped, strands 0..40 on the head sphere (qp) | 14,047; 17, 117 | 14,047; 17, 117 | 13,971; 17, 117 | – |
    /// | Sintel (cm) | 12,935; 1, 2 | 12,935; 1, 2 | 12,513; 1, 2 | – |
    ///
    /// The straight 0.25 m groom (44,227), the 10k wavy groom (11,094), the wavy 100 × 100
    /// groom (2,861) and the curly 20 × 100 groom (33,599; 20, 725) are the same at all
    /// four.
    pub fall_limit: f64,
    /// With `pin_search`: where the first settle of an attempt leaves the free part farther
    /// from the goal than this many times its length (as `fall_limit` measures it), the part
    /// has toppled, though perhaps not far enough to stop the attempt at once: a test of the
    /// pin search fails there (counted as `fell`; a test also fails at a later settle that
    /// leaves it that far), and a ramp attempt at a stop that goes on to fail searches the
    /// pins at once instead of halving the load step first. Neither can cost a strand that
    /// converges at the load its attempt is at; only the test's pin count or the ramp's
    /// halvings are at stake. 0.7 is a straight part turned about its base by 41°.
    /// Positive; a value above 2 turns it off (as for `fall_limit`). Default 0.7. Of Ratboy's
    /// 4,085 tests, the 216
    /// whose first settle was above 0.7 of the free length all failed (9 of the 628 above 0.5
    /// converged). Measured against off (3), with the other defaults (Newton iterations;
    /// strands pinned, vertices pinned; off before `MOMENT_RATIO_LIMIT`):
    ///
    /// | groom | off | 0.7 |
    /// |---|---|---|
    /// | Ratboy | 358,834; 751, 11,800 | 269,645; 751, 11,805 |
    /// | draped 0.3 m, 400 × 25 | 418,164; 89, 417 | 405,150; 90, 424 |
    /// | straight 0.25 m, 400 × 25 | 67,996; 400, 6,719 | 45,324; 400, 6,719 |
    pub topple_limit: f64,
    /// An accelerated attempt whose first settle left the strand farther than this many strand
    /// lengths from the goal iterates the update in intrinsic coordinates
    /// ([`crate::deformation::intrinsic_update`]) instead of `X + F⁻¹ (x_goal - x)`: every edge
    /// of the rest shape changes its length and its turn from its parent edge by the difference
    /// between the goal's edge and the settled edge, each in its own curve's parent frame, and
    /// the rest shape is rebuilt from the root. Both updates agree to first order in small
    /// motions; at large rotations (a sag of half the strand) the position update is off by the
    /// rotation the displacement went through along the strand, the intrinsic one only by the
    /// change of the load's moment with the shape, since it works on the strain (the change of
    /// the strand's local shape) that the material responds to, and `moment_correction` takes
    /// most of that. Below the threshold the position update is kept: on strands that lie on a
    /// collider it pins fewer (the contact, not the rest shape, sets their turns there), and
    /// where they sag little the two differ little. At least 0; 0 always, `inf` never. Default
    /// 0.3. Measured with the other defaults (Newton iterations; strands pinned, vertices
    /// pinned; the 0 and `inf` columns before `MOMENT_RATIO_LIMIT`, which changed the 0.3
    /// column by at most 2 %):
    ///
    /// | groom | `inf` (the position update) | 0.3 | 0 |
    /// |---|---|---|---|
    /// | 10k wavy 0.1 m, 400 × 25 | 29,615 | 11,094 | 10,896 |
    /// | wavy 0.1 m, 100 × 100 | 17,990 | 2,861 | 2,822 |
    /// | Sintel (cm) | 14,869; 1, 2 | 12,961; 1, 2 | 10,282; 1, 2 |
    /// | Ratboy | 288,836; 752, 11,807 | 269,645; 751, 11,805 | 256,862; 752, 11,912 |
    /// | draped 0.3 m, 400 × 25 | 383,745; 91, 427 | 405,150; 90, 424 | 253,048; 90, 438 |
    /// | draped, strands 0..40 on the head sphere (qp) | 14,034; 17, 117 | 14,214; 17, 117 | 11,693; 23, 146 |
    /// | straight 0.25 m, 400 × 25 | 45,324; 400, 6,719 | 45,324; 400, 6,719 | 41,247; 400, 6,727 |
    pub intrinsic_above: f64,
    /// With the update in intrinsic coordinates, in ramp attempts and polishes whose first settle did not
    /// topple the strand (`topple_limit`): correct each edge's bend for the change of the
    /// load's moment between the settled shape and the goal, with the hinge's compliance
    /// estimated from the settle (`deformation::intrinsic_update`). For a strand that holds
    /// itself up under a large sag, the plain update adds the bend the settled shape's moment
    /// caused, which is not the bend the goal's moment will cause; a linear hinge makes the
    /// corrected step exact. The vertices' mass shares are the goal's Voronoi lengths (times
    /// the radius squared where the groom has radii). The fixed point is the same with or
    /// without it, whatever the mass model: at the goal the correction vanishes. Not in the
    /// pin search's tests (measured, in the vector form of the update: 8 % more Newton
    /// iterations on Ratboy) nor after a topple (a falling strand's moment says nothing of the
    /// hinge). Default true. Measured against false, with the other defaults (Newton
    /// iterations; strands pinned, vertices pinned; false before `MOMENT_RATIO_LIMIT`, which
    /// does not act there):
    ///
    /// | groom | false | true |
    /// |---|---|---|
    /// | 10k wavy 0.1 m, 400 × 25 | 20,957 | 11,094 |
    /// | wavy 0.1 m, 100 × 100 | 13,334 | 2,861 |
    /// | Sintel (cm) | 14,888; 1, 2 | 12,961; 1, 2 |
    /// | Ratboy | 268,759; 751, 11,805 | 269,645; 751, 11,805 |
    /// | draped 0.3 m, 400 × 25 | 393,312; 90, 425 | 405,150; 90, 424 |
    /// | straight 0.25 m, 400 × 25 | 45,324; 400, 6,719 | 45,324; 400, 6,719 |
    pub moment_correction: bool,
    /// With `pin_search`: a test with fewer pins than the count it starts from frees edges
    /// that were held at the goal, whose rest shape the search never preloaded; before its first
    /// settle each of them gets the bend preload of the free part extended onto it
    /// ([`crate::deformation::extend_preload`]): the compliance that the first free edge's
    /// preload shows against the load's moment on it, applied to the load's moment on the
    /// freed edge at the goal, which is largest at the root side. Without it the freed part
    /// starts straight from the goal and the load's moment bends the whole free part down at
    /// the first settle. Closed-box: the compliance is read off the rest shape the search's
    /// own settles produced, with the same mass shares as `moment_correction`. Default true.
    /// Measured with the other defaults (Newton iterations; strands pinned, vertices pinned):
    ///
    /// | groom | false | true |
    /// |---|---|---|
    /// | Ratboy | 230,888; 751, 11,778 | 198,377; 753, 11,930 |
    /// | straight 0.25 m, 400 × 25 | 44,227; 400, 6,719 | 32,178; 400, 6,697 |
    /// | draped 0.3 m, 400 × 25 | 406,183; 90, 416 | 350,554; 91, 434 |
    /// | draped, strands 0..40 on the head sphere (qp) | 13,727; 17, 117 | 12,900; 11, 51 |
    /// | Sintel (cm) | 12,347; 1, 2 | 12,138; 1, 2 |
    /// | curly 0.2 m, 20 × 100 | 33,599; 20, 725 | 33,524; 20, 718 |
    ///
    /// The 10k wavy groom (11,094) and the wavy 100 × 100 groom (2,861), which pin nothing,
    /// are the same. The mass-spring model on 40 strands of the straight groom: 4,225 → 2,741;
    /// 606 → 581 pinned vertices. Scaled down (measured before the cap on the total turn), it
    /// gains less and pins about as many as it does unscaled or none (Ratboy: 0.75 of it
    /// 222,688; 751, 11,809; half of it 232,661; 752, 11,792).
    /// Where it pins more on Ratboy (152 strands one pin more, 27 one fewer), the test at the
    /// smallest count that converged without it fails from the extended start.
    pub extend_preload: bool,
    /// With `pin_search`: the polish of the count the search's last converged test was at
    /// goes on with that test's Anderson history (where the test iterated the position
    /// update, as the polish does), so that its first step is already a secant step, instead
    /// of starting a fresh history. Default true. Measured with the other defaults (Newton
    /// iterations; strands pinned, vertices pinned):
    ///
    /// | groom | false | true |
    /// |---|---|---|
    /// | Ratboy | 166,670; 753, 11,935 | 163,464; 753, 11,935 |
    /// | draped 0.3 m, 400 × 25 | 332,537; 91, 440 | 331,429; 91, 439 |
    /// | straight 0.25 m, 400 × 25 | 30,032; 400, 6,697 | 29,709; 400, 6,697 |
    /// | draped, strands 0..40 on the head sphere (qp) | 12,593; 11, 51 | 12,431; 11, 51 |
    /// | Sintel (cm) | 11,699; 1, 2 | 11,655; 1, 2 |
    /// | curly 0.2 m, 20 × 100 | 33,524; 20, 718 | 33,058; 20, 718 |
    ///
    /// The 10k wavy groom (11,094) and the wavy 100 × 100 groom (2,861), which pin nothing,
    /// are the same.
    pub resume_polish: bool,
}

impl Default for FastSettings {
    fn default() -> Self {
        FastSettings {
            memory: 5,
            mixing: 1.0,
            initial_step: 1.0,
            intermediate_tolerance: 1e-3,
            max_iterations: 40,
            stall_window: 6,
            predictor: true,
            damped_fallback: true,
            pin_search: true,
            search_rejections: 2,
            search_after_rejections: 1,
            fall_limit: 0.8,
            topple_limit: 0.7,
            intrinsic_above: 0.3,
            moment_correction: true,
            extend_preload: true,
            resume_polish: true,
            ramp_check_fraction: 0.25,
            ramp_check_failures: 3,
        }
    }
}

/// The smallest [`PreloadSettings::step_size`] accepted: at `α` the paper's damped update
/// closes the gap by about `α` of itself per settle, so below this it needs thousands of
/// settles per ramp step.
pub const MIN_STEP_SIZE: f64 = 1e-3;

fn invalid(field: &'static str, message: impl Into<String>) -> PreloadError {
    PreloadError::InvalidSettings {
        field,
        message: message.into(),
    }
}

impl PreloadSettings {
    /// Paper settings (Algorithm 1) with everything else at its default.
    pub fn paper() -> Self {
        PreloadSettings {
            method: Method::Paper,
            ..PreloadSettings::default()
        }
    }

    /// Fast settings with everything else at its default (the same as the default).
    pub fn fast() -> Self {
        PreloadSettings::default()
    }

    /// Check every field's range; the error names the field.
    pub fn validate(&self) -> Result<(), PreloadError> {
        if self.steps == 0 || self.steps > 1_000_000 {
            return Err(invalid("steps", "must be between 1 and 1000000"));
        }
        if !(self.step_size >= MIN_STEP_SIZE && self.step_size <= 1.0) {
            return Err(invalid(
                "step_size",
                format!(
                    "must be in [{MIN_STEP_SIZE}, 1] (a smaller damping moves the rest shape too \
                     little per settle to converge)"
                ),
            ));
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(invalid(
                "tolerance",
                "must be in (0, 1) (relative to strand length)",
            ));
        }
        if self.max_inner_iterations == 0 {
            return Err(invalid("max_inner_iterations", "must be at least 1"));
        }
        if self.growth_limit == 0 {
            return Err(invalid("growth_limit", "must be at least 1"));
        }
        self.fast.validate()
    }
}

impl FastSettings {
    /// Check every field's range; the error names the field.
    pub fn validate(&self) -> Result<(), PreloadError> {
        if !(1..=20).contains(&self.memory) {
            return Err(invalid("fast.memory", "must be between 1 and 20"));
        }
        if !(self.mixing > 0.0 && self.mixing <= 1.0) {
            return Err(invalid("fast.mixing", "must be in (0, 1]"));
        }
        if !(self.initial_step > 0.0 && self.initial_step <= 1.0) {
            return Err(invalid("fast.initial_step", "must be in (0, 1]"));
        }
        if !(self.intermediate_tolerance > 0.0 && self.intermediate_tolerance < 1.0) {
            return Err(invalid("fast.intermediate_tolerance", "must be in (0, 1)"));
        }
        if self.max_iterations == 0 {
            return Err(invalid("fast.max_iterations", "must be at least 1"));
        }
        if !(0.0..=1.0).contains(&self.ramp_check_fraction) {
            return Err(invalid("fast.ramp_check_fraction", "must be in [0, 1]"));
        }
        if !(self.fall_limit.is_finite() && self.fall_limit > 0.0) {
            return Err(invalid("fast.fall_limit", "must be finite and positive"));
        }
        if !(self.topple_limit.is_finite() && self.topple_limit > 0.0) {
            return Err(invalid("fast.topple_limit", "must be finite and positive"));
        }
        if self.intrinsic_above.is_nan() || self.intrinsic_above < 0.0 {
            return Err(invalid(
                "fast.intrinsic_above",
                "must be at least 0 (inf: never)",
            ));
        }
        if self.search_rejections == 0 {
            return Err(invalid("fast.search_rejections", "must be at least 1"));
        }
        Ok(())
    }
}
