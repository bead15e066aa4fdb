//! A 1-D pile-up of ice pushed by an onshore wind onto a straight coast, and its analytic
//! steady state (PHYSICS.md §4, issue 13).
//!
//! **Set-up.** A channel `NY` km wide between free-slip land walls, ice `NX` km long (particles
//! on a 1-km lattice, h0 = 0.1 m, N0 = 0.9) with its downwind edge 4 km from a coast across the
//! channel at x = `X_WALL`. A wind U blows along the channel, either from the start (sudden) or
//! rising linearly over `RAMP_S` (ramped). Land bands are 6 km thick, twice the support of the
//! default kernel at the seeding smoothing length, so no particle's kernel reaches past them.
//!
//! **Reference** (independent of the model: a quadrature of the balance, below). At rest the
//! water drag and Coriolis vanish, and the vertically integrated stress S = N h |σ_xx| balances
//! the wind stress along the pack, dS/dξ = τ_a = N ρ_a c_a U² (ξ measured from the upwind edge,
//! where S = 0). Ice yields only where the load exceeds the strength it has:
//! - where S ≤ S_y(M0) the ice is as seeded (held elastically, below yield);
//! - beyond, the ice has compacted until its strength equals the load, S_y(M) = S, with
//!   S_y = N h σ_c P* exp(−C(1 − N)) and σ_c = (3 + sin φ)/2 the confined (uniaxial-strain)
//!   strength factor of the yield surface (`rheology.rs`): first by closing leads at h = h0
//!   (N from N0 up to N_max), then by ridging at N = N_max (h = S/(N_max σ_c P*)).
//!
//! The pack length follows from mass: ∫ ρ N h dξ over the pack equals the seeded mass.

#![allow(dead_code)]

use ice_component::dynamics::boundary::Domain;
use ice_component::dynamics::forcing::{DynForcing, Sample};
use ice_component::dynamics::params::DynParams;
use ice_component::pipeline::Dynamics;
use ice_component::sph::Particles;
use ice_component::sph::density::initialise;

/// Lattice spacing of the seeded ice, m.
pub const D: f64 = 1000.0;
/// Seeded ice columns (along the channel) and rows (across it).
pub const NX: usize = 36;
/// Rows across the channel.
pub const NY: usize = 8;
/// Seeded thickness, m, and concentration.
pub const H0: f64 = 0.1;
/// Seeded concentration.
pub const N0: f64 = 0.9;
/// The coast's face across the channel, m (the ice's downwind edge is at NX·D).
pub const X_WALL: f64 = NX as f64 * D + 4000.0;
/// Time over which a ramped wind rises to its full speed, s.
pub const RAMP_S: f64 = 12.0 * 3600.0;
/// Model step, s (sub-cycled to the limits).
pub const DT: f64 = 300.0;

/// The parameters of the pile-up runs: the defaults with free-slip coasts (the 1-D balance has
/// no friction at the channel's sides).
pub fn params() -> DynParams {
    DynParams {
        coast_slip: 1.0,
        ..DynParams::default()
    }
}

/// An onshore wind, sudden or ramped.
#[derive(Clone, Copy, Debug)]
pub struct Wind {
    /// Full speed, m/s (blowing toward +x).
    pub speed: f64,
    /// Rising linearly over [`RAMP_S`] rather than from the start.
    pub ramped: bool,
}

impl Wind {
    /// Speed at time t, m/s.
    pub fn at(&self, t: f64) -> f64 {
        if self.ramped {
            self.speed * (t / RAMP_S).min(1.0)
        } else {
            self.speed
        }
    }
}

impl DynForcing for Wind {
    fn sample(&self, _: f64, _: f64, t: f64) -> Option<Sample> {
        Some(Sample {
            wind: [self.at(t), 0.0],
            ..Sample::default()
        })
    }
}

/// The channel's mask: cells of 500 m, land across the channel from [`X_WALL`] and along both
/// sides outside 0 ≤ y ≤ NY·D, in bands 6 km thick; the west edge (upwind) is open.
pub fn domain() -> Domain {
    let c = 500.0;
    let band = 6000.0;
    let x_west = -10_000.0;
    let y_south = -band;
    let nx = ((X_WALL + band - x_west) / c).round() as usize;
    let ny = ((NY as f64 * D + 2.0 * band) / c).round() as usize;
    super::mask_domain((x_west, y_south), c, (nx, ny), |x, y| {
        x > X_WALL || y < 0.0 || y > NY as f64 * D
    })
}

