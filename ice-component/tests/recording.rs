//! Recording, inspection and replay as users run them (issue 11): the real `seaice` processes.
//!
//! - `seaice run` records every message of the run into `run.mcap` (listed in the manifest):
//!   one channel per stream, each message the bytes that crossed the bus, log time = model
//!   time, and a JSON diagnostics channel per component; `seaice replay` of it gives output files identical byte for byte to the live run's
//!   and says the feedback is identical — over iceoryx2 and zenoh, each replayed on the other;
//! - a replay against a changed ice (another parameter) reports the first differing step and
//!   field, and fails with `--strict`; a recorded scene that changed is refused by name;
//! - a recorder SIGKILLed mid-run leaves the run going and a file whose complete steps replay
//!   to the live run's bits, `inspect` and `replay` naming the byte where it breaks;
//! - a flipped byte, a cut file and a file that is not MCAP give named errors, never a panic.

use std::path::Path;
use std::time::Duration;

use recorder::file::read_recording;
use seaice_tests::{Proc, unique_run_id};

mod common;

use common::{manifest, read_var, scene, tmp};

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");
const T: Duration = Duration::from_secs(240);

fn seaice(args: &[&str]) -> (bool, String) {
    let mut p = Proc::spawn(SEAICE, args).unwrap();
    let (status, lines) = p.wait_exit(T);
    (status.success(), lines.join("\n"))
}

/// The output files of a run folder but the manifest and the recording, sorted.
fn outputs(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "manifest.json" && n != "run.mcap")
        .collect();
    v.sort();
    v
}

/// A live run of `steps` steps of `scene_path` over `transport` into `out`.
fn live(scene_path: &Path, transport: &str, steps: u32, out: &Path) -> String {
    let run = unique_run_id("rec");
    let (ok, text) = seaice(&[
        "run",
        &scene_path.to_string_lossy(),
        "--steps",
        &steps.to_string(),
        "--transport",
        transport,
        "--run-id",
        &run,
        "--out",
        &out.to_string_lossy(),
    ]);
    assert!(ok, "{text}");
    text
}

