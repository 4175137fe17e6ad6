//! The errors of the pipeline. Their texts are the CLI's messages (it prints them behind
//! `error: `, with the sources joined by `: `), so they name the file and the key.

use std::path::PathBuf;

/// A configuration that cannot be read or is not valid.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The configuration file cannot be read.
    #[error("{}: cannot read config", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The configuration file is not TOML.
    #[error("{}: invalid TOML", path.display())]
    Toml {
        /// The file.
        path: PathBuf,
        /// The parser's message (with line and column).
        source: toml::de::Error,
    },
    /// The TOML does not describe a configuration (unknown key, wrong type); the source names
    /// the key.
    #[error("{origin}: invalid configuration")]
    Invalid {
        /// The file, or `--set` when there is none.
        origin: String,
        /// The deserialiser's message.
        source: toml::de::Error,
    },
    /// A key that earlier versions read and this one does not, with what became of it.
    #[error("{origin}: {key} is no longer a setting ({what})")]
    RemovedKey {
        /// The file, or `--set` when there is none.
        origin: String,
        /// The key, e.g. `preload.fast.pin_search`.
        key: &'static str,
        /// What replaced it.
        what: &'static str,
    },
    /// Two choices over the configuration that contradict each other (e.g. a settle server's
    /// command with another backend).
    #[error("{0}")]
    Conflict(String),
    /// A `--set` item without `=`.
    #[error("--set {item}: expected key=value, e.g. material.model=mass-spring")]
    OverrideSyntax {
        /// The item as given.
        item: String,
    },
    /// A `--set` item with a line break (its value would be cut at it).
    #[error("--set {item}: a value cannot contain a line break (give one --set per key)")]
    OverrideLineBreak {
        /// The item, escaped.
        item: String,
    },
    /// A `--set` key with an empty segment (`a..b`, `.a`).
    #[error("--set {item}: empty key segment")]
    EmptyKeySegment {
        /// The item as given.
        item: String,
    },
    /// A `--set` key that goes through a value that is not a table.
    #[error("--set {item}: `{part}` is not a table")]
    NotATable {
        /// The item as given.
        item: String,
        /// The segment that is not a table.
        part: String,
    },
    /// A material parameter is out of range (the message names the `material.*` key).
    #[error("{0}")]
    Material(String),
    /// A value is out of range.
    #[error("{key} {message}")]
    Value {
        /// The key, e.g. `scene.gravity`.
        key: &'static str,
        /// What is wrong, e.g. `must be finite, got [...]`.
        message: String,
    },
    /// A physical quantity derived from the settings and the groom is out of range (see
    /// [`crate::Config::check_physical`]); the message names the settings it derives from.
    #[error("strand {strand}: {message}")]
    Physical {
        /// The strand.
        strand: usize,
        /// The quantity, its value and the settings it derives from.
        message: String,
    },
    /// A `preload.*` setting is out of range (the message names the field).
    #[error(transparent)]
    Preload(#[from] preload_optimizer::PreloadError),
    /// A `dynamics.*` setting is out of range (the message names the key).
    #[error("{0}")]
    Dynamics(String),
}

impl ConfigError {
    /// A [`ConfigError::Value`].
    pub(crate) fn value(key: &'static str, message: impl Into<String>) -> ConfigError {
        ConfigError::Value {
            key,
            message: message.into(),
        }
    }
}

