//! The reference Python peers (`examples/python/`: an ocean and an atmosphere written from
//! `docs/protocol.md`, with eclipse-zenoh and numpy from PyPI, which `.ci/run` installs) run the
//! coupled Liaodong Bay case against the real `seaice ice`, started as a user starts it: with
//! zenoh on an ephemeral port that the ice prints. Also the refusals an outside model meets:
//! a field left out, a lost step.

mod common;

use std::path::PathBuf;
use std::time::Duration;

use seaice_tests::{Proc, unique_run_id};

const WAIT: Duration = Duration::from_secs(180);

fn examples() -> PathBuf {
    common::repo().join("examples/python")
}

/// `seaice ice` on zenoh with an ephemeral port, as docs/protocol.md's quick start starts it
/// (the default scene, no --scene); returns it and the endpoint it printed.
fn start_ice(run: &str, out: &std::path::Path, steps: u64) -> (Proc, String) {
    let mut ice = Proc::spawn(
        env!("CARGO_BIN_EXE_seaice"),
        &[
            "ice",
            "--out",
            out.to_str().unwrap(),
            "--steps",
            &steps.to_string(),
            "--transport",
            "zenoh",
            "--run-id",
            run,
            "--timeout",
            "30",
        ],
    )
    .expect("seaice starts");
    let line = ice.wait_line("listening: ", Duration::from_secs(30));
    let endpoint = line
        .split_whitespace()
        .nth(1)
        .expect("listening: ENDPOINT")
        .to_owned();
    assert!(
        endpoint.starts_with("tcp/127.0.0.1:") && !endpoint.ends_with(":0"),
        "{line}"
    );
    (ice, endpoint)
}

fn start_peer(script: &str, endpoint: &str, run: &str, steps: u64, extra: &[&str]) -> Proc {
    let path = examples().join(script);
    let steps = steps.to_string();
    let mut args = vec![
        path.to_str().unwrap(),
        "--connect",
        endpoint,
        "--run-id",
        run,
        "--steps",
        &steps,
        "--timeout",
        "30",
    ];
    args.extend_from_slice(extra);
    Proc::spawn("python3", &args).expect("python3 runs")
}

/// The JSON summary line a peer prints at the end.
fn summary(lines: &[String], component: &str) -> serde_json::Value {
    let tag = format!("{{\"component\": \"{component}\"");
    let line = lines
        .iter()
        .find(|l| l.starts_with(&tag))
        .unwrap_or_else(|| panic!("no summary of the {component}:\n{}", lines.join("\n")));
    serde_json::from_str(line).unwrap()
}

#[test]
fn python_ocean_and_atmosphere_run_the_coupled_case_against_seaice_ice() {
    let steps = 4;
    let run = unique_run_id("py");
    let out = common::tmp("python-peers");
    let (mut ice, ep) = start_ice(&run, &out, steps);
    let mut ocean = start_peer("ocean.py", &ep, &run, steps, &[]);
    let mut atmosphere = start_peer("atmosphere.py", &ep, &run, steps, &[]);
    let (o, o_lines) = ocean.wait_exit(WAIT);
    let (a, a_lines) = atmosphere.wait_exit(WAIT);
    let (i, i_lines) = ice.wait_exit(WAIT);
    let all = || {
        format!(
            "ice:\n{}\nocean:\n{}\natmosphere:\n{}",
            i_lines.join("\n"),
            o_lines.join("\n"),
            a_lines.join("\n")
        )
    };
    assert!(o.success() && a.success() && i.success(), "{}", all());
    let m = common::manifest(&out);
    assert_eq!(m["status"], "complete", "{m}");
    // Both peers saw the whole protocol: every step's feedback (checked for step, model time
    // and grid id by the peer), then the ice's Finish with step N at the end time.
    let start = 948_674_400.0; // 2000-01-24T00:40:00Z
    for (lines, name) in [(&o_lines, "ocean"), (&a_lines, "atmosphere")] {
        let s = summary(lines, name);
        assert_eq!(s["steps"], steps, "{s}");
        assert_eq!(s["finish_step"], steps, "{s}");
        assert_eq!(
            s["finish_time_s"].as_f64(),
            Some(start + 3600.0 * steps as f64)
        );
    }
    // A balance through the contract: the fresh water the Python ocean integrates from the
    // ice's fw_flux (Σ over its grid of flux × cell area of the ice's plane × interval) is what
    // the ice's budget says its thermodynamics took from the ocean: basal growth − surface melt
    // + new ice, less the frazil still pooled (it counts when it joins the particles). The ice
    // deposits conservatively, so the two agree to round-off but for the plane's origin, which
    // the ocean takes as the domain's centre (39.85 N) while the ice snaps it to the mask's
    // 30″ cells: ≤ 1/240° of latitude, ≤ 1.3e-4 relative in cos(lat0). Tolerance 1e-3.
    let s = summary(&o_lines, "ocean");
    let fw = s["fresh_water_kg"].as_f64().unwrap();
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("budget.json")).unwrap()).unwrap();
    let f = |k: &str| b[k].as_f64().unwrap();
    let taken = f("basal_growth_net") - f("surface_melt") + f("new_ice") - f("frazil_pool");
    assert!(taken > 1e9, "the cold night freezes: {b}");
    assert!(
        (fw + taken).abs() < 1e-3 * taken,
        "ocean's fresh water {fw:e} kg vs the ice's budget −{taken:e} kg"
    );
    // The ice exists and moves little in 4 h: the mean concentration on the ocean grid stays
    // within 5 % of its first value and is a fraction.
    let c: Vec<f64> = s["mean_ice_concentration"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(c.len() as u64, steps);
    assert!(c.iter().all(|x| (0.01..1.0).contains(x)), "{c:?}");
    assert!(c.iter().all(|x| (x / c[0] - 1.0).abs() < 0.05), "{c:?}");
}

