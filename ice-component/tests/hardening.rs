//! Issue 9's defects, each as the user met it: the real `seaice` binary on scenes, flags and
//! signals. (The generated mutations are in `probe.rs`.)

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ice_component::driver::column::run_column;
use ice_component::scene::column::parse_column_scene;
use ice_component::scene::dynamics::parse_dynamics_scene;
use seaice_tests::{Proc, unique_run_id};

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");
const T: Duration = Duration::from_secs(120);

fn scenes() -> PathBuf {
    common::repo().join("scenes")
}

fn column_text() -> String {
    std::fs::read_to_string(scenes().join("jz20-2-column.toml")).unwrap()
}

fn dynamics_text() -> String {
    std::fs::read_to_string(scenes().join("liaodong-dynamics.toml")).unwrap()
}

/// A scene text written to a fresh folder, its relative data paths made absolute.
fn write_scene(tag: &str, text: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(unique_run_id(tag));
    std::fs::create_dir_all(&dir).unwrap();
    let s = scenes().to_string_lossy().into_owned();
    let text = text
        .replace("\"../data/", &format!("\"{s}/../data/"))
        .replace(
            "\"jz20-2-weather.csv\"",
            &format!("\"{s}/jz20-2-weather.csv\""),
        );
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    (path, dir)
}