/// The seeded ice: particles at the centres of a 1-km lattice filling 0 ≤ x ≤ NX·D,
/// 0 ≤ y ≤ NY·D.
pub fn seed(p: &DynParams) -> Particles {
    let mut parts =
        Particles::seed_lattice(0.5 * D, 0.5 * D, NX, NY, D, 1.0, p.rho_ice, &|_, _| {
            Some((H0, N0))
        });
    initialise(&mut parts, p.kernel.build().as_ref());
    parts
}

/// Analytic free drift (PHYSICS.md §4): |u|² = [−B² + √(B⁴ + 4A²τ²)]/(2A²), A = ρ_w c_w,
/// B = ρ_i h f, turned clockwise from the wind by atan(B/(A|u|)): (speed m/s, angle rad).
pub fn free_drift(p: &DynParams, wind: f64, h: f64) -> (f64, f64) {
    let tau = p.rho_air * p.c_air * wind * wind;
    let a = p.rho_water * p.c_water;
    let b = p.rho_ice * h * p.coriolis;
    let u2 = (-b * b + (b.powi(4) + 4.0 * a * a * tau * tau).sqrt()) / (2.0 * a * a);
    let u = u2.sqrt();
    (u, (b / (a * u)).atan())
}

/// σ_c P*, Pa: the confined (uniaxial-strain) strength factor (3 + sin φ)/2 of the yield
/// surface times P*.
pub fn confined_factor(p: &DynParams) -> f64 {
    0.5 * (3.0 + p.friction_angle_deg.to_radians().sin()) * p.p_star
}

/// The confined strength of ice of concentration `n` and thickness `h` (m),
/// S_y = N h σ_c P* exp(−C(1 − N)), N/m.
pub fn confined_strength(p: &DynParams, n: f64, h: f64) -> f64 {
    n * h * confined_factor(p) * (-p.c_strength * (1.0 - n)).exp()
}

/// The analytic steady pack: `xi` distances from the upwind edge (m) with the concentration,
/// thickness and load there, and the pack length (m).
#[derive(Clone, Debug)]
pub struct Reference {
    /// Sample points ξ from the upwind edge, m (uniform, fine).
    pub xi: Vec<f64>,
    /// Concentration at each.
    pub conc: Vec<f64>,
    /// Thickness h at each, m.
    pub thickness: Vec<f64>,
    /// Load S = N h |σ_xx| at each, N/m: the wind stress integrated from the upwind edge.
    pub load: Vec<f64>,
    /// Pack length, m.
    pub length: f64,
}

