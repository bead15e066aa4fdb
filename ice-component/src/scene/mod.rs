//! Scenes: a TOML file parsed into raw structures, then validated into a scene the model runs
//! (two stages, as ripgrep does with its configuration). Every error names the file, the field
//! (or CSV line and column), the value and what is allowed.
//!
//! Temperatures in scene files and forcing files are in kelvin (an interface); the column
//! physics works in °C internally.

pub mod column;
pub mod dynamics;
pub mod grid_file;
pub mod time;

use std::path::PathBuf;

/// Why a scene cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The TOML is malformed or has unknown or mistyped keys.
    #[error("{path}: {message}")]
    Toml {
        /// File.
        path: PathBuf,
        /// What the parser said (with line and column).
        message: String,
    },
    /// A value is outside what is allowed.
    #[error("{path}: {field} = {value}: {allowed}")]
    Field {
        /// File.
        path: PathBuf,
        /// Field, dotted.
        field: String,
        /// The value as written.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A forcing CSV file is malformed.
    #[error("{path}:{line}: {message}")]
    Csv {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong (column, value, allowed range).
        message: String,
    },
}

/// Names the scene file in errors about its fields.
pub(crate) struct Ctx<'a> {
    pub(crate) path: &'a std::path::Path,
}

impl Ctx<'_> {
    pub(crate) fn field(
        &self,
        field: &str,
        value: impl std::fmt::Display,
        allowed: &str,
    ) -> SceneError {
        SceneError::Field {
            path: self.path.to_path_buf(),
            field: field.to_owned(),
            value: value.to_string(),
            allowed: allowed.to_owned(),
        }
    }

    pub(crate) fn range(
        &self,
        field: &str,
        v: f64,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<f64, SceneError> {
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(self.field(field, v, &format!("must lie in [{lo}, {hi}] {unit}")))
        }
    }
}

/// The `[scene] kind` of a scene file ("column" or "dynamics"), read before the whole scene is
/// parsed so the binary knows which reader to use.
pub fn scene_kind(path: &std::path::Path) -> Result<String, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let value: toml::Table = toml::from_str(&text).map_err(|e| SceneError::Toml {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let kind = value
        .get("scene")
        .and_then(|s| s.get("kind"))
        .and_then(|k| k.as_str());
    match kind {
        Some(k @ ("column" | "dynamics")) => Ok(k.to_owned()),
        Some(k) => Err(SceneError::Field {
            path: path.to_path_buf(),
            field: "scene.kind".to_owned(),
            value: k.to_owned(),
            allowed: "must be \"column\" or \"dynamics\"".to_owned(),
        }),
        None => Err(SceneError::Field {
            path: path.to_path_buf(),
            field: "scene.kind".to_owned(),
            value: "(missing)".to_owned(),
            allowed: "a [scene] table with kind = \"column\" or \"dynamics\" is required"
                .to_owned(),
        }),
    }
}