/// `seaice ARGS…`: exit code and output.
fn seaice(args: &[&str]) -> (Option<i32>, String) {
    let mut p = Proc::spawn(SEAICE, args).unwrap();
    let (status, lines) = p.wait_exit(T);
    (status.code(), lines.join("\n"))
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

fn column_err(text: &str) -> String {
    parse_column_scene(text, &scenes().join("x.toml"))
        .unwrap_err()
        .to_string()
}

// ---- 1. hang: see output/figures tests and probe.rs (layers = 0, thickness 0) ----

#[test]
fn zero_layer_and_ice_free_column_runs_end_with_their_figures() {
    for (tag, edit) in [
        ("zero-layers", ("layers = 10", "layers = 0")),
        ("no-ice", ("thickness_m = 0.15", "thickness_m = 0.0")),
        ("melt-out", ("thickness_m = 0.15", "thickness_m = 0.005")),
    ] {
        let text = column_text().replace(edit.0, edit.1);
        assert_ne!(text, column_text());
        let (scene, dir) = write_scene(tag, &text);
        let out = dir.join("out");
        let (code, text) = seaice(&[
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(0), "{tag}: {text}");
        assert_eq!(manifest(&out)["status"], "complete", "{tag}");
        assert!(out.join("fig5_layer_temperatures.png").exists(), "{tag}");
    }
}

// ---- 2. flags: probe.rs (bad_flag_values_are_usage_errors_naming_the_flag) ----

// ---- 3. NaN and huge parameters; NaN budget residuals ----

#[test]
fn nan_or_huge_ocean_heat_flux_is_refused_by_name() {
    for v in ["nan", "1e7", "inf", "-1e4"] {
        let e = column_err(
            &column_text().replace("ocean_heat_flux = 2.0", &format!("ocean_heat_flux = {v}")),
        );
        assert!(
            e.contains("physics.ocean_heat_flux") && e.contains("W/m²"),
            "{v}: {e}"
        );
    }
}

#[test]
fn a_nan_energy_residual_fails_the_budget_check() {
    // The scene reader refuses NaN now; a model built in code can still carry one, and the
    // driver must not report its NaN residual as closed.
    let mut scene =
        parse_column_scene(&column_text(), &scenes().join("jz20-2-column.toml")).unwrap();
    scene.params.ocean_heat_flux = f64::NAN;
    let e = run_column(&scene).expect_err("a NaN budget must stop the run");
    let e = e.to_string();
    assert!(e.contains("NaN") || e.contains("finite"), "{e}");
}

#[test]
fn a_nan_particle_mass_fails_the_dynamics_run() {
    let mut scene =
        parse_dynamics_scene(&dynamics_text(), &scenes().join("liaodong-dynamics.toml")).unwrap();
    scene.particles.mass[0] = f64::NAN;
    assert!(ice_component::driver::dynamics::run_dynamics(&scene).is_err());
}

/// The column physics, the scene readers and the coupling catalogue accept the same forcing
/// (one home: `thermo::params::forcing_range`; the catalogue is the contract's copy).
#[test]
fn forcing_ranges_agree_with_the_coupling_catalogue() {
    use ice_component::thermo::params::forcing_range as r;
    use interfaces::{Direction, catalogue::lookup};
    for (dir, name, range) in [
        (Direction::AtmosphereToIce, "t_air", r::T_AIR_K),
        (Direction::AtmosphereToIce, "q_air", r::Q_AIR_KG_KG),
        (Direction::AtmosphereToIce, "cloud", r::CLOUD),
        (Direction::AtmosphereToIce, "sw_down", r::SW_DOWN_W_M2),
        (Direction::AtmosphereToIce, "lw_down", r::LW_DOWN_W_M2),
        (Direction::OceanToIce, "q_ocean", r::OCEAN_HEAT_FLUX_W_M2),
    ] {
        let q = lookup(dir, name).unwrap();
        assert_eq!((q.min, q.max), range, "{name}");
    }
    // Wind: the catalogue bounds each component, the column its speed.
    let u = lookup(Direction::AtmosphereToIce, "u_wind").unwrap();
    assert_eq!((u.min.abs(), u.max), (r::WIND_M_S.1, r::WIND_M_S.1));
}

// ---- 4. outputs complete or absent, manifest, --out refused, --force ----

#[test]
fn a_second_run_into_the_same_out_is_refused_and_force_replaces_only_ours() {
    let (scene, dir) = write_scene("out-reuse", &column_text());
    let out = dir.join("out");
    let (s, o) = (scene.to_str().unwrap(), out.to_str().unwrap());
    assert_eq!(seaice(&["run", s, "--out", o]).0, Some(0));
    let first = std::fs::read(out.join("manifest.json")).unwrap();
    let m = manifest(&out);
    assert_eq!(m["status"], "complete");
    assert_eq!(m["outputs"].as_array().unwrap().len(), 5, "{m}");
    assert_eq!(m["model_time_reached_utc"], "2000-01-26T00:40:00Z");

    let (code, text) = seaice(&["run", s, "--out", o]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("not empty") && text.contains("--force"),
        "{text}"
    );
    assert_eq!(
        std::fs::read(out.join("manifest.json")).unwrap(),
        first,
        "untouched"
    );

    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let (code, text) = seaice(&["run", s, "--out", o, "--force"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("notes.txt"), "{text}");
    assert!(out.join("notes.txt").exists() && out.join("column.csv").exists());

    std::fs::remove_file(out.join("notes.txt")).unwrap();
    let (code, text) = seaice(&["run", s, "--out", o, "--force"]);
    assert_eq!(code, Some(0), "{text}");
    assert_eq!(manifest(&out)["status"], "complete");
    assert!(!out.join(".partial").exists());
}

/// A long dynamics scene (240 h: ≈ 20 s of compute) for signal tests.
fn long_dynamics(tag: &str) -> (PathBuf, PathBuf) {
    let text = dynamics_text().replace("duration_h = 24", "duration_h = 240");
    assert_ne!(text, dynamics_text());
    write_scene(tag, &text)
}

fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) on a child of this test that has not been reaped.
    assert_eq!(unsafe { libc::kill(pid as libc::pid_t, sig) }, 0);
}

#[test]
fn sigint_or_sigterm_during_a_scene_run_writes_complete_outputs_marked_incomplete() {
    for (sig, name) in [(libc::SIGINT, "INT"), (libc::SIGTERM, "TERM")] {
        let (scene, dir) = long_dynamics(&format!("sig{name}"));
        let out = dir.join("out");
        let mut p = common::spawn_scene_run(&scene, &out);
        p.wait_line("SPH dynamics only", T);
        std::thread::sleep(Duration::from_millis(1500));
        assert_eq!(manifest(&out)["status"], "running");
        signal(p.id(), sig);
        let (status, lines) = p.wait_exit(T);
        let text = lines.join("\n");
        assert_eq!(status.code(), Some(1), "{name}: {text}");
        let m = manifest(&out);
        assert_eq!(m["status"], "incomplete", "{name}: {m}");
        assert!(m["reason"].as_str().unwrap().contains("interrupted"), "{m}");
        assert!(!out.join(".partial").exists());
        // The NetCDF file is whole: it opens and holds the snapshots up to the stop, finite.
        let mut r = netcdf3::FileReader::open(out.join("dynamics.nc")).unwrap();
        let nt = r.data_set().get_dim("time").unwrap().size();
        assert!((1..81).contains(&nt), "{name}: {nt} snapshots");
        let time = r.read_var_f64("time").unwrap();
        assert_eq!(time.len(), nt);
        assert!(
            r.read_var_f64("sea_ice_thickness")
                .unwrap()
                .iter()
                .all(|x| x.is_finite())
        );
    }
}

#[test]
fn sigkill_during_a_scene_run_leaves_no_output_that_reads_as_valid() {
    let (scene, dir) = long_dynamics("sigkill");
    let out = dir.join("out");
    let mut p = common::spawn_scene_run(&scene, &out);
    p.wait_line("SPH dynamics only", T);
    std::thread::sleep(Duration::from_millis(1000));
    p.kill();
    assert_eq!(manifest(&out)["status"], "running");
    assert!(!out.join("dynamics.nc").exists());
    // The next run refuses the folder unless forced.
    let (code, text) = seaice(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1), "{text}");
}

