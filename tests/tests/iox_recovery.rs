//! iceoryx2: a service whose creator was killed between writing its static configuration and
//! its dynamic configuration (a SIGKILL during start-up) is removed and created afresh by the
//! next process that opens it, instead of failing with `HangsInCreation` for ever.
//!
//! The killed creator's leftovers are reproduced exactly from a real service of the same name,
//! back-dated past the creation timeout: its finished (read-only) static configurations, either
//! without any dynamic configuration or with a write-only (never initialised) one, or its
//! unfinished (read-write) static configurations, empty or cut.

use std::os::unix::fs::PermissionsExt;
use std::time::{Duration, SystemTime};

use interfaces::transport::{self, TransportConfig, iox};
use interfaces::{Backend, ComponentName, RunId, Stream, Topic};

fn open(run: &RunId) -> Box<dyn transport::Transport> {
    let cfg = TransportConfig::new(Backend::Iceoryx2, run.clone(), ComponentName::ocean());
    transport::open(&cfg).expect("an iceoryx2 transport")
}

/// The static configuration files of `topic`'s services (publish-subscribe and event).
fn configs_of(dir: &std::path::Path, topic: &Topic) -> Vec<(std::path::PathBuf, String)> {
    let line = format!("service_name = \"{topic}\"");
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter_map(|e| {
            let text = std::fs::read_to_string(e.path()).ok()?;
            text.lines().any(|l| l == line).then(|| (e.path(), text))
        })
        .collect()
}

/// The dynamic segments in /dev/shm of the services whose static configurations are `saved`.
fn dynamic_segments_of(saved: &[(std::path::PathBuf, String)]) -> Vec<std::path::PathBuf> {
    let ids: Vec<String> = saved
        .iter()
        .map(|(_, text)| {
            let value = |key: &str| -> u128 {
                text.lines()
                    .find_map(|l| l.strip_prefix(key))
                    .and_then(|r| r.trim_start().strip_prefix('='))
                    .and_then(|v| v.trim().parse().ok())
                    .unwrap_or_else(|| panic!("{key} in {text}"))
            };
            format!(
                "_{}.dynamic",
                value("unique_value") << 64 | value("payload_value")
            )
        })
        .collect();
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            ids.iter()
                .any(|id| p.to_string_lossy().ends_with(id.as_str()))
        })
        .collect()
}

/// Writes `text` at `path` with `mode`, last modified `age` ago.
fn leave(path: &std::path::Path, bytes: &[u8], mode: u32, age: Duration) {
    std::fs::write(path, bytes).unwrap();
    let f = std::fs::File::options().write(true).open(path).unwrap();
    f.set_modified(SystemTime::now() - age).unwrap();
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)).unwrap();
}

/// Opens `topic` in a fresh process-like transport and checks a message goes through.
fn works(run: &RunId, topic: &Topic) {
    let mut t = open(run);
    let mut p = t.publisher(topic).expect("the hung service is replaced");
    let mut s = t.subscriber(topic).unwrap();
    p.wait_for_subscribers(1, Duration::from_secs(10)).unwrap();
    let msg = seaice_tests::testkit::ocean_message(
        run,
        &seaice_tests::testkit::cartesian_grid(3, 2),
        2,
        0,
        7,
    );
    p.publish(&msg).unwrap();
    assert_eq!(s.receive(Duration::from_secs(10)).unwrap(), msg);
}

/// What a killed creator left of a service.
#[derive(Clone, Copy)]
enum Left {
    /// Its finished static configurations, without any dynamic configuration.
    NoDynamic,
    /// Its finished static configurations and write-only, never-initialised dynamic segments.
    UninitialisedDynamic,
    /// Unfinished static configurations (owner read-write) holding the first `n` bytes of
    /// their content: killed while writing it (0: before writing anything).
    UnfinishedStatic(usize),
}

/// A killed creator's leftovers of `topic`'s services (publish-subscribe and event).
fn hung_service(tag: &str, left: Left) -> (RunId, Topic) {
    let run = RunId::new(format!("iox-hung-{tag}-{}", std::process::id())).unwrap();
    let topic = Topic::new(&run, &ComponentName::ocean(), Stream::ToIce);
    let (dir, creation_timeout) = iox::service_directory();
    // A real service: its static configurations and dynamic segments as iceoryx2 writes them.
    let (saved, segments) = {
        let mut t = open(&run);
        let _p = t.publisher(&topic).unwrap();
        let saved = configs_of(&dir, &topic);
        let segments = dynamic_segments_of(&saved);
        (saved, segments)
    };
    assert!(
        !saved.is_empty(),
        "no static configuration of {topic} in {}",
        dir.display()
    );
    assert_eq!(segments.len(), saved.len(), "{segments:?}");
    // Dropping the last port and node removed the service.
    assert!(configs_of(&dir, &topic).is_empty());
    let old = creation_timeout + Duration::from_secs(5);
    for (path, text) in &saved {
        match left {
            Left::UnfinishedStatic(n) => leave(path, &text.as_bytes()[..n], 0o600, old),
            _ => leave(path, text.as_bytes(), 0o400, old),
        }
    }
    if let Left::UninitialisedDynamic = left {
        // Sized (so the start-up sweep of empty segments leaves them) but never initialised.
        for seg in &segments {
            leave(seg, &[0u8; 4096], 0o200, old);
        }
    }
    (run, topic)
}

#[test]
fn a_service_left_without_its_dynamic_part_is_recreated() {
    let (run, topic) = hung_service("none", Left::NoDynamic);
    works(&run, &topic);
}

#[test]
fn a_service_left_with_a_never_initialised_dynamic_part_is_recreated() {
    let (run, topic) = hung_service("uninit", Left::UninitialisedDynamic);
    works(&run, &topic);
}

/// The case a CI run met: the creator was killed after creating its static configuration file
/// and before writing its content, so nothing in the file names the service.
#[test]
fn a_service_left_with_an_empty_unfinished_static_part_is_recreated() {
    let (run, topic) = hung_service("empty", Left::UnfinishedStatic(0));
    works(&run, &topic);
}

#[test]
fn a_service_left_with_a_half_written_static_part_is_recreated() {
    let (run, topic) = hung_service("half", Left::UnfinishedStatic(40));
    works(&run, &topic);
}

/// A process killed between creating a segment and sizing it, the moment before the next
/// process starts: that process waits until the segment is as old as the creation timeout and
/// removes it, instead of leaving it to iceoryx2's dead-node cleanup, which waited on it for ever
/// (a CI run hung 60 s in a node creation right after such a kill).
#[test]
fn a_young_never_sized_segment_is_waited_for_then_removed() {
    let g = &iceoryx2::config::Config::global_config().global;
    let seg = std::path::Path::new("/dev/shm").join(format!(
        "{}seaice-test-young-{}.dynamic",
        g.prefix,
        std::process::id()
    ));
    std::fs::write(&seg, b"").unwrap();
    std::fs::set_permissions(&seg, std::fs::Permissions::from_mode(0o200)).unwrap();
    let run = RunId::new(format!("iox-young-{}", std::process::id())).unwrap();
    let started = std::time::Instant::now();
    let t = open(&run);
    let took = started.elapsed();
    let left = seg.exists();
    let _ = std::fs::remove_file(&seg);
    drop(t);
    assert!(
        !left,
        "the unfinished segment {} is still there",
        seg.display()
    );
    // It was young: removed only once it had aged past the creation timeout.
    assert!(
        took >= g.creation_timeout && took < g.creation_timeout + Duration::from_secs(5),
        "{took:?}"
    );
}
