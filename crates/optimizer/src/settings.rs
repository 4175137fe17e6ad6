//! Settings of the optimizer: plain structs with documented defaults and a `validate()`.
//!
//! **Key settings for a TD**: [`PreloadSettings::method`], [`PreloadSettings::steps`],
//! [`PreloadSettings::step_size`] (paper method) and [`PreloadSettings::tolerance`]. Everything
//! else is the expert tier: its defaults were measured on real and generated grooms (the figures
//! are in `docs/performance.md`) and a TD should not need to change them. A limit that can be
//! turned off is an `Option` (`None`, written `"off"` in a configuration file).

use crate::PreloadError;

/// Which optimizer runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Algorithm 1 of the production talk, faithfully: `steps` ramp steps, damped fixed-point
    /// iteration `X += α F⁻¹ dx` at each, fail-safe pins on failure.
    Paper,
    /// The accelerated closed-box method (the default): Anderson-accelerated fixed point,
    /// adaptive ramp, loose intermediate tolerances, and a search of the fail-safe pin count.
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
    /// Which optimizer runs. Default [`Method::Fast`]: the same verify and pins only where
    /// needed, at a fraction of the settles; [`Method::Paper`] is the faithful Algorithm 1.
    pub method: Method,
    /// Ramp steps `n`: the load grows as `i / n` of the full load. The paper method takes all
    /// of them; the fast method never steps finer than `1 / n` and stops exactly at the
    /// fractions the artist map needs. In [1, 10⁶]. Default 100.
    pub steps: usize,
    /// Damping `α` of the paper's update `X += α F⁻¹ dx`, in [1e-3, 1]. Default 0.1. Raise it
    /// for fewer settles on stiff grooms; lower it where the paper method oscillates.
    pub step_size: f64,
    /// Threshold `h`: a strand has converged when the largest distance of a free vertex from
    /// its goal is at most `h · L`. In (0, 1). Default 5e-6: half of the 1e-5 that `verify` is
    /// held to, since verify settles from a cold start and the backend's own force tolerance
    /// moves the equilibrium slightly.
    pub tolerance: f64,
    /// Expert. Cap on rest-shape updates of one attempt of the paper's damped loop (at most
    /// this many + 1 settles); reaching it triggers the fail-safe. At least 1. Default 1000.
    pub max_inner_iterations: usize,
    /// Expert. An attempt fails when its residual grew (the fast method: was rejected) this
    /// many times in a row (the paper's "growing residual"). At least 1. Default 5.
    pub growth_limit: usize,
    /// Expert. The damped loop also fails when its best residual has not improved by 1 %
    /// within this many iterations (a strand whose shape no longer depends on its rest shape);
    /// an extension of the paper that only saves settles. `None` (`"off"`): never. Default 100.
    #[serde(with = "off_or_count")]
    pub stall_iterations: Option<usize>,
    /// Settings of the fast method (ignored by the paper method).
    pub fast: FastSettings,
    /// Switches for comparison studies and for tests of the method's mechanisms; not read
    /// from configuration files (a study sets them in code).
    #[serde(skip)]
    pub study: StudySwitches,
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
            stall_iterations: Some(100),
            fast: FastSettings::default(),
            study: StudySwitches::default(),
        }
    }
}

