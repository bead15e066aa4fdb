//! Scenes: a TOML file parsed into raw structures, then validated into a scene the model runs
//! (two stages, as ripgrep does with its configuration). Every error names the file, the field
//! (or CSV line and column), the value and what is allowed.
//!
//! Temperatures in scene files and forcing files are in kelvin (an interface); the column
//! physics works in °C internally.

pub mod column;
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
