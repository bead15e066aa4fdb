//! What recording costs and what replay takes, on the default 48 h Liaodong Bay run over
//! iceoryx2, as a user starts them. Prints Markdown tables:
//!
//! 1. `seaice run` with and without the recorder (`--no-record`), alternated, N times each:
//!    wall times, their ratio, the recorder's own busy time (decoding headers, writing) as a
//!    share of the wall time, the recording's size;
//! 2. `seaice replay --strict` of the recording against the live run's wall time;
//! 3. the MCAP writer against a plain buffered file write of the same bytes, with the same
//!    flushes (one per coupling step), on this machine's disk.
//!
//! ```sh
//! cargo bench -p ice-component --bench recording          # ≈ 2 min (RECORDING_BENCH_RUNS=2)
//! ```

use std::io::Write;
use std::process::Command;
use std::time::Instant;

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");

fn run(args: &[&str]) -> (f64, String) {
    let t0 = Instant::now();
    let o = Command::new(SEAICE)
        .args(args)
        .output()
        .expect("seaice starts");
    let wall = t0.elapsed().as_secs_f64();
    let text =
        String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{args:?}: {text}");
    (wall, text)
}

/// The recorder's busy seconds from its closing line.
fn busy(text: &str) -> f64 {
    text.lines()
        .find(|l| l.starts_with("recorder: ") && l.contains(" busy "))
        .and_then(|l| l.split(" busy ").nth(1))
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN)
}

fn main() {
    let runs: usize = std::env::var("RECORDING_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2);
    let tmp = std::env::temp_dir().join(format!("seaice-rec-bench-{}", std::process::id()));
    println!(
        "| run | wall recorded (s) | wall unrecorded (s) | recorded / unrecorded | recorder busy (s) | busy % of wall | recording (MB) |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut kept = None;
    let mut live_walls = Vec::new();
    for r in 0..runs {
        let with = tmp.join(format!("with-{r}"));
        let without = tmp.join(format!("without-{r}"));
        let w = with.to_string_lossy().into_owned();
        let wo = without.to_string_lossy().into_owned();
        // Alternate which goes first, so a drift of the machine's speed hits both.
        let (a, b) = if r % 2 == 0 {
            let a = run(&["run", "--out", &w]);
            (a, run(&["run", "--no-record", "--out", &wo]))
        } else {
            let b = run(&["run", "--no-record", "--out", &wo]);
            (run(&["run", "--out", &w]), b)
        };
        let size = std::fs::metadata(with.join("run.mcap")).map_or(0, |m| m.len());
        println!(
            "| {r} | {:.2} | {:.2} | {:.3} | {:.4} | {:.3} % | {:.1} |",
            a.0,
            b.0,
            a.0 / b.0,
            busy(&a.1),
            100.0 * busy(&a.1) / a.0,
            size as f64 / 1e6
        );
        live_walls.push(a.0);
        let _ = std::fs::remove_dir_all(&without);
        if kept.is_none() {
            kept = Some(with);
        } else {
            let _ = std::fs::remove_dir_all(&with);
        }
    }
    let kept = kept.expect("at least one run");
    let file = kept.join("run.mcap");
    println!();
    println!("| replay | wall (s) | live run's wall (s) | replay / live |");
    println!("|---|---|---|---|");
    let out = tmp.join("replay");
    let (wall, text) = run(&[
        "replay",
        &file.to_string_lossy(),
        "--strict",
        "--out",
        &out.to_string_lossy(),
    ]);
    assert!(text.contains("identical to the recording"), "{text}");
    let live = live_walls[0];
    println!(
        "| `seaice replay --strict` | {wall:.2} | {live:.2} | {:.3} |",
        wall / live
    );

    // The writer against a plain file, same bytes, same flushes.
    let bytes = std::fs::read(&file).unwrap();
    let rec = recorder::file::read_recording(&bytes, &file).unwrap();
    let payload: u64 = rec.messages.iter().map(|m| m.data.len() as u64).sum();
    let reps = 5;
    let (mut mcap_s, mut plain_s) = (f64::INFINITY, f64::INFINITY);
    for k in 0..reps {
        let p = tmp.join(format!("w-{k}.mcap"));
        let t0 = Instant::now();
        let mut w = recorder::file::RecordingWriter::create(&p).unwrap();
        for m in &rec.messages {
            let t = m.log_time_ns as f64 / 1e9;
            if m.topic.ends_with("/diagnostics") {
                w.write_json(&m.topic, t, m.publish_time_ns, &m.data)
                    .unwrap();
            } else {
                w.write(&m.topic, t, m.publish_time_ns, &m.data).unwrap();
            }
            if m.topic.ends_with("/ice/to-atmosphere") {
                w.flush().unwrap();
            }
        }
        w.finish().unwrap();
        mcap_s = mcap_s.min(t0.elapsed().as_secs_f64());
        let p = tmp.join(format!("w-{k}.bin"));
        let t0 = Instant::now();
        let mut f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        for m in &rec.messages {
            f.write_all(&m.data).unwrap();
            if m.topic.ends_with("/ice/to-atmosphere") {
                f.flush().unwrap();
            }
        }
        f.flush().unwrap();
        drop(f);
        plain_s = plain_s.min(t0.elapsed().as_secs_f64());
    }
    println!();
    println!(
        "| writer ({} messages, {:.1} MB, best of {reps}) | time (s) | MB/s | vs plain |",
        rec.messages.len(),
        payload as f64 / 1e6
    );
    println!("|---|---|---|---|");
    println!(
        "| MCAP (`RecordingWriter`, a chunk per step) | {mcap_s:.4} | {:.0} | {:.2} |",
        payload as f64 / 1e6 / mcap_s,
        mcap_s / plain_s
    );
    println!(
        "| plain `BufWriter<File>` | {plain_s:.4} | {:.0} | 1.00 |",
        payload as f64 / 1e6 / plain_s
    );
    let _ = std::fs::remove_dir_all(&tmp);
}
