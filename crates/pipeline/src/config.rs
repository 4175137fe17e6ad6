//! The effective configuration: TOML file, then `--set key=value` overrides, then validation.
//!
//! Every field has a documented default (real hair, SI units), so an empty file is a valid config.
//! `preload config` prints the effective configuration as TOML.

use crate::error::ConfigError;
use preload_groom::Groom;
use preload_optimizer::PreloadSettings;
use preload_settle::Load;
use preload_sim::{Material, ModelKind};
use std::path::Path;

/// Which settle backend answers `S(X, f)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum BackendKind {
    /// Unconstrained Newton on faer's sparse LDLT (no colliders).
    #[default]
    Newton,
    /// Sequential QP through clarabel, with colliders and pins as constraints.
    Qp,
    /// A settle server in another process (`settle.command`), spoken to through the settle
    /// protocol (`docs/settle-protocol.md`); its own material and model, not `[material]`'s.
    External,
}

impl BackendKind {
    /// The config spelling.
    pub fn label(self) -> &'static str {
        match self {
            BackendKind::Newton => "newton",
            BackendKind::Qp => "qp",
            BackendKind::External => "external",
        }
    }
}

/// `[material]`: the rod model and the fibre's physical parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialConfig {
    /// Rod model: `der` (default) or `mass-spring`.
    pub model: ModelKind,
    /// Density, kg/m³ (default 1300).
    pub density: f64,
    /// Fibre radius, m, where the groom has no widths (default 50e-6).
    pub radius: f64,
    /// Young's modulus, Pa (default 3.5e9).
    pub youngs_modulus: f64,
    /// Shear modulus, Pa (default 1.3e9).
    pub shear_modulus: f64,
    /// Use the groom's per-vertex widths as fibre diameters (default false: real grooms store
    /// display widths, not physical fibre diameters).
    pub use_widths: bool,
}

impl Default for MaterialConfig {
    fn default() -> Self {
        let m = Material::default();
        MaterialConfig {
            model: ModelKind::Der,
            density: m.density,
            radius: m.radius,
            youngs_modulus: m.youngs_modulus,
            shear_modulus: m.shear_modulus,
            use_widths: false,
        }
    }
}

impl MaterialConfig {
    /// The physical material.
    pub fn material(&self) -> Material {
        Material {
            density: self.density,
            radius: self.radius,
            youngs_modulus: self.youngs_modulus,
            shear_modulus: self.shear_modulus,
        }
    }
}

/// `[scene]`: gravity and units.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneConfig {
    /// Gravity in m/s² in the groom's axes; absent means 9.81 m/s² along minus the groom's up axis.
    pub gravity: Option<[f64; 3]>,
    /// Groom length units per metre, overriding the file's (absent: the file's value).
    pub units_per_meter: Option<f64>,
}

/// The loosest `settle.tolerance` accepted: a settle stopped at a force residual above this
/// share of the strand's weight leaves a long strand off its equilibrium by more than any
/// preload tolerance can absorb.
pub const MAX_SETTLE_TOLERANCE: f64 = 1e-4;

/// `[settle]`: the forward settle.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SettleConfig {
    /// Backend: `newton` (default), `qp`, or `external` (a settle server: `settle.command`).
    pub backend: BackendKind,
    /// Converged when the force residual (inf-norm over strand weight) is below this (default
    /// 1e-9; at most 1e-4).
    pub tolerance: f64,
    /// Newton (or SQP) iteration cap per strand and settle (default 100; a settle that needs more
    /// is reported `iteration_cap`, and the optimizer treats it as a failed inner iteration).
    pub max_iterations: u32,
    /// The `external` backend's server command line (program and arguments, split like a shell
    /// does; no shell runs), e.g. `"python3 examples/python-settle/server.py"`. Default empty;
    /// required by `external` (`--settle-cmd` sets it). `tolerance` and `max_iterations` are
    /// the server's business then.
    pub command: String,
    /// Seconds the `external` server may take for one request (the handshake included) before
    /// the job fails, its process group killed (default 600).
    pub timeout: f64,
}

impl Default for SettleConfig {
    fn default() -> Self {
        SettleConfig {
            backend: BackendKind::Newton,
            tolerance: 1e-9,
            max_iterations: 100,
            command: String::new(),
            timeout: 600.0,
        }
    }
}

