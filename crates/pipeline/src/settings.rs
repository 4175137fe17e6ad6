//! The effective settings of a job, in one place for the command line and the Python module:
//! the defaults, then the configuration file, then `--set` overrides, then the choices a
//! command's flags (or a Python call's arguments) make.

use crate::config::{BackendKind, Config};
use crate::error::{ConfigError, PipelineError};
use preload_optimizer::{Method, PreloadSettings};
use std::path::Path;

/// What a job chose over its configuration file (command-line flags, Python arguments); each
/// `None` or empty keeps what the configuration says.
#[derive(Debug, Clone, Copy, Default)]
pub struct Choices<'a> {
    /// The configuration file (`--config`).
    pub config_file: Option<&'a Path>,
    /// `key=value` overrides of configuration keys (`--set`), applied after the file.
    pub overrides: &'a [String],
    /// The settle backend (`--backend`), over `settle.backend`.
    pub backend: Option<BackendKind>,
    /// The external backend's server command line (`--settle-cmd`), over `settle.command`;
    /// it selects the `external` backend unless `backend` says otherwise (which is an error).
    pub settle_command: Option<&'a str>,
    /// Whether the job settles against colliders (`--colliders`): without a `backend`
    /// choice (or a server command), they select `qp`.
    pub colliders: bool,
}

impl Choices<'_> {
    /// The effective configuration: defaults, file, overrides, then the choices, validated.
    pub fn config(&self) -> Result<Config, ConfigError> {
        let mut config = Config::load(self.config_file, self.overrides)?;
        if let Some(command) = self.settle_command {
            config.settle.command = command.to_string();
            if let Some(backend) = self.backend.filter(|b| *b != BackendKind::External) {
                return Err(ConfigError::Conflict(format!(
                    "--settle-cmd is the external backend's server, but --backend is {}",
                    backend.label()
                )));
            }
        }
        if let Some(backend) = self.backend {
            config.settle.backend = backend;
        } else if self.settle_command.is_some() {
            config.settle.backend = BackendKind::External;
        } else if self.colliders {
            config.settle.backend = BackendKind::Qp;
        }
        config.validate()?;
        Ok(config)
    }
}

/// Per-run overrides of the configuration's `[preload]` section (e.g. from command-line flags);
/// `None` keeps the configured value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PreloadOverrides {
    /// Method: paper (Algorithm 1) or fast (accelerated); default: `preload.method`.
    pub method: Option<Method>,
    /// Gravity ramp steps `n`; default: `preload.steps`.
    pub steps: Option<usize>,
    /// Step size `α` of the update `X += α F⁻¹ dx`; default: `preload.step_size`.
    pub step_size: Option<f64>,
    /// Residual threshold `h`, relative to strand length; default: `preload.tolerance`.
    pub tolerance: Option<f64>,
}

impl Config {
    /// The preload settings: `[preload]` with `overrides` applied, validated (the error names
    /// the field).
    pub fn preload_settings(
        &self,
        overrides: &PreloadOverrides,
    ) -> Result<PreloadSettings, PipelineError> {
        let mut settings = self.preload.clone();
        if let Some(m) = overrides.method {
            settings.method = m;
        }
        if let Some(n) = overrides.steps {
            settings.steps = n;
        }
        if let Some(a) = overrides.step_size {
            settings.step_size = a;
        }
        if let Some(h) = overrides.tolerance {
            settings.tolerance = h;
        }
        settings.validate()?;
        Ok(settings)
    }
}
