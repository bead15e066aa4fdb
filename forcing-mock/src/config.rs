//! The error of the `[ocean]` and `[atmosphere]` tables of a scene file, and the range checks
//! their validation shares.

use std::path::PathBuf;

use thiserror::Error;

/// Why a forcing config was refused.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// A key with a value outside what is allowed (or missing, or not used in this mode).
    #[error("{field} = {value}: {allowed}")]
    Field {
        /// Dotted key, e.g. `atmosphere.t_air_k`.
        field: String,
        /// The value as written (`missing` when absent).
        value: String,
        /// What is allowed, in words with the unit.
        allowed: String,
    },
    /// A file the config names cannot be read.
    #[error("{field}: cannot read {}: {source}", path.display())]
    Read {
        /// Dotted key naming the file, e.g. `atmosphere.file`.
        field: String,
        /// The file, joined to the scene's folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The station CSV does not parse or holds a value out of range.
    #[error("{}:{line}: {message}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

impl ConfigError {
    /// A [`ConfigError::Field`].
    pub fn field(field: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Self {
        ConfigError::Field {
            field: field.to_owned(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// `v` if finite and in `[lo, hi]`, else an error naming `table.key`, the value and the range.
pub(crate) fn in_range(
    table: &str,
    key: &str,
    v: f64,
    (lo, hi): (f64, f64),
    unit: &str,
) -> Result<f64, ConfigError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        Err(ConfigError::field(
            &format!("{table}.{key}"),
            v,
            format!("must lie in [{lo}, {hi}]{unit}"),
        ))
    }
}

/// The value of a key a mode requires.
pub(crate) fn required<T>(
    table: &str,
    key: &str,
    v: Option<T>,
    mode: &str,
) -> Result<T, ConfigError> {
    v.ok_or_else(|| {
        ConfigError::field(
            &format!("{table}.{key}"),
            "missing",
            format!("required for mode \"{mode}\""),
        )
    })
}

/// Refuses a key given in a mode that does not use it (rather than silently ignoring it).
pub(crate) fn unused<T: std::fmt::Debug>(
    table: &str,
    key: &str,
    v: &Option<T>,
    mode: &str,
) -> Result<(), ConfigError> {
    match v {
        Some(v) => Err(ConfigError::field(
            &format!("{table}.{key}"),
            format!("{v:?}"),
            format!("not used in mode \"{mode}\"; remove it"),
        )),
        None => Ok(()),
    }
}

/// Allowed grid spacing, degrees.
pub(crate) const GRID_SPACING_DEG: (f64, f64) = (1e-4, 10.0);