impl Reference {
    /// The steady state under wind `u` m/s for parameters `p` (see the module's doc): the load
    /// S is marched from the upwind edge with dS = N τ0 dξ, the state (N, h) at each load found
    /// from the strength, and the mass summed until it equals the seeded mass (per unit width,
    /// ρ N0 h0 NX·D). Steps of 1 m: the profile is smooth on that scale, and the midpoint rule's
    /// error is far below the 10 % tolerance.
    pub fn new(p: &DynParams, u: f64) -> Reference {
        let tau0 = p.rho_air * p.c_air * u * u;
        let sc = confined_factor(p);
        let strength = |n: f64, h: f64| confined_strength(p, n, h);
        let s_seeded = strength(N0, H0);
        let s_closed = strength(p.n_max, H0);
        // (N, h) carrying load s.
        let state = |s: f64| -> (f64, f64) {
            if s <= s_seeded {
                (N0, H0)
            } else if s <= s_closed {
                let (mut lo, mut hi) = (N0, p.n_max);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if strength(mid, H0) < s {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                (0.5 * (lo + hi), H0)
            } else {
                (p.n_max, s / (p.n_max * sc))
            }
        };
        let target = N0 * H0 * NX as f64 * D; // ice volume per unit width, m²
        let dxi = 1.0;
        let (mut xi, mut s, mut vol) = (0.0, 0.0, 0.0);
        let mut r = Reference {
            xi: Vec::new(),
            conc: Vec::new(),
            thickness: Vec::new(),
            load: Vec::new(),
            length: 0.0,
        };
        while vol < target {
            // Midpoint: the state half a step on.
            let (n, _) = state(s);
            let s_mid = s + 0.5 * dxi * n * tau0;
            let (n, h) = state(s_mid);
            r.xi.push(xi + 0.5 * dxi);
            r.conc.push(n);
            r.thickness.push(h);
            r.load.push(s_mid);
            let step = dxi.min((target - vol) / (n * h));
            vol += n * h * step;
            s += n * tau0 * step;
            xi += step;
        }
        r.length = xi;
        r
    }

    /// (N, h) at distance `xi` from the upwind edge (the nearest sample).
    pub fn at(&self, xi: f64) -> (f64, f64) {
        let k = self.sample(xi);
        (self.conc[k], self.thickness[k])
    }

    /// The load S at distance `xi` from the upwind edge (the nearest sample), N/m.
    pub fn load_at(&self, xi: f64) -> f64 {
        self.load[self.sample(xi)]
    }

    /// The sample nearest `xi`.
    fn sample(&self, xi: f64) -> usize {
        ((xi - 0.5).round().max(0.0) as usize).min(self.xi.len() - 1)
    }
}

/// What a pile-up run ended with, and the largest speeds it saw.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Final particles.
    pub parts: Particles,
    /// Largest ratio of a particle's speed to the free drift at its thickness and the wind of
    /// the moment, over the run.
    pub max_speed_ratio: f64,
    /// Largest particle speed over the last 12 h, m/s.
    pub settled_speed: f64,
    /// Mass at the start and the end, kg.
    pub mass: (f64, f64),
}

/// Runs the pile-up for `days` after the wind has reached full speed.
pub fn run(p: &DynParams, wind: Wind, days: f64) -> Outcome {
    let domain = domain();
    let mut parts = seed(p);
    let m0 = parts.total_mass();
    let mut dynamics = Dynamics::new(p.clone(), domain.clone()).expect("valid parameters");
    let total = days * 86_400.0 + if wind.ramped { RAMP_S } else { 0.0 };
    let steps = (total / DT).round() as usize;
    let last_12h = steps - (12.0 * 3600.0 / DT) as usize;
    let (mut ratio, mut settled) = (0.0_f64, 0.0_f64);
    for s in 0..steps {
        let t = s as f64 * DT;
        let r = dynamics
            .step(&mut parts, &wind, t, DT)
            .expect("pile-up step");
        assert_eq!(r.outflow_particles, 0, "ice left the channel");
        let u_wind = wind.at(t + DT);
        for k in 0..parts.len() {
            assert!(!domain.is_land(parts.x[k], parts.y[k]), "particle on land");
            let speed = parts.u[k].hypot(parts.v[k]);
            let fd = free_drift(p, u_wind, parts.thickness[k]).0;
            if fd > 0.0 {
                ratio = ratio.max(speed / fd);
            }
            if s >= last_12h {
                settled = settled.max(speed);
            }
        }
    }
    Outcome {
        max_speed_ratio: ratio,
        settled_speed: settled,
        mass: (m0, parts.total_mass()),
        parts,
    }
}

/// The comparison of a run's final pack with the reference.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// Pack length, model and reference, m.
    pub length: (f64, f64),
    /// Largest relative error of the profile — the mean N h of the particles in each 1-km bin
    /// along the channel, all rows, against the reference's mean over the same particles'
    /// positions — outside the edge zone.
    pub nh_error: f64,
    /// Where that error is (the bin's distance from the coast, m) and (model, reference) N h.
    pub nh_worst: (f64, f64, f64),
    /// The same largest error over the bins beyond the first kilometre from the coast.
    pub nh_error_beyond_wall: f64,
    /// Largest relative error of one particle's N h against the reference at its position
    /// (particle-scale scatter), outside the edge zone.
    pub particle_error: f64,
    /// Mean N h of the particles within 2 km of the coast, model and reference, m.
    pub wall_nh: (f64, f64),
    /// The load the particles within 2 km of the coast carry, Σ −N h σ_xx (compression
    /// positive), against the reference's load at their positions (the wind stress integrated
    /// over the pack upwind of each): the momentum balance at the coast. NaN if no particle
    /// is within 2 km of the coast.
    pub wall_load: f64,
    /// The same load against the confined strength those particles have,
    /// Σ N h σ_c P* exp(−C(1 − N)), the strength of the uniaxial-strain corner the reference's
    /// ridged ice holds: 1 where the coast ice is at that corner; below 1 where it holds less
    /// σ_xx (e.g. on the flat part of the mean-stress cap) and so is thicker for its load.
    pub wall_confined: f64,
    /// Largest relative deviation of a row's mean N h from the mean across the rows, over
    /// 2-km bins along the pack (outside the edge zone).
    pub across: f64,
}