impl SettleConfig {
    /// The external backend's settings from `command` and `timeout`.
    pub fn external(&self) -> preload_external::ExternalSettings {
        preload_external::ExternalSettings {
            command: self.command.clone(),
            timeout: self.timeout,
            ..preload_external::ExternalSettings::new("")
        }
    }
}

/// The range, in SI units, every physical quantity a settle derives (lengths, radius, mass and
/// weight per length, stiffnesses) must lie in. Far outside it the solver's products and
/// squared forces overflow or underflow (a weight of 1e155 N gives an infinite squared norm and
/// every residual 0, a false "converged"), and well before that its line search stalls on
/// rounding (a strand of 1e-94 m, or a modulus of 1e-80 Pa under 1e90 m/s², "converged" by
/// pinning everything without a step). 1e±30 holds every fibre, rope and cable with margins of
/// ten orders and more (real hair: radius 5e-5 m, bend stiffness 2e-8 N·m², stretch
/// stiffness 27 N).
pub const PHYSICAL_RANGE: (f64, f64) = (1e-30, 1e30);

/// `[output]`: the USD property names a result file gives the preload result, so that the
/// tool reading it picks it up (`docs/formats.md`, "Rest-shape names", lists which tool reads which).
/// Applies to `.usda`, `.usdc`, `.usd` and `.usdz` outputs (`.json` has fixed keys); a file
/// written under other names than the defaults marks the properties (`customData`), and every
/// `preload` command finds them again whatever the names.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Full USD property name of the rest points (point3d[]): default
    /// `"primvars:preload:restPoints"`; `"primvars:rest"` for Houdini's `rest` point attribute,
    /// `"primvars:__Pref"` for RenderMan's reference position, `"restShapePoints"` for the
    /// OmniPhysics deformable-curves proposal.
    pub rest_name: String,
    /// Full USD property name of the per-vertex pinned flags (bool[]): default
    /// `"primvars:preload:pinned"`.
    pub pinned_name: String,
}

impl Default for OutputConfig {
    fn default() -> Self {
        let names = preload_groom::UsdNames::default();
        OutputConfig {
            rest_name: names.rest_points,
            pinned_name: names.pinned,
        }
    }
}

impl OutputConfig {
    /// The names as the groom writers take them.
    pub fn usd_names(&self) -> preload_groom::UsdNames {
        preload_groom::UsdNames {
            rest_points: self.rest_name.clone(),
            pinned: self.pinned_name.clone(),
        }
    }
}

/// The keys of the expert tier: their defaults were measured on real and generated grooms
/// (`docs/performance.md`), and a TD should not need them. `preload config` shows them only
/// where a configuration changes them.
pub const EXPERT_KEYS: &[&str] = &[
    "settle.max_iterations",
    "preload.max_inner_iterations",
    "preload.growth_limit",
    "preload.stall_iterations",
    "preload.fast.search_rejections",
    "preload.fast.search_after_rejections",
    "preload.fast.topple_limit",
    "preload.fast.topple_abandon_limit",
    "preload.fast.intrinsic_above",
    "preload.fast.ramp_check_fraction",
    "preload.fast.ramp_check_failures",
    "dynamics.max_splits",
    "dynamics.max_iterations",
];

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Rod model and material.
    pub material: MaterialConfig,
    /// Gravity and units.
    pub scene: SceneConfig,
    /// Forward settle.
    pub settle: SettleConfig,
    /// Preload optimizer (`preload.method`, `preload.steps`, `preload.step_size`,
    /// `preload.tolerance`, `preload.fast.*`; see `preload_optimizer::PreloadSettings`).
    pub preload: PreloadSettings,
    /// Time stepping of `preload simulate` (`dynamics.fps`, `dynamics.substeps`,
    /// `dynamics.mass_damping`, `dynamics.stiffness_damping`; see
    /// `preload_sim::dynamics::StepSettings`).
    pub dynamics: preload_sim::dynamics::StepSettings,
    /// Result file names (`output.rest_name`, `output.pinned_name`).
    pub output: OutputConfig,
}

impl Config {
    /// Load `file` (when given), apply `overrides` (`key.path=value`, value parsed as TOML, else as a
    /// string), and validate.
    pub fn load(file: Option<&Path>, overrides: &[String]) -> Result<Config, ConfigError> {
        match file {
            Some(path) => {
                let text =
                    preload_groom::read_regular_text(path).map_err(|source| ConfigError::Read {
                        path: path.to_path_buf(),
                        source,
                    })?;
                Config::from_text(Some((&text, path)), overrides)
            }
            None => Config::from_text(None, overrides),
        }
    }