fn replay(recording: &Path, transport: &str, out: &Path, extra: &[&str]) -> (bool, String) {
    let mut args = vec![
        "replay".to_owned(),
        recording.to_string_lossy().into_owned(),
        "--transport".into(),
        transport.into(),
        "--run-id".into(),
        unique_run_id("replay"),
        "--out".into(),
        out.to_string_lossy().into_owned(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    seaice(&a)
}

#[test]
fn a_recorded_run_replays_to_the_same_bits_over_iceoryx2_and_zenoh() {
    let base = tmp("rec-bits");
    let s = scene(&base, "scene.toml", &[]);
    for (live_t, replay_t) in [("iceoryx2", "zenoh"), ("zenoh", "iceoryx2")] {
        let a = base.join(format!("live-{live_t}"));
        live(&s, live_t, 3, &a);
        let file = a.join("run.mcap");
        let bytes = std::fs::read(&file).unwrap();
        // Listed in the manifest with its final size.
        let m = manifest(&a);
        let listed = m["outputs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|o| o["file"] == "run.mcap")
            .unwrap_or_else(|| panic!("run.mcap is not listed: {m}"));
        assert_eq!(listed["bytes"].as_u64(), Some(bytes.len() as u64));
        // Every message of the run, once, in one channel per stream.
        let rec = read_recording(&bytes, &file).unwrap();
        assert_eq!(rec.broken, None);
        let count = |stream: &str| {
            rec.messages
                .iter()
                .filter(|r| r.topic.ends_with(stream))
                .count()
        };
        for (stream, n) in [
            ("/ocean/handshake", 1),
            ("/atmosphere/handshake", 1),
            ("/ice/handshake", 1),
            ("/ocean/to-ice", 3),
            ("/atmosphere/to-ice", 3),
            ("/ice/to-ocean", 3),
            ("/ice/to-atmosphere", 3),
            ("/ocean/control", 1),
            ("/atmosphere/control", 1),
            ("/ice/control", 1),
            ("/ocean/diagnostics", 3),
            ("/atmosphere/diagnostics", 3),
            ("/ice/diagnostics", 3),
        ] {
            assert_eq!(count(stream), n, "{stream}");
        }
        assert_eq!(rec.messages.len(), 27);
        // The ice's diagnostics: its mass at the end of each step, as the budget says at
        // the end of the last one.
        let last: serde_json::Value = serde_json::from_slice(
            &rec.messages
                .iter()
                .rfind(|r| r.topic.ends_with("/ice/diagnostics"))
                .unwrap()
                .data,
        )
        .unwrap();
        let budget: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(a.join("budget.json")).unwrap()).unwrap();
        assert_eq!(last["step"], 2);
        assert_eq!(last["mass_kg"].as_f64(), budget["mass"].as_f64());
        assert_eq!(last["particles"], budget["particles"]);
        // Log time = model time: the scene starts 2000-01-24T00:40Z, hourly steps.
        let start_ns = 948_674_400u64 * 1_000_000_000;
        let forcing: Vec<u64> = rec
            .messages
            .iter()
            .filter(|r| r.topic.ends_with("/ocean/to-ice"))
            .map(|r| r.log_time_ns)
            .collect();
        let hour = 3_600_000_000_000u64;
        assert_eq!(forcing, [start_ns, start_ns + hour, start_ns + 2 * hour]);

        let b = base.join(format!("replay-{live_t}-on-{replay_t}"));
        let (ok, text) = replay(&file, replay_t, &b, &["--strict"]);
        assert!(ok, "{text}");
        assert!(
            text.contains("feedback is identical to the recording: 6 messages"),
            "{text}"
        );
        assert_eq!(manifest(&b)["status"], "complete");
        assert_eq!(outputs(&a), outputs(&b));
        assert!(outputs(&a).len() >= 8, "{:?}", outputs(&a));
        for f in outputs(&a) {
            assert!(
                std::fs::read(a.join(&f)).unwrap() == std::fs::read(b.join(&f)).unwrap(),
                "{f} differs between the live run over {live_t} and its replay over {replay_t}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_changed_ice_is_reported_at_the_first_differing_step_and_a_changed_scene_is_refused() {
    let base = tmp("rec-diff");
    let s = scene(&base, "scene.toml", &[]);
    let a = base.join("live");
    live(&s, "iceoryx2", 2, &a);
    let file = a.join("run.mcap");
    // The recorded scene is edited: replaying against it needs saying so.
    scene(
        &base,
        "scene.toml",
        &[(
            "base_temperature_k = 271.42",
            "layers = 6\nbase_temperature_k = 271.42",
        )],
    );
    let (ok, text) = replay(&file, "iceoryx2", &base.join("refused"), &[]);
    assert!(!ok);
    assert!(
        text.contains("has changed since the recording") && text.contains("scene.toml"),
        "{text}"
    );
    // Given explicitly: the ice runs with 6 layers instead of 10 and its feedback differs
    // from the first step on (every feedback field but the concentration depends on the
    // column's temperatures; the first compared is to-ocean's first field that differs).
    let b = base.join("changed");
    let (ok, text) = replay(&file, "iceoryx2", &b, &["--scene", &s.to_string_lossy()]);
    assert!(
        ok,
        "without --strict a difference is reported, not failed: {text}"
    );
    let line = text
        .lines()
        .find(|l| l.contains("differs from the recording, first at"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains("first at step 0, to-ocean, "), "{line}");
    assert!(line.contains("of 4 feedback messages differ"), "{line}");
    // The difference is real: the two runs' outputs differ.
    assert_ne!(
        read_var(&a.join("ice.nc"), "sea_ice_thickness"),
        read_var(&b.join("ice.nc"), "sea_ice_thickness")
    );
    let (ok, text) = replay(
        &file,
        "iceoryx2",
        &base.join("strict"),
        &["--scene", &s.to_string_lossy(), "--strict"],
    );
    assert!(!ok, "--strict fails on a difference: {text}");
    assert!(text.contains("(--strict)"), "{text}");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_killed_recorder_leaves_the_run_going_and_a_file_whose_complete_steps_replay() {
    let base = tmp("rec-kill");
    let s = scene(&base, "scene.toml", &[]);
    let a = base.join("live");
    let run = unique_run_id("rec-kill");
    let mut p = Proc::spawn(
        SEAICE,
        &[
            "run",
            &s.to_string_lossy(),
            "--steps",
            "10",
            "--run-id",
            &run,
            "--out",
            &a.to_string_lossy(),
        ],
    )
    .unwrap();
    let started = p.wait_line("recorder (pid ", T);
    let pid: i32 = started
        .split("recorder (pid ")
        .nth(1)
        .and_then(|r| r.split(')').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{started}"));
    // Kill once the first step's feedback is on disk (read as a user would, from the file
    // being written), so that more steps follow than a subscriber's buffer holds (4): the
    // publishers must find the dead recorder and skip it, or the run fails at its send timeout.
    let file = a.join("run.mcap");
    let deadline = std::time::Instant::now() + T;
    let feedback_on_disk = || {
        std::fs::read(&file).ok().is_some_and(|b| {
            read_recording(&b, &file).is_ok_and(|r| {
                r.messages
                    .iter()
                    .any(|m| m.topic.ends_with("/ice/to-atmosphere"))
            })
        })
    };
    while !feedback_on_disk() {
        assert!(
            std::time::Instant::now() < deadline,
            "the recording does not grow"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // SAFETY: kill(2) on the recorder's pid, which this test's process tree started.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let (status, lines) = p.wait_exit(T);
    let text = lines.join("\n");
    assert!(
        status.success(),
        "the run goes on without its recorder: {text}"
    );
    assert!(
        text.contains("the recorder process failed") && text.contains("goes on without it"),
        "{text}"
    );
    assert_eq!(manifest(&a)["status"], "complete");
    let rec = read_recording(&std::fs::read(&file).unwrap(), &file).unwrap();
    let b = rec
        .broken
        .clone()
        .expect("a killed recorder never finished its file");
    assert!(b.offset > 0, "{b:?}");
    let steps = rec
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/ice/to-atmosphere"))
        .count();
    assert!((1..10).contains(&steps), "{steps} complete steps recorded");
    assert_eq!(
        read_var(&a.join("ice.nc"), "time").len(),
        11,
        "the live run went on to its end"
    );
    // inspect names the break; replay plays the complete steps and says where it stops.
    let (ok, text) = seaice(&["inspect", &file.to_string_lossy()]);
    assert!(!ok, "{text}");
    assert!(
        text.contains(&format!("breaks at byte {}", b.offset)),
        "{text}"
    );
    let r = base.join("replay");
    let (ok, text) = replay(&file, "iceoryx2", &r, &[]);
    assert!(!ok, "{text}");
    assert!(
        text.contains(&format!("breaks at byte {}", b.offset))
            && text.contains("the recording ends after step"),
        "{text}"
    );
    let m = manifest(&r);
    assert_eq!(m["status"], "incomplete", "{m}");
    // The replayed steps have the live run's bits.
    let live_h = read_var(&a.join("ice.nc"), "sea_ice_thickness");
    let replay_h = read_var(&r.join("ice.nc"), "sea_ice_thickness");
    assert!(!replay_h.is_empty() && replay_h.len() < live_h.len());
    assert!(
        live_h[..replay_h.len()]
            .iter()
            .zip(&replay_h)
            .all(|(x, y)| x.to_bits() == y.to_bits()),
        "the replayed steps differ from the live run's"
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn flipped_bytes_cut_files_and_other_files_give_named_errors() {
    let base = tmp("rec-bad");
    let s = scene(&base, "scene.toml", &[]);
    let a = base.join("live");
    live(&s, "iceoryx2", 2, &a);
    let good = std::fs::read(a.join("run.mcap")).unwrap();
    let rec = read_recording(&good, &a.join("run.mcap")).unwrap();
    assert_eq!(rec.broken, None);
    // A byte in the middle of the file flipped: inside a chunk's messages (the file is
    // almost all chunks), which the chunk's CRC catches.
    let mut flipped = good.clone();
    let at = good.len() / 2;
    flipped[at] ^= 0x20;
    let cut = &good[..good.len() * 3 / 5];
    let not_mcap = b"time,t_air\n0,263.15\n".to_vec();
    for (name, bytes, expect) in [
        ("flipped.mcap", flipped.as_slice(), "CRC"),
        ("cut.mcap", cut, "cut"),
        ("notmcap.mcap", not_mcap.as_slice(), "not an MCAP file"),
        ("empty.mcap", &b""[..], "not an MCAP file"),
        ("magic.mcap", &good[..5], "not an MCAP file"),
    ] {
        let f = base.join(name);
        std::fs::write(&f, bytes).unwrap();
        let (ok, text) = seaice(&["inspect", &f.to_string_lossy(), "--verify"]);
        assert!(!ok, "{name}: {text}");
        assert!(text.contains(expect), "{name}: {text}");
        assert!(!text.contains("panicked"), "{name}: {text}");
        if expect != "not an MCAP file" {
            let r = read_recording(bytes, &f).unwrap();
            let b = r.broken.unwrap();
            assert!(b.offset as usize <= at.max(cut.len()), "{b:?}");
            assert!(
                text.contains(&format!("breaks at byte {}", b.offset)),
                "{text}"
            );
            // Every message before the break is whole: the messages read are a prefix of
            // the good file's.
            assert!(r.messages.len() < rec.messages.len());
            assert_eq!(r.messages[..], rec.messages[..r.messages.len()]);
        }
        let (ok, text) = replay(&f, "iceoryx2", &base.join(format!("r-{name}")), &[]);
        assert!(!ok, "{name}: {text}");
        assert!(
            text.contains(expect) || text.contains("no complete coupling step"),
            "{name}: {text}"
        );
        assert!(!text.contains("panicked"), "{name}: {text}");
    }
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn an_outside_python_reader_decodes_one_message_per_stream_with_the_documented_layout() {
    // The `mcap` package from PyPI (installed by .ci/run) and the reference decoder written
    // from docs/wire-format.md: what an outside user of a recording does.
    let base = tmp("rec-python");
    let s = scene(&base, "scene.toml", &[]);
    let a = base.join("live");
    live(&s, "iceoryx2", 2, &a);
    let file = a.join("run.mcap");
    let script = common::repo().join("recorder/python/read_recording.py");
    let out = std::process::Command::new("python3")
        .arg(&script)
        .arg(&file)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{} (the test needs `python3 -m pip install mcap`, which .ci/run does): {}",
        script.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let rec = read_recording(&std::fs::read(&file).unwrap(), &file).unwrap();
    let mut topics: Vec<&str> = rec.messages.iter().map(|m| m.topic.as_str()).collect();
    topics.sort_unstable();
    topics.dedup();
    assert_eq!(lines.len(), topics.len(), "one line per channel");
    assert_eq!(lines.len(), 13);
    for l in lines.iter().filter(|l| l["kind"] == "diagnostics") {
        let topic = l["topic"].as_str().unwrap();
        assert_eq!(l["schema"], "seaice.Diagnostics");
        assert_eq!(l["schema_encoding"], "jsonschema");
        assert_eq!(l["message_encoding"], "json");
        assert_eq!(l["schema_title"], "seaice diagnostics of one coupling step");
        let first = rec.messages.iter().find(|m| m.topic == topic).unwrap();
        let mine: serde_json::Value = serde_json::from_slice(&first.data).unwrap();
        assert_eq!(l["record"], mine, "{topic}");
        assert_eq!(l["record"]["step"], 0, "{topic}");
    }
    assert_eq!(
        lines.iter().filter(|l| l["kind"] == "diagnostics").count(),
        3
    );
    for l in lines.iter().filter(|l| l["kind"] != "diagnostics") {
        let topic = l["topic"].as_str().unwrap();
        assert_eq!(l["schema"], "seaice.Message");
        assert_eq!(l["schema_encoding"], "x-seaice-wire-layout");
        assert_eq!(l["message_encoding"], "x-seaice-wire-v1");
        let mine: Vec<_> = rec.messages.iter().filter(|m| m.topic == topic).collect();
        assert_eq!(l["messages"].as_u64(), Some(mine.len() as u64), "{topic}");
        let t = interfaces::Topic::parse(topic).unwrap();
        let m = interfaces::codec::decode_for(&mine[0].data, &t).unwrap();
        assert_eq!(
            l["header"]["producer"],
            m.header.producer.as_str(),
            "{topic}"
        );
        assert_eq!(l["header"]["step"].as_u64(), Some(m.header.step), "{topic}");
        assert_eq!(
            l["header"]["model_time_s"].as_f64(),
            Some(m.header.model_time_s),
            "{topic}"
        );
        let kind = match &m.body {
            interfaces::Body::Handshake(_) => "Handshake",
            interfaces::Body::OceanToIce(_) => "OceanToIce",
            interfaces::Body::AtmosphereToIce(_) => "AtmosphereToIce",
            interfaces::Body::IceToOcean(_) => "IceToOcean",
            interfaces::Body::IceToAtmosphere(_) => "IceToAtmosphere",
            interfaces::Body::Control(_) => "Control",
        };
        assert_eq!(l["kind"], kind, "{topic}");
        if let Some((_, set)) = m.body.field_set() {
            let fields = l["fields"].as_array().unwrap();
            assert_eq!(fields.len(), set.fields.len(), "{topic}");
            for (p, f) in fields.iter().zip(&set.fields) {
                assert_eq!(p["name"], f.name.as_str());
                assert_eq!(p["unit"], f.unit.as_str());
                assert_eq!(p["len"].as_u64(), Some(f.data.len() as u64));
                // JSON carries shortest round-trip decimals: equal to 1 ulp.
                let close =
                    |a: f64, b: f64| (a - b).abs() <= 2.0 * f64::EPSILON * a.abs().max(b.abs());
                assert!(
                    close(p["first"].as_f64().unwrap(), f.data[0]),
                    "{topic} {}",
                    f.name
                );
                let sum: f64 = f.data.iter().sum();
                assert!(close(p["sum"].as_f64().unwrap(), sum), "{topic} {}", f.name);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn one_recorded_stream_exports_as_cf_netcdf() {
    let base = tmp("rec-export");
    let s = scene(&base, "scene.toml", &[]);
    let a = base.join("live");
    live(&s, "iceoryx2", 2, &a);
    let file = a.join("run.mcap");
    let rec = read_recording(&std::fs::read(&file).unwrap(), &file).unwrap();
    let nc = base.join("ocean.nc");
    let (ok, text) = seaice(&[
        "inspect",
        &file.to_string_lossy(),
        "--export",
        "ocean/to-ice",
        "--out",
        &nc.to_string_lossy(),
    ]);
    assert!(ok, "{text}");
    assert!(text.contains("2 steps of"), "{text}");
    // The values are the recorded messages' fields, time by time, row by row.
    let msgs: Vec<interfaces::Message> = rec
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/ocean/to-ice"))
        .map(|m| {
            interfaces::codec::decode_for(&m.data, &interfaces::Topic::parse(&m.topic).unwrap())
                .unwrap()
        })
        .collect();
    assert_eq!(msgs.len(), 2);
    let times = read_var(&nc, "time");
    assert_eq!(
        times,
        msgs.iter()
            .map(|m| m.header.model_time_s)
            .collect::<Vec<_>>()
    );
    let (_, set) = msgs[1].body.field_set().unwrap();
    for f in &set.fields {
        let all = read_var(&nc, &f.name);
        let n = f.data.len();
        assert_eq!(all.len(), 2 * n, "{}", f.name);
        assert!(
            all[n..]
                .iter()
                .zip(&f.data)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "{}",
            f.name
        );
    }
    let r = netcdf3::FileReader::open(&nc).unwrap();
    let ds = r.data_set();
    assert_eq!(
        ds.get_var_attr_as_string("ssh", "units").as_deref(),
        Some("m")
    );
    assert_eq!(
        ds.get_var_attr_as_string("time", "units").as_deref(),
        Some("seconds since 1970-01-01 00:00:00")
    );
    // A stream that is not there is named with those that are.
    let (ok, text) = seaice(&[
        "inspect",
        &file.to_string_lossy(),
        "--export",
        "ocean/to-nowhere",
        "--out",
        &base.join("x.nc").to_string_lossy(),
    ]);
    assert!(!ok);
    assert!(
        text.contains("no channel ends with") && text.contains("ocean/to-ice"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&base);
}
