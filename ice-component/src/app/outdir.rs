//! The output folder of a run: refused when it holds something else, files written under a
//! staging name and moved in only when complete, and a manifest written first (status
//! `running`) and last (`complete` or `incomplete` with the reason), so that no reader can take
//! a truncated or stale file for a finished result.
//!
//! Layout of `DIR` after a run:
//! - the output files, each complete (a file is written in `DIR/.partial/` and renamed into
//!   `DIR` when its writer has returned);
//! - `manifest.json`: tool and version, command line, scene, wall-clock start and end (UTC),
//!   model-time start, end and reached, status, reason, and every output file with its size.
//!
//! A SIGKILL leaves the manifest at `running` and at most a staging file in `.partial/`.

use std::path::{Path, PathBuf};

use serde::Serialize;

/// Name of the manifest file.
pub const MANIFEST: &str = "manifest.json";
/// Name of the staging folder inside the output folder.
pub const STAGING: &str = ".partial";
/// Name of the run's recording beside its outputs (written by the recorder, listed in the
/// manifest by the launcher when the recorder has finished).
pub const RECORDING: &str = recorder::record::RECORDING_FILE;

/// The ice's checkpoints folder.
pub const CHECKPOINTS: &str = super::checkpoint::CHECKPOINTS;

/// Lists `name` (a file in `dir` written by another process, e.g. the recorder) in the
/// manifest of `dir` with its size now. Does nothing if `dir` has no seaice manifest.
pub fn list_in_manifest(dir: &Path, name: &str) -> Result<(), OutputError> {
    let Some(mut manifest) = read_manifest(dir) else {
        return Ok(());
    };
    let p = dir.join(name);
    let bytes = std::fs::metadata(&p)
        .map_err(io(&p, "reading the size of"))?
        .len();
    manifest.outputs.retain(|o| o.file != name);
    manifest.outputs.push(OutputFile {
        file: name.to_owned(),
        bytes,
    });
    write_manifest(dir, &manifest)
}

/// The manifest of `dir`, if it holds one that parses as a seaice manifest.
fn read_manifest(dir: &Path) -> Option<Manifest> {
    std::fs::read_to_string(dir.join(MANIFEST))
        .ok()
        .and_then(|t| serde_json::from_str::<Manifest>(&t).ok())
        .filter(|m| m.tool == "seaice")
}

/// Writes `manifest` as `dir/manifest.json` atomically (temporary name, then rename).
fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<(), OutputError> {
    let text = serde_json::to_string_pretty(manifest).unwrap_or_default();
    let tmp = dir.join(format!(".{MANIFEST}.tmp"));
    std::fs::write(&tmp, text + "\n").map_err(io(&tmp, "writing"))?;
    let m = dir.join(MANIFEST);
    std::fs::rename(&tmp, &m).map_err(io(&m, "moving into place"))
}

/// Why the output folder cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The folder holds files from elsewhere.
    #[error(
        "{dir}: not empty ({what}); give --force to replace a previous seaice run's outputs, or choose another --out"
    )]
    NotEmpty {
        /// Folder.
        dir: PathBuf,
        /// What it holds.
        what: String,
    },
    /// `--force` was given, but the folder holds files no seaice run wrote.
    #[error(
        "{dir}: holds {what}, which its manifest does not list as a seaice output; not deleted even with --force (choose another --out)"
    )]
    Foreign {
        /// Folder.
        dir: PathBuf,
        /// What it holds.
        what: String,
    },
    /// A file operation failed.
    #[error("{path}: {what}: {source}")]
    Io {
        /// Path.
        path: PathBuf,
        /// Operation.
        what: &'static str,
        /// Cause.
        source: std::io::Error,
    },
}

fn io<'a>(path: &'a Path, what: &'static str) -> impl FnOnce(std::io::Error) -> OutputError + 'a {
    move |source| OutputError::Io {
        path: path.to_path_buf(),
        what,
        source,
    }
}

/// One output file in the manifest.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct OutputFile {
    /// File name inside the output folder.
    pub file: String,
    /// Size, bytes.
    pub bytes: u64,
}

/// Status of a run.
#[derive(Clone, Copy, Debug, Serialize, serde::Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Still running (or killed without a chance to say so).
    Running,
    /// Finished its whole model time; every output complete.
    Complete,
    /// Stopped early; the outputs hold what was computed up to `model_time_reached`.
    Incomplete,
}

/// The run manifest (`manifest.json`).
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct Manifest {
    /// Always "seaice".
    pub tool: String,
    /// Version of the tool.
    pub version: String,
    /// The command line.
    pub command: Vec<String>,
    /// Scene file, as given.
    pub scene: String,
    /// Scene name.
    pub scene_name: String,
    /// Scene kind.
    pub kind: String,
    /// Wall-clock start, UTC.
    pub started_utc: String,
    /// Wall-clock end, UTC (empty while running).
    pub finished_utc: String,
    /// Model start, UTC.
    pub model_start_utc: String,
    /// Model end the scene asks for, UTC.
    pub model_end_utc: String,
    /// Model time the outputs reach, UTC (empty while running).
    pub model_time_reached_utc: String,
    /// Status.
    pub status: Status,
    /// Why the run is incomplete (empty otherwise).
    pub reason: String,
    /// Output files, each complete.
    pub outputs: Vec<OutputFile>,
    /// Units of the outputs (SI; temperatures of interfaces in kelvin).
    pub units: String,
    /// The checkpoint this run continued from and its step (empty for a fresh run).
    #[serde(default)]
    pub restarted_from: String,
    /// The checkpoints the run wrote (`checkpoints/step-NNNNNN.ckpt`), each whole.
    #[serde(default)]
    pub checkpoints: Vec<OutputFile>,
}