/// Anything the pipeline cannot do: bad configuration or input, or a computation that failed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The configuration is not valid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Colliders were given with a backend that cannot use them.
    #[error("{}: colliders need the qp backend (--backend qp)", path.display())]
    CollidersNeedQp {
        /// The collider scene.
        path: PathBuf,
    },
    /// A strand's root lies inside a collider (see [`crate::check_roots_outside`]).
    #[error(
        "strand {strand}: {}: move the collider or shrink it (or its offset) so the roots lie on \
         or outside it",
        root_inside(*depth, *length, *collider, kind)
    )]
    RootInsideCollider {
        /// The strand.
        strand: usize,
        /// How deep the root is inside, in groom units.
        depth: f64,
        /// The strand's length, in groom units.
        length: f64,
        /// The collider's index in the scene (0-based, in file order).
        collider: usize,
        /// The collider's kind (`sphere`, `capsule`, `plane`, `mesh`).
        kind: &'static str,
    },
    /// The collider scene cannot be read or is not valid.
    #[error(transparent)]
    Scene(#[from] preload_qp::SceneError),
    /// Backend settings are out of range (the message names the setting, e.g.
    /// `newton.tolerance`).
    #[error("{0}")]
    BackendSettings(String),
    /// `--map NAME` names no primvar of the groom.
    #[error("--map {name}: no such primvar (the groom has: {known})")]
    NoSuchPrimvar {
        /// The requested primvar.
        name: String,
        /// The groom's primvars, comma separated, or `none`.
        known: String,
    },
    /// A residual was asked against a reference with other strands or vertex counts.
    #[error("the reference has other strands or vertex counts than the groom")]
    ReferenceMismatch,
    /// The optimizer or verify refused its input or settings.
    #[error(transparent)]
    Preload(#[from] preload_optimizer::PreloadError),
    /// A settle refused its input.
    #[error(transparent)]
    Settle(#[from] preload_settle::SettleError),
    /// The external settle server could not be started or refused the handshake.
    #[error("{0}")]
    ServerStart(String),
    /// A motion (`--motion`) that is no preset and cannot be read, or is not valid; the message
    /// names the file and the key.
    #[error("{origin}: {message}")]
    Motion {
        /// The motion file, or the `--motion` value.
        origin: String,
        /// What is wrong, naming the key (`key[1].time: ...`).
        message: String,
    },
}

impl PipelineError {
    /// Whether the error is a fault of the settle backend during the job (an external server
    /// that exited, timed out or broke the protocol): the input was fine, the run failed.
    pub fn is_backend_fault(&self) -> bool {
        use preload_optimizer::PreloadError;
        use preload_settle::SettleError;
        matches!(
            self,
            PipelineError::Settle(SettleError::Backend(_))
                | PipelineError::Preload(PreloadError::Settle(SettleError::Backend(_)))
        )
    }
}

/// An error and its causes joined by `: `, as the CLI prints it, leaving out a cause whose text
/// is empty or already in the message (many errors print their source in their own text).
pub fn error_text(err: &(dyn std::error::Error + 'static)) -> String {
    let mut message = String::new();
    for cause in std::iter::successors(Some(err), |e| e.source()) {
        let text = cause.to_string();
        if text.is_empty() || message.contains(&text) {
            continue;
        }
        if !message.is_empty() {
            message.push_str(": ");
        }
        message.push_str(&text);
    }
    shorten_long_lines(&message)
}

/// How deep a root lies inside a collider, as [`PipelineError::RootInsideCollider`] and a
/// settle server's answer (`crate::Served`) say it.
pub(crate) fn root_inside(depth: f64, length: f64, collider: usize, kind: &str) -> String {
    format!(
        "its root is {depth:.3e} inside collider {collider} ({kind}), {:.2} % of the strand's \
         length {length:.3e} (groom units; at most {:.0} % is accepted)",
        100.0 * depth / length,
        100.0 * crate::ROOT_DEPTH_TOLERANCE
    )
}

/// The longest line of an error message kept whole, characters: a parser that quotes the line
/// it failed on would otherwise echo a whole file written on one line.
const MAX_MESSAGE_LINE: usize = 1000;

/// `text` with every line longer than [`MAX_MESSAGE_LINE`] cut, saying how much was left out.
fn shorten_long_lines(text: &str) -> String {
    text.split('\n')
        .map(|line| {
            let count = line.chars().count();
            if count <= MAX_MESSAGE_LINE {
                line.to_string()
            } else {
                let kept: String = line.chars().take(MAX_MESSAGE_LINE - 100).collect();
                format!(
                    "{kept}… ({} more characters)",
                    count - (MAX_MESSAGE_LINE - 100)
                )
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}