#[test]
fn a_python_ocean_without_a_needed_field_is_refused_by_name() {
    let run = unique_run_id("py-omit");
    let out = common::tmp("python-omit");
    let (mut ice, ep) = start_ice(&run, &out, 2);
    let mut ocean = start_peer("ocean.py", &ep, &run, 2, &["--omit", "ssh"]);
    let mut atmosphere = start_peer("atmosphere.py", &ep, &run, 2, &[]);
    let (i, i_lines) = ice.wait_exit(WAIT);
    let (o, o_lines) = ocean.wait_exit(WAIT);
    let (a, a_lines) = atmosphere.wait_exit(WAIT);
    assert!(!i.success() && !o.success() && !a.success());
    let ice_text = i_lines.join("\n");
    assert!(
        ice_text.contains("the ocean's handshake does not provide \"ssh\", which the ice needs"),
        "{ice_text}"
    );
    // The ice tells the ocean why (Abort), and the Python ocean reports it.
    let text = o_lines.join("\n");
    assert!(
        text.contains("ocean: the ice aborted the run:") && text.contains("\"ssh\""),
        "ocean: {text}"
    );
    // The atmosphere gets the Abort too if it subscribed before the ice sent it, else it sees
    // the ice leave, or finds it gone (the ice checks the ocean's handshake first and stops at
    // once, maybe before the atmosphere's Python has started).
    let text = a_lines.join("\n");
    assert!(
        (text.contains("atmosphere: the ice aborted the run:") && text.contains("\"ssh\""))
            || text.contains("atmosphere: the ice process is gone")
            || text.contains("atmosphere: cannot reach the ice at"),
        "atmosphere: {text}"
    );
}

#[test]
fn a_lost_step_is_named_not_waited_for() {
    let run = unique_run_id("py-lost");
    let out = common::tmp("python-lost");
    let (mut ice, ep) = start_ice(&run, &out, 4);
    let mut ocean = start_peer("ocean.py", &ep, &run, 4, &["--skip-step", "1"]);
    let mut atmosphere = start_peer("atmosphere.py", &ep, &run, 4, &[]);
    let t0 = std::time::Instant::now();
    let (i, i_lines) = ice.wait_exit(WAIT);
    let (_, o_lines) = ocean.wait_exit(WAIT);
    let _ = atmosphere.wait_exit(WAIT);
    assert!(!i.success());
    let ice_text = i_lines.join("\n");
    assert!(
        ice_text.contains("step 1 was lost"),
        "the ice names the lost step: {ice_text}\nocean: {}",
        o_lines.join("\n")
    );
    // Detected when step 2 arrives, not after the 30 s timeout.
    assert!(t0.elapsed() < Duration::from_secs(25), "{:?}", t0.elapsed());
}
