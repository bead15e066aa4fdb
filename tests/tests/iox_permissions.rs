//! iceoryx2: every file a run creates (shared-memory segments in /dev/shm, static service
//! configurations, node records and event sockets under /tmp/iceoryx2) is readable and writable
//! by the run's user only, whatever the process's umask. Another local user can neither read
//! the fields nor write into a segment.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use interfaces::transport::{self, TransportConfig};
use interfaces::{Backend, ComponentName, RunId, Stream, Topic};
use seaice_tests::testkit;

/// Every file (not directory) under `dir`, recursively, changed at or after `since`.
fn files_since(dir: &Path, since: SystemTime, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let Ok(m) = std::fs::symlink_metadata(&p) else {
            continue;
        };
        if m.is_dir() {
            files_since(&p, since, out);
        } else if m.modified().is_ok_and(|t| t >= since)
            && p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("iox2_"))
        {
            out.push(p);
        }
    }
}

#[test]
fn iceoryx2_files_of_a_run_are_private_to_its_user_even_with_an_open_umask() {
    // The coarsest file times are 1 s apart on some file systems.
    let since = SystemTime::now() - Duration::from_secs(1);
    // SAFETY: umask only sets this process's file-creation mask.
    let old = unsafe { libc::umask(0) };
    let run = RunId::new(format!("perm-{}", std::process::id())).unwrap();
    let topic = Topic::new(&run, &ComponentName::ocean(), Stream::ToIce);
    let mut a = transport::open(&TransportConfig::new(
        Backend::Iceoryx2,
        run.clone(),
        ComponentName::ocean(),
    ))
    .unwrap();
    let mut b = transport::open(&TransportConfig::new(
        Backend::Iceoryx2,
        run.clone(),
        ComponentName::ice(),
    ))
    .unwrap();
    let mut sub = b.subscriber(&topic).unwrap();
    let mut publ = a.publisher(&topic).unwrap();
    publ.wait_for_subscribers(1, Duration::from_secs(10))
        .unwrap();
    let msg = testkit::ocean_message(&run, &testkit::cartesian_grid(8, 4), 2, 0, 1);
    publ.publish(&msg).unwrap();
    assert_eq!(sub.receive(Duration::from_secs(10)).unwrap(), msg);
    let mut files = Vec::new();
    files_since(Path::new("/dev/shm"), since, &mut files);
    files_since(Path::new("/tmp/iceoryx2"), since, &mut files);
    unsafe { libc::umask(old) };
    assert!(files.len() >= 4, "the run's files: {files:?}");
    let uid = unsafe { libc::getuid() };
    for f in &files {
        let Ok(m) = std::fs::symlink_metadata(f) else {
            continue; // removed meanwhile by another test's run
        };
        if m.uid() != uid {
            continue;
        }
        let mode = m.permissions().mode() & 0o777;
        assert_eq!(
            mode & 0o077,
            0,
            "{} has mode {mode:o}: group or others may use it",
            f.display()
        );
    }
}
