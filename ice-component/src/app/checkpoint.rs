//! Checkpoints of the coupled ice (`[coupling] checkpoint_every`): after every K coupling steps
//! the ice writes `DIR/checkpoints/step-NNNNNN.ckpt`, everything its future depends on, so
//! that `seaice run SCENE --restart FILE` continues the run to the same bits as an
//! uninterrupted one.
//!
//! A checkpoint holds the model's state ([`ModelState`]: particles with their identities,
//! columns, interval sums, frazil pools, the mass budget and the neighbour-list state, whose
//! pairs and order decide the sums' bits), what the outputs have collected so far
//! ([`OutputsState`]: the snapshots, the station series, the run's extremes), the step it
//! continues from, the scene's path and hash and the seaice version.
//!
//! File layout (all integers little-endian):
//!
//! | bytes     | content                                                          |
//! |-----------|------------------------------------------------------------------|
//! | 0..8      | magic `SEAICECK`                                                 |
//! | 8..12     | format version (u32), [`FORMAT`]                                 |
//! | 12..20    | body length n (u64)                                              |
//! | 20..20+n  | body: [`Checkpoint`], bincode 2 `config::standard()` via serde   |
//! | 20+n..+4  | CRC-32 (IEEE) of the body (u32)                                  |
//!
//! Written under a temporary name, synced, then renamed, so a kill leaves either the previous
//! checkpoints or the new one whole, never a torn file under the final name. Read back, a cut
//! or altered file, another format, another version or another scene is refused by name.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::driver::column::Record;
use crate::model::ModelState;
use crate::output::coupled::CoupledSnapshot;

/// The folder of a run's checkpoints, inside its output folder.
pub const CHECKPOINTS: &str = "checkpoints";

/// The first bytes of every checkpoint.
pub const MAGIC: &[u8; 8] = b"SEAICECK";

/// The layout version this seaice writes and reads.
pub const FORMAT: u32 = 1;

/// The version of seaice that writes the checkpoints (and the only one that reads them: the
/// state's meaning may change with the code).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

const HEADER: usize = 20;

/// What the outputs of the ice role have collected (written at the end of the run).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct OutputsState {
    /// The output-grid snapshots so far, the initial state first.
    pub snaps: Vec<CoupledSnapshot>,
    /// The station's series so far.
    pub station: Vec<Record>,
    /// Model time reached, s since 1970-01-01 UTC.
    pub reached_s: f64,
    /// Largest column energy residual so far, W/m².
    pub worst_energy: f64,
    /// Largest relative mass-budget residual so far.
    pub worst_mass: f64,
    /// Dynamics sub-steps so far.
    pub substeps: usize,
    /// Particles formed from frazil so far.
    pub new_particles: usize,
    /// Particles after the last step.
    pub particles: usize,
}

/// One checkpoint.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The seaice version that wrote it.
    pub version: String,
    /// The scene's path when it was written.
    pub scene: String,
    /// FNV-1a 64 of the scene's text (hex), as a recording stores it.
    pub scene_hash: String,
    /// The next coupling step: steps 0..step − 1 are done and fed back.
    pub step: u64,
    /// Model time of that step, s since 1970-01-01 UTC.
    pub time_s: f64,
    /// The model.
    pub model: ModelState,
    /// The outputs so far.
    pub outputs: OutputsState,
}

/// Why a checkpoint cannot be written or used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file system failed.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Not a checkpoint.
    #[error("{path} is not a seaice checkpoint (it does not start with \"SEAICECK\")")]
    NotACheckpoint {
        /// The file.
        path: PathBuf,
    },
    /// Another layout.
    #[error("{path} is a checkpoint of format {found}; this seaice reads format {FORMAT}")]
    Format {
        /// The file.
        path: PathBuf,
        /// Its format.
        found: u32,
    },
    /// Shorter than its header says.
    #[error(
        "{path} is cut: {len} bytes, its header announces {needed} (was its writing interrupted? use an earlier checkpoint)"
    )]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Its length.
        len: u64,
        /// The length announced.
        needed: u64,
    },
    /// The body does not match its CRC.
    #[error(
        "{path} is corrupt: the CRC-32 of its {len} body bytes is {found:08x}, the file says {expected:08x}"
    )]
    Crc {
        /// The file.
        path: PathBuf,
        /// Body length.
        len: u64,
        /// Computed.
        found: u32,
        /// Stored.
        expected: u32,
    },
    /// The body does not decode.
    #[error("{path}: the checkpoint's body does not decode: {message}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// Written by another version.
    #[error(
        "{path} was written by seaice {found}; this is seaice {VERSION}, which restarts only from its own checkpoints"
    )]
    Version {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: String,
    },
    /// Of another scene.
    #[error(
        "{path} is a checkpoint of the scene {scene} (text hash {found}); {given} has hash {expected}: restart with the scene that wrote it"
    )]
    Scene {
        /// The file.
        path: PathBuf,
        /// Its scene.
        scene: String,
        /// Its hash.
        found: String,
        /// The scene given.
        given: String,
        /// Its hash.
        expected: String,
    },
    /// Past the run's end.
    #[error(
        "{path} continues from step {step}; the run has {steps} steps (0 to {last}), so nothing is left to run"
    )]
    PastTheEnd {
        /// The file.
        path: PathBuf,
        /// Its step.
        step: u64,
        /// The run's steps.
        steps: u64,
        /// The last step.
        last: u64,
    },
}

