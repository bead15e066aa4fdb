//! Checkpoints and restart as users run them (issue 11, points 6-7): the real `seaice`
//! processes on the Liaodong Bay scene with a checkpoint every 2 coupling steps.
//!
//! - a run restarted from each of its checkpoints (over iceoryx2 and over zenoh) writes output
//!   files identical byte for byte to the uninterrupted run's, and the later checkpoints too;
//!   a replay of the uninterrupted run's recording from a checkpoint gives the same files and
//!   identical feedback;
//! - an ice SIGKILLed mid-run is resumed from its last checkpoint to the same final bits;
//! - a checkpoint of another scene, a cut one, a flipped byte, a file that is not a checkpoint
//!   and one past the run's end are refused by name before any process starts; a peer started
//!   at another step than the restarted ice is refused by name.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use seaice_tests::{Proc, unique_run_id};

mod common;

use common::{manifest, scene, tmp};

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");
const T: Duration = Duration::from_secs(240);
const EVERY_2: (&str, &str) = ("checkpoint_every = 12 ", "checkpoint_every = 2  ");

fn seaice(args: &[&str]) -> (bool, String) {
    let mut p = Proc::spawn(SEAICE, args).unwrap();
    let (status, lines) = p.wait_exit(T);
    (status.success(), lines.join("\n"))
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// `seaice run SCENE --steps N --out OUT --transport T [extra]`, on a fresh run id.
fn run(scene: &Path, steps: u32, out: &Path, transport: &str, extra: &[&str]) -> (bool, String) {
    let run = unique_run_id("ckpt");
    let steps = steps.to_string();
    let mut args = vec![
        "run",
        s(scene),
        "--steps",
        &steps,
        "--out",
        s(out),
        "--transport",
        transport,
        "--run-id",
        &run,
    ];
    args.extend_from_slice(extra);
    seaice(&args)
}

/// The output files of a run folder but the manifest and the recording, sorted.
fn outputs(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().unwrap().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "manifest.json" && n != "run.mcap")
        .collect();
    v.sort();
    v
}

/// Every output file of `b` is byte for byte that of `a`, and `a` has them all.
fn same_outputs(a: &Path, b: &Path, what: &str) {
    assert_eq!(outputs(a), outputs(b), "{what}");
    assert!(outputs(a).len() >= 8, "{:?}", outputs(a));
    for f in outputs(a) {
        assert!(
            std::fs::read(a.join(&f)).unwrap() == std::fs::read(b.join(&f)).unwrap(),
            "{f} differs: {what}"
        );
    }
}

fn checkpoint(dir: &Path, step: u64) -> PathBuf {
    dir.join("checkpoints").join(format!("step-{step:06}.ckpt"))
}