    /// [`Config::load`] from memory: `file` is the configuration file's text and the path that
    /// errors name (nothing is read from disk), `None` for no file; then `overrides` are applied
    /// and the result validated, exactly as `load` does. Every input gives a configuration or a
    /// [`ConfigError`] (the fuzz target `config` checks this).
    pub fn from_text(
        file: Option<(&str, &Path)>,
        overrides: &[String],
    ) -> Result<Config, ConfigError> {
        let mut table: toml::Table = match file {
            Some((text, path)) => toml::from_str(text).map_err(|source| ConfigError::Toml {
                path: path.to_path_buf(),
                source,
            })?,
            None => toml::Table::new(),
        };
        let origin = file
            .map(|(_, p)| p.display().to_string())
            .unwrap_or_else(|| "--set".into());
        // A key of an earlier version is named where it was written: the file, or `--set`.
        if let Some((key, what)) = removed_key(&table) {
            return Err(ConfigError::RemovedKey { origin, key, what });
        }
        for item in overrides {
            apply_override(&mut table, item)?;
        }
        if let Some((key, what)) = removed_key(&table) {
            return Err(ConfigError::RemovedKey {
                origin: "--set".into(),
                key,
                what,
            });
        }
        let config: Config = toml::Value::Table(table)
            .try_into()
            .map_err(|source| ConfigError::Invalid { origin, source })?;
        config.validate()?;
        Ok(config)
    }

