//! Particle-steps and pair-steps per second of the full SPH dynamics step (neighbour search,
//! density, limits, velocity gradient, stress update, force, integration) for 10^3-10^6
//! particles on 1 and 2 threads, with the split by stage. Prints Markdown tables.
//!
//! Run: `cargo bench -p ice-component --bench sph_steps`. `SPH_BENCH_N` (comma-separated
//! particle counts, default 1000,8000,10000,100000,1000000) and `SPH_BENCH_THREADS` (default
//! 1,2) narrow the run.
//!
//! The particles sit on a square lattice of 1 km (smoothing length 1 km, the Gaussian cut at
//! 3h: ≈ 14 unordered pairs per particle), jittered by ±10 %, with random velocities of
//! ±0.1 m/s, under a 12 m/s wind and a 0.2 m/s current, at concentration 0.95 so the ice is
//! stressed. Each step is one sub-step of 30 s (below every stability limit), timed stage by
//! stage in the order `Dynamics::step` runs them (the velocity gradient and the stress update
//! share one sweep, so they are timed together). A pair-step is one unordered neighbour pair
//! within the cutoff in one step.

use std::time::Instant;

use ice_component::dynamics::boundary::Domain;
use ice_component::dynamics::forcing::{Sample, Uniform};
use ice_component::dynamics::params::DynParams;
use ice_component::pipeline::{DynReport, Dynamics};
use ice_component::sph::Particles;
use ice_component::sph::density::initialise;

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

fn particles(n: usize, p: &DynParams) -> Particles {
    let side = (n as f64).sqrt().ceil() as usize;
    let d = 1000.0;
    let mut parts = Particles::seed_lattice(0.0, 0.0, side, side, d, 1.0, p.rho_ice, &|_, _| {
        Some((0.3, 0.95))
    });
    parts.retain(&(0..parts.len()).map(|k| k < n).collect::<Vec<_>>());
    let mut s = 11u64;
    for k in 0..parts.len() {
        parts.x[k] += 0.2 * d * (lcg(&mut s) - 0.5);
        parts.y[k] += 0.2 * d * (lcg(&mut s) - 0.5);
        parts.u[k] = 0.2 * (lcg(&mut s) - 0.5);
        parts.v[k] = 0.2 * (lcg(&mut s) - 0.5);
    }
    initialise(&mut parts, p.kernel.build().as_ref());
    parts
}

const STAGES: [&str; 6] = [
    "neighbours (refresh or rebuild)",
    "density",
    "limits",
    "velocity gradient + stress",
    "force",
    "integrate",
];

#[derive(Clone)]
struct Result {
    n: usize,
    threads: usize,
    steps: usize,
    pairs: usize,
    rebuilds: usize,
    seconds: f64,
    stage: [f64; 6],
}

fn bench(n: usize, threads: usize) -> Result {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let params = DynParams::default();
        let mut p = particles(n, &params);
        let mut d = Dynamics::new(params, Domain::open(-1e9, 1e9, -1e9, 1e9)).expect("params");
        let f = Uniform(Sample {
            wind: [12.0, 3.0],
            current: [0.2, 0.0],
            slope: [0.0, 0.0],
        });
        let dt = 30.0;
        let steps = (3_000_000 / n).clamp(3, 200);
        // One warm-up step (allocations, page faults).
        d.step(&mut p, &f, 0.0, dt).expect("step");
        let mut stage = [0.0; 6];
        let mut pairs = 0;
        let rebuilds0 = d.rebuilds();
        let t_all = Instant::now();
        for s in 0..steps {
            let mut rep = DynReport::default();
            let mut t = Instant::now();
            let mut lap = |k: usize, t: &mut Instant| {
                stage[k] += t.elapsed().as_secs_f64();
                *t = Instant::now();
            };
            d.neighbours(&p);
            lap(0, &mut t);
            d.density(&mut p);
            lap(1, &mut t);
            let lim = d.limits(&p);
            assert!(lim.governing().1 >= dt, "bench step above a limit");
            lap(2, &mut t);
            d.velocity_gradient_and_stress(&mut p, dt);
            lap(3, &mut t);
            d.force(&p);
            lap(4, &mut t);
            rep.substeps = 1;
            d.integrate(&mut p, &f, (s + 1) as f64 * dt, dt, &mut rep)
                .expect("integrate");
            lap(5, &mut t);
            pairs += d.pairs.inside();
        }
        let seconds = t_all.elapsed().as_secs_f64();
        std::hint::black_box(&p);
        Result {
            n,
            threads,
            steps,
            pairs,
            rebuilds: d.rebuilds() - rebuilds0,
            seconds,
            stage,
        }
    })
}

