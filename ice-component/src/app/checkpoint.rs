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
//! | bytes          | content                                                          |
//! |----------------|------------------------------------------------------------------|
//! | 0..8           | magic `SEAICECK`                                                 |
//! | 8..12          | format version (u32), [`FORMAT`]                                 |
//! | 12..14         | length m of the build id (u16)                                   |
//! | 14..14+m       | build id, UTF-8: `<version>+<code id>` ([`build_id`])            |
//! | 14+m..22+m     | body length n (u64)                                              |
//! | 22+m..22+m+n   | body: [`Checkpoint`], bincode 2 `config::standard()` via serde   |
//! | last 4         | CRC-32 (IEEE) of every byte after the magic and before the CRC   |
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

/// The version of seaice that writes the checkpoints.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// A hash of the crate's source files (see `build.rs`): any edit changes it.
pub const CODE_ID: &str = env!("SEAICE_CODE_ID");

/// The build that writes the checkpoints, and the only one that reads them (the state's meaning
/// and the physics may change with any edit): `<version>+<code id>`.
pub fn build_id() -> String {
    format!("{VERSION}+{CODE_ID}")
}

/// The largest body decoded, bytes: bounds what a crafted length inside the body can make the
/// decoder allocate (a 48 h run's last checkpoint is 31 MB).
const MAX_BODY: usize = 1 << 32;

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

/// One checkpoint (its build id is in the file's header).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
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
    /// Written by another build.
    #[error(
        "{path} was written by seaice {found}; this is seaice {ours}, which restarts only from checkpoints of its own build (same version and code)"
    )]
    Version {
        /// The file.
        path: PathBuf,
        /// Its build id.
        found: String,
        /// This build's.
        ours: String,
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
    /// Its model time is not its step's.
    #[error(
        "{path} continues from step {step} at model time {time_s} s; the scene's step {step} is at {expected} s"
    )]
    Time {
        /// The file.
        path: PathBuf,
        /// Its step.
        step: u64,
        /// Its time.
        time_s: f64,
        /// The scene's.
        expected: f64,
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
    encode_as(c, &build_id())
}

/// The bytes of a checkpoint file as build `id` writes it.
fn encode_as(c: &Checkpoint, id: &str) -> Vec<u8> {
    let body = bincode::serde::encode_to_vec(c, bincode::config::standard())
        .expect("the checkpoint types serialize (no maps with non-string keys, no skipped fields)");
    frame(id, &body)
}

