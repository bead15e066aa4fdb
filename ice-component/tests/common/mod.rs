//! Shared inputs and helpers of the ice-component tests.

#![allow(dead_code)]

pub mod pile_up;

use std::path::{Path, PathBuf};
use std::time::Duration;

use ice_component::dynamics::boundary::{Domain, LandMask};
use ice_component::thermo::column::ColumnForcing;
use seaice_tests::Proc;

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("ice-component lives in the workspace")
        .to_path_buf()
}

/// A fresh temporary folder named after `tag`, unique to this test process and call.
pub fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(seaice_tests::unique_run_id(tag));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The default coupled scene with `replace` applied (pairs of exact strings), its data paths
/// made absolute, written into `dir` as `name`.
pub fn scene(dir: &Path, name: &str, replace: &[(&str, &str)]) -> PathBuf {
    let repo = repo();
    let mut text = std::fs::read_to_string(repo.join("scenes/liaodong-bay.toml"))
        .unwrap()
        .replace("\"../data/", &format!("\"{}/data/", repo.display()));
    for (a, b) in replace {
        assert!(text.contains(a), "the default scene holds {a:?}");
        text = text.replace(a, b);
    }
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The `manifest.json` of a run folder.
pub fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

/// Every value of the f64 variable `name` of a NetCDF file.
pub fn read_var(path: &Path, name: &str) -> Vec<f64> {
    let mut r = netcdf3::FileReader::open(path).unwrap();
    r.read_var_f64(name).unwrap()
}

/// Starts `seaice run <scene> --out <out>`.
pub fn spawn_scene_run(scene: &Path, out: &Path) -> Proc {
    Proc::spawn(
        env!("CARGO_BIN_EXE_seaice"),
        &[
            "run",
            scene.to_str().expect("UTF-8 path"),
            "--out",
            out.to_str().expect("UTF-8 path"),
        ],
    )
    .expect("seaice starts")
}

/// Runs `seaice run <scene> --out <out>`, requires success within `timeout`, returns its output.
pub fn run_scene_to(scene: &Path, out: &Path, timeout: Duration) -> Vec<String> {
    let mut p = spawn_scene_run(scene, out);
    let (status, lines) = p.wait_exit(timeout);
    assert!(status.success(), "{}", lines.join("\n"));
    lines
}

/// Runs `f` on a rayon pool of `threads` threads.
pub fn with_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

/// 2000-01-24T00:40:00Z (08:40 Beijing time), the JZ20-2 case start.
pub const CASE: f64 = 948_674_400.0;

/// Mid-winter weather at JZ20-2 (121.35°E, 40.5°N): 5 m/s, −10 °C, 1.2 g/kg, cloud 0.3,
/// radiation from the parameterisations, the default ocean heat flux.
pub fn jz_forcing(t: f64) -> ColumnForcing {
    ColumnForcing {
        time_s: t,
        lat_deg: 40.5,
        lon_deg: 121.35,
        wind: 5.0,
        t_air: -10.0,
        q_air: 1.2e-3,
        cloud: 0.3,
        sw_down: None,
        lw_down: None,
        ocean_heat_flux: None,
    }
}

/// A domain on a mask of `nx` × `ny` square cells of `cell` m from (`x_west`, `y_south`), a cell
/// being land where `land(x, y)` holds at its centre.
pub fn mask_domain(
    (x_west, y_south): (f64, f64),
    cell: f64,
    (nx, ny): (usize, usize),
    land: impl Fn(f64, f64) -> bool,
) -> Domain {
    let land = (0..nx * ny)
        .map(|k| {
            let x = x_west + ((k % nx) as f64 + 0.5) * cell;
            let y = y_south + ((k / nx) as f64 + 0.5) * cell;
            land(x, y)
        })
        .collect();
    Domain::of_mask(LandMask {
        x_west,
        y_south,
        dx: cell,
        dy: cell,
        nx,
        ny,
        land,
    })
}