fn list(var: &str, default: &[usize]) -> Vec<usize> {
    std::env::var(var)
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| default.to_vec())
}

fn main() {
    let ns = list("SPH_BENCH_N", &[1000, 8000, 10_000, 100_000, 1_000_000]);
    let threads = list("SPH_BENCH_THREADS", &[1, 2]);
    let repeat = list("SPH_BENCH_REPEAT", &[3])[0].max(1);
    // Each configuration runs `repeat` times, interleaved with the others so a burst of load
    // on this shared machine hits all alike; the table keeps the fastest run (the least
    // disturbed) and the spread of the runs.
    let mut results: Vec<(Result, Vec<f64>)> = Vec::new();
    for &n in &ns {
        let mut runs: Vec<Vec<Result>> = vec![Vec::new(); threads.len()];
        for _ in 0..repeat {
            for (ti, &t) in threads.iter().enumerate() {
                let r = bench(n, t);
                eprintln!(
                    "n = {n}, {t} threads: {:.3e} pair-steps/s",
                    r.pairs as f64 / r.seconds
                );
                runs[ti].push(r);
            }
        }
        for rs in runs {
            let rates: Vec<f64> = rs.iter().map(|r| r.pairs as f64 / r.seconds).collect();
            let best = rs
                .into_iter()
                .min_by(|a, b| {
                    (a.seconds / a.steps as f64).total_cmp(&(b.seconds / b.steps as f64))
                })
                .expect("at least one run");
            results.push((best, rates));
        }
    }
    println!(
        "| particles | threads | steps | pairs/particle | rebuilds | particle-steps/s | pair-steps/s (best) | pair-steps/s (all runs) | ns per particle-step | speed-up |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (r, rates) in &results {
        let one = results
            .iter()
            .find(|(o, _)| o.n == r.n && o.threads == 1)
            .map(|(o, _)| o.seconds / o.steps as f64);
        let per_step = r.seconds / r.steps as f64;
        let all: Vec<String> = rates.iter().map(|x| format!("{x:.2e}")).collect();
        println!(
            "| {} | {} | {} | {:.1} | {} | {:.3e} | {:.3e} | {} | {:.0} | {} |",
            r.n,
            r.threads,
            r.steps,
            r.pairs as f64 / (r.steps * r.n) as f64,
            r.rebuilds,
            (r.n * r.steps) as f64 / r.seconds,
            r.pairs as f64 / r.seconds,
            all.join(", "),
            1e9 * r.seconds / (r.n * r.steps) as f64,
            one.map_or("—".to_owned(), |o| format!("{:.2}×", o / per_step)),
        );
    }
    println!();
    println!("Stage split of the fastest run, ns per particle-step:");
    println!();
    print!("| particles | threads |");
    for s in STAGES {
        print!(" {s} |");
    }
    println!();
    println!("|---|---|{}", "---|".repeat(STAGES.len()));
    for (r, _) in &results {
        print!("| {} | {} |", r.n, r.threads);
        for s in r.stage {
            print!(" {:.0} |", 1e9 * s / (r.n * r.steps) as f64);
        }
        println!();
    }
}
