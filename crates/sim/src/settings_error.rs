//! The error of a settings check: which setting, its value, and what it must satisfy.

use std::fmt;

/// What a setting must satisfy.
#[derive(Debug, Clone, PartialEq)]
pub enum Requirement {
    /// A finite number above zero.
    FinitePositive,
    /// A finite number, zero or above.
    FiniteNonNegative,
    /// A count of at least one.
    AtLeastOne,
    /// Strictly between `low` and `high`.
    OpenInterval {
        /// Lower bound (excluded).
        low: f64,
        /// Upper bound (excluded).
        high: f64,
    },
    /// In the closed interval `[low, high]` (finite).
    ClosedInterval {
        /// Lower bound (included).
        low: f64,
        /// Upper bound (included).
        high: f64,
        /// Why the bounds are what they are.
        why: &'static str,
    },
    /// Strictly below another setting.
    Below {
        /// The other setting's name.
        setting: &'static str,
        /// The other setting's value.
        value: String,
    },
}

/// A setting out of its range. The message names the setting as the configuration spells it
/// (`newton.tolerance`), so the CLI can print it as it is.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct SettingsError {
    /// The setting, as the configuration spells it (`section.field`).
    pub setting: &'static str,
    /// Its value, formatted.
    pub value: String,
    /// What it must satisfy.
    pub requirement: Requirement,
}

impl SettingsError {
    /// `setting` (of value `value`) does not satisfy `requirement`.
    pub fn new(setting: &'static str, value: impl fmt::Display, requirement: Requirement) -> Self {
        SettingsError {
            setting,
            value: value.to_string(),
            requirement,
        }
    }

    /// `Err` unless `value` is finite and positive.
    pub fn check_positive(setting: &'static str, value: f64) -> Result<(), SettingsError> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(Self::new(setting, value, Requirement::FinitePositive))
        }
    }

    /// `Err` for the first `(setting, value)` of `fields` that is not finite and positive (see
    /// [`crate::check_positive_fields`], which names the fields as the configuration does).
    pub fn check_all_positive(fields: &[(&'static str, f64)]) -> Result<(), SettingsError> {
        fields
            .iter()
            .try_for_each(|&(setting, v)| Self::check_positive(setting, v))
    }

    /// `Err` unless `value` lies in the open interval `(low, high)`.
    pub fn check_open(
        setting: &'static str,
        value: f64,
        low: f64,
        high: f64,
    ) -> Result<(), SettingsError> {
        if value > low && value < high {
            Ok(())
        } else {
            Err(Self::new(
                setting,
                value,
                Requirement::OpenInterval { low, high },
            ))
        }
    }

    /// `Err` unless `value` lies in `[low, high]` (`why`: what the bounds stand for).
    pub fn check_closed(
        setting: &'static str,
        value: f64,
        low: f64,
        high: f64,
        why: &'static str,
    ) -> Result<(), SettingsError> {
        if (low..=high).contains(&value) {
            Ok(())
        } else {
            Err(Self::new(
                setting,
                value,
                Requirement::ClosedInterval { low, high, why },
            ))
        }
    }

    /// `Err` unless `value` is finite and not negative.
    pub fn check_non_negative(setting: &'static str, value: f64) -> Result<(), SettingsError> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(Self::new(setting, value, Requirement::FiniteNonNegative))
        }
    }

    /// `Err` unless the count `value` is at least 1.
    pub fn check_count(setting: &'static str, value: u32) -> Result<(), SettingsError> {
        if value >= 1 {
            Ok(())
        } else {
            Err(Self::new(setting, value, Requirement::AtLeastOne))
        }
    }
}

// A settle reports invalid settings as unsupported, with the same message.
impl From<SettingsError> for preload_settle::SettleError {
    fn from(e: SettingsError) -> Self {
        preload_settle::SettleError::Unsupported(e.to_string())
    }
}

impl fmt::Display for SettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (s, v) = (self.setting, &self.value);
        match &self.requirement {
            Requirement::FinitePositive => write!(f, "{s} must be finite and positive, got {v}"),
            Requirement::FiniteNonNegative => {
                write!(f, "{s} must be finite and not negative, got {v}")
            }
            Requirement::AtLeastOne => write!(f, "{s} must be at least 1"),
            Requirement::OpenInterval { low, high } => {
                write!(f, "{s} must lie in ({low}, {high}), got {v}")
            }
            Requirement::ClosedInterval { low, high, why } => {
                write!(f, "{s} must lie in [{low}, {high}] ({why}), got {v}")
            }
            Requirement::Below { setting, value } => {
                write!(f, "{s} ({v}) must be below {setting} ({value})")
            }
        }
    }
}

/// [`SettingsError::check_all_positive`] over fields of a settings struct, each named
/// `section.field` as the configuration spells it (the field name is the key, so the two cannot
/// drift apart): `check_positive_fields!("newton", self; tolerance, max_step)`.
#[macro_export]
macro_rules! check_positive_fields {
    ($section:literal, $settings:expr; $($field:ident),+ $(,)?) => {
        $crate::SettingsError::check_all_positive(&[
            $((concat!($section, ".", stringify!($field)), $settings.$field)),+
        ])
    };
}
