//! The column figures never hang (issue 9): records without layers (zero-layer model, no ice,
//! melt-out), constant series, non-finite values, a single record or none. Before the fix a run
//! with `physics.layers = 0` spun at 100 % CPU forever in the plotting library: Fig. 5 had no
//! points, so its axis went from f64::MAX to f64::MIN. Each call runs on its own thread and the
//! test waits for it with a timeout, so a regression fails instead of hanging CI.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use ice_component::driver::column::Record;
use ice_component::output::figures::{FigureError, write_column_figures};
use ice_component::thermo::column::Fluxes;
use seaice_tests::unique_run_id;

/// A healthy call takes well under a second; the bar is generous for a loaded CI machine.
const LIMIT: Duration = Duration::from_secs(60);

fn records(n: usize, layers: usize, value: impl Fn(usize) -> f64) -> Vec<Record> {
    (0..n)
        .map(|k| {
            let v = value(k);
            Record {
                time_s: 948_674_400.0 + 3600.0 * k as f64,
                h: 0.15 + 1e-3 * v,
                t_surface_c: -5.0 + v,
                t_layers_c: vec![-3.0 + v; layers],
                fluxes: Fluxes {
                    sw_absorbed_surface: 100.0 + v,
                    lw_down: 200.0,
                    lw_up: 250.0 + v,
                    sensible: v,
                    latent: -v,
                    net_surface: -20.0 + v,
                    cond_base: 5.0,
                    ..Fluxes::default()
                },
                dh_top: 0.0,
                dh_bottom: 0.0,
                max_residual: 0.0,
            }
        })
        .collect()
}

/// Writes the figures of `recs` into a fresh directory on another thread; fails the test if that
/// takes longer than [`LIMIT`].
fn write_within_limit(
    tag: &str,
    recs: Vec<Record>,
) -> (PathBuf, Result<Vec<PathBuf>, FigureError>) {
    let dir = std::env::temp_dir().join(unique_run_id(tag));
    std::fs::create_dir_all(&dir).unwrap();
    let (tx, rx) = mpsc::channel();
    let d = dir.clone();
    std::thread::spawn(move || {
        let _ = tx.send(write_column_figures(&d, &recs, 0.97));
    });
    match rx.recv_timeout(LIMIT) {
        Ok(r) => (dir, r),
        Err(_) => panic!("{tag}: the figures took more than {LIMIT:?} (hang)"),
    }
}

/// Width and height of a PNG, and its size in bytes.
fn png(path: &Path) -> (u32, u32, usize) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    (
        u32::from_be_bytes(b[16..20].try_into().unwrap()),
        u32::from_be_bytes(b[20..24].try_into().unwrap()),
        b.len(),
    )
}

/// All three figures written at their sizes.
fn assert_three(tag: &str, dir: &Path, r: Result<Vec<PathBuf>, FigureError>) {
    let paths = r.unwrap_or_else(|e| panic!("{tag}: {e}"));
    assert_eq!(paths.len(), 3, "{tag}");
    for (name, height) in [
        ("fig3_heat_fluxes.png", 420u32),
        ("fig4_net_flux_thickness.png", 840),
        ("fig5_layer_temperatures.png", 420),
    ] {
        let p = dir.join(name);
        assert!(paths.contains(&p), "{tag}: {name} not returned");
        let (w, h, _) = png(&p);
        assert_eq!((w, h), (1000, height), "{tag}: {name}");
    }
}

#[test]
fn records_without_layers_draw_a_no_layers_figure() {
    // The zero-layer model: 49 hourly records, varying fluxes, no layer temperatures.
    let (dir, r) = write_within_limit("fig-zero-layer", records(49, 0, |k| k as f64 * 0.5));
    assert_three("zero-layer", &dir, r);
    // Fig. 5 holds only its title and the note: far fewer bytes than a plotted panel with
    // axes, grid and legend (≈ 40 kB for the JZ20-2 case), but not blank.
    let (_, _, bytes) = png(&dir.join("fig5_layer_temperatures.png"));
    let (_, _, plotted) = png(&dir.join("fig3_heat_fluxes.png"));
    assert!(
        bytes > 2_000 && bytes * 2 < plotted,
        "fig5 {bytes} B, fig3 {plotted} B"
    );
    let _ = std::fs::remove_dir_all(&dir);

    // Layered ice that melts out: layers in the first records only.
    let mut recs = records(49, 10, |k| k as f64 * 0.1);
    for r in &mut recs[20..] {
        r.t_layers_c.clear();
        r.h = 0.0;
    }
    let (dir, r) = write_within_limit("fig-melt-out", recs);
    assert_three("melt-out", &dir, r);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn constant_single_empty_and_non_finite_series_do_not_hang() {
    // Constant in time (no ice at all: every value the same in every record).
    let (dir, r) = write_within_limit("fig-constant", records(49, 10, |_| 0.0));
    assert_three("constant", &dir, r);
    let _ = std::fs::remove_dir_all(&dir);
    // Constant and large: a range [x, x] must be widened relative to x.
    let (dir, r) = write_within_limit("fig-constant-large", records(49, 10, |_| 1e12));
    assert_three("constant 1e12", &dir, r);
    let _ = std::fs::remove_dir_all(&dir);
    // One record (the initial state only) and none at all.
    let (dir, r) = write_within_limit("fig-single", records(1, 10, |_| 0.0));
    assert_three("single record", &dir, r);
    let _ = std::fs::remove_dir_all(&dir);
    let (dir, r) = write_within_limit("fig-none", Vec::new());
    assert_three("no records", &dir, r);
    let _ = std::fs::remove_dir_all(&dir);
    // NaN and ±inf among finite values: left out of the lines.
    let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    let (dir, r) = write_within_limit(
        "fig-non-finite",
        records(49, 10, |k| if k % 7 == 3 { bad[k % 3] } else { k as f64 }),
    );
    assert_three("non-finite values", &dir, r);
    let _ = std::fs::remove_dir_all(&dir);
    // Every value non-finite: panels say there is nothing to plot.
    let (dir, r) = write_within_limit("fig-all-nan", records(49, 10, |_| f64::NAN));
    assert_three("all NaN", &dir, r);
    let _ = std::fs::remove_dir_all(&dir);
    // Finite values whose range overflows (−1e308 … 1e308): an error, not a hang.
    let (dir, r) = write_within_limit(
        "fig-overflow",
        records(49, 10, |k| if k % 2 == 0 { 1e308 } else { -1e308 }),
    );
    let e = r.expect_err("a range wider than f64 can hold");
    assert!(e.message.contains("too wide"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
