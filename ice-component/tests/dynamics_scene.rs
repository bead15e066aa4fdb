//! The dynamics scene end to end: `seaice run scenes/liaodong-dynamics.toml --out DIR` writes CF
//! NetCDF snapshots and a PNG; the run conserves mass, keeps every particle off the land and is
//! bit-identical on 1 and 2 threads; bad scenes and mask files give errors naming the problem.

use std::path::PathBuf;
use std::time::Duration;

use ice_component::driver::dynamics::run_dynamics;
use ice_component::output::netcdf::FILL;
use ice_component::scene::dynamics::{DynScene, parse_dynamics_scene};
use seaice_tests::{Proc, unique_run_id};

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");

mod common;
use common::{repo, run_scene_to, with_threads};

fn scene_path() -> PathBuf {
    repo().join("scenes").join("liaodong-dynamics.toml")
}

fn scene_text() -> String {
    std::fs::read_to_string(scene_path()).unwrap()
}

fn parse(text: &str) -> Result<DynScene, String> {
    parse_dynamics_scene(text, &scene_path()).map_err(|e| e.to_string())
}

#[test]
fn liaodong_scene_runs_and_writes_netcdf_and_png() {
    let out = std::env::temp_dir().join(unique_run_id("liaodong-dynamics"));
    let scene = scene_path();
    run_scene_to(&scene, &out, Duration::from_secs(300));
    let mut reader = netcdf3::FileReader::open(out.join("dynamics.nc")).unwrap();
    let ds = reader.data_set();
    let (nt, ny, nx) = (
        ds.get_dim("time").unwrap().size(),
        ds.get_dim("y").unwrap().size(),
        ds.get_dim("x").unwrap().size(),
    );
    // 24 h every 3 h plus the start; 256 km at 5 km.
    assert_eq!((nt, ny, nx), (9, 51, 51));
    assert_eq!(
        ds.get_global_attr_as_string("Conventions").unwrap(),
        "CF-1.8"
    );
    for (v, units) in [
        ("sea_ice_thickness", "m"),
        ("sea_ice_area_fraction", "1"),
        ("sea_ice_amount", "kg m-2"),
        ("sea_ice_x_velocity", "m s-1"),
        ("x", "m"),
        ("lon", "degrees_east"),
    ] {
        assert_eq!(ds.get_var_attr_as_string(v, "units").unwrap(), units, "{v}");
    }
    let h = reader.read_var_f64("sea_ice_thickness").unwrap();
    let n = reader.read_var_f64("sea_ice_area_fraction").unwrap();
    let land = reader.read_var_f64("land").unwrap();
    let mass = reader.read_var_f64("ice_mass").unwrap();
    let outflow = reader.read_var_f64("outflow_mass").unwrap();
    let lat = reader.read_var_f64("lat").unwrap();
    assert!((lat[0] - 38.72).abs() < 0.05 && (lat[ny - 1] - 40.98).abs() < 0.05);
    // The initial ice lies north of 39.6 N only: no ice in the southern rows at t = 0.
    let south_rows = lat.iter().filter(|&&l| l < 39.4).count();
    assert!(south_rows > 5);
    for j in 0..south_rows {
        for i in 0..nx {
            assert_eq!(
                h[j * nx + i],
                FILL,
                "ice at t = 0 south of the initial edge"
            );
        }
    }
    // Thickness where defined is positive and bounded; concentration within [0, 1].
    let defined: Vec<f64> = h.iter().copied().filter(|&v| v != FILL).collect();
    assert!(defined.len() > 1000);
    assert!(defined.iter().all(|&v| v > 0.0 && v < 5.0));
    assert!(n.iter().all(|&v| (0.0..=1.0 + 1e-9).contains(&v)));
    assert!(land.contains(&1.0) && land.contains(&0.0));
    // Mass budget per snapshot.
    for t in 0..nt {
        assert!(
            ((mass[t] + outflow[t]) / mass[0] - 1.0).abs() < 1e-12,
            "snapshot {t}"
        );
    }
    // The PNG exists and is a 1500-pixel-wide image.
    let png = std::fs::read(out.join("dynamics.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let width = u32::from_be_bytes(png[16..20].try_into().unwrap());
    assert_eq!(width, 1500);
    assert!(png.len() > 50_000, "an empty figure compresses to far less");
}

/// Over 6 h of the scene, no particle is ever on land, the wind moves the ice, and 1 and 2
/// threads give the same bits.
#[test]
fn liaodong_particles_stay_at_sea_and_runs_are_bit_identical() {
    let text = scene_text().replace("duration_h = 24", "duration_h = 6");
    let run = |threads: usize| {
        with_threads(threads, || {
            let scene = parse(&text).unwrap();
            let r = run_dynamics(&scene).unwrap();
            (scene, r)
        })
    };
    let (scene, a) = run(1);
    let (_, b) = run(2);
    let p = &a.particles;
    for k in 0..p.len() {
        assert!(
            !scene.domain.is_land(p.x[k], p.y[k]),
            "particle {k} on land"
        );
    }
    assert!(a.coast_contacts > 0, "the coast never acted");
    let moved = (0..p.len())
        .map(|k| p.u[k].hypot(p.v[k]))
        .fold(0.0, f64::max);
    assert!(moved > 0.05);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.particles.x), bits(&b.particles.x));
    assert_eq!(bits(&a.particles.v), bits(&b.particles.v));
    assert_eq!(bits(&a.particles.thickness), bits(&b.particles.thickness));
    let last = |r: &ice_component::driver::dynamics::DynRun| r.snapshots.last().unwrap().clone();
    assert_eq!(last(&a).gridded, last(&b).gridded);
}