fn now_utc() -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    crate::scene::time::format_utc(t.floor())
}

impl Manifest {
    /// A manifest for a run starting now.
    pub fn start(
        scene: &Path,
        scene_name: &str,
        kind: &str,
        model_start_s: f64,
        model_end_s: f64,
    ) -> Self {
        use crate::scene::time::format_utc;
        Self {
            tool: "seaice".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            command: std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect(),
            scene: scene.display().to_string(),
            scene_name: scene_name.into(),
            kind: kind.into(),
            started_utc: now_utc(),
            finished_utc: String::new(),
            model_start_utc: format_utc(model_start_s),
            model_end_utc: format_utc(model_end_s),
            model_time_reached_utc: String::new(),
            status: Status::Running,
            reason: String::new(),
            outputs: Vec::new(),
            units: "SI (m, s, kg, W/m²); temperatures in the NetCDF files in kelvin, in the CSV and figures in °C as labelled".into(),
            restarted_from: String::new(),
            checkpoints: Vec::new(),
        }
    }
}

/// An output folder in use by a run.
#[derive(Debug)]
pub struct RunOutput {
    dir: PathBuf,
    staging: PathBuf,
    manifest: Manifest,
}

/// Lists a folder's entries (names), sorted.
fn entries(dir: &Path) -> Result<Vec<String>, OutputError> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io(dir, "listing"))? {
        let e = e.map_err(io(dir, "listing"))?;
        v.push(e.file_name().to_string_lossy().into_owned());
    }
    v.sort();
    Ok(v)
}

fn describe(names: &[String]) -> String {
    let shown: Vec<&str> = names.iter().take(3).map(String::as_str).collect();
    format!(
        "{} entr{}: {}{}",
        names.len(),
        if names.len() == 1 { "y" } else { "ies" },
        shown.join(", "),
        if names.len() > 3 { ", …" } else { "" }
    )
}

impl RunOutput {
    /// Prepares `dir`: created if absent; if it holds anything, refused unless `force`, and with
    /// `force` only a previous seaice run's outputs (those its manifest lists, the manifest and
    /// the staging folder) are removed — anything else is refused. Writes the manifest with
    /// status `running`.
    pub fn create(dir: &Path, force: bool, manifest: Manifest) -> Result<Self, OutputError> {
        if dir.exists() {
            let names = entries(dir)?;
            if !names.is_empty() {
                if !force {
                    return Err(OutputError::NotEmpty {
                        dir: dir.to_path_buf(),
                        what: describe(&names),
                    });
                }
                // Ours only if the manifest parses as a seaice manifest; then only the plain
                // file names it lists that are in this folder.
                let previous = read_manifest(dir);
                let listed: Vec<String> = previous
                    .iter()
                    .flat_map(|m| m.outputs.iter().map(|o| o.file.clone()))
                    .filter(|f| {
                        Path::new(f).file_name().is_some_and(|n| n == f.as_str())
                            && names.contains(f)
                    })
                    .collect();
                let tmp_manifest = format!(".{MANIFEST}.tmp");
                let foreign: Vec<String> = names
                    .iter()
                    .filter(|n| {
                        let ours = previous.is_some()
                            && (*n == MANIFEST
                                || *n == STAGING
                                || **n == tmp_manifest
                                || *n == RECORDING
                                || *n == CHECKPOINTS);
                        !ours && !listed.contains(n)
                    })
                    .cloned()
                    .collect();
                if !foreign.is_empty() {
                    return Err(OutputError::Foreign {
                        dir: dir.to_path_buf(),
                        what: describe(&foreign),
                    });
                }
                // The manifest goes first: a folder without one is visibly not a finished run.
                for n in [MANIFEST, tmp_manifest.as_str()] {
                    let p = dir.join(n);
                    if p.exists() {
                        std::fs::remove_file(&p).map_err(io(&p, "removing"))?;
                    }
                }
                for n in &listed {
                    let p = dir.join(n);
                    std::fs::remove_file(&p).map_err(io(&p, "removing"))?;
                }
                // A previous run's recording, listed or not (a killed launcher never lists it).
                let rec = dir.join(RECORDING);
                if previous.is_some() && rec.exists() {
                    std::fs::remove_file(&rec).map_err(io(&rec, "removing"))?;
                }
                // And its checkpoints (a killed ice never lists them); anything else in that
                // folder is left, and so is the folder then.
                let ck = dir.join(CHECKPOINTS);
                if previous.is_some() && ck.is_dir() {
                    for p in super::checkpoint::list_with_leftovers(&ck) {
                        std::fs::remove_file(&p).map_err(io(&p, "removing"))?;
                    }
                    let _ = std::fs::remove_dir(&ck);
                }
            }
        }
        let staging = dir.join(STAGING);
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(io(&staging, "removing"))?;
        }
        std::fs::create_dir_all(&staging).map_err(io(&staging, "creating"))?;
        let out = Self {
            dir: dir.to_path_buf(),
            staging,
            manifest,
        };
        out.write_manifest()?;
        Ok(out)
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where writers put files before they are complete.
    pub fn staging(&self) -> &Path {
        &self.staging
    }