// ---- 5 and 11. the supervisor forwards signals and leaves no orphan ----

/// Pids the supervisor reports: "started ice (pid N), ocean (pid M), atmosphere (pid K)".
fn child_pids(line: &str) -> Vec<u32> {
    line.split("(pid ")
        .skip(1)
        .map(|s| s.split(')').next().unwrap().parse().unwrap())
        .collect()
}

/// True while `pid` exists and is not a zombie.
fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => {
            let state = s
                .rsplit(')')
                .next()
                .unwrap()
                .split_whitespace()
                .next()
                .unwrap();
            state != "Z" && state != "X"
        }
        Err(_) => false,
    }
}

fn wait_gone(pids: &[u32], within: Duration) -> Duration {
    let t0 = Instant::now();
    while pids.iter().any(|&p| alive(p)) {
        assert!(
            t0.elapsed() < within,
            "processes {pids:?} still alive after {within:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    t0.elapsed()
}

/// The default coupled run (the whole 48 h Liaodong Bay scene, ≈ 16 s), its outputs in a
/// fresh folder; returns the supervisor, its children's pids and the output folder once every
/// child has had time to reach the exchange of steps.
fn long_coupled_run(transport: &str) -> (Proc, Vec<u32>, PathBuf) {
    let run = unique_run_id("sup");
    let out = std::env::temp_dir()
        .join(unique_run_id("sup-out"))
        .join("out");
    let mut p = Proc::spawn(
        SEAICE,
        &[
            "run",
            "--transport",
            transport,
            "--run-id",
            &run,
            "--timeout",
            "20",
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .unwrap();
    let line = p.wait_line("started ice", T);
    let pids = child_pids(&line);
    assert_eq!(
        pids.len(),
        4,
        "ice, ocean, atmosphere and the recorder: {line}"
    );
    // Let all four reach the exchange of steps.
    std::thread::sleep(Duration::from_millis(2000));
    assert!(pids.iter().all(|&c| alive(c)), "{pids:?}: {line}");
    (p, pids, out)
}

fn supervisor_forwards(transport: &str) {
    for (sig, name) in [(libc::SIGTERM, "TERM"), (libc::SIGINT, "INT")] {
        let (mut p, pids, out) = long_coupled_run(transport);
        signal(p.id(), sig);
        let t0 = Instant::now();
        let (status, lines) = p.wait_exit(T);
        let text = lines.join("\n");
        let took = t0.elapsed();
        assert_eq!(status.code(), Some(1), "{transport} {name}: {text}");
        assert!(text.contains("interrupted"), "{text}");
        // The children stopped on SIGTERM within the grace period (no SIGKILL needed) and
        // the supervisor waited for them.
        assert!(!text.contains("did not stop within"), "{text}");
        assert!(
            pids.iter().all(|&c| !alive(c)),
            "{pids:?} outlived the supervisor"
        );
        assert!(
            took < Duration::from_secs(10),
            "{transport} {name}: {took:?}"
        );
        // The ice, stopped by the forwarded SIGTERM, wrote what it computed and why.
        let m = manifest(&out);
        assert_eq!(m["status"], "incomplete", "{transport} {name}: {m}");
        eprintln!("{transport} SIG{name}: supervisor and children gone in {took:?}");
    }
}

#[test]
fn supervisor_forwards_sigterm_and_sigint_over_iceoryx2() {
    supervisor_forwards("iceoryx2");
}

#[test]
fn supervisor_forwards_sigterm_and_sigint_over_zenoh() {
    supervisor_forwards("zenoh");
}

fn children_die_with_a_killed_supervisor(transport: &str) {
    let (mut p, pids, _out) = long_coupled_run(transport);
    p.kill();
    // Up to zenoh's wait before it closes a link whose peer stopped reading (see
    // interfaces' zenoh backend), plus scheduling on a loaded 2-core machine.
    let took = wait_gone(&pids, Duration::from_secs(10));
    eprintln!("{transport}: children gone {took:?} after the supervisor's SIGKILL");
}

#[test]
fn children_die_with_a_killed_supervisor_over_iceoryx2() {
    children_die_with_a_killed_supervisor("iceoryx2");
}

#[test]
fn children_die_with_a_killed_supervisor_over_zenoh() {
    children_die_with_a_killed_supervisor("zenoh");
}

// ---- 9. silently accepted inputs ----

#[test]
fn impossible_dates_partial_steps_and_duplicate_columns_are_refused() {
    let e = column_err(&column_text().replace(
        "start = \"2000-01-24T00:40:00Z\"",
        "start = \"2000-02-31T00:40:00Z\"",
    ));
    assert!(
        e.contains("scene.start") && e.contains("days 1 to 29"),
        "{e}"
    );
    let e = column_err(&column_text().replace("duration_h = 48.0", "duration_h = 1.05"));
    assert!(
        e.contains("scene.duration_h = 1.05") && e.contains("whole number of steps"),
        "{e}"
    );
    let csv = "time,wind_m_s,t_air_k,q_air_kg_kg,cloud_fraction,t_air_k\n\
               2000-01-24T00:00:00Z,5,263,0.001,0.3,263\n";
    let e = ice_component::scene::column::parse_weather_csv(csv, Path::new("w.csv"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("w.csv:1:") && e.contains("\"t_air_k\" appears twice"),
        "{e}"
    );
}

#[test]
fn bus_flags_with_a_scene_are_refused() {
    let scene = scenes().join("jz20-2-column.toml");
    for flags in [
        vec!["--transport", "zenoh"],
        vec!["--steps", "3"],
        vec!["--timeout", "5"],
    ] {
        let mut args = vec!["run", scene.to_str().unwrap()];
        args.extend(&flags);
        let (code, text) = seaice(&args);
        assert_eq!(code, Some(1), "{flags:?}: {text}");
        assert!(
            text.contains(flags[0])
                && text.contains("applies to coupled runs")
                && text.contains("without a bus"),
            "{text}"
        );
    }
    // The scene sets the coupling interval: `run` has no --interval at all (a usage error).
    let (code, text) = seaice(&["run", scene.to_str().unwrap(), "--interval", "60"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("--interval"), "{text}");
}

#[test]
fn check_evaluates_the_time_step_limits_at_the_start() {
    let (code, text) = seaice(&[
        "check",
        scenes().join("liaodong-dynamics.toml").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("time-step limits at t = 0"), "{text}");
    // Without sub-cycling, a 600 s step beyond the limits is an error naming the limit.
    let (scene, _) = write_scene(
        "check-limits",
        &dynamics_text().replace(
            "kernel = \"gaussian\"",
            "kernel = \"gaussian\"\nsubcycle = false",
        ),
    );
    let (code, text) = seaice(&["check", scene.to_str().unwrap()]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("scene.dt_s = 600")
            && text.contains("limit")
            && text.contains("physics.subcycle"),
        "{text}"
    );
}

// ---- 10. errors name what the user wrote ----

#[test]
fn errors_name_the_key_and_unit_the_user_wrote() {
    let e = column_err(
        &column_text().replace("base_temperature_k = 271.42", "base_temperature_k = 200"),
    );
    assert!(
        e.contains("physics.base_temperature_k = 200") && e.contains(" K"),
        "{e}"
    );
    let e = parse_dynamics_scene(
        &dynamics_text().replace("lat_min = 38.7", "lat_min = nan"),
        &scenes().join("liaodong-dynamics.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("domain.lat_min = NaN"), "{e}");
}

#[test]
fn a_lattice_or_grid_that_does_not_fit_is_a_named_error() {
    let small = dynamics_text()
        .replace("lon_max = 122.5", "lon_max = 121.1")
        .replace("lon_min = 119.5", "lon_min = 121.0")
        .replace("lat_min = 38.7", "lat_min = 40.0")
        .replace("lat_max = 41.0", "lat_max = 40.1")
        .replace("lat_min = 39.6 ", "lat_min = 40.0 ");
    let path = scenes().join("liaodong-dynamics.toml");
    let e = parse_dynamics_scene(
        &small.replace("spacing_m = 2500", "spacing_m = 20000"),
        &path,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("ice.spacing_m = 20000") && e.contains("wider than the domain"),
        "{e}"
    );
}

#[test]
fn coverage_and_mask_cell_errors_cite_a_real_line() {
    // The series ends before the run: the error points at its last row.
    let e = column_err(&column_text().replace("duration_h = 48.0", "duration_h = 96.0"));
    let csv = std::fs::read_to_string(scenes().join("jz20-2-weather.csv")).unwrap();
    let last = csv.lines().count();
    assert!(e.contains(&format!("jz20-2-weather.csv:{last}:")), "{e}");
    // A mask cell holding 7: the error names its file line and column.
    let dir = std::env::temp_dir().join(unique_run_id("mask-cell"));
    std::fs::create_dir_all(&dir).unwrap();
    let mask =
        std::fs::read_to_string(common::repo().join("data/bohai_landsea_gshhg_f_30s.txt")).unwrap();
    let lines: Vec<&str> = mask.lines().collect();
    let first_data = lines.iter().position(|l| !l.starts_with('#')).unwrap();
    // The row of 40.0 N (inside the scene's box): replace its first value inside the box.
    let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    let g = ice_component::scene::grid_file::parse_grid(&mask, Path::new("m")).unwrap();
    let j = ((40.0 - (g.lat0 - 0.5 * g.dlat)) / g.dlat) as usize;
    let i = ((121.0 - (g.lon0 - 0.5 * g.dlon)) / g.dlon) as usize;
    let row_line = g.row_lines[j];
    let mut cells: Vec<String> = out[row_line - 1]
        .split_whitespace()
        .map(str::to_owned)
        .collect();
    cells[i] = "7".into();
    out[row_line - 1] = cells.join(" ");
    assert!(row_line > first_data);
    std::fs::write(dir.join("mask.txt"), out.join("\n") + "\n").unwrap();
    let text = dynamics_text().replace(
        "\"../data/bohai_landsea_gshhg_f_30s.txt\"",
        &format!("{:?}", dir.join("mask.txt").to_str().unwrap()),
    );
    let e = parse_dynamics_scene(&text, &scenes().join("liaodong-dynamics.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("mask.txt:{row_line}:")) && e.contains(&format!("column {}", i + 1)),
        "{e}"
    );
}

// ---- 12. a run that stops still writes what it computed and why ----

#[test]
fn a_run_that_fails_mid_way_writes_its_snapshots_and_the_reason() {
    // Without sub-cycling (and without the elastic and viscous limits) a 600 s step stops the
    // run once the tide, rising from slack, moves the ice faster than the advection limit
    // allows: some steps in.
    let text = dynamics_text()
        .replace(
            "kernel = \"gaussian\"",
            "kernel = \"gaussian\"\nsubcycle = false\nshear_modulus = 0.0\nbulk_modulus = 0.0\nshear_viscosity = 0.0\nbulk_viscosity = 0.0",
        )
        .replace("output_interval_s = 10800", "output_interval_s = 600")
        .replace("tide_direction_deg = 30.0", "tide_direction_deg = 30.0\ntide_phase_deg = 90.0");
    let (scene, dir) = write_scene("fails-mid-way", &text);
    let out = dir.join("out");
    let (code, text) = seaice(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1), "{text}");
    let m = manifest(&out);
    assert_eq!(m["status"], "incomplete", "{m}");
    let reason = m["reason"].as_str().unwrap();
    assert!(
        reason.contains("limit") || reason.contains("sub-step"),
        "{reason}"
    );
    let mut r = netcdf3::FileReader::open(out.join("dynamics.nc")).unwrap();
    let nt = r.data_set().get_dim("time").unwrap().size();
    assert!(
        nt >= 2,
        "the snapshots before the failure are written: {nt}"
    );
    assert!(text.contains("stopped early"), "{text}");
    let _ = r.read_var_f64("time").unwrap();
}