#[test]
fn scene_errors_name_the_field_value_and_range() {
    let text = scene_text();
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            text.replace("spacing_m = 2500", "spacing_m = 2500\ncolour = 3"),
            vec!["unknown field `colour`"],
        ),
        (
            text.replace("lat_max = 41.0", "lat_max = 42.0"),
            vec!["domain", "must lie inside the mask", "37.0000-41.0000 N"],
        ),
        (
            text.replace("concentration = 0.9", "concentration = 1.5"),
            vec!["ice.concentration = 1.5", "[0.001, 1]"],
        ),
        (
            text.replace(
                "kernel_cutoff = 3.0",
                "kernel_cutoff = 3.0\nfriction_angle_deg = 95.0",
            ),
            vec!["physics.friction_angle_deg = 95", "[1, 89] degrees"],
        ),
        (
            text.replace("kernel = \"gaussian\"", "kernel = \"cubic\""),
            vec!["physics.kernel = cubic", "wendland_c2"],
        ),
        (
            text.replace("kernel_cutoff = 3.0", "kernel_cutoff = 9.0"),
            vec!["physics.kernel_cutoff = 9", "[1, 6]"],
        ),
        (
            text.replace("lat_min = 39.6", "lat_min = 40.99"),
            vec!["ice", "no sea point"],
        ),
        (
            text.replace("bohai_landsea_gshhg_f_30s.txt", "missing.txt"),
            vec!["missing.txt", "cannot read"],
        ),
        (
            text.replace(
                "tide_direction_deg = 30.0",
                "tide_direction_deg = 30.0\ntide_period_s = -1.0",
            ),
            vec!["forcing.tide_period_s = -1", "[60, 10000000] s"],
        ),
        (
            text.replace(
                "kernel_cutoff = 3.0",
                "kernel_cutoff = 3.0\ncoast_viscosity = -0.5",
            ),
            vec!["physics.coast_viscosity = -0.5", "[0, 10]"],
        ),
    ];
    for (t, needles) in cases {
        let e = parse(&t).unwrap_err();
        for n in needles {
            assert!(e.contains(n), "{e:?} lacks {n:?}");
        }
    }
    // The coast's viscosity reaches the dynamics' parameters (default 0: none).
    assert_eq!(parse(&text).unwrap().params.coast_viscosity, 0.0);
    let on = text.replace(
        "kernel_cutoff = 3.0",
        "kernel_cutoff = 3.0\ncoast_viscosity = 1.0",
    );
    assert_eq!(parse(&on).unwrap().params.coast_viscosity, 1.0);
}

/// A mask with a short row is refused with the file and line.
#[test]
fn a_malformed_mask_names_file_and_line() {
    let dir = std::env::temp_dir().join(unique_run_id("badmask"));
    std::fs::create_dir_all(&dir).unwrap();
    let mask = dir.join("mask.txt");
    std::fs::write(
        &mask,
        "# nx: 4\n# ny: 2\n# lon0: 120.5\n# lat0: 40.5\n# dlon: 1\n# dlat: 1\n1 1 1 1\n1 1 0\n",
    )
    .unwrap();
    let scene = scene_text()
        .replace(
            "../data/bohai_landsea_gshhg_f_30s.txt",
            mask.to_str().unwrap(),
        )
        .replace("coastline = \"../data/bohai_coastline_gshhg_f.txt\"\n", "");
    let e = parse(&scene).unwrap_err();
    assert!(
        e.contains("mask.txt:8") && e.contains("3 values") && e.contains("nx = 4"),
        "{e}"
    );
}

#[test]
fn check_describes_a_dynamics_scene() {
    let scene = scene_path();
    let mut p = Proc::spawn(SEAICE, &["check", scene.to_str().unwrap()]).unwrap();
    let (status, lines) = p.wait_exit(Duration::from_secs(60));
    assert!(status.success(), "{}", lines.join("\n"));
    let all = lines.join("\n");
    for needle in [
        "(dynamics scene)",
        "particles at 2500 m spacing",
        "10 m wind",
        "no thermodynamics",
    ] {
        assert!(all.contains(needle), "{all}");
    }
}

