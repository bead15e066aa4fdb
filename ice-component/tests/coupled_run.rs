//! End-to-end: the real `seaice` processes of the coupled Liaodong Bay run (ice, ocean,
//! atmosphere), over each transport.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use seaice_tests::{Proc, unique_run_id};

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");
const T: Duration = Duration::from_secs(120);

/// The coupled scene `seaice run` runs by default.
fn scene() -> PathBuf {
    common::repo().join("scenes/liaodong-bay.toml")
}

/// A fresh output folder of this test (absent until the run creates it).
fn out_dir(tag: &str) -> PathBuf {
    std::env::temp_dir().join(unique_run_id(tag)).join("out")
}

fn manifest_status(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    serde_json::from_str::<serde_json::Value>(&text).unwrap()["status"].clone()
}

fn coupled_run(transport: &str) {
    let run = unique_run_id("e2e");
    let out = out_dir("e2e");
    let mut p = Proc::spawn(
        SEAICE,
        &[
            "run",
            "--steps",
            "2",
            "--transport",
            transport,
            "--run-id",
            &run,
            "--timeout",
            "30",
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .unwrap();
    let (status, lines) = p.wait_exit(T);
    let text = lines.join("\n");
    assert!(status.success(), "seaice run failed:\n{text}");
    assert!(
        text.contains("started ice (pid")
            && text.contains("ocean (pid")
            && text.contains("atmosphere (pid"),
        "{text}"
    );
    assert!(
        text.contains("ice: 2 coupling steps with ocean and atmosphere"),
        "{text}"
    );
    assert!(text.contains("ocean: 2 steps"), "{text}");
    assert!(text.contains("atmosphere: 2 steps"), "{text}");
    assert_eq!(manifest_status(&out), "complete", "{text}");
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

#[test]
fn coupled_run_over_iceoryx2() {
    coupled_run("iceoryx2");
}

#[test]
fn coupled_run_over_zenoh() {
    coupled_run("zenoh");
}

/// The three roles of the scene started by hand (as a scheduler would, without `seaice run`)
/// on one run id find each other and all finish.
#[test]
fn scene_roles_started_by_hand_run_together() {
    let run = unique_run_id("by-hand");
    let out = out_dir("by-hand");
    let scene = scene();
    let s = scene.to_str().unwrap();
    let common = [
        "--scene",
        s,
        "--steps",
        "2",
        "--run-id",
        &run,
        "--timeout",
        "30",
    ];
    let mut ice_args = vec!["ice"];
    ice_args.extend(common);
    ice_args.extend(["--out", out.to_str().unwrap()]);
    let mut ice = Proc::spawn(SEAICE, &ice_args).unwrap();
    let mut peers: Vec<(&str, Proc)> = ["ocean", "atmosphere"]
        .into_iter()
        .map(|role| {
            let mut args = vec![role];
            args.extend(common);
            (role, Proc::spawn(SEAICE, &args).unwrap())
        })
        .collect();
    let (status, lines) = ice.wait_exit(T);
    let text = lines.join("\n");
    assert!(status.success(), "ice:\n{text}");
    assert!(
        text.contains("ice: 2 coupling steps with ocean and atmosphere"),
        "{text}"
    );
    for (role, p) in &mut peers {
        let (status, lines) = p.wait_exit(T);
        let text = lines.join("\n");
        assert!(status.success(), "{role}:\n{text}");
        assert!(text.contains(&format!("{role}: 2 steps")), "{role}: {text}");
    }
    assert_eq!(manifest_status(&out), "complete");
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

/// The ice reports a dead ocean (SIGKILL mid-run) and exits with an error naming it, within its
/// timeout, instead of hanging; its outputs say incomplete; the atmosphere is told and stops.
#[test]
fn ice_reports_a_killed_ocean() {
    let run = unique_run_id("dead-ocean");
    let out = out_dir("dead-ocean");
    let scene = scene();
    let s = scene.to_str().unwrap();
    // The whole 48 h scene: ≈ 16 s, so the ocean dies mid-run.
    let mut ice = Proc::spawn(
        SEAICE,
        &[
            "ice",
            "--scene",
            s,
            "--run-id",
            &run,
            "--timeout",
            "5",
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .unwrap();
    let peer = |role: &str| {
        Proc::spawn(
            SEAICE,
            &[role, "--scene", s, "--run-id", &run, "--timeout", "30"],
        )
        .unwrap()
    };
    let mut ocean = peer("ocean");
    let mut atmosphere = peer("atmosphere");
    std::thread::sleep(Duration::from_millis(3000));
    ocean.kill();
    let t0 = Instant::now();
    let (status, lines) = ice.wait_exit(Duration::from_secs(30));
    let text = lines.join("\n");
    assert!(!status.success(), "{text}");
    assert!(text.contains("the ocean process is gone"), "{text}");
    assert!(
        t0.elapsed() < Duration::from_secs(15),
        "took {:?}",
        t0.elapsed()
    );
    assert_eq!(manifest_status(&out), "incomplete", "{text}");
    let (status, lines) = atmosphere.wait_exit(Duration::from_secs(30));
    assert!(!status.success(), "{}", lines.join("\n"));
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

/// A bad argument is a clear usage error naming the value, not a panic, and starts nothing.
#[test]
fn bad_transport_name_is_a_clear_error() {
    let out = out_dir("pigeon");
    let mut p = Proc::spawn(
        SEAICE,
        &[
            "run",
            "--transport",
            "carrier-pigeon",
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .unwrap();
    let (status, lines) = p.wait_exit(T);
    let text = lines.join("\n");
    assert_eq!(status.code(), Some(2), "{text}");
    assert!(
        text.contains("unknown transport \"carrier-pigeon\""),
        "{text}"
    );
    assert!(!text.contains("panicked"), "{text}");
    assert!(!text.contains("seaice run:"), "a run started: {text}");
    assert!(!out.exists(), "a run started: {text}");
}

/// `--steps` beyond the scene's 48 coupling steps is an error naming the flag, before any
/// process starts or any output is written.
#[test]
fn more_steps_than_the_scene_has_is_refused() {
    let out = out_dir("too-many");
    let mut p = Proc::spawn(
        SEAICE,
        &["run", "--steps", "49", "--out", out.to_str().unwrap()],
    )
    .unwrap();
    let (status, lines) = p.wait_exit(T);
    let text = lines.join("\n");
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(text.contains("--steps 49") && text.contains("48"), "{text}");
    assert!(!text.contains("started"), "a run started: {text}");
    assert!(!out.exists(), "{text}");
}
