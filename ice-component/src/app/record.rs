//! `seaice record`: the recorder of a run (see `recorder::record`), as a role of its own that
//! `seaice run` starts by default, or that a user starts beside hand-started roles (each given
//! `--recorded`).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use interfaces::ComponentName;
use recorder::record::{Ending, RecorderSettings, record};

use super::coupled::BusChoice;

/// The run's description stored in the recording: what a replay needs to start the ice again.
pub fn run_metadata(
    scene: Option<&Path>,
    steps: Option<u64>,
    bus: &BusChoice,
) -> Result<BTreeMap<String, String>> {
    let mut m = BTreeMap::new();
    m.insert("tool".into(), "seaice".into());
    m.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    m.insert("run_id".into(), bus.run.to_string());
    m.insert("transport".into(), bus.transport.as_str().into());
    m.insert(
        "units".into(),
        "SI; model time (log time) ns since 1970-01-01 UTC; publish time wall-clock ns since 1970-01-01 UTC".into(),
    );
    if let Some(p) = scene {
        let path = std::fs::canonicalize(p)
            .with_context(|| format!("locating the scene {}", p.display()))?;
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading the scene {}", path.display()))?;
        m.insert("scene".into(), path.display().to_string());
        m.insert("scene_fnv1a64".into(), scene_hash(&text));
        m.insert("scene_text".into(), text);
    }
    if let Some(n) = steps {
        m.insert("steps".into(), n.to_string());
    }
    Ok(m)
}

/// [`scene_hash`] of the scene file at `path`.
pub fn scene_file_hash(path: &Path) -> Result<String> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the scene {}", path.display()))?;
    Ok(scene_hash(&text))
}

/// The hash a recording stores of its scene's text (FNV-1a 64, hex).
pub fn scene_hash(text: &str) -> String {
    format!("{:016x}", interfaces::codec::fnv1a64(text.as_bytes()))
}

/// Runs the recorder of `bus.run` into `out` until the run is over.
pub fn run_recorder(
    out: &Path,
    scene: Option<&Path>,
    steps: Option<u64>,
    bus: &BusChoice,
) -> Result<()> {
    let settings = RecorderSettings {
        out: out.to_path_buf(),
        metadata: run_metadata(scene, steps, bus)?,
    };
    interfaces::signals::install();
    let mut t = bus.open(ComponentName::recorder())?;
    let s = record(t.as_mut(), &settings).context("the recorder")?;
    drop(t);
    let file = s.file.as_ref().map_or_else(
        || "no file (no message came)".to_owned(),
        |p| p.display().to_string(),
    );
    println!(
        "recorder: {} messages, {:.2} MB in {file}; busy {:.4} s (decoding headers, writing); {}",
        s.messages,
        s.bytes as f64 / 1e6,
        s.busy.as_secs_f64(),
        s.ending
    );
    if s.undecodable > 0 {
        eprintln!(
            "recorder: {} messages did not decode (recorded as they came)",
            s.undecodable
        );
    }
    match s.ending {
        Ending::Interrupted => anyhow::bail!("the recorder was interrupted; the file is finished"),
        _ => Ok(()),
    }
}
