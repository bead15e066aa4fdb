//! The default coupled run (Liaodong Bay, 48 h) as a user starts it, over each transport: the
//! wall time, the ice's time breakdown as it prints it, and the peak resident memory of the
//! largest process. Prints a Markdown table.
//!
//! ```sh
//! cargo bench -p ice-component --bench coupled_run              # ≈ 1 min
//! COUPLED_BENCH_TRANSPORTS=iceoryx2 COUPLED_BENCH_RUNS=3 cargo bench -p ice-component --bench coupled_run
//! ```

use std::process::Command;
use std::time::Instant;

use ice_component::app::coupled_run::{breakdown_seconds, line};

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");

/// The seconds on the breakdown line of the ice's output named `name` (NaN if absent).
fn seconds(text: &str, name: &str) -> f64 {
    breakdown_seconds(text, name).unwrap_or(f64::NAN)
}

/// Peak resident set of the largest waited-for descendant so far, MB.
fn peak_rss_mb() -> f64 {
    // SAFETY: getrusage writes into the struct we pass and nothing else.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) } != 0 {
        return f64::NAN;
    }
    u.ru_maxrss as f64 / 1024.0
}

fn main() {
    let transports = std::env::var("COUPLED_BENCH_TRANSPORTS")
        .unwrap_or_else(|_| "iceoryx2,zenoh,inproc".into());
    let runs: usize = std::env::var("COUPLED_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let tmp = std::env::temp_dir().join(format!("seaice-bench-{}", std::process::id()));
    println!(
        "| transport | run | wall (s) | model h / wall s | dynamics (s) | thermodynamics (s) | new ice (s) | regridding (s) | encode (s) | transport (s) | wait (s) | decode (s) | liveness + checks (s) | coupling % of wall | output (s) | peak RSS of the largest process (MB) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for t in transports.split(',') {
        for r in 0..runs {
            let out = tmp.join(format!("{t}-{r}"));
            let t0 = Instant::now();
            let o = Command::new(SEAICE)
                .args(["run", "--transport", t, "--out"])
                .arg(&out)
                .output()
                .expect("seaice starts");
            let wall = t0.elapsed().as_secs_f64();
            let text = String::from_utf8_lossy(&o.stdout).into_owned()
                + &String::from_utf8_lossy(&o.stderr);
            assert!(o.status.success(), "{t}: {text}");
            let encode = seconds(&text, line::COUPLING[0]);
            let transport = seconds(&text, line::COUPLING[1]);
            let wait = seconds(&text, line::COUPLING[2]);
            let decode = seconds(&text, line::COUPLING[3]);
            let checks = seconds(&text, line::COUPLING[4]);
            let coupling = encode + transport + wait + decode + checks;
            println!(
                "| {t} | {r} | {wall:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {encode:.4} | {transport:.4} | {wait:.4} | {decode:.4} | {checks:.4} | {:.2} % | {:.2} | {:.0} |",
                48.0 / wall,
                seconds(&text, line::DYNAMICS),
                seconds(&text, line::THERMODYNAMICS),
                seconds(&text, line::NEW_ICE),
                seconds(&text, line::REGRIDDING),
                100.0 * coupling / wall,
                seconds(&text, line::SNAPSHOTS) + seconds(&text, line::FILES),
                peak_rss_mb()
            );
            let _ = std::fs::remove_dir_all(&out);
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