/// Compares the final pack of `o` with `r`, for the parameters `q` it ran with (their
/// strength). The pack's upwind edge is the westmost particle
/// plus half a seeded spacing (the area it stands for). Particles within two smoothing lengths
/// of that edge are left out of the profile comparison: there the SPH sum of eq. 15 falls off
/// over the kernel's width, a resolution effect at a free edge, not an error in the balance.
pub fn compare(o: &Outcome, r: &Reference, q: &DynParams) -> Comparison {
    let p = &o.parts;
    let (mut load, mut load_ref, mut strength) = (0.0, 0.0, 0.0);
    let x_min = p.x.iter().copied().fold(f64::INFINITY, f64::min);
    let edge = x_min - 0.5 * D;
    let length = X_WALL - edge;
    let sml = p.sml.iter().copied().fold(0.0, f64::max);
    let mut err: f64 = 0.0;
    let mut worst = (0.0, 0.0, 0.0);
    let mut particle_error: f64 = 0.0;
    let mut profile = vec![(0.0, 0.0); (length / 1000.0).ceil() as usize + 1];
    let (mut wall, mut wall_ref, mut wall_n) = (0.0, 0.0, 0);
    let bins = ((length / 2000.0).ceil() as usize).max(1);
    let mut rows = vec![vec![(0.0, 0usize); NY]; bins];
    for k in 0..p.len() {
        let nh = p.conc[k] * p.thickness[k];
        // The reference is placed by its own length from the coast, so a pack of the wrong
        // length shows as a profile error too.
        let xi = r.length - (X_WALL - p.x[k]);
        let (rn, rh) = r.at(xi.max(0.0));
        let rnh = rn * rh;
        if X_WALL - p.x[k] < 2000.0 {
            wall += nh;
            wall_ref += rnh;
            wall_n += 1;
            load -= nh * p.stress[k][0];
            load_ref += r.load_at(xi.max(0.0));
            strength += confined_strength(q, p.conc[k], p.thickness[k]);
        }
        if p.x[k] - x_min < 2.0 * sml {
            continue;
        }
        particle_error = particle_error.max((nh / rnh - 1.0).abs());
        let bin = (((X_WALL - p.x[k]) / 1000.0) as usize).min(profile.len() - 1);
        profile[bin].0 += nh;
        profile[bin].1 += rnh;
        let b = (((X_WALL - p.x[k]) / 2000.0) as usize).min(bins - 1);
        let row = ((p.y[k] / D).floor().max(0.0) as usize).min(NY - 1);
        rows[b][row].0 += nh;
        rows[b][row].1 += 1;
    }
    let mut beyond: f64 = 0.0;
    for (b, (m, r)) in profile.iter().enumerate() {
        if *r > 0.0 {
            let e = (m / r - 1.0).abs();
            if b > 0 {
                beyond = beyond.max(e);
            }
            if e > err {
                err = e;
                worst = ((b as f64 + 0.5) * 1000.0, *m, *r);
            }
        }
    }
    let mut across: f64 = 0.0;
    for b in &rows {
        let means: Vec<f64> = b
            .iter()
            .filter(|c| c.1 > 0)
            .map(|c| c.0 / c.1 as f64)
            .collect();
        if means.len() < NY {
            continue;
        }
        let avg = means.iter().sum::<f64>() / means.len() as f64;
        for m in means {
            across = across.max((m / avg - 1.0).abs());
        }
    }
    Comparison {
        length: (length, r.length),
        nh_error: err,
        nh_worst: worst,
        nh_error_beyond_wall: beyond,
        particle_error,
        wall_nh: (wall / wall_n.max(1) as f64, wall_ref / wall_n.max(1) as f64),
        wall_load: load / load_ref,
        wall_confined: load / strength,
        across,
    }
}