    /// Check every value is usable; the error names the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        // `to_string`: the material's own message already names its `material.*` key.
        self.material
            .material()
            .validate()
            .map_err(|e| ConfigError::Material(e.to_string()))?;
        if let Some(g) = self.scene.gravity
            && !g.iter().all(|v| v.is_finite())
        {
            return Err(ConfigError::value(
                "scene.gravity",
                format!("must be finite, got {g:?}"),
            ));
        }
        if let Some(u) = self.scene.units_per_meter
            && !(u.is_finite() && u > 0.0)
        {
            return Err(ConfigError::value(
                "scene.units_per_meter",
                format!("must be finite and positive, got {u}"),
            ));
        }
        if !(self.settle.tolerance > 0.0 && self.settle.tolerance <= MAX_SETTLE_TOLERANCE) {
            return Err(ConfigError::value(
                "settle.tolerance",
                format!(
                    "must be in (0, {MAX_SETTLE_TOLERANCE:e}] (a force residual over strand \
                     weight; a looser settle leaves rest shapes off by more than the preload \
                     tolerance), got {}",
                    self.settle.tolerance
                ),
            ));
        }
        if self.settle.max_iterations == 0 {
            return Err(ConfigError::value(
                "settle.max_iterations",
                "must be at least 1",
            ));
        }
        let external = self.settle.external();
        if let Err((key, message)) = external.validate() {
            // The timeout is checked whatever the backend; the command only for `external`.
            if key != "settle.command" || self.settle.backend == BackendKind::External {
                return Err(ConfigError::value(key, message));
            }
        }
        self.preload.validate()?;
        self.dynamics
            .validate()
            .map_err(|e| ConfigError::Dynamics(e.to_string()))?;
        if let Err(e) = self.output.usd_names().validate() {
            let key = if e.to_string().contains("pinned_name '") {
                "output.pinned_name"
            } else {
                "output.rest_name"
            };
            let message = match &e {
                preload_groom::GroomError::Invalid { message, .. } => message.clone(),
                other => other.to_string(),
            };
            return Err(ConfigError::value(key, message));
        }
        Ok(())
    }

    /// Check that the physical quantities the settle derives from this configuration and
    /// `groom` (its units already applied) are in the range the solver can compute in, and say
    /// what the configuration will silently do. Every quantity — strand and segment lengths in
    /// metres, fibre radius, mass and weight per length, stretch and bend stiffness — must be
    /// finite and within [`PHYSICAL_RANGE`]: the settle multiplies and squares them (a squared
    /// force norm of a weight of 1e155 N is infinite, and every residual relative to it is 0, a
    /// false "converged"; a radius of 1e-200 m gives a mass of 0). The error names the strand,
    /// the quantity, and the settings it derives from. Returns the warnings (e.g.
    /// `material.use_widths` on a groom without widths).
    pub fn check_physical(&self, groom: &Groom) -> Result<Vec<String>, ConfigError> {
        let mut warnings = Vec::new();
        let material = self.material.material();
        let widths = match (&groom.widths, self.material.use_widths) {
            (Some(w), true) => Some(w.as_slice()),
            (None, true) => {
                warnings.push(format!(
                    "material.use_widths is set but the groom has no widths: every fibre has \
                     material.radius = {} m",
                    exact(material.radius)
                ));
                None
            }
            (_, false) => None,
        };
        let upm = groom.units_per_meter;
        let units = match self.scene.units_per_meter {
            Some(u) => format!("scene.units_per_meter = {}", exact(u)),
            None => format!(
                "the file's units ({} per metre; scene.units_per_meter overrides)",
                exact(upm)
            ),
        };
        let g = self.gravity(groom.up_axis.vector());
        let g_norm = preload_math::vec3::norm_scaled(g);
        let gravity = format!("scene.gravity = [{}] m/s²", g.map(exact).join(", "));
        let rest = groom.rest_or_points();
        let in_range = |v: f64| v.is_finite() && (PHYSICAL_RANGE.0..=PHYSICAL_RANGE.1).contains(&v);
        for (s, range) in groom.strand_ranges().into_iter().enumerate() {
            let refuse = |what: &str, value: f64, unit: &str, from: String| {
                Err(ConfigError::Physical {
                    strand: s,
                    message: format!(
                        "{what} {value:.3e} {unit} is outside the range the solver computes in \
                         ({:e} to {:e}); it follows from {from}",
                        PHYSICAL_RANGE.0, PHYSICAL_RANGE.1
                    ),
                })
            };
            let (shortest, length) = rest[range.clone()]
                .windows(2)
                .map(|w| preload_math::vec3::norm_scaled(preload_math::vec3::sub(w[1], w[0])) / upm)
                .fold((f64::INFINITY, 0.0), |(lo, sum), l| (lo.min(l), sum + l));
            for (what, value) in [
                ("the strand length", length),
                ("the shortest segment", shortest),
            ] {
                if !in_range(value) {
                    return refuse(what, value, "m", format!("its coordinates and {units}"));
                }
            }
            if self.settle.backend == BackendKind::External {
                // The server has its own material: `[material]` derives nothing it uses.
                continue;
            }
            let radii: Vec<f64> = match widths {
                Some(w) => w[range.clone()].iter().map(|d| 0.5 * d / upm).collect(),
                None => vec![material.radius],
            };
            let thinnest = radii.iter().copied().fold(f64::INFINITY, f64::min);
            let thickest = radii.iter().copied().fold(0.0, f64::max);
            for r in [thinnest, thickest] {
                let section = material.section(r);
                let weight = section.mass_per_length * g_norm;
                // What each quantity follows from besides the radius; the message is written
                // only for the quantity refused.
                let quantities = [
                    ("the fibre radius", r, "m", None),
                    (
                        "the mass per length",
                        section.mass_per_length,
                        "kg/m",
                        Some(Source::Density),
                    ),
                    (
                        "the stretch stiffness EA",
                        section.stretch,
                        "N",
                        Some(Source::Youngs),
                    ),
                    (
                        "the bend stiffness EI",
                        section.bend,
                        "N·m²",
                        Some(Source::Youngs),
                    ),
                    (
                        "the twist stiffness GJ",
                        section.twist,
                        "N·m²",
                        Some(Source::Shear),
                    ),
                    (
                        "the weight per length",
                        weight,
                        "N/m",
                        Some(Source::Gravity),
                    ),
                    (
                        "the strand weight",
                        weight * length,
                        "N",
                        Some(Source::GravityAndLength),
                    ),
                ];
                for (what, value, unit, source) in quantities {
                    // Zero gravity is a valid load (the settle keeps the rest shape).
                    let weightless = g_norm == 0.0 && what.contains("weight");
                    if weightless || in_range(value) {
                        continue;
                    }
                    let radius = match widths {
                        Some(_) => format!("the groom's widths (material.use_widths) and {units}"),
                        None => format!("material.radius = {}", exact(r)),
                    };
                    let rho = exact(material.density);
                    let from = match source {
                        None => radius,
                        Some(Source::Density) => format!("material.density = {rho} and {radius}"),
                        Some(Source::Youngs) => format!(
                            "material.youngs_modulus = {} and {radius}",
                            exact(material.youngs_modulus)
                        ),
                        Some(Source::Shear) => format!(
                            "material.shear_modulus = {} and {radius}",
                            exact(material.shear_modulus)
                        ),
                        Some(Source::Gravity) => {
                            format!("{gravity}, material.density = {rho} and {radius}")
                        }
                        Some(Source::GravityAndLength) => format!(
                            "{gravity}, material.density = {rho}, its length and {units} and \
                             {radius}"
                        ),
                    };
                    return refuse(what, value, unit, from);
                }
            }
        }
        Ok(warnings)
    }

    /// Apply `scene.units_per_meter` (when set) to `groom`, whose file may carry no units.
    pub fn apply_units(&self, groom: &mut Groom) {
        if let Some(u) = self.scene.units_per_meter {
            groom.units_per_meter = u;
        }
    }

    /// The full load for a groom whose up axis is `up`: [`Config::gravity`] at factor 1.
    pub fn load_for(&self, up: [f64; 3]) -> Load {
        Load {
            gravity: self.gravity(up),
            factor: 1.0,
        }
    }

    /// The groom the backend sees: widths dropped unless `material.use_widths` says they are
    /// fibre diameters (real grooms store display widths).
    pub fn physical_view(&self, groom: &Groom) -> Groom {
        let mut g = groom.clone();
        if !self.material.use_widths {
            g.widths = None;
        }
        g
    }

    /// Gravity in m/s² for a groom whose up axis is `up`.
    pub fn gravity(&self, up: [f64; 3]) -> [f64; 3] {
        self.scene
            .gravity
            .unwrap_or([-9.81 * up[0], -9.81 * up[1], -9.81 * up[2]])
    }

    /// The effective configuration as TOML, every key.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print config: {e}\n"))
    }

    /// The effective configuration as TOML, the user tier: every key except the
    /// [`EXPERT_KEYS`] at their defaults (an expert key this configuration changes is shown),
    /// so that what is printed loads back to the same configuration.
    pub fn to_toml_user_tier(&self) -> String {
        // Lines of the printed TOML, each with the key path it sets (`None`: not a key line).
        fn keyed_lines(text: &str) -> Vec<(Option<String>, &str)> {
            let mut section = String::new();
            // Inside a multi-line string (a `settle.command` with a line break) no line is a
            // key or a section header.
            let mut in_string = false;
            text.lines()
                .map(|line| {
                    let was_in_string = in_string;
                    if (line.matches("\"\"\"").count() + line.matches("'''").count()) % 2 == 1 {
                        in_string = !in_string;
                    }
                    if was_in_string {
                        (None, line)
                    } else if let Some(name) =
                        line.strip_prefix('[').and_then(|l| l.strip_suffix(']'))
                    {
                        section = name.to_string();
                        (None, line)
                    } else if let Some((key, _)) = line.split_once(" = ") {
                        (Some(format!("{section}.{key}")), line)
                    } else {
                        (None, line)
                    }
                })
                .collect()
        }
        let defaults = Config::default().to_toml();
        let at_default: Vec<(String, &str)> = keyed_lines(&defaults)
            .into_iter()
            .filter_map(|(key, line)| Some((key?, line)))
            .filter(|(key, _)| EXPERT_KEYS.contains(&key.as_str()))
            .collect();
        let full = self.to_toml();
        let mut text = String::new();
        for (key, line) in keyed_lines(&full) {
            let hidden =
                key.is_some_and(|key| at_default.iter().any(|(k, l)| *k == key && *l == line));
            if !hidden {
                text.push_str(line);
                text.push('\n');
            }
        }
        text.push_str(
            "\n# Expert settings at their defaults are not shown: `preload config --expert` \
             prints every key (docs/configuration.md).\n",
        );
        text
    }
}