    /// Staging path of output `name`.
    pub fn staged(&self, name: &str) -> PathBuf {
        self.staging.join(name)
    }

    /// Moves every staged file (complete, since its writer returned) into the folder and lists
    /// it in the manifest. Returns the final paths.
    pub fn commit(&mut self, staged: &[PathBuf]) -> Result<Vec<PathBuf>, OutputError> {
        // The manifest lists the files before they move in, so a kill in between leaves a
        // folder whose every file a later --force recognises.
        let mut moves = Vec::new();
        for p in staged {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let bytes = std::fs::metadata(p)
                .map_err(io(p, "reading the size of"))?
                .len();
            self.manifest.outputs.retain(|o| o.file != name);
            self.manifest.outputs.push(OutputFile {
                file: name.clone(),
                bytes,
            });
            moves.push((p.clone(), self.dir.join(name)));
        }
        self.write_manifest()?;
        let mut done = Vec::new();
        for (from, to) in moves {
            std::fs::rename(&from, &to).map_err(io(&from, "moving into place"))?;
            done.push(to);
        }
        Ok(done)
    }

    /// Lists every checkpoint now in the folder's `checkpoints/` (this run's: `--force` removed
    /// a previous run's) and notes the checkpoint the run continued from, if any.
    pub fn note_checkpoints(&mut self, restarted_from: Option<String>) {
        if let Some(r) = restarted_from {
            self.manifest.restarted_from = r;
        }
        self.manifest.checkpoints = super::checkpoint::list(&self.dir.join(CHECKPOINTS))
            .into_iter()
            .map(|(step, p)| OutputFile {
                file: format!("{CHECKPOINTS}/{}", super::checkpoint::file_name(step)),
                bytes: std::fs::metadata(&p).map_or(0, |m| m.len()),
            })
            .collect();
    }

    /// Writes the manifest last: `reason` `None` for a complete run. Removes the staging folder.
    pub fn finish(
        mut self,
        reached_s: f64,
        reason: Option<String>,
    ) -> Result<PathBuf, OutputError> {
        self.manifest.finished_utc = now_utc();
        self.manifest.model_time_reached_utc = crate::scene::time::format_utc(reached_s);
        match reason {
            None => self.manifest.status = Status::Complete,
            Some(r) => {
                self.manifest.status = Status::Incomplete;
                self.manifest.reason = r;
            }
        }
        std::fs::remove_dir_all(&self.staging).map_err(io(&self.staging, "removing"))?;
        self.write_manifest()?;
        Ok(self.dir.join(MANIFEST))
    }

    fn write_manifest(&self) -> Result<(), OutputError> {
        write_manifest(&self.dir, &self.manifest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fresh(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("outdir-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn manifest() -> Manifest {
        Manifest::start(Path::new("s.toml"), "s", "column", 0.0, 3600.0)
    }

    #[test]
    fn force_refuses_a_manifest_that_is_not_a_seaice_one() {
        let d = fresh("foreign-manifest");
        std::fs::write(d.join(MANIFEST), "{\"name\": \"my web app\"}").unwrap();
        let e = RunOutput::create(&d, true, manifest()).unwrap_err();
        assert!(matches!(e, OutputError::Foreign { .. }), "{e}");
        assert!(d.join(MANIFEST).exists(), "left alone");
    }

    #[test]
    fn force_deletes_only_plain_listed_names_inside_the_folder() {
        let d = fresh("listed");
        let outside = d.with_extension("keep");
        std::fs::write(&outside, "mine").unwrap();
        let mut m = manifest();
        m.outputs = vec![
            OutputFile {
                file: "column.csv".into(),
                bytes: 1,
            },
            OutputFile {
                file: format!("../{}", outside.file_name().unwrap().to_string_lossy()),
                bytes: 4,
            },
        ];
        std::fs::write(d.join(MANIFEST), serde_json::to_string(&m).unwrap()).unwrap();
        std::fs::write(d.join("column.csv"), "x").unwrap();
        let out = RunOutput::create(&d, true, manifest()).unwrap();
        assert!(
            !d.join("column.csv").exists(),
            "the listed output is replaced"
        );
        assert!(
            outside.exists(),
            "a name that leaves the folder is never deleted"
        );
        out.finish(3600.0, None).unwrap();
        let m: Manifest =
            serde_json::from_str(&std::fs::read_to_string(d.join(MANIFEST)).unwrap()).unwrap();
        assert_eq!(m.status, Status::Complete);
        let _ = std::fs::remove_file(outside);
    }
}
