//! Column-steps per second of the thermodynamics for the zero-layer model and 1, 10 and 20
//! layers, on one thread and with rayon over 10^5 columns.
//!
//! Run: `cargo bench -p ice-component --bench column_steps` (prints a Markdown table).
//! `COLUMN_BENCH_N` (columns, default 10^5) and `COLUMN_BENCH_LAYERS` (one of 0, 1, 10, 20) narrow
//! the run, e.g. for repeatable instruction counts:
//! `COLUMN_BENCH_N=2000 COLUMN_BENCH_LAYERS=10 RAYON_NUM_THREADS=1 valgrind --tool=callgrind <bench binary>`.
//! Each column is a JZ20-2-like winter column (0.2 m, S = 5 ppt) under a cold night and a sunny
//! noon in turn, dt = 600 s; every column gets slightly different forcing so no two are equal.

use std::time::Instant;

use ice_component::thermo::column::{Column, ColumnForcing, step};
use ice_component::thermo::params::ThermoParams;
use rayon::prelude::*;

/// Columns per run; `COLUMN_BENCH_N` overrides it (e.g. for instruction counts under callgrind).
fn n_columns() -> usize {
    std::env::var("COLUMN_BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100_000)
}
const STEPS: usize = 6;

fn forcing(k: usize, i: usize) -> ColumnForcing {
    let noon = k % 2 == 1;
    ColumnForcing {
        time_s: 948_674_400.0 + 600.0 * k as f64,
        lat_deg: 40.5,
        lon_deg: 121.35,
        wind: 4.0 + (i % 7) as f64,
        t_air: -12.0 + (i % 11) as f64 * 0.5,
        q_air: 1.0e-3,
        cloud: 0.3,
        sw_down: Some(if noon { 350.0 } else { 0.0 }),
        lw_down: None,
        ocean_heat_flux: None,
    }
}

fn mean_iterations(p: &ThermoParams) -> f64 {
    let mut cols: Vec<Column> = (0..1000)
        .map(|i| Column::linear(p, 0.2 + 1e-6 * i as f64, -8.0))
        .collect();
    let mut it = 0usize;
    for k in 0..STEPS {
        for (i, c) in cols.iter_mut().enumerate() {
            it += step(p, c, &forcing(k, i), 600.0)
                .expect("column step")
                .iterations;
        }
    }
    it as f64 / (1000 * STEPS) as f64
}

fn run(p: &ThermoParams, parallel: bool) -> f64 {
    let n = n_columns();
    let mut cols: Vec<Column> = (0..n)
        .map(|i| Column::linear(p, 0.2 + 1e-6 * i as f64, -8.0))
        .collect();
    let t0 = Instant::now();
    for k in 0..STEPS {
        if parallel {
            cols.par_iter_mut().enumerate().for_each(|(i, c)| {
                step(p, c, &forcing(k, i), 600.0).expect("column step");
            });
        } else {
            for (i, c) in cols.iter_mut().enumerate() {
                step(p, c, &forcing(k, i), 600.0).expect("column step");
            }
        }
    }
    let dt = t0.elapsed().as_secs_f64();
    std::hint::black_box(&cols);
    (n * STEPS) as f64 / dt
}

fn main() {
    let threads = rayon::current_num_threads();
    println!(
        "| model | 1 thread (column-steps/s) | rayon, {threads} threads (column-steps/s) | speed-up | mean iterations |"
    );
    println!("|---|---|---|---|---|");
    let only: Option<usize> = std::env::var("COLUMN_BENCH_LAYERS")
        .ok()
        .and_then(|v| v.parse().ok());
    for layers in [0usize, 1, 10, 20]
        .into_iter()
        .filter(|l| only.is_none_or(|o| o == *l))
    {
        let p = ThermoParams {
            layers,
            ..ThermoParams::default()
        };
        let one = run(&p, false);
        let par = run(&p, true);
        let name = if layers == 0 {
            "zero-layer".to_owned()
        } else {
            format!("{layers} layers")
        };
        println!(
            "| {name} | {one:.3e} | {par:.3e} | {:.2}× | {:.1} |",
            par / one,
            mean_iterations(&p)
        );
    }
}
