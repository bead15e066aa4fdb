//! Scenes: a TOML file parsed into raw structures, then validated into a scene the model runs
//! (two stages, as ripgrep does with its configuration). Every error names the file, the field
//! (or CSV line and column), the value and what is allowed.
//!
//! Temperatures in scene files and forcing files are in kelvin (an interface); the column
//! physics works in °C internally.

pub mod column;
pub mod coupled;
pub mod dynamics;
pub mod grid_file;
pub mod preset;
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

/// The `[scene]` table every scene file starts with.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawHeader {
    pub(crate) name: String,
    pub(crate) kind: String,
    pub(crate) start: String,
    pub(crate) duration_h: f64,
    pub(crate) dt_s: f64,
    pub(crate) output_interval_s: Option<f64>,
    pub(crate) description: Option<String>,
}

/// The validated timing of a scene, s (start since 1970-01-01 UTC).
pub(crate) struct Timing {
    pub(crate) start_s: f64,
    pub(crate) duration_s: f64,
    pub(crate) dt_s: f64,
    pub(crate) output_interval_s: f64,
}

/// Parses scene text into its raw form; errors carry the parser's line and column.
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    path: &std::path::Path,
) -> Result<T, SceneError> {
    toml::from_str(text).map_err(|e| SceneError::Toml {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// Reads a scene file.
pub(crate) fn read_scene(path: &std::path::Path) -> Result<String, SceneError> {
    std::fs::read_to_string(path).map_err(|source| SceneError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Checks the header's kind and timing: `kind` is what the calling reader takes,
/// `default_interval_s` the output interval when none is given.
pub(crate) fn timing(
    c: &Ctx<'_>,
    h: &RawHeader,
    kind: &str,
    other_readers: &str,
    default_interval_s: f64,
) -> Result<Timing, SceneError> {
    if h.kind != kind {
        return Err(c.field(
            "scene.kind",
            &h.kind,
            &format!("this reader takes \"{kind}\" scenes{other_readers}"),
        ));
    }
    let start_s = time::parse_utc(&h.start).map_err(|e| c.field("scene.start", &h.start, &e))?;
    let duration_s = c.range("scene.duration_h", h.duration_h, 1e-6, 24.0 * 366.0, "h")? * 3600.0;
    let dt_s = c.range("scene.dt_s", h.dt_s, 1e-3, 86_400.0, "s")?;
    let steps = duration_s / dt_s;
    if (steps - steps.round()).abs() > 1e-9 * steps.max(1.0) || steps.round() < 1.0 {
        return Err(c.field(
            "scene.duration_h",
            h.duration_h,
            &format!(
                "must be a whole number of steps of dt_s = {dt_s} s ({steps:.4} steps; e.g. {} h or {} h)",
                (steps.floor().max(1.0) * dt_s / 3600.0),
                (steps.ceil().max(1.0) * dt_s / 3600.0)
            ),
        ));
    }
    let output_interval_s = c.range(
        "scene.output_interval_s",
        h.output_interval_s.unwrap_or(default_interval_s),
        dt_s,
        duration_s.max(dt_s),
        "s",
    )?;
    let ratio = output_interval_s / dt_s;
    if (ratio - ratio.round()).abs() > 1e-9 {
        return Err(c.field(
            "scene.output_interval_s",
            output_interval_s,
            &format!("must be a whole multiple of dt_s = {dt_s}"),
        ));
    }
    Ok(Timing {
        start_s,
        duration_s,
        dt_s,
        output_interval_s,
    })
}

/// A key of a scene table with its allowed closed range and unit, as the user writes it.
pub type KeyRange = (&'static str, f64, f64, &'static str);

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

    /// Checks `table.key = v` against the key's entry in `ranges` (a key without an entry is
    /// only required to be finite).
    pub(crate) fn keyed_range(
        &self,
        ranges: &[KeyRange],
        table: &str,
        key: &str,
        v: f64,
    ) -> Result<f64, SceneError> {
        let (lo, hi, unit) = ranges
            .iter()
            .find(|r| r.0 == key)
            .map_or((f64::MIN, f64::MAX, ""), |r| (r.1, r.2, r.3));
        self.range(&format!("{table}.{key}"), v, lo, hi, unit)
    }

    /// Names the scene key that referenced a file when that file cannot be read (other errors
    /// of the file already name its path and line).
    pub(crate) fn referenced(
        &self,
        key: &str,
        given: &std::path::Path,
        e: SceneError,
    ) -> SceneError {
        match e {
            SceneError::Read { path, source } => self.field(
                key,
                format!("{:?}", given.display().to_string()),
                &format!("cannot read {}: {source}", path.display()),
            ),
            other => other,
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
        Some(k @ ("column" | "dynamics" | "coupled")) => Ok(k.to_owned()),
        Some(k) => Err(SceneError::Field {
            path: path.to_path_buf(),
            field: "scene.kind".to_owned(),
            value: k.to_owned(),
            allowed: "must be \"column\", \"dynamics\" or \"coupled\"".to_owned(),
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
