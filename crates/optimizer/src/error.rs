//! Errors: bad input or misuse. Numerical trouble is reported in the strand reports instead.

use preload_settle::SettleError;

fn location(strand: &Option<usize>, vertex: &Option<usize>) -> String {
    match (strand, vertex) {
        (Some(s), Some(v)) => format!("strand {s}, vertex {v}: "),
        (Some(s), None) => format!("strand {s}: "),
        (None, Some(v)) => format!("vertex {v}: "),
        (None, None) => String::new(),
    }
}

/// What went wrong before or outside the numerics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PreloadError {
    /// A setting is out of range.
    #[error("setting `{}`: {message}", config_key(.field))]
    InvalidSettings {
        /// The setting's name in [`crate::PreloadSettings`] (nested ones as `fast.memory`;
        /// the message spells it as the configuration does, `preload.fast.memory`), or
        /// `verify.tolerance`.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The groom cannot be preloaded (counts disagree with data, too few points, non-finite or
    /// zero-length segments).
    #[error("groom: {}{message}", location(.strand, .vertex))]
    InvalidGroom {
        /// The strand concerned, where it applies.
        strand: Option<usize>,
        /// The vertex (index within the strand), where it applies.
        vertex: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// The artist map is not a per-vertex field of finite values in [0, 1].
    #[error("artist map: {}{message}", location(.strand, .vertex))]
    InvalidMap {
        /// The strand concerned, where it applies.
        strand: Option<usize>,
        /// The vertex (index within the strand), where it applies.
        vertex: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// The load is not finite.
    #[error("load: {0}")]
    InvalidLoad(String),
    /// The settle backend rejected a problem as bad input.
    #[error("settle: {0}")]
    Settle(#[from] SettleError),
    /// Results of strand ranges that cannot be joined (other settings, gaps); see
    /// [`crate::join_preload_results`].
    #[error("cannot join: {0}")]
    Incompatible(String),
    /// The settle backend broke its contract (e.g. returned the wrong number of positions).
    #[error("settle backend, strand {strand}: {message}")]
    Backend {
        /// The strand concerned.
        strand: usize,
        /// What the backend did wrong.
        message: String,
    },
}

/// A setting's name as the configuration spells it: [`crate::PreloadSettings`]' fields live
/// under `[preload]`.
fn config_key(field: &str) -> String {
    if field.starts_with("verify.") {
        field.to_string()
    } else {
        format!("preload.{field}")
    }
}