/// Settings of the accelerated method. The first six are the ones worth knowing; the rest are
/// expert settings of the fail-safe pin search (the measure of a topple, the ramp check).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FastSettings {
    /// Anderson memory: how many past iterates the extrapolation uses, in [1, 20]. Default 5.
    pub memory: usize,
    /// Mixing `β` of the Anderson update (1 is the undamped fixed-point map), in (0, 1].
    /// Default 1.
    pub mixing: f64,
    /// First ramp step as a fraction of the full load, in (0, 1]; it doubles after an
    /// accepted step and halves after a rejected one. Default 1: most strands converge at full
    /// load straight away, and a rejected step costs only its capped attempt.
    pub initial_step: f64,
    /// Tolerance (over `L`) of the ramp steps that are neither the last nor a map stop: they
    /// only give the next step its start. In (0, 1); below `tolerance` it acts as `tolerance`.
    /// Default 1e-3.
    pub intermediate_tolerance: f64,
    /// Settles per accelerated attempt before it is rejected. At least 1. Default 40.
    pub max_iterations: usize,
    /// An attempt fails (as stalled) when its best residual has not halved within this many
    /// settles: one that converges gains an order of magnitude in a few. At least 1; `None`
    /// (`"off"`): never. Default 6.
    #[serde(with = "off_or_count")]
    pub stall_window: Option<usize>,
    /// Expert. Consecutive rejected iterates that fail one test of the pin search (the ramp's
    /// own attempts use `growth_limit`); a test only has to tell a pin count that converges
    /// from one that does not. At least 1. Default 2.
    pub search_rejections: usize,
    /// Expert. Failed attempts at a stop that first halve the ramp step before the pin count
    /// is searched (0: search at the first failure), so that a strand which stands with a
    /// load ramp gets its ramp before any pins. A strand that toppled skips the halvings.
    /// Default 1.
    pub search_after_rejections: usize,
    /// Expert. The topple measure is the largest distance of a free vertex from its goal
    /// after a settle, over the length of the strand's free part (the part hanging from the
    /// last fail-safe pin). At the first settle of an attempt above this limit the part has
    /// **toppled** (0.7 is a straight part turned about its base by 41°): a pin-search test
    /// fails there, and a failed stop searches the pins at once instead of halving the load
    /// step first. Positive; `None` (`"off"`): never. Default 0.7.
    #[serde(with = "off_or_fraction")]
    pub topple_limit: Option<f64>,
    /// Expert. On the topple measure (see `topple_limit`): a ramp attempt whose first settle
    /// is above this limit (a ramp check's: any settle) is **abandoned** there and the pin
    /// count searched, since a smaller load step does not stand a toppled strand up again.
    /// Positive; `None` (`"off"`): never. Default 0.8.
    #[serde(with = "off_or_fraction")]
    pub topple_abandon_limit: Option<f64>,
    /// Expert. An attempt whose first settle left the strand farther than this many strand
    /// lengths from its goal iterates the update in intrinsic coordinates
    /// ([`crate::deformation::intrinsic_update`]: edge lengths and turns, rebuilt from the
    /// root, with the load's moment corrected) instead of `X + F⁻¹ (x_goal − x)`, which is off
    /// by the rotation at large sags. At least 0 (0: always); `None` (`"off"`): never.
    /// Default 0.3.
    #[serde(with = "off_or_fraction")]
    pub intrinsic_above: Option<f64>,
    /// Expert. When a pin search added at most this fraction of the strand's vertices as
    /// pins, the strand stands nearly on its own: a **ramp check** goes on from where the
    /// failed step began with the pins from before, halving the step, and drops the search's
    /// pins where its ramp reaches the stop. In (0, 1]; `None` (`"off"`): no ramp check.
    /// Default 0.25.
    #[serde(with = "off_or_fraction")]
    pub ramp_check_fraction: Option<f64>,
    /// Expert. Failed attempts in a row after which a ramp check searches the pin count at its
    /// stop (over the counts below the first search's). At least 1. Default 3.
    pub ramp_check_failures: usize,
}

impl Default for FastSettings {
    fn default() -> Self {
        FastSettings {
            memory: 5,
            mixing: 1.0,
            initial_step: 1.0,
            intermediate_tolerance: 1e-3,
            max_iterations: 40,
            stall_window: Some(6),
            search_rejections: 2,
            search_after_rejections: 1,
            topple_limit: Some(0.7),
            topple_abandon_limit: Some(0.8),
            intrinsic_above: Some(0.3),
            ramp_check_fraction: Some(0.25),
            ramp_check_failures: 3,
        }
    }
}

/// Switches of the fast method that a comparison study (or a test of one mechanism) turns
/// off; every run from the command line, a configuration file or Python has them on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StudySwitches {
    /// The pin search's tests give the edges they free the bend preload of the free part
    /// extended onto them ([`crate::deformation::extend_preload`]). Default true; off, a
    /// freed part starts straight from the goal.
    pub extend_preload: bool,
}

impl Default for StudySwitches {
    fn default() -> Self {
        StudySwitches {
            extend_preload: true,
        }
    }
}