/// The file name of the checkpoint that continues from `step`.
pub fn file_name(step: u64) -> String {
    format!("step-{step:06}.ckpt")
}

/// The bytes of a checkpoint file.
pub fn encode(c: &Checkpoint) -> Vec<u8> {
    let body = bincode::serde::encode_to_vec(c, bincode::config::standard())
        .expect("the checkpoint types serialize (no maps with non-string keys, no skipped fields)");
    let mut out = Vec::with_capacity(HEADER + body.len() + 4);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&body);
    out.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    out
}

/// Decodes the bytes of the checkpoint file `path`.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Checkpoint, CheckpointError> {
    let path = path.to_path_buf();
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(CheckpointError::NotACheckpoint { path });
    }
    let len = bytes.len() as u64;
    if bytes.len() < HEADER {
        return Err(CheckpointError::Truncated {
            path,
            len,
            needed: HEADER as u64,
        });
    }
    let format = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if format != FORMAT {
        return Err(CheckpointError::Format {
            path,
            found: format,
        });
    }
    let n = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
    let needed = (HEADER as u64).saturating_add(n).saturating_add(4);
    if len != needed {
        // Longer is as wrong as shorter: the file is not what was written.
        return Err(CheckpointError::Truncated { path, len, needed });
    }
    let body = &bytes[HEADER..HEADER + n as usize];
    let stored = u32::from_le_bytes(bytes[HEADER + n as usize..].try_into().expect("4 bytes"));
    let found = crc32fast::hash(body);
    if found != stored {
        return Err(CheckpointError::Crc {
            path,
            len: n,
            found,
            expected: stored,
        });
    }
    let (c, used): (Checkpoint, usize) =
        bincode::serde::decode_from_slice(body, bincode::config::standard()).map_err(|e| {
            CheckpointError::Decode {
                path: path.clone(),
                message: e.to_string(),
            }
        })?;
    if used != body.len() {
        return Err(CheckpointError::Decode {
            path,
            message: format!("{} bytes left over after the checkpoint", body.len() - used),
        });
    }
    if c.version != VERSION {
        return Err(CheckpointError::Version {
            path,
            found: c.version,
        });
    }
    Ok(c)
}

/// Reads the checkpoint file `path`.
pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        action: "reading the checkpoint",
        path: path.to_path_buf(),
        source,
    })?;
    decode(&bytes, path)
}

/// Checks that `c` (read from `path`) continues the scene whose text hash is `scene_hash`,
/// given as `scene`, within its `steps` steps.
pub fn check_fits(
    c: &Checkpoint,
    path: &Path,
    scene: &Path,
    scene_hash: &str,
    steps: u64,
) -> Result<(), CheckpointError> {
    if c.scene_hash != scene_hash {
        return Err(CheckpointError::Scene {
            path: path.to_path_buf(),
            scene: c.scene.clone(),
            found: c.scene_hash.clone(),
            given: scene.display().to_string(),
            expected: scene_hash.to_owned(),
        });
    }
    if c.step >= steps {
        return Err(CheckpointError::PastTheEnd {
            path: path.to_path_buf(),
            step: c.step,
            steps,
            last: steps.saturating_sub(1),
        });
    }
    Ok(())
}

