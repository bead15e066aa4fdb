//! A run's snapshots spooled to a file as they are made, and read back one at a time, so a long
//! dynamics run keeps one snapshot in memory instead of all of them (97 snapshots of the
//! Liaodong scene held 104 MB). The file lives in the run's staging folder and is removed when
//! read (or when the reader is dropped).

use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use super::netcdf::NetcdfError;
use crate::driver::dynamics::Snapshot;

fn config() -> bincode::config::Configuration {
    bincode::config::standard()
}

/// Snapshots written one after another (bincode).
#[derive(Debug)]
pub struct SnapshotSpool {
    w: BufWriter<File>,
    path: PathBuf,
    count: usize,
}

impl SnapshotSpool {
    /// A new spool file at `path`.
    pub fn create(path: &Path) -> Result<SnapshotSpool, String> {
        let f = File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(SnapshotSpool {
            w: BufWriter::with_capacity(1 << 20, f),
            path: path.to_path_buf(),
            count: 0,
        })
    }

    /// Appends a snapshot.
    pub fn push(&mut self, s: &Snapshot) -> Result<(), String> {
        bincode::serde::encode_into_std_write(s, &mut self.w, config())
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        self.count += 1;
        Ok(())
    }

    /// Snapshots pushed so far.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether none was pushed.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Flushes the file and opens it for reading, from the first snapshot.
    pub fn into_reader(mut self) -> Result<SpoolReader, String> {
        let at = |e: std::io::Error| format!("{}: {e}", self.path.display());
        self.w.flush().map_err(at)?;
        let f = File::open(&self.path).map_err(at)?;
        Ok(SpoolReader {
            r: BufReader::with_capacity(1 << 20, f),
            path: self.path.clone(),
            left: self.count,
        })
    }
}

/// The snapshots of a spool, in order; removes the file when dropped.
#[derive(Debug)]
pub struct SpoolReader {
    r: BufReader<File>,
    path: PathBuf,
    left: usize,
}

impl Iterator for SpoolReader {
    type Item = Result<Snapshot, NetcdfError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        Some(
            bincode::serde::decode_from_std_read(&mut self.r, config()).map_err(|e| NetcdfError {
                path: self.path.display().to_string(),
                what: "read back a spooled snapshot",
                message: e.to_string(),
            }),
        )
    }
}

impl Drop for SpoolReader {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