/// The checkpoint steps a run folder holds.
fn checkpoint_steps(dir: &Path) -> Vec<u64> {
    let mut v: Vec<u64> = std::fs::read_dir(dir.join("checkpoints"))
        .map(|d| {
            d.flatten()
                .filter_map(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    n.strip_prefix("step-")?.strip_suffix(".ckpt")?.parse().ok()
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn restarts_from_each_checkpoint_give_the_bits_of_the_uninterrupted_run() {
    let base = tmp("ckpt-bits");
    let sc = scene(&base, "scene.toml", &[EVERY_2]);
    let whole = base.join("whole");
    let (ok, text) = run(&sc, 6, &whole, "iceoryx2", &[]);
    assert!(ok, "{text}");
    // Every 2 steps, none after the last: continuing from steps 2 and 4.
    assert_eq!(checkpoint_steps(&whole), [2, 4], "{text}");
    let m = manifest(&whole);
    let listed: Vec<&str> = m["checkpoints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["file"].as_str().unwrap())
        .collect();
    assert_eq!(
        listed,
        [
            "checkpoints/step-000002.ckpt",
            "checkpoints/step-000004.ckpt"
        ]
    );
    for (step, transport) in [(2, "zenoh"), (4, "iceoryx2")] {
        let again = base.join(format!("from-{step}-{transport}"));
        let ck = checkpoint(&whole, step);
        let (ok, text) = run(&sc, 6, &again, transport, &["--restart", s(&ck)]);
        assert!(ok, "{text}");
        assert!(
            text.contains(&format!("restarting at step {step}")),
            "{text}"
        );
        let m = manifest(&again);
        assert_eq!(m["status"], "complete");
        assert!(
            m["restarted_from"]
                .as_str()
                .unwrap()
                .ends_with(&format!("step-{step:06}.ckpt (step {step})")),
            "{m}"
        );
        same_outputs(
            &whole,
            &again,
            &format!("restarted from step {step} over {transport}"),
        );
        // The checkpoints it wrote on the way are the uninterrupted run's, bit for bit.
        for later in checkpoint_steps(&again) {
            assert!(later > step);
            assert!(
                std::fs::read(checkpoint(&whole, later)).unwrap()
                    == std::fs::read(checkpoint(&again, later)).unwrap(),
                "checkpoint {later} of the run restarted from {step}"
            );
        }
        // Its recording holds the steps it ran, from the checkpoint's on.
        let (ok, text) = seaice(&["inspect", s(&again.join("run.mcap"))]);
        assert!(text.contains(&format!(" {step}-5\n")), "{ok} {text}");
    }
    // A replay of the whole run's recording from a checkpoint: the same files, and the
    // feedback of steps 4 and 5 identical to the recorded.
    let replayed = base.join("replay-from-4");
    let run_id = unique_run_id("ckpt-replay");
    let (ok, text) = seaice(&[
        "replay",
        s(&whole.join("run.mcap")),
        "--restart",
        s(&checkpoint(&whole, 4)),
        "--out",
        s(&replayed),
        "--run-id",
        &run_id,
        "--strict",
    ]);
    assert!(ok, "{text}");
    assert!(
        text.contains("feedback is identical to the recording: 4 messages"),
        "{text}"
    );
    same_outputs(&whole, &replayed, "replayed from step 4");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn an_ice_killed_mid_run_resumes_from_its_last_checkpoint_to_the_same_bits() {
    let base = tmp("ckpt-kill");
    let sc = scene(&base, "scene.toml", &[EVERY_2]);
    let steps = 12;
    let whole = base.join("whole");
    let (ok, text) = run(&sc, steps, &whole, "iceoryx2", &["--no-record"]);
    assert!(ok, "{text}");

    let killed = base.join("killed");
    let run_id = unique_run_id("ckpt-kill");
    let steps_arg = steps.to_string();
    let mut p = Proc::spawn(
        SEAICE,
        &[
            "run",
            s(&sc),
            "--steps",
            &steps_arg,
            "--out",
            s(&killed),
            "--run-id",
            &run_id,
            "--no-record",
        ],
    )
    .unwrap();
    let started = p.wait_line("started ice (pid ", T);
    let pid: i32 = started
        .split("started ice (pid ")
        .nth(1)
        .and_then(|r| r.split(')').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no ice pid in {started:?}"));
    // Stopped (SIGSTOP) as soon as its second checkpoint is in place, so that however loaded
    // the machine it cannot reach the 12th step first, then SIGKILLed.
    let deadline = Instant::now() + T;
    while !checkpoint(&killed, 4).exists() {
        assert!(
            Instant::now() < deadline,
            "no checkpoint 4: {:?}",
            p.output()
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    // SAFETY: kill(2) on the ice's pid, which this test's process tree started.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGSTOP) }, 0);
    // A write cut short leaves a hidden temporary file, never a torn checkpoint.
    std::fs::write(killed.join("checkpoints/.step-000010.ckpt.tmp"), b"cut").unwrap();
    // SAFETY: as above.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let (status, lines) = p.wait_exit(T);
    let text = lines.join("\n");
    assert!(
        !status.success(),
        "the run goes on without its ice:\n{text}"
    );
    // Killed mid-run: no final outputs, and the manifest still says running.
    assert_eq!(manifest(&killed)["status"], "running", "{text}");
    assert!(!killed.join("ice.nc").exists(), "{text}");
    let last = *checkpoint_steps(&killed).last().unwrap();
    assert!((4..10).contains(&last), "{last}");

    let resumed = base.join("resumed");
    let (ok, text) = run(
        &sc,
        steps,
        &resumed,
        "iceoryx2",
        &["--no-record", "--restart", s(&checkpoint(&killed, last))],
    );
    assert!(ok, "{text}");
    same_outputs(
        &whole,
        &resumed,
        &format!("resumed from step {last} after the kill"),
    );
    // --force on the killed run's folder removes its checkpoints and the leftover.
    let (ok, text) = run(&sc, 2, &killed, "iceoryx2", &["--no-record", "--force"]);
    assert!(ok, "{text}");
    assert!(!killed.join("checkpoints").exists(), "{text}");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn wrong_checkpoints_and_peers_at_another_step_are_refused_by_name() {
    let base = tmp("ckpt-bad");
    let sc = scene(&base, "scene.toml", &[EVERY_2]);
    let a = base.join("a");
    let (ok, text) = run(&sc, 3, &a, "iceoryx2", &["--no-record"]);
    assert!(ok, "{text}");
    let ck = checkpoint(&a, 2);
    let bytes = std::fs::read(&ck).unwrap();
    let other = scene(
        &base,
        "other.toml",
        &[
            EVERY_2,
            (
                "base_temperature_k = 271.42",
                "layers = 9\nbase_temperature_k = 271.42",
            ),
        ],
    );
    let cut = base.join("cut.ckpt");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let flipped = base.join("flipped.ckpt");
    let mut f = bytes.clone();
    f[bytes.len() / 3] ^= 0x10;
    std::fs::write(&flipped, &f).unwrap();
    let cases: [(&Path, &Path, u32, String); 5] = [
        (
            &other,
            &ck,
            3,
            format!("{} is a checkpoint of the scene", ck.display()),
        ),
        (
            &sc,
            &cut,
            3,
            format!("{} is cut: {} bytes", cut.display(), bytes.len() / 2),
        ),
        (
            &sc,
            &flipped,
            3,
            format!("{} is corrupt", flipped.display()),
        ),
        (
            &sc,
            &sc,
            3,
            format!("{} is not a seaice checkpoint", sc.display()),
        ),
        (
            &sc,
            &ck,
            2,
            "continues from step 2; the run has 2 steps".to_owned(),
        ),
    ];
    for (k, (scene_path, file, steps, says)) in cases.iter().enumerate() {
        let out = base.join(format!("refused-{k}"));
        let (ok, text) = run(
            scene_path,
            *steps,
            &out,
            "iceoryx2",
            &["--restart", s(file)],
        );
        assert!(!ok, "{text}");
        assert!(
            text.contains(says.as_str()),
            "expected {says:?} in:\n{text}"
        );
        assert!(!text.contains("panicked"), "{text}");
        assert!(!out.exists(), "nothing starts: {text}");
    }
    // A restarted ice and an ocean started from step 0: the ice names the step to start at.
    let run_id = unique_run_id("ckpt-step");
    let out = base.join("wrong-step");
    let mut ice = Proc::spawn(
        SEAICE,
        &[
            "ice",
            "--scene",
            s(&sc),
            "--steps",
            "3",
            "--restart",
            s(&ck),
            "--out",
            s(&out),
            "--run-id",
            &run_id,
            "--timeout",
            "30",
        ],
    )
    .unwrap();
    let mut ocean = Proc::spawn(
        SEAICE,
        &[
            "ocean",
            "--scene",
            s(&sc),
            "--steps",
            "3",
            "--run-id",
            &run_id,
            "--timeout",
            "30",
        ],
    )
    .unwrap();
    let (status, lines) = ice.wait_exit(T);
    let text = lines.join("\n");
    assert!(!status.success(), "{text}");
    assert!(
        text.contains(
            "the ocean's handshake starts at step 0; the ice restarts at step 2: start the peer at that step (seaice: --start-step 2)"
        ),
        "{text}"
    );
    let (status, lines) = ocean.wait_exit(T);
    assert!(!status.success(), "{}", lines.join("\n"));
    let _ = std::fs::remove_dir_all(&base);
}