/// Writes `c` into `dir` (created if needed) as [`file_name`]`(c.step)`: under a temporary
/// name first, synced, then renamed, and the folder synced. Returns the path.
pub fn write(dir: &Path, c: &Checkpoint) -> Result<PathBuf, CheckpointError> {
    let io = |action, path: &Path| {
        let path = path.to_path_buf();
        move |source| CheckpointError::Io {
            action,
            path,
            source,
        }
    };
    std::fs::create_dir_all(dir).map_err(io("creating", dir))?;
    let name = file_name(c.step);
    let tmp = dir.join(format!(".{name}.tmp"));
    let path = dir.join(&name);
    let bytes = encode(c);
    let mut f = std::fs::File::create(&tmp).map_err(io("creating", &tmp))?;
    f.write_all(&bytes).map_err(io("writing", &tmp))?;
    f.sync_all().map_err(io("syncing", &tmp))?;
    drop(f);
    std::fs::rename(&tmp, &path).map_err(io("renaming into place", &tmp))?;
    if let Ok(d) = std::fs::File::open(dir) {
        // The rename itself durable (best effort: not every file system syncs folders).
        let _ = d.sync_all();
    }
    Ok(path)
}

/// The checkpoints in `dir`, by step.
pub fn list(dir: &Path) -> Vec<(u64, PathBuf)> {
    let mut v: Vec<(u64, PathBuf)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let step = name
                .strip_prefix("step-")?
                .strip_suffix(".ckpt")?
                .parse()
                .ok()?;
            Some((step, e.path()))
        })
        .collect();
    v.sort();
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::MassBudget;
    use crate::pipeline::DynamicsState;

    fn small() -> Checkpoint {
        let mut particles = crate::sph::Particles::default();
        particles.push(1.0, 2.0, 3.0, 0.2, 0.9, 2000.0);
        let n = particles.len();
        Checkpoint {
            version: VERSION.to_owned(),
            scene: "s.toml".into(),
            scene_hash: "0123456789abcdef".into(),
            step: 3,
            time_s: 948_674_400.0 + 3.0 * 3600.0,
            model: ModelState {
                particles,
                columns: vec![
                    crate::thermo::Column {
                        h: 0.2,
                        t_surface: -5.0,
                        t: vec![-4.0, -3.0],
                    };
                    n
                ],
                last: vec![Default::default(); n],
                diag: vec![Default::default(); n],
                departed: Vec::new(),
                pool: vec![0.0, 1e-3],
                budget: MassBudget::default(),
                dynamics: DynamicsState {
                    pairs: Default::default(),
                    rebuilds: 7,
                    drift: None,
                    rebuild: true,
                    vol: vec![f64::from_bits(0x7ff8_0000_0000_0001)],
                },
            },
            outputs: OutputsState {
                snaps: Vec::new(),
                station: Vec::new(),
                reached_s: 948_674_400.0 + 3.0 * 3600.0,
                worst_energy: 1e-5,
                worst_mass: 0.0,
                substeps: 90,
                new_particles: 0,
                particles: n,
            },
        }
    }

    #[test]
    fn a_checkpoint_decodes_to_the_same_bits() {
        let c = small();
        let bytes = encode(&c);
        let d = decode(&bytes, Path::new("x.ckpt")).unwrap();
        // Through the encoding again: every field, NaN payloads included, kept bit for bit.
        assert_eq!(encode(&d), bytes);
        assert_eq!(d.model.dynamics.vol[0].to_bits(), 0x7ff8_0000_0000_0001);
        assert_eq!(d.step, 3);
    }

    #[test]
    fn another_version_or_format_is_refused_by_name() {
        let mut c = small();
        c.version = "0.0.1-elsewhere".into();
        let e = decode(&encode(&c), Path::new("old.ckpt")).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "old.ckpt was written by seaice 0.0.1-elsewhere; this is seaice {VERSION}, which restarts only from its own checkpoints"
            )
        );
        let mut bytes = encode(&small());
        bytes[8..12].copy_from_slice(&2u32.to_le_bytes());
        let e = decode(&bytes, Path::new("new.ckpt")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "new.ckpt is a checkpoint of format 2; this seaice reads format 1"
        );
        // One byte more than written is as wrong as one less.
        let mut bytes = encode(&small());
        let n = bytes.len() as u64;
        bytes.push(0);
        let e = decode(&bytes, Path::new("long.ckpt")).unwrap_err();
        assert!(
            matches!(e, CheckpointError::Truncated { len, needed, .. } if len == n + 1 && needed == n),
            "{e}"
        );
    }
}
