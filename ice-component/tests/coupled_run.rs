//! End-to-end: the real `seaice` processes, coupled over each transport.

use std::time::Duration;

use seaice_tests::{Proc, unique_run_id};

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");
const T: Duration = Duration::from_secs(120);

fn coupled_run(transport: &str) {
    let run = unique_run_id("e2e");
    let mut p = Proc::spawn(
        SEAICE,
        &[
            "run",
            "--transport",
            transport,
            "--run-id",
            &run,
            "--steps",
            "6",
            "--timeout",
            "30",
        ],
    )
    .unwrap();
    let (status, out) = p.wait_exit(T);
    let text = out.join("\n");
    assert!(status.success(), "seaice run failed:\n{text}");
    assert!(
        text.contains("ice: 6 steps, 82.9 MB of forcing received"),
        "{text}"
    );
    // The ocean saw concentration 1 in every feedback: 6 steps × mean 1.0.
    assert!(
        text.contains("ocean: 6 steps, feedback fingerprint 6.000000e0"),
        "{text}"
    );
}

#[test]
fn coupled_run_over_iceoryx2() {
    coupled_run("iceoryx2");
}

#[test]
fn coupled_run_over_zenoh() {
    coupled_run("zenoh");
}

/// The ice reports a dead ocean (SIGKILL mid-run) and exits with an error naming it, within its
/// timeout, instead of hanging.
#[test]
fn ice_reports_a_killed_ocean() {
    let run = unique_run_id("dead-ocean");
    let mut ice = Proc::spawn(SEAICE, &["ice", "--run-id", &run, "--timeout", "3"]).unwrap();
    let mut ocean = Proc::spawn(
        SEAICE,
        &[
            "ocean",
            "--run-id",
            &run,
            "--steps",
            "100000",
            "--interval",
            "60",
            "--timeout",
            "30",
        ],
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    ocean.kill();
    let t0 = std::time::Instant::now();
    let (status, out) = ice.wait_exit(Duration::from_secs(30));
    let text = out.join("\n");
    assert!(!status.success(), "{text}");
    assert!(text.contains("the ocean process is gone"), "{text}");
    assert!(
        t0.elapsed() < Duration::from_secs(15),
        "took {:?}",
        t0.elapsed()
    );
}

/// A bad argument is a clear error, not a panic.
#[test]
fn bad_transport_name_is_a_clear_error() {
    let mut p = Proc::spawn(SEAICE, &["run", "--transport", "carrier-pigeon"]).unwrap();
    let (status, out) = p.wait_exit(T);
    assert!(!status.success());
    let text = out.join("\n");
    assert!(
        text.contains("unknown transport \"carrier-pigeon\""),
        "{text}"
    );
    assert!(!text.contains("panicked"), "{text}");
}
