//! The coupled run as users start it (issue 10): the real `seaice` processes.
//!
//! - a short run gives the same output bits over in-process, iceoryx2 and zenoh, and on 1 or
//!   2 threads;
//! - a thermodynamics-only scene starts only the atmosphere; a dynamics-only scene asks only
//!   for wind, currents and elevation;
//! - one particle forced through the atmosphere process reproduces the standalone column scene
//!   to round-off (the coupling adds no error);
//! - SIGKILL of the ocean or the atmosphere mid-run stops the ice within 2 s naming the peer,
//!   with the outputs so far complete and the manifest incomplete;
//! - the default 48 h run writes every output and shows the paper's behaviour.

use std::path::Path;
use std::time::{Duration, Instant};

use seaice_tests::{Proc, unique_run_id};

mod common;

use common::{manifest, read_var, scene, tmp};

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");
/// Longest wait for any run here (the 48 h run takes ≈ 16 s alone on the 2-core machine).
const T: Duration = Duration::from_secs(300);

fn seaice(args: &[&str], env: &[(&str, &str)]) -> (bool, String) {
    let mut p = Proc::spawn_env(SEAICE, args, env).unwrap();
    let (status, lines) = p.wait_exit(T);
    (status.success(), lines.join("\n"))
}

#[test]
fn short_runs_give_the_same_bits_over_every_transport_and_thread_count() {
    let base = tmp("bits");
    let cases: [(&str, &str); 4] = [
        ("inproc", "2"),
        ("iceoryx2", "2"),
        ("zenoh", "2"),
        ("iceoryx2", "1"),
    ];
    let mut outs = Vec::new();
    for (k, (transport, threads)) in cases.iter().enumerate() {
        let out = base.join(format!("{k}-{transport}-{threads}"));
        let run = unique_run_id("bits");
        let (ok, text) = seaice(
            &[
                "run",
                "--steps",
                "3",
                "--transport",
                transport,
                "--run-id",
                &run,
                "--timeout",
                "60",
                "--out",
                out.to_str().unwrap(),
            ],
            &[("RAYON_NUM_THREADS", threads)],
        );
        assert!(ok, "{transport}, {threads} threads:\n{text}");
        assert_eq!(manifest(&out)["status"], "complete");
        outs.push(out);
    }
    let files = [
        "ice.nc",
        "particles.nc",
        "station-jz202.nc",
        "station-jz202.csv",
        "budget.json",
    ];
    for f in files {
        let first = std::fs::read(outs[0].join(f)).unwrap();
        assert!(first.len() > 100, "{f} is written");
        for (o, case) in outs[1..].iter().zip(&cases[1..]) {
            let other = std::fs::read(o.join(f)).unwrap();
            assert!(first == other, "{f} differs between inproc and {case:?}");
        }
    }
    // The three steps moved and grew the ice (the comparison is not of empty files).
    let h = read_var(&outs[0].join("station-jz202.nc"), "sea_ice_thickness");
    assert_eq!(h.len(), 4);
    assert!(h[3] != h[0], "{h:?}");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_thermodynamics_only_scene_starts_only_the_atmosphere() {
    let dir = tmp("thermo");
    let s = scene(
        &dir,
        "thermo.toml",
        &[(
            "\ndynamics = true",
            "\ndynamics = false\nocean_heat_flux_w_m2 = 2.0",
        )],
    );
    let out = dir.join("out");
    let run = unique_run_id("thermo");
    let (ok, text) = seaice(
        &[
            "run",
            s.to_str().unwrap(),
            "--steps",
            "2",
            "--run-id",
            &run,
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(ok, "{text}");
    let started = text.lines().find(|l| l.contains("started ice")).unwrap();
    assert!(started.contains("atmosphere (pid"), "{started}");
    assert!(!started.contains("ocean"), "{started}");
    assert!(
        text.contains("ice: 2 coupling steps with atmosphere in"),
        "{text}"
    );
    assert_eq!(manifest(&out)["status"], "complete");
}

#[test]
fn a_dynamics_only_scene_asks_only_for_wind_currents_and_elevation() {
    let dir = tmp("dyn");
    let s = scene(
        &dir,
        "dyn.toml",
        &[("thermodynamics = true", "thermodynamics = false")],
    );
    let (ok, text) = seaice(&["check", s.to_str().unwrap()], &[]);
    assert!(ok, "{text}");
    assert!(
        text.contains("ocean on a 92×71 grid; the ice asks it for u_ocean, v_ocean, ssh\n"),
        "{text}"
    );
    assert!(
        text.contains("atmosphere on a 14×11 grid; the ice asks it for u_wind, v_wind\n"),
        "{text}"
    );
    let out = dir.join("out");
    let run = unique_run_id("dyn");
    let (ok, text) = seaice(
        &[
            "run",
            s.to_str().unwrap(),
            "--steps",
            "2",
            "--run-id",
            &run,
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(ok, "{text}");
    assert!(
        text.contains("ice: 2 coupling steps with ocean and atmosphere"),
        "{text}"
    );
    // Without thermodynamics the mass changes only by outflow.
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("budget.json")).unwrap()).unwrap();
    assert_eq!(b["new_ice"], 0.0);
    assert_eq!(b["basal_growth_net"], 0.0);
    assert_eq!(b["sublimation_net"], 0.0);
}

#[test]
fn one_particle_through_the_atmosphere_process_reproduces_the_column_scene() {
    let dir = tmp("column");
    let repo = common::repo();
    // The standalone column scene, run as shipped.
    let column_out = dir.join("column");
    common::run_scene_to(&repo.join("scenes/jz20-2-column.toml"), &column_out, T);
    // The same column as one particle at JZ20-2 in a coupled scene: thermodynamics only, no
    // new ice, the ocean heat flux of Table 1, the station weather applied by the atmosphere
    // process, steps and coupling of 600 s as the column scene's dt.
    let column_text = std::fs::read_to_string(repo.join("scenes/jz20-2-column.toml")).unwrap();
    let physics = column_text
        .split("[physics]")
        .nth(1)
        .unwrap()
        .split("[forcing]")
        .next()
        .unwrap();
    let weather = repo.join("scenes/jz20-2-weather.csv");
    let s = scene(
        &dir,
        "one.toml",
        &[
            ("dt_s = 40", "dt_s = 600"),
            (
                "\ndynamics = true",
                "\ndynamics = false\nocean_heat_flux_w_m2 = 2.0",
            ),
            ("interval_s = 3600", "interval_s = 600"),
            (
                "initial = \"synthetic\"\nsurface_temperature_k = 263.15",
                "initial = \"point\"\nlon_deg = 121.35\nlat_deg = 40.5\nthickness_m = 0.15\nconcentration = 0.9\nsurface_temperature_k = 265.15",
            ),
            (
                "base_temperature_k = 271.42        # -1.73 C, the paper's ice-water interface\nsalinity = { kind = \"uniform\", value = 5.0 }",
                physics,
            ),
            (
                "mode = \"analytic-winter\"",
                &format!("mode = \"station\"\nfile = \"{}\"", weather.display()),
            ),
            (
                "particles = true",
                "particles = false\n\n[new_ice]\nenabled = false",
            ),
        ],
    );
    let out = dir.join("coupled");
    let run = unique_run_id("column");
    let (ok, text) = seaice(
        &[
            "run",
            s.to_str().unwrap(),
            "--run-id",
            &run,
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(ok, "{text}");
    let standalone = read_var(&column_out.join("column.nc"), "sea_ice_thickness");
    let coupled = read_var(&out.join("station-jz202.nc"), "sea_ice_thickness");
    // The column scene writes hourly, the coupled station every coupling step (600 s).
    assert_eq!(standalone.len(), 49);
    assert_eq!(coupled.len(), 289);
    for (k, h) in standalone.iter().enumerate() {
        let c = coupled[6 * k];
        // Round-off only: the forcing crosses the bus in kelvin and m/s components, the
        // position goes through the plane and back (each a few ulp).
        assert!(
            (c - h).abs() < 1e-9,
            "hour {k}: coupled {c} m, standalone {h} m"
        );
    }
    assert!(
        (standalone[48] - standalone[0]).abs() > 0.01,
        "the column changed"
    );
}

/// Starts the three roles of the default scene by hand (no supervisor), waits until the ice
/// is some steps in, kills `victim` and checks the ice stops within 2 s naming it.
fn peer_killed_mid_run(victim: &str) {
    let dir = tmp(victim);
    let out = dir.join("out");
    let run = unique_run_id("kill");
    let s = common::repo().join("scenes/liaodong-bay.toml");
    let common_args = |role: &'static str| -> Vec<String> {
        [
            role,
            "--scene",
            s.to_str().unwrap(),
            "--run-id",
            &run,
            "--timeout",
            "60",
        ]
        .iter()
        .map(|a| a.to_string())
        .collect()
    };
    let mut ice_args = common_args("ice");
    ice_args.extend(["--out".into(), out.to_str().unwrap().into()]);
    fn as_str(v: &[String]) -> Vec<&str> {
        v.iter().map(String::as_str).collect()
    }
    let mut ice = Proc::spawn(SEAICE, &as_str(&ice_args)).unwrap();
    let mut ocean = Proc::spawn(SEAICE, &as_str(&common_args("ocean"))).unwrap();
    let mut atmosphere = Proc::spawn(SEAICE, &as_str(&common_args("atmosphere"))).unwrap();
    ice.wait_line("waiting for the handshake", T);
    // A few coupling steps in (≈ 0.3 s each).
    std::thread::sleep(Duration::from_secs(3));
    let victim_proc = if victim == "ocean" {
        &mut ocean
    } else {
        &mut atmosphere
    };
    assert!(
        victim_proc.exit_within(Duration::ZERO).is_none(),
        "the {victim} is still running"
    );
    let t0 = Instant::now();
    victim_proc.kill();
    let line = ice.wait_line("ice: stopping", Duration::from_secs(10));
    let took = t0.elapsed();
    println!("ice stopped {took:?} after SIGKILL of the {victim}: {line}");
    assert!(took < Duration::from_secs(2), "{took:?}: {line}");
    assert!(
        line.contains(&format!("the {victim} process is gone")),
        "{line}"
    );
    let (status, lines) = ice.wait_exit(T);
    assert!(!status.success(), "{}", lines.join("\n"));
    let m = manifest(&out);
    assert_eq!(m["status"], "incomplete", "{m}");
    assert!(m["reason"].as_str().unwrap().contains(victim), "{m}");
    // The outputs so far are complete files.
    let times = read_var(&out.join("ice.nc"), "time");
    assert!(times.len() >= 2, "{times:?}");
    assert!(out.join("fig2-thickness-velocity.png").exists());
    assert!(!out.join(".partial").exists());
    // The surviving peer stops too (the ice's Abort, or the dead ice).
    let survivor = if victim == "ocean" {
        &mut atmosphere
    } else {
        &mut ocean
    };
    let (status, _) = survivor.wait_exit(Duration::from_secs(30));
    assert!(!status.success());
}

#[test]
fn sigkill_of_the_ocean_stops_the_ice_within_two_seconds() {
    peer_killed_mid_run("ocean");
}

#[test]
fn sigkill_of_the_atmosphere_stops_the_ice_within_two_seconds() {
    peer_killed_mid_run("atmosphere");
}

/// Mean of the finite, non-fill values.
fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v
        .filter(|x| x.is_finite() && x.abs() < 1e30)
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n.max(1) as f64
}

#[test]
fn the_default_48_h_run_writes_every_output_and_shows_the_papers_behaviour() {
    let dir = tmp("default");
    let out = dir.join("out");
    let run = unique_run_id("default");
    let (ok, text) = seaice(
        &["run", "--run-id", &run, "--out", out.to_str().unwrap()],
        &[],
    );
    assert!(ok, "{text}");
    assert!(text.contains("started ice (pid"), "{text}");
    assert!(
        text.contains("ocean (pid") && text.contains("atmosphere (pid"),
        "{text}"
    );
    assert!(text.contains("time breakdown:"), "{text}");
    // The coupling is split into its parts, counted inside the transports; 48 steps with two
    // peers encode and decode 2 × 48 messages each way, so neither part is zero, and together
    // they fit in the time the loop measured around its calls to the bus (a separate clock).
    let row = |name: &str| -> f64 {
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with(name))
            .unwrap_or_else(|| panic!("no row {name:?} in\n{text}"));
        line.trim_start()[name.len()..]
            .split_whitespace()
            .next()
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("row {line:?}"))
    };
    let parts = [
        row("coupling: encode"),
        row("coupling: transport (send + take)"),
        row("coupling: wait for the peers"),
        row("coupling: decode"),
    ];
    assert!(parts[0] > 0.0 && parts[3] > 0.0, "{parts:?}\n{text}");
    assert!(
        parts.iter().all(|p| p.is_finite() && *p >= 0.0),
        "{parts:?}"
    );
    // The dynamics' seven stages, timed inside the pipeline, make up its row: each is there,
    // none is negative, and together they are the dynamics clock less the columns'
    // bookkeeping after each step (outflow, ridging; measured ≈ 0.3 % of it), which may not
    // reach 10 %. Each is printed to 0.1 ms.
    let dynamics = row("dynamics (SPH)");
    let stages: Vec<f64> = ice_component::pipeline::STAGE_NAMES
        .iter()
        .map(|n| row(&format!("dynamics: {n}")))
        .collect();
    assert!(stages.iter().all(|v| *v >= 0.0), "{stages:?}");
    let sum: f64 = stages.iter().sum();
    assert!(
        sum <= dynamics + 8.0 * 5e-5 && sum >= 0.9 * dynamics,
        "the stages {stages:?} (sum {sum}) against the dynamics' {dynamics} s"
    );
    let checks = row("coupling: peer liveness and message checks");
    let total: f64 = text
        .lines()
        .find_map(|l| {
            l.split("coupling in all (its calls to the bus, timed around them): ")
                .nth(1)
        })
        .and_then(|r| r.split(" s").next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no coupling total in\n{text}"));
    // Printed to 0.1 ms: four values rounded, 0.2 ms in all.
    let inside: f64 = parts.iter().sum();
    assert!(
        inside <= total + 2e-4,
        "{parts:?} exceed the calls' {total} s"
    );
    assert!(
        (inside + checks - total).abs() <= 3e-4,
        "{parts:?} + {checks} vs {total}"
    );
    let m = manifest(&out);
    assert_eq!(m["status"], "complete", "{m}");
    for f in [
        "ice.nc",
        "particles.nc",
        "fig2-thickness-velocity.png",
        "station-jz202.csv",
        "station-jz202.nc",
        "station-jz202-fig3_heat_fluxes.png",
        "station-jz202-fig4_net_flux_thickness.png",
        "station-jz202-fig5_layer_temperatures.png",
        "budget.json",
    ] {
        let len = std::fs::metadata(out.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 500, "{f}: {len} bytes");
    }
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("budget.json")).unwrap()).unwrap();
    assert!(
        b["mass_residual_relative"].as_f64().unwrap().abs() < 1e-10,
        "{b}"
    );
    assert!(
        b["largest_column_energy_residual_w_m2"].as_f64().unwrap() < 1e-3,
        "{b}"
    );
    assert!(b["sublimation_net"].as_f64().unwrap() != 0.0, "{b}");

    let nc = out.join("ice.nc");
    let (lat, lon) = (read_var(&nc, "lat"), read_var(&nc, "lon"));
    let (nx, ny) = (lon.len(), lat.len());
    let h = read_var(&nc, "sea_ice_thickness");
    let v = read_var(&nc, "northward_sea_ice_velocity");
    let u = read_var(&nc, "eastward_sea_ice_velocity");
    let nt = h.len() / (nx * ny);
    assert_eq!(nt, 49);
    let last = nt - 1;
    let at = |f: &[f64], t: usize, pick: &dyn Fn(f64, f64) -> bool| {
        mean(
            (0..nx * ny)
                .filter(|&k| pick(lon[k % nx], lat[k / nx]))
                .map(|k| f[t * nx * ny + k]),
        )
    };
    // Thickest near the north coast: the net northerly wind carries the pack ≈ 10 km south in
    // 48 h and opens a narrow polynya of new thin ice at the coast itself, so the thick ice
    // lies between 40.4°N and 40.8°N, thicker than at the ice edge (south of 40.2°N).
    let north = at(&h, last, &|_, la| (40.4..40.8).contains(&la));
    let south = at(&h, last, &|lo, la| la < 40.2 && lo > 120.8);
    assert!(north > south + 0.03, "north {north} m, south {south} m");
    // Carried back and forth by the tide: the flow along the bay axis (30° from north) over
    // the ice near JZ20-2 changes sign at least twice in 48 h (M2: ≈ 7 reversals).
    let near = |lo: f64, la: f64| (lo - 121.35).abs() < 0.3 && (la - 40.5).abs() < 0.2;
    let (s, c) = 30f64.to_radians().sin_cos();
    let along: Vec<f64> = (0..nt)
        .map(|t| s * at(&u, t, &near) + c * at(&v, t, &near))
        .collect();
    let reversals = along.windows(2).filter(|w| w[0] * w[1] < 0.0).count();
    assert!(reversals >= 4, "{along:?}");
    // Drifting with the northerly wind: the mean over the run is southward.
    let v_mean = mean((0..nt).map(|t| at(&v, t, &near)));
    assert!(v_mean < 0.0, "{v_mean}");
    // JZ20-2: the surface loses heat at night and gains by day; the basal growth that follows
    // lags the surface by the diurnal wave's travel through the ice (phase lag z/δ at depth z,
    // δ = √(2κ/ω) ≈ 0.1 m with the brine heat capacity at −5 °C: ≈ 2 rad ≈ 7.6 h at the base
    // of 0.2 m ice), so growth is fastest in the morning and slowest in the evening, after
    // the day's warming has reached the base. Hourly thermodynamic change of the station's
    // column, binned by local solar time (≈ UTC + 8.1 h).
    let st = out.join("station-jz202.nc");
    let (top, bottom, time, net) = (
        read_var(&st, "dh_top"),
        read_var(&st, "dh_bottom"),
        read_var(&st, "time"),
        read_var(&st, "net_surface"),
    );
    let mut growth = [(0.0, 0usize); 24];
    let (mut night, mut day) = (Vec::new(), Vec::new());
    for k in 1..time.len() {
        // The hour the interval ending at time[k] covers, in local solar time.
        let local = (((time[k] - 1800.0) / 3600.0 + 8.1) % 24.0 + 24.0) % 24.0;
        let b = &mut growth[local as usize % 24];
        b.0 += top[k] + bottom[k];
        b.1 += 1;
        if !(4.0..=20.0).contains(&local) {
            night.push(net[k]);
        } else if (10.0..=15.0).contains(&local) {
            day.push(net[k]);
        }
    }
    let (n, d) = (mean(night.into_iter()), mean(day.into_iter()));
    assert!(
        n < -50.0 && d > n + 80.0,
        "net surface flux: night {n} W/m², day {d} W/m²"
    );
    let rate: Vec<f64> = growth.iter().map(|(s, c)| s / (*c).max(1) as f64).collect();
    let argmax = (0..24)
        .max_by(|&a, &b| rate[a].total_cmp(&rate[b]))
        .unwrap();
    let argmin = (0..24)
        .min_by(|&a, &b| rate[a].total_cmp(&rate[b]))
        .unwrap();
    assert!(
        (4..=12).contains(&argmax),
        "fastest growth at {argmax} h local: {rate:?}"
    );
    assert!(
        (16..=23).contains(&argmin),
        "slowest growth at {argmin} h local: {rate:?}"
    );
    assert!(
        rate.iter().all(|r| *r > 0.0),
        "it grows all day in this cold: {rate:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The particle count `seaice check` reports for a scene.
fn particles_of(scene: &Path) -> usize {
    let (ok, text) = seaice(&["check", scene.to_str().unwrap()], &[]);
    assert!(ok, "{text}");
    let line = text.lines().find(|l| l.contains(" particles of ")).unwrap();
    let n = line.split("; ").nth(1).unwrap().split(' ').next().unwrap();
    n.parse().unwrap()
}

#[test]
fn initial_ice_comes_from_a_previous_run_netcdf_or_from_grid_text_files() {
    let dir = tmp("initial");
    let out = dir.join("first");
    let run = unique_run_id("initial");
    let (ok, text) = seaice(
        &[
            "run",
            "--steps",
            "1",
            "--run-id",
            &run,
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(ok, "{text}");
    let synthetic = particles_of(&common::repo().join("scenes/liaodong-bay.toml"));
    let nc = scene(
        &dir,
        "from-nc.toml",
        &[(
            "initial = \"synthetic\"",
            &format!(
                "initial = \"netcdf\"\nnetcdf_file = \"{}\"",
                out.join("ice.nc").display()
            ),
        )],
    );
    let from_nc = particles_of(&nc);
    // The ice after an hour, sampled back from the 0.02° output grid onto the 2 km lattice:
    // about as many particles as the synthetic start (its edge moved and frazil grew).
    assert!(
        (from_nc as f64) > 0.8 * synthetic as f64 && (from_nc as f64) < 1.3 * synthetic as f64,
        "{from_nc} from the NetCDF, {synthetic} synthetic"
    );
    // Grid text files (data/README.md format): ice 0.2 m, N = 0.8 in the NE quarter of a
    // 2 × 2 grid over the box, none elsewhere.
    let grid = |v: [f64; 4]| {
        format!(
            "# nx: 2\n# ny: 2\n# lon0: 120.25\n# lat0: 39.275\n# dlon: 1.5\n# dlat: 1.15\n{} {}\n{} {}\n",
            v[0], v[1], v[2], v[3]
        )
    };
    std::fs::write(dir.join("h.txt"), grid([0.0, 0.0, 0.0, 0.2])).unwrap();
    std::fs::write(dir.join("n.txt"), grid([0.0, 0.0, 0.0, 0.8])).unwrap();
    let files = scene(
        &dir,
        "from-files.toml",
        &[(
            "initial = \"synthetic\"",
            "initial = \"files\"\nthickness_file = \"h.txt\"\nconcentration_file = \"n.txt\"",
        )],
    );
    let n = particles_of(&files);
    assert!(n > 500 && n < synthetic, "{n}");
    // A concentration above 1 is refused naming the file and line.
    std::fs::write(dir.join("n.txt"), grid([0.0, 0.0, 0.0, 1.8])).unwrap();
    let (ok, text) = seaice(&["check", files.to_str().unwrap()], &[]);
    assert!(!ok);
    assert!(text.contains("n.txt:8:") && text.contains("1.8"), "{text}");
}
