//! The preload settings of a run: the configuration's `[preload]`, then per-run overrides.

use crate::config::Config;
use crate::error::PipelineError;
use preload_optimizer::{Method, PreloadSettings};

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