/// Keys that configuration files of earlier versions may hold, with what became of them.
pub const REMOVED_KEYS: &[(&str, &str)] = &[
    (
        "preload.fast.predictor",
        "removed: the secant predictor of the ramp is always on",
    ),
    (
        "preload.fast.damped_fallback",
        "removed: the fast method's fail-safe is the pin search, which never falls back to the \
         damped loop",
    ),
    (
        "preload.fast.pin_search",
        "removed: the fast method always searches the pin count (the step-by-step fail-safe is \
         the paper method's: preload.method = \"paper\")",
    ),
    (
        "preload.fast.moment_correction",
        "removed: the update in intrinsic coordinates always corrects the load's moment",
    ),
    (
        "preload.fast.extend_preload",
        "removed: the pin search always extends the preload onto the edges it frees",
    ),
    (
        "preload.fast.resume_polish",
        "removed: the pin search's polish always resumes its test's Anderson history",
    ),
    (
        "preload.fast.fall_limit",
        "renamed preload.fast.topple_abandon_limit (\"off\" turns it off)",
    ),
];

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
        if self.stall_iterations == Some(0) {
            return Err(invalid(
                "stall_iterations",
                "must be at least 1 (\"off\" turns the test off)",
            ));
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
        if self.stall_window == Some(0) {
            return Err(invalid(
                "fast.stall_window",
                "must be at least 1 (\"off\" turns the test off)",
            ));
        }
        if self.search_rejections == 0 {
            return Err(invalid("fast.search_rejections", "must be at least 1"));
        }
        for (field, limit) in [
            ("fast.topple_limit", self.topple_limit),
            ("fast.topple_abandon_limit", self.topple_abandon_limit),
        ] {
            if let Some(v) = limit
                && !(v.is_finite() && v > 0.0)
            {
                return Err(invalid(
                    field,
                    "must be finite and positive (\"off\": never)",
                ));
            }
        }
        if let Some(v) = self.intrinsic_above
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(invalid(
                "fast.intrinsic_above",
                "must be finite and at least 0 (\"off\": never)",
            ));
        }
        if let Some(v) = self.ramp_check_fraction
            && !(v > 0.0 && v <= 1.0)
        {
            return Err(invalid(
                "fast.ramp_check_fraction",
                "must be in (0, 1] (\"off\": no ramp check)",
            ));
        }
        if self.ramp_check_failures == 0 {
            return Err(invalid(
                "fast.ramp_check_failures",
                "must be at least 1 (ramp_check_fraction = \"off\" turns the ramp check off)",
            ));
        }
        Ok(())
    }
}

/// The word that turns a limit off in a configuration file.
const OFF: &str = "off";

/// A number of a configuration file, or the word that turns a limit off. Integers stay
/// integers, so that every count round-trips exactly.
enum NumberOrOff {
    Integer(i128),
    Float(f64),
    Off,
}

/// Read a [`NumberOrOff`] from whatever the format holds (TOML and JSON integers and floats,
/// the string `"off"`).
fn number_or_off<'de, D: serde::Deserializer<'de>>(
    d: D,
    expecting: &'static str,
) -> Result<NumberOrOff, D::Error> {
    use serde::de;
    struct Visitor(&'static str);
    impl de::Visitor<'_> for Visitor {
        type Value = NumberOrOff;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str(self.0)
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> Result<NumberOrOff, E> {
            Ok(NumberOrOff::Float(v))
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<NumberOrOff, E> {
            Ok(NumberOrOff::Integer(i128::from(v)))
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<NumberOrOff, E> {
            Ok(NumberOrOff::Integer(i128::from(v)))
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<NumberOrOff, E> {
            match v {
                OFF => Ok(NumberOrOff::Off),
                _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
            }
        }
    }
    d.deserialize_any(Visitor(expecting))
}

/// Serde for an `Option<usize>` written as a count or `"off"`.
mod off_or_count {
    use super::{NumberOrOff, OFF, number_or_off};
    use serde::{Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(value: &Option<usize>, s: S) -> Result<S::Ok, S::Error> {
        match value {
            Some(n) => s.serialize_u64(*n as u64),
            None => s.serialize_str(OFF),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<usize>, D::Error> {
        let expected = "a count (a non-negative integer) or \"off\"";
        match number_or_off(d, expected)? {
            NumberOrOff::Off => Ok(None),
            NumberOrOff::Integer(v) => usize::try_from(v)
                .map(Some)
                .map_err(|_| D::Error::custom(format!("expected {expected}, got {v}"))),
            NumberOrOff::Float(v) => Err(D::Error::custom(format!("expected {expected}, got {v}"))),
        }
    }
}

/// Serde for an `Option<f64>` written as a number or `"off"`.
mod off_or_fraction {
    use super::{NumberOrOff, OFF, number_or_off};
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(value: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match value {
            Some(v) => s.serialize_f64(*v),
            None => s.serialize_str(OFF),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        Ok(match number_or_off(d, "a number or \"off\"")? {
            NumberOrOff::Off => None,
            NumberOrOff::Integer(v) => Some(v as f64),
            NumberOrOff::Float(v) => Some(v),
        })
    }
}