/// A checkpoint file around the encoded `body`, written by build `id`.
fn frame(id: &str, body: &[u8]) -> Vec<u8> {
    let id = &id.as_bytes()[..id.len().min(u16::MAX as usize)];
    let mut out = Vec::with_capacity(MAGIC.len() + 18 + id.len() + body.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    out.extend_from_slice(&(id.len() as u16).to_le_bytes());
    out.extend_from_slice(id);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
    let crc = crc32fast::hash(&out[MAGIC.len()..]);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Decodes the bytes of the checkpoint file `path`: magic, format, length, CRC, build id,
/// then the body, each refused by name.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Checkpoint, CheckpointError> {
    let path = path.to_path_buf();
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(CheckpointError::NotACheckpoint { path });
    }
    let len = bytes.len() as u64;
    let cut = |needed: u64| CheckpointError::Truncated {
        path: path.clone(),
        len,
        needed,
    };
    let le = |at: usize, n: usize| bytes.get(at..at + n);
    let format = le(8, 4).ok_or_else(|| cut(14))?;
    let format = u32::from_le_bytes(format.try_into().expect("4 bytes"));
    if format != FORMAT {
        return Err(CheckpointError::Format {
            path,
            found: format,
        });
    }
    let m = le(12, 2).ok_or_else(|| cut(14))?;
    let m = u16::from_le_bytes(m.try_into().expect("2 bytes")) as usize;
    let body_at = 14 + m + 8;
    let n = le(14 + m, 8).ok_or_else(|| cut(body_at as u64))?;
    let n = u64::from_le_bytes(n.try_into().expect("8 bytes"));
    let needed = (body_at as u64).saturating_add(n).saturating_add(4);
    if len != needed {
        // Longer is as wrong as shorter: the file is not what was written.
        return Err(cut(needed));
    }
    let crc_at = bytes.len() - 4;
    let stored = u32::from_le_bytes(bytes[crc_at..].try_into().expect("4 bytes"));
    let found = crc32fast::hash(&bytes[MAGIC.len()..crc_at]);
    if found != stored {
        return Err(CheckpointError::Crc {
            path,
            len: crc_at as u64 - MAGIC.len() as u64,
            found,
            expected: stored,
        });
    }
    let id = String::from_utf8_lossy(&bytes[14..14 + m]).into_owned();
    let ours = build_id();
    if id != ours {
        return Err(CheckpointError::Version {
            path,
            found: id,
            ours,
        });
    }
    let body = &bytes[body_at..crc_at];
    let config = bincode::config::standard().with_limit::<MAX_BODY>();
    let (c, used): (Checkpoint, usize) =
        bincode::serde::decode_from_slice(body, config).map_err(|e| CheckpointError::Decode {
            path: path.clone(),
            message: e.to_string(),
        })?;
    if used != body.len() {
        return Err(CheckpointError::Decode {
            path,
            message: format!("{} bytes left over after the checkpoint", body.len() - used),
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

/// The scene a checkpoint must continue: its path, text hash, schedule and steps.
#[derive(Clone, Copy, Debug)]
pub struct SceneKey<'a> {
    /// As given.
    pub path: &'a Path,
    /// FNV-1a 64 of its text, hex.
    pub hash: &'a str,
    /// Model start, s since 1970-01-01 UTC.
    pub start_s: f64,
    /// Coupling interval, s.
    pub interval_s: f64,
    /// Coupling steps of the run.
    pub steps: u64,
}

/// Checks that `c` (read from `path`) continues the scene `scene`: the same text, its step's
/// model time, and a step before the run's end.
pub fn check_fits(c: &Checkpoint, path: &Path, scene: SceneKey<'_>) -> Result<(), CheckpointError> {
    let (scene_hash, steps) = (scene.hash, scene.steps);
    if c.scene_hash != scene_hash {
        return Err(CheckpointError::Scene {
            path: path.to_path_buf(),
            scene: c.scene.clone(),
            found: c.scene_hash.clone(),
            given: scene.path.display().to_string(),
            expected: scene_hash.to_owned(),
        });
    }
    let expected = scene.start_s + c.step as f64 * scene.interval_s;
    if (c.time_s - expected).abs() > 1e-6 || !c.time_s.is_finite() {
        return Err(CheckpointError::Time {
            path: path.to_path_buf(),
            step: c.step,
            time_s: c.time_s,
            expected,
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

/// The files of a checkpoints folder that seaice made: each checkpoint with its step, and each
/// temporary file of a write cut short (a kill between creating and renaming) with `None`.
fn entries(dir: &Path) -> Vec<(Option<u64>, PathBuf)> {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(step) = name
                .strip_prefix("step-")
                .and_then(|r| r.strip_suffix(".ckpt"))
            {
                return Some((Some(step.parse().ok()?), e.path()));
            }
            let tmp = name.strip_prefix(".step-")?.strip_suffix(".ckpt.tmp")?;
            tmp.parse::<u64>().ok()?;
            Some((None, e.path()))
        })
        .collect()
}

/// The checkpoints in `dir` and the temporary files of writes that were cut short: every file
/// of a checkpoints folder that seaice made.
pub fn list_with_leftovers(dir: &Path) -> Vec<PathBuf> {
    entries(dir).into_iter().map(|(_, p)| p).collect()
}

/// The checkpoints in `dir`, by step.
pub fn list(dir: &Path) -> Vec<(u64, PathBuf)> {
    let mut v: Vec<(u64, PathBuf)> = entries(dir)
        .into_iter()
        .filter_map(|(step, p)| Some((step?, p)))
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
                    land_in_density: true,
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
    fn another_build_or_format_is_refused_by_name() {
        let ours = build_id();
        assert!(ours.starts_with(&format!("{VERSION}+")) && ours.len() == VERSION.len() + 17);
        // Same layout, other code: refused on its id, not taken as ours.
        let e = decode(
            &encode_as(&small(), "0.1.0+0000000000000000"),
            Path::new("old.ckpt"),
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "old.ckpt was written by seaice 0.1.0+0000000000000000; this is seaice {ours}, which restarts only from checkpoints of its own build (same version and code)"
            )
        );
        // Another layout of the body altogether: still the build's name, not a decode error.
        let e = decode(
            &frame("9.9.9+elsewhere", &[0xff; 64]),
            Path::new("new.ckpt"),
        )
        .unwrap_err();
        assert!(
            matches!(&e, CheckpointError::Version { found, .. } if found == "9.9.9+elsewhere"),
            "{e}"
        );
        // Our id with a body that is not a checkpoint: a decode error naming the file.
        let e = decode(&frame(&ours, &[0xff; 64]), Path::new("bad.ckpt")).unwrap_err();
        assert!(matches!(e, CheckpointError::Decode { .. }), "{e}");
        assert!(
            e.to_string()
                .starts_with("bad.ckpt: the checkpoint's body does not decode")
        );
        let mut bytes = encode(&small());
        bytes[8..12].copy_from_slice(&2u32.to_le_bytes());
        let e = decode(&bytes, Path::new("new.ckpt")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "new.ckpt is a checkpoint of format 2; this seaice reads format 1"
        );
        // One byte more than written is as wrong as one less; every cut is named, none panics.
        let bytes = encode(&small());
        let n = bytes.len() as u64;
        let mut long = bytes.clone();
        long.push(0);
        let e = decode(&long, Path::new("long.ckpt")).unwrap_err();
        assert!(
            matches!(e, CheckpointError::Truncated { len, needed, .. } if len == n + 1 && needed == n),
            "{e}"
        );
        for cut in 0..bytes.len() {
            let e = decode(&bytes[..cut], Path::new("cut.ckpt")).unwrap_err();
            assert!(
                matches!(
                    e,
                    CheckpointError::NotACheckpoint { .. } | CheckpointError::Truncated { .. }
                ),
                "cut at {cut}: {e}"
            );
        }
    }

    #[test]
    fn a_checkpoint_at_another_time_than_its_step_is_refused() {
        let c = small();
        let key = |start_s| SceneKey {
            path: Path::new("s.toml"),
            hash: "0123456789abcdef",
            start_s,
            interval_s: 3600.0,
            steps: 48,
        };
        check_fits(&c, Path::new("x.ckpt"), key(948_674_400.0)).unwrap();
        let e = check_fits(&c, Path::new("x.ckpt"), key(948_674_400.0 + 60.0)).unwrap_err();
        assert!(matches!(e, CheckpointError::Time { step: 3, .. }), "{e}");
        let mut far = small();
        far.time_s = 1e300;
        let e = check_fits(&far, Path::new("x.ckpt"), key(948_674_400.0)).unwrap_err();
        assert!(matches!(e, CheckpointError::Time { .. }), "{e}");
    }
}
