//! iceoryx2: a service whose creator was killed between writing its static configuration and
//! its dynamic configuration (a SIGKILL during start-up) is removed and created afresh by the
//! next process that opens it, instead of failing with `HangsInCreation` for ever.
//!
//! The killed creator's leftovers are reproduced exactly: the finished (read-only) static
//! configuration of a real service of the same name, back-dated past the creation timeout,
//! without any dynamic configuration.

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

#[test]
fn a_service_left_without_its_dynamic_part_is_recreated() {
    let run = RunId::new(format!("iox-hung-{}", std::process::id())).unwrap();
    let topic = Topic::new(&run, &ComponentName::ocean(), Stream::ToIce);
    let (dir, creation_timeout) = iox::service_directory();
    // 1. A real service: its static configurations as iceoryx2 writes them.
    let saved = {
        let mut t = open(&run);
        let _p = t.publisher(&topic).unwrap();
        configs_of(&dir, &topic)
    };
    assert!(
        !saved.is_empty(),
        "no static configuration of {topic} in {}",
        dir.display()
    );
    // Dropping the last port and node removed the service.
    assert!(configs_of(&dir, &topic).is_empty());
    // 2. What a creator killed before its dynamic configuration leaves: the finished static
    // configuration alone, older than the creation timeout.
    let old = SystemTime::now() - creation_timeout - Duration::from_secs(5);
    for (path, text) in &saved {
        std::fs::write(path, text).unwrap();
        let f = std::fs::File::options().write(true).open(path).unwrap();
        f.set_modified(old).unwrap();
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o400)).unwrap();
    }
    // 3. A fresh process opens the service: it is removed and created again, and it works.
    let mut t = open(&run);
    let mut p = t.publisher(&topic).expect("the hung service is replaced");
    let mut s = t.subscriber(&topic).unwrap();
    p.wait_for_subscribers(1, Duration::from_secs(10)).unwrap();
    let msg = interfaces::testkit::ocean_message(
        &run,
        &interfaces::testkit::cartesian_grid(3, 2),
        2,
        0,
        7,
    );
    p.publish(&msg).unwrap();
    assert_eq!(s.receive(Duration::from_secs(10)).unwrap(), msg);
}
