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
}

impl BackendKind {
    /// The config spelling.
    pub fn label(self) -> &'static str {
        match self {
            BackendKind::Newton => "newton",
            BackendKind::Qp => "qp",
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

/// `[settle]`: the forward settle.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SettleConfig {
    /// Backend: `newton` (default) or `qp`.
    pub backend: BackendKind,
    /// Converged when the force residual (inf-norm over strand weight) is below this (default 1e-9).
    pub tolerance: f64,
    /// Newton (or SQP) iteration cap per strand and settle (default 100; a settle that needs more
    /// is reported `iteration_cap`, and the optimizer treats it as a failed inner iteration).
    pub max_iterations: u32,
}

impl Default for SettleConfig {
    fn default() -> Self {
        SettleConfig {
            backend: BackendKind::Newton,
            tolerance: 1e-9,
            max_iterations: 100,
        }
    }
}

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
}

impl Config {
    /// Load `file` (when given), apply `overrides` (`key.path=value`, value parsed as TOML, else as a
    /// string), and validate.
    pub fn load(file: Option<&Path>, overrides: &[String]) -> Result<Config, ConfigError> {
        match file {
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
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
        for item in overrides {
            apply_override(&mut table, item)?;
        }
        let origin = file
            .map(|(_, p)| p.display().to_string())
            .unwrap_or_else(|| "--set".into());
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
        if !(self.settle.tolerance.is_finite() && self.settle.tolerance > 0.0) {
            return Err(ConfigError::value(
                "settle.tolerance",
                format!("must be finite and positive, got {}", self.settle.tolerance),
            ));
        }
        if self.settle.max_iterations == 0 {
            return Err(ConfigError::value(
                "settle.max_iterations",
                "must be at least 1",
            ));
        }
        self.preload.validate()?;
        Ok(())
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

    /// The effective configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print config: {e}\n"))
    }
}

/// Set `key.path=value` in `table`; the value is TOML when it parses as TOML, else a string (so
/// that `material.model=mass-spring` needs no quotes).
fn apply_override(table: &mut toml::Table, item: &str) -> Result<(), ConfigError> {
    let Some((key, raw)) = item.split_once('=') else {
        return Err(ConfigError::OverrideSyntax { item: item.into() });
    };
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
}