/// The settings a derived quantity of [`Config::check_physical`] follows from, besides the
/// fibre radius.
#[derive(Debug, Clone, Copy)]
enum Source {
    /// `material.density`.
    Density,
    /// `material.youngs_modulus`.
    Youngs,
    /// `material.shear_modulus`.
    Shear,
    /// `scene.gravity` and `material.density`.
    Gravity,
    /// `scene.gravity`, `material.density` and the strand's length.
    GravityAndLength,
}

/// A setting's value as the user would write it, exactly: plain where that is short, else in
/// scientific notation (`5e-5`, not 0.00005 spelled out to 200 digits).
fn exact(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-3..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The first key of [`preload_optimizer::REMOVED_KEYS`] that `table` sets.
fn removed_key(table: &toml::Table) -> Option<(&'static str, &'static str)> {
    preload_optimizer::REMOVED_KEYS
        .iter()
        .copied()
        .find(|(key, _)| {
            let mut node = table;
            let mut parts = key.split('.').peekable();
            while let Some(part) = parts.next() {
                match node.get(part) {
                    None => return false,
                    Some(_) if parts.peek().is_none() => return true,
                    Some(toml::Value::Table(t)) => node = t,
                    Some(_) => return false,
                }
            }
            false
        })
}

/// Set `key.path=value` in `table`; the value is TOML when it parses as TOML, else a string (so
/// that `material.model=mass-spring` needs no quotes).
fn apply_override(table: &mut toml::Table, item: &str) -> Result<(), ConfigError> {
    let Some((key, raw)) = item.split_once('=') else {
        return Err(ConfigError::OverrideSyntax { item: item.into() });
    };
    // A value pasted with its line break would be cut at it by the TOML parse and the rest
    // dropped without a word.
    if item.contains(['\n', '\r']) {
        return Err(ConfigError::OverrideLineBreak {
            item: item.escape_debug().to_string(),
        });
    }
    let key = key.trim();
    let raw = raw.trim();
    let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(ConfigError::EmptyKeySegment { item: item.into() });
    }
    let mut node = table;
    for part in &parts[..parts.len() - 1] {
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = match entry {
            toml::Value::Table(t) => t,
            _ => {
                return Err(ConfigError::NotATable {
                    item: item.into(),
                    part: part.to_string(),
                });
            }
        };
    }
    node.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_real_hair() {
        let c = Config::load(None, &[]).unwrap();
        assert_eq!(c.material.density, 1300.0);
        assert_eq!(c.material.radius, 50e-6);
        assert_eq!(c.gravity([0.0, 1.0, 0.0]), [0.0, -9.81, 0.0]);
    }

    #[test]
    fn overrides_parse_numbers_strings_and_arrays() {
        let c = Config::load(
            None,
            &[
                "material.model=mass-spring".into(),
                "material.radius=4e-5".into(),
                "scene.gravity=[0, 0, -9.81]".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.material.model, ModelKind::MassSpring);
        assert_eq!(c.material.radius, 4e-5);
        assert_eq!(c.scene.gravity, Some([0.0, 0.0, -9.81]));
    }

    #[test]
    fn unknown_keys_and_bad_values_are_errors() {
        assert!(Config::load(None, &["material.colour=3".into()]).is_err());
        assert!(Config::load(None, &["material.radius=-1".into()]).is_err());
        assert!(Config::load(None, &["preload.method=magic".into()]).is_err());
        assert!(Config::load(None, &["preload.step_size=0".into()]).is_err());
        assert!(Config::load(None, &["nokey".into()]).is_err());
    }

    #[test]
    fn keys_of_earlier_versions_are_refused_saying_what_replaced_them() {
        for (key, what) in preload_optimizer::REMOVED_KEYS {
            let err = Config::load(None, &[format!("{key}=true")]).unwrap_err();
            assert!(
                matches!(err, ConfigError::RemovedKey { .. }),
                "{key}: {err:?}"
            );
            let text = err.to_string();
            assert!(text.contains(key) && text.contains(what), "{text}");
        }
        // The key is named where it was written.
        let err = Config::from_text(
            Some(("", Path::new("new.toml"))),
            &["preload.fast.predictor=true".into()],
        )
        .unwrap_err();
        assert!(err.to_string().starts_with("--set: "), "{err}");
        let file = "[preload.fast]\npredictor = true\n";
        let err = Config::from_text(Some((file, Path::new("old.toml"))), &[]).unwrap_err();
        assert!(err.to_string().starts_with("old.toml: "), "{err}");
        let file = "[preload.fast]\nfall_limit = 0.8\n";
        let err = Config::from_text(Some((file, Path::new("old.toml"))), &[]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "old.toml: preload.fast.fall_limit is no longer a setting (renamed \
             preload.fast.topple_abandon_limit (\"off\" turns it off))"
        );
    }

    #[test]
    fn the_user_tier_hides_expert_keys_at_their_defaults_and_loads_back() {
        let defaults = Config::default();
        let user = defaults.to_toml_user_tier();
        let expert = defaults.to_toml();
        assert!(expert.contains("\ntopple_limit = 0.7\n"), "{expert}");
        for key in [
            "search_rejections",
            "topple_limit",
            "ramp_check_failures",
            "growth_limit",
        ] {
            assert!(
                !user.contains(&format!("\n{key} = ")),
                "{key} shown:\n{user}"
            );
        }
        // `fast.max_iterations` is in the user tier, `settle.max_iterations` is not.
        assert_eq!(user.matches("\nmax_iterations = ").count(), 1, "{user}");
        assert!(user.contains("\ninitial_step = "), "{user}");
        assert_eq!(
            Config::from_text(Some((&user, Path::new("u.toml"))), &[]).unwrap(),
            defaults
        );
        // An expert key that the configuration changes is shown, so that it loads back.
        let changed = Config::load(None, &["preload.fast.topple_limit=0.6".into()]).unwrap();
        let user = changed.to_toml_user_tier();
        assert!(user.contains("\ntopple_limit = 0.6"), "{user}");
        assert_eq!(
            Config::from_text(Some((&user, Path::new("u.toml"))), &[]).unwrap(),
            changed
        );
        // A string with line breaks that look like keys hides nothing of itself.
        let file = "[settle]\ncommand = \"\"\"server\ntopple_limit = 0.7\n[preload.fast]\"\"\"\n";
        let odd = Config::from_text(Some((file, Path::new("odd.toml"))), &[]).unwrap();
        let user = odd.to_toml_user_tier();
        assert_eq!(
            Config::from_text(Some((&user, Path::new("u.toml"))), &[]).unwrap(),
            odd
        );
    }

    #[test]
    fn off_turns_a_limit_off_and_prints_back() {
        let config = Config::load(
            None,
            &[
                "preload.fast.topple_limit=off".into(),
                "preload.fast.stall_window=off".into(),
                "preload.stall_iterations=off".into(),
                "preload.fast.intrinsic_above=0".into(),
            ],
        )
        .unwrap();
        assert_eq!(config.preload.fast.topple_limit, None);
        assert_eq!(config.preload.fast.stall_window, None);
        assert_eq!(config.preload.stall_iterations, None);
        assert_eq!(config.preload.fast.intrinsic_above, Some(0.0));
        let printed = config.to_toml();
        assert!(printed.contains("topple_limit = \"off\""), "{printed}");
        let again = Config::from_text(Some((&printed, Path::new("printed.toml"))), &[]).unwrap();
        assert_eq!(again, config);
        // The spellings of "off" that earlier versions used are refused, naming the word.
        for bad in [
            "preload.fast.stall_window=0",
            "preload.stall_iterations=0",
            "preload.fast.ramp_check_failures=0",
            "preload.fast.intrinsic_above=inf",
            "preload.fast.topple_limit=never",
        ] {
            let err = Config::load(None, &[bad.into()]).unwrap_err();
            let text = format!(
                "{err}: {}",
                std::error::Error::source(&err)
                    .map(|e| e.to_string())
                    .unwrap_or_default()
            );
            assert!(text.contains("off"), "{bad}: {text}");
        }
    }

    #[test]
    fn a_settle_tolerance_that_cannot_settle_to_the_preload_tolerance_is_refused() {
        for bad in ["1e300", "1.5", "1e-3", "0", "-1e-9", "nan", "inf"] {
            let err = Config::load(None, &[format!("settle.tolerance={bad}")])
                .expect_err(bad)
                .to_string();
            assert!(err.contains("settle.tolerance"), "{bad}: {err}");
            assert!(err.contains("(0, 1e-4]"), "{bad}: {err}");
        }
        for good in ["1e-4", "1e-9", "1e-14"] {
            Config::load(None, &[format!("settle.tolerance={good}")]).expect(good);
        }
    }

    #[test]
    fn from_text_is_load_from_memory() {
        let text = "[material]\nradius = 4e-5\n";
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(&path, text).unwrap();
        let set = ["settle.tolerance=1e-8".to_string()];
        let from_file = Config::load(Some(&path), &set).unwrap();
        assert_eq!(from_file.material.radius, 4e-5);
        assert_eq!(
            Config::from_text(Some((text, &path)), &set).unwrap(),
            from_file
        );
        // Errors name the given path, though nothing is read from it.
        let e = Config::from_text(Some(("[material\n", Path::new("x/y.toml"))), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("x/y.toml"), "{e}");
        assert!(matches!(
            Config::from_text(None, &["nokey".into()]),
            Err(ConfigError::OverrideSyntax { .. })
        ));
    }

    #[test]
    fn printed_config_loads_back_identically() {
        let c = Config::load(None, &["settle.tolerance=1e-10".into()]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(&path, c.to_toml()).unwrap();
        assert_eq!(Config::load(Some(&path), &[]).unwrap(), c);
    }

    /// A 25 cm strand of 26 vertices along +Y, in a groom of `units_per_meter`.
    fn strand_groom(units_per_meter: f64) -> Groom {
        let points: Vec<[f64; 3]> = (0..26)
            .map(|i| [0.0, 0.01 * i as f64 * units_per_meter, 0.0])
            .collect();
        let mut g = Groom::from_curves(vec![26], points);
        g.units_per_meter = units_per_meter;
        g
    }

    fn physical(groom: &Groom, overrides: &[&str]) -> Result<Vec<String>, String> {
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let config = Config::load(None, &overrides).map_err(|e| e.to_string())?;
        config.check_physical(groom).map_err(|e| e.to_string())
    }

    #[test]
    fn real_hair_is_in_range_in_metres_centimetres_and_millimetres() {
        for units in [1.0, 100.0, 1000.0] {
            let g = strand_groom(units);
            assert_eq!(physical(&g, &[]), Ok(vec![]), "units {units}");
            // Thick, stiff, light and heavy fibres and weak gravity stay in range.
            for set in [
                "material.radius=1e-3",
                "material.radius=1e-6",
                "material.youngs_modulus=1e6",
                "scene.gravity=[0, -1e-3, 0]",
                "scene.gravity=[0, 0, 0]",
            ] {
                assert_eq!(physical(&g, &[set]), Ok(vec![]), "units {units}, {set}");
            }
        }
    }

    #[test]
    fn derived_quantities_out_of_range_are_refused_naming_the_setting() {
        let g = strand_groom(100.0);
        let cases = [
            (
                "scene.gravity=[0, -1e155, 0]",
                "the weight per length",
                "scene.gravity = [0, -1e155, 0]",
            ),
            (
                "material.radius=1e-200",
                "the fibre radius",
                "material.radius = 1e-200",
            ),
            (
                "material.density=1e-300",
                "the mass per length",
                "material.density = 1e-300",
            ),
            (
                "material.youngs_modulus=1e300",
                "the stretch stiffness",
                "material.youngs_modulus = 1e300",
            ),
            (
                "scene.units_per_meter=1e300",
                "the strand length",
                "scene.units_per_meter = 1e300",
            ),
            (
                "scene.units_per_meter=1e-300",
                "the strand length",
                "scene.units_per_meter = 1e-300",
            ),
            // Inside f64's range but where the line search stalls on rounding and the
            // fail-safe "converged" by pinning everything (seen in practice).
            (
                "scene.units_per_meter=1e-93",
                "the strand length",
                "scene.units_per_meter = 1e-93",
            ),
            (
                "scene.units_per_meter=1e93",
                "the strand length",
                "scene.units_per_meter = 1e93",
            ),
            (
                "material.youngs_modulus=1e-80",
                "the stretch stiffness",
                "material.youngs_modulus = 1e-80",
            ),
        ];
        for (set, quantity, setting) in cases {
            let mut g = g.clone();
            let config = Config::load(None, &[set.to_string()]).unwrap();
            config.apply_units(&mut g);
            let e = config.check_physical(&g).unwrap_err().to_string();
            assert!(
                e.starts_with("strand 0: ") && e.contains(quantity) && e.contains(setting),
                "{set}: {e}"
            );
        }
        // Widths taken as fibre diameters are checked as radii.
        let mut thin = g.clone();
        thin.widths = Some(vec![1e-250; 26]);
        let e = physical(&thin, &["material.use_widths=true"]).unwrap_err();
        assert!(e.contains("fibre radius") && e.contains("widths"), "{e}");
    }

    #[test]
    fn use_widths_without_widths_says_so() {
        let warnings = physical(&strand_groom(1.0), &["material.use_widths=true"]).unwrap();
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].contains("no widths"), "{warnings:?}");
    }

    #[test]
    fn an_override_with_a_line_break_is_refused() {
        let e = Config::load(None, &["material.radius=4e-5\nmaterial.density=1".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("line break"), "{e}");
    }
}
