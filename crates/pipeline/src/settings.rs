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
    /// choice (or a server command), they select `qp`; with `settle.backend = "external"`
    /// configured they are an error.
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
            // A configured settle server is not dropped for the in-process QP without a word.
            if config.settle.backend == BackendKind::External {
                return Err(ConfigError::Conflict(
                    "colliders are settled by the qp backend, but settle.backend is external \
                     (a settle server handles its own colliders)"
                        .into(),
                ));
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_take_precedence_over_the_configuration_in_one_order() {
        let set = |items: &[&str]| items.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        // Colliders select qp; a server command selects external; an explicit backend wins.
        let overrides = set(&[]);
        let choose = |backend, settle_command, colliders| Choices {
            overrides: &overrides,
            backend,
            settle_command,
            colliders,
            ..Default::default()
        };
        assert_eq!(
            choose(None, None, true).config().unwrap().settle.backend,
            BackendKind::Qp
        );
        assert_eq!(
            choose(None, Some("server"), false)
                .config()
                .unwrap()
                .settle
                .backend,
            BackendKind::External
        );
        assert_eq!(
            choose(Some(BackendKind::Newton), None, false)
                .config()
                .unwrap()
                .settle
                .backend,
            BackendKind::Newton
        );
        let conflict = choose(Some(BackendKind::Qp), Some("server"), false).config();
        assert!(
            matches!(conflict, Err(ConfigError::Conflict(_))),
            "{conflict:?}"
        );
        // A configured server is not dropped for colliders without a word.
        let external = set(&["settle.backend=external", "settle.command=server"]);
        let choices = Choices {
            overrides: &external,
            colliders: true,
            ..Default::default()
        };
        let err = choices.config().unwrap_err();
        assert!(
            err.to_string().contains("settle.backend is external"),
            "{err}"
        );
    }
}