/// The scene's tidal current is sampled at absolute model time with the ocean mock's phase
/// convention, U cos(ω (t − t_ref) − φ), ω = 2π/T_M2: flood maximum at the start by default,
/// and a quarter period later at `tide_reference_utc` = start + T/4 (slack at the start).
#[test]
fn the_tide_has_one_phase_convention_at_absolute_time() {
    use ice_component::dynamics::forcing::DynForcing;
    const M2: f64 = 44_714.16;
    let s = parse(&scene_text()).unwrap();
    let speed = |s: &DynScene, t: f64| {
        let c = s.forcing.sample(0.0, 0.0, t).unwrap().current;
        // Along the flood direction, 30° clockwise from north.
        let d = 30f64.to_radians();
        c[0] * d.sin() + c[1] * d.cos()
    };
    assert!((speed(&s, s.start_s) - 0.5).abs() < 1e-12);
    // Half a period on: ebb maximum (cos π = −1).
    assert!((speed(&s, s.start_s + 0.5 * M2) + 0.5).abs() < 1e-12);
    // The reference a quarter period after the start (2000-01-24T00:40Z + 11 178.54 s):
    // cos(−π/2) = 0 at the start, flood maximum at the reference.
    let text = scene_text().replace(
        "tide_direction_deg = 30.0",
        "tide_direction_deg = 30.0\ntide_reference_utc = \"2000-01-24T03:46:18.54Z\"",
    );
    // t − t_ref carries the rounding of times near 1e9 s (≈ 1e-7 s): 1e-11 m/s here.
    let q = parse(&text).unwrap();
    let t_ref = q.start_s + 0.25 * M2;
    assert!(
        speed(&q, q.start_s).abs() < 1e-9,
        "{}",
        speed(&q, q.start_s)
    );
    assert!((speed(&q, t_ref) - 0.5).abs() < 1e-9);
    let e = parse(&scene_text().replace(
        "tide_direction_deg = 30.0",
        "tide_direction_deg = 30.0\ntide_reference_utc = \"noon\"",
    ))
    .unwrap_err();
    assert!(e.contains("forcing.tide_reference_utc = \"noon\""), "{e}");
}

/// Snapshots are streamed (issue 13 item 5): a run hands each snapshot on as it is made and
/// keeps only the first and the last; spooled to a file and written from there one at a time,
/// they give the same NetCDF bytes as the run that kept them all.
#[test]
fn streamed_snapshots_give_the_bytes_of_the_kept_ones_and_memory_holds_two() {
    use ice_component::driver::dynamics::{run_dynamics_streaming, run_dynamics_until};
    use ice_component::output::dynamics_netcdf::{
        write_dynamics_netcdf, write_dynamics_netcdf_streamed,
    };
    use ice_component::output::spool::SnapshotSpool;
    let text = scene_text()
        .replace("duration_h = 24", "duration_h = 6")
        .replace("output_interval_s = 10800", "output_interval_s = 1800");
    let scene = parse(&text).unwrap();
    let dir = std::env::temp_dir().join(unique_run_id("spool"));
    std::fs::create_dir_all(&dir).unwrap();
    let all = run_dynamics_until(&scene, &scene.forcing, &|| false).unwrap();
    assert_eq!(
        all.snapshots.len(),
        13,
        "every 30 min for 6 h, and the start"
    );
    assert_eq!(all.snapshot_count, all.snapshots.len());
    let kept = dir.join("kept.nc");
    write_dynamics_netcdf(&kept, &scene, &all).unwrap();

    let spool_path = dir.join("snapshots.spool");
    let mut spool = SnapshotSpool::create(&spool_path).unwrap();
    let mut seen = 0;
    let streamed = run_dynamics_streaming(&scene, &scene.forcing, &|| false, &mut |s| {
        seen += 1;
        spool.push(s)
    })
    .unwrap();
    assert_eq!(seen, all.snapshots.len());
    assert_eq!(streamed.snapshot_count, all.snapshots.len());
    assert_eq!(
        streamed.snapshots.len(),
        2,
        "only the first and the last are kept"
    );
    assert_eq!(streamed.snapshots[0].gridded, all.snapshots[0].gridded);
    assert_eq!(
        streamed.snapshots[1].gridded,
        all.snapshots.last().unwrap().gridded
    );
    let count = spool.len();
    let mut reader = spool.into_reader().unwrap();
    let out = dir.join("streamed.nc");
    write_dynamics_netcdf_streamed(&out, &scene, count, &mut reader).unwrap();
    drop(reader);
    assert!(!spool_path.exists(), "the spool is removed once read");
    assert!(
        std::fs::read(&out).unwrap() == std::fs::read(&kept).unwrap(),
        "the streamed NetCDF differs from the kept one"
    );
    // A sink that fails stops the run, naming why, with what it made before.
    let mut n = 0;
    let r = run_dynamics_streaming(&scene, &scene.forcing, &|| false, &mut |_| {
        n += 1;
        if n == 3 {
            Err("disk full".into())
        } else {
            Ok(())
        }
    })
    .unwrap();
    let why = r.stopped.expect("the run stopped").to_string();
    assert!(
        why.contains("disk full") && why.contains("snapshot"),
        "{why}"
    );
    assert_eq!(r.snapshot_count, 2);
    let _ = std::fs::remove_dir_all(&dir);
}
