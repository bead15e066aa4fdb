//! Verification of the SPH dynamics against analytic solutions and conservation laws
//! (PHYSICS.md §4): free drift, rigid advection, conservation of mass and momentum, a 1-D
//! pile-up against a wall, and bit-identical results on 1 and 2 threads.

use ice_component::dynamics::boundary::Domain;
use ice_component::dynamics::forcing::{Sample, Uniform};
use ice_component::dynamics::momentum::{internal_acceleration, stress_over_m2};
use ice_component::dynamics::params::DynParams;
use ice_component::pipeline::Dynamics;
use ice_component::sph::Particles;
use ice_component::sph::density::initialise;

mod common;

use common::pile_up::free_drift;

/// A square patch of nx × ny particles of spacing `d` m, thickness h, concentration n.
fn patch(nx: usize, ny: usize, d: f64, h: f64, n: f64, p: &DynParams) -> Particles {
    patch_sml(nx, ny, d, 1.0, h, n, p)
}

/// As [`patch`] with smoothing length `sml` · d.
fn patch_sml(nx: usize, ny: usize, d: f64, sml: f64, h: f64, n: f64, p: &DynParams) -> Particles {
    let mut parts =
        Particles::seed_lattice(0.0, 0.0, nx, ny, d, sml, p.rho_ice, &|_, _| Some((h, n)));
    initialise(&mut parts, p.kernel.build().as_ref());
    parts
}

fn big_open_domain() -> Domain {
    Domain::open(-1e9, 1e9, -1e9, 1e9)
}

/// Free drift: a 6×6 patch under a steady uniform wind, no current, run 6 days with 600 s steps
/// (≥ 20 drag time scales and 8 inertial periods, so the inertial oscillation has decayed below
/// 1e-4): speed and turning angle within 1 % of the analytic values for winds 5-20 m/s and
/// thicknesses 0.1-2 m. The discrete steady state of the implicit scheme is the analytic one,
/// so the residual error measures only the decay of the transient.
#[test]
fn free_drift_matches_the_analytic_speed_and_turning_angle() {
    let params = DynParams::default();
    let mut worst: (f64, f64) = (0.0, 0.0);
    for wind in [5.0, 10.0, 20.0] {
        for h in [0.1, 0.5, 2.0] {
            let mut parts = patch(6, 6, 2000.0, h, 0.9, &params);
            let mut dynamics = Dynamics::new(params.clone(), big_open_domain()).unwrap();
            // Wind from the south-west, toward the north-east.
            let dir = 45f64.to_radians();
            let f = Uniform(Sample {
                wind: [wind * dir.sin(), wind * dir.cos()],
                ..Sample::default()
            });
            let steps = 6 * 144;
            for s in 0..steps {
                dynamics
                    .step(&mut parts, &f, s as f64 * 600.0, 600.0)
                    .unwrap();
            }
            let (u_exact, angle_exact) = free_drift(&params, wind, h);
            for k in 0..parts.len() {
                let speed = parts.u[k].hypot(parts.v[k]);
                // Bearing of the drift (clockwise from north) minus that of the wind.
                let bearing = parts.u[k].atan2(parts.v[k]);
                let turn = bearing - dir;
                let e_speed = (speed / u_exact - 1.0).abs();
                let e_angle = (turn / angle_exact - 1.0).abs();
                worst = (worst.0.max(e_speed), worst.1.max(e_angle));
                assert!(
                    e_speed < 0.01,
                    "wind {wind} h {h}: speed {speed} vs {u_exact} ({e_speed:.2e})"
                );
                assert!(
                    e_angle < 0.01,
                    "wind {wind} h {h}: turning {turn} vs {angle_exact} rad ({e_angle:.2e})"
                );
            }
        }
    }
    eprintln!(
        "free drift: worst relative error speed {:.2e}, angle {:.2e}",
        worst.0, worst.1
    );
}

/// Without Coriolis the free-drift speed is √(ρ_a c_a/(ρ_w c_w)) of the wind: 2.774 %.
#[test]
fn free_drift_without_coriolis_is_2_774_percent_of_the_wind() {
    let params = DynParams {
        coriolis: 0.0,
        ..DynParams::default()
    };
    let mut parts = patch(3, 3, 2000.0, 0.3, 0.9, &params);
    let mut dynamics = Dynamics::new(params.clone(), big_open_domain()).unwrap();
    let f = Uniform(Sample {
        wind: [10.0, 0.0],
        ..Sample::default()
    });
    for s in 0..2000 {
        dynamics
            .step(&mut parts, &f, s as f64 * 300.0, 300.0)
            .unwrap();
    }
    let ratio = parts.u[4] / 10.0;
    assert!((ratio - 0.02774).abs() < 1e-5, "ratio {ratio}");
    assert_eq!(parts.v[4], 0.0);
}

/// A uniform current with no wind carries a uniform ice field rigidly: every particle moves by
/// the same displacement (to 1e-8 m after 24 h and 35 km: round-off, which the elastic moduli
/// multiply — 1.4e-9 m with the default 1e6 Pa, below 1e-9 with the 1e5 Pa of before), no stress appears, thickness and concentration
/// stay as they were (to 1e-12 relative: only round-off of r_i − r_j changes). The smoothing
/// length is 1.1 Δ so that no lattice distance sits on the 3h cut of the Gaussian (at h = Δ the
/// neighbours at exactly 3Δ flip in and out with round-off and move M by ~1e-7).
#[test]
fn uniform_current_advects_the_ice_rigidly() {
    let params = DynParams::default();
    let mut parts = patch_sml(12, 12, 2000.0, 1.1, 0.3, 0.95, &params);
    let x0 = parts.x.clone();
    let y0 = parts.y.clone();
    let h0 = parts.thickness.clone();
    let n0 = {
        let mut d = Dynamics::new(params.clone(), big_open_domain()).unwrap();
        d.neighbours(&parts);
        let mut p2 = parts.clone();
        d.density(&mut p2);
        p2.conc
    };
    let mut dynamics = Dynamics::new(params.clone(), big_open_domain()).unwrap();
    let f = Uniform(Sample {
        current: [0.4, -0.3],
        ..Sample::default()
    });
    for s in 0..144 {
        dynamics
            .step(&mut parts, &f, s as f64 * 600.0, 600.0)
            .unwrap();
    }
    let (dx0, dy0) = (parts.x[0] - x0[0], parts.y[0] - y0[0]);
    assert!(dx0 > 20_000.0, "moved {dx0} m");
    for k in 0..parts.len() {
        let (ex, ey) = ((parts.x[k] - x0[k]) - dx0, (parts.y[k] - y0[k]) - dy0);
        assert!(
            ex.abs() < 1e-8 && ey.abs() < 1e-8,
            "particle {k}: off by ({ex:e}, {ey:e}) m"
        );
        assert!(
            parts.stress[k].iter().all(|s| s.abs() < 1e-9),
            "{:?}",
            parts.stress[k]
        );
        assert!((parts.thickness[k] / h0[k] - 1.0).abs() < 1e-12);
        assert!(
            (parts.conc[k] / n0[k] - 1.0).abs() < 1e-12,
            "particle {k}: N {} vs {}, h {} sml {} vs {}",
            parts.conc[k],
            n0[k],
            parts.thickness[k],
            parts.sml[k],
            parts.sml0[k]
        );
    }
}

/// Deterministic pseudo-random numbers in [0, 1) (a 64-bit LCG), for perturbed lattices.
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// A perturbed patch with random velocities, thicknesses and stresses: the internal forces sum
/// to zero to round-off (|Σ m a| ≤ 1e-13 Σ |m a|), because each pair's force is computed once
/// and applied with opposite signs. With round kernels, and with ellipses of random shapes
/// (axis ratios up to 3, any orientation; `sml_aspect_max` = 3): the same pair application
/// through the shaped pair list (what this checks is the pair sweep, not the kernel, whose
/// ∇_j W = −∇_i W holds by the one stored gradient per pair).
#[test]
fn internal_forces_sum_to_zero() {
    internal_forces_sum_to_zero_with(1.0);
    internal_forces_sum_to_zero_with(3.0);
}

fn internal_forces_sum_to_zero_with(aspect: f64) {
    let params = DynParams {
        sml_aspect_max: aspect,
        ..DynParams::default()
    };
    let mut parts = patch(20, 20, 1000.0, 0.3, 0.9, &params);
    let mut rng = 7u64;
    for k in 0..parts.len() {
        parts.x[k] += 300.0 * (lcg(&mut rng) - 0.5);
        parts.y[k] += 300.0 * (lcg(&mut rng) - 0.5);
        parts.u[k] = 0.3 * (lcg(&mut rng) - 0.5);
        parts.v[k] = 0.3 * (lcg(&mut rng) - 0.5);
        parts.thickness[k] = 0.1 + 0.5 * lcg(&mut rng);
        if aspect > 1.0 {
            // Axes √μ and 1/√μ at angle θ.
            let (mu, th) = (1.0 + (aspect - 1.0) * lcg(&mut rng), 3.2 * lcg(&mut rng));
            parts.shape[k] = ice_component::sph::shape::along(mu.sqrt(), th);
        }
    }
    let mut d = Dynamics::new(params.clone(), big_open_domain()).unwrap();
    d.neighbours(&parts);
    d.density(&mut parts);
    let yielding = d.velocity_gradient_and_stress(&mut parts, 600.0);
    assert!(
        parts.stress.iter().any(|s| s[0].abs() > 1.0),
        "stresses are not trivial"
    );
    let (mut acc, mut scratch) = (Vec::new(), Vec::new());
    let sm: Vec<[f64; 3]> = (0..parts.len())
        .map(|k| {
            stress_over_m2(
                parts.conc[k],
                parts.thickness[k],
                parts.dens[k],
                parts.stress[k],
            )
        })
        .collect();
    internal_acceleration(&parts, &d.pairs, &sm, 0.0, &mut acc, &mut scratch);
    let (mut sx, mut sy, mut scale) = (0.0, 0.0, 0.0);
    for (m, a) in parts.mass.iter().zip(&acc) {
        sx += m * a[0];
        sy += m * a[1];
        scale += m * a[0].hypot(a[1]);
    }
    eprintln!("Σ m a = ({sx:e}, {sy:e}) N against Σ|m a| = {scale:e} N; {yielding} yielding");
    assert!(scale > 0.0);
    assert!(sx.abs().max(sy.abs()) <= 1e-13 * scale);
}

/// Mass is conserved to round-off, minus what leaves through the open boundary: a patch blown
/// across the domain's east edge.
#[test]
fn mass_is_conserved_minus_outflow() {
    let params = DynParams::default();
    let mut parts = patch(15, 15, 1000.0, 0.3, 0.9, &params);
    let m0 = parts.total_mass();
    let mut d = Dynamics::new(params.clone(), Domain::open(-5e3, 20e3, -5e3, 20e3)).unwrap();
    let f = Uniform(Sample {
        wind: [20.0, 0.0],
        current: [0.3, 0.0],
        ..Sample::default()
    });
    let mut outflow = 0.0;
    let mut removed = 0;
    for s in 0..24 {
        let r = d.step(&mut parts, &f, s as f64 * 600.0, 600.0).unwrap();
        outflow += r.outflow_mass;
        removed += r.outflow_particles;
    }
    assert!(
        removed > 0 && !parts.is_empty(),
        "{removed} removed, {} left",
        parts.len()
    );
    let residual = (parts.total_mass() + outflow - m0) / m0;
    eprintln!("mass residual {residual:e} with {removed} particles out");
    assert!(residual.abs() < 1e-14);
}

/// 1-D pile-up: ice 0.1 m thick, concentration 0.9, in a channel 40 km long with land east
/// of x = 40 km, free-slip walls along the channel (periodic-like: land rows north and south),
/// a steady 15 m/s onshore wind, 4 days. Checks: mass conserved to round-off, no particle ever
/// in land, the ice near the wall thickens, the profile is steady (the maximum thickness
/// changes by < 2 % over the last 12 h) and bounded by the strength: the compressive mean
/// stress never exceeds σ_P = P* exp(−C(1−N)) (the yield cap), and the wall thickness is at
/// least what the strength needs to hold the wind stress over the fetch L (the compacted ice's
/// extent),
/// h_wall ≥ τ_a L / (N σ_max) with σ_max = σ_P (1 + sin φ) + c cos φ the largest |σ_xx| the
/// yield surface allows.
#[test]
fn pile_up_against_a_wall_is_conservative_bounded_and_steady() {
    let params = DynParams {
        coast_slip: 1.0,
        ..DynParams::default()
    };
    let d = 1000.0;
    let (nx, ny) = (36usize, 10usize);
    // Mask cells of 1 km: land from x = 40 km and on the rows below y = 0 and above y = 10 km.
    let (mnx, mny) = (44usize, 14usize);
    let corner = (-2.0 * d - 0.5 * d, -2.0 * d - 0.5 * d);
    let domain = common::mask_domain(corner, d, (mnx, mny), |x, y| {
        x > 39_500.0 || !(-1000.0..=10_000.0).contains(&y)
    });
    let mut parts = Particles::seed_lattice(0.0, 0.0, nx, ny, d, 1.0, params.rho_ice, &|_, _| {
        Some((0.1, 0.9))
    });
    initialise(&mut parts, params.kernel.build().as_ref());
    let m0 = parts.total_mass();
    let mut dynamics = Dynamics::new(params.clone(), domain.clone()).unwrap();
    let wind = 15.0;
    let f = Uniform(Sample {
        wind: [wind, 0.0],
        ..Sample::default()
    });
    let dt = 300.0;
    let steps = 4 * 288;
    let mut h_max_history = Vec::new();
    for s in 0..steps {
        let r = dynamics.step(&mut parts, &f, s as f64 * dt, dt).unwrap();
        assert_eq!(r.outflow_particles, 0);
        for k in 0..parts.len() {
            assert!(
                !domain.is_land(parts.x[k], parts.y[k]),
                "particle {k} on land"
            );
        }
        let sp = params.p_star;
        for k in 0..parts.len() {
            let p_mean = 0.5 * (parts.stress[k][0] + parts.stress[k][1]);
            let cap = sp * (-params.c_strength * (1.0 - parts.conc[k])).exp();
            assert!(-p_mean <= cap * (1.0 + 1e-12), "compression above strength");
        }
        h_max_history.push(parts.thickness.iter().copied().fold(0.0, f64::max));
    }
    assert!((parts.total_mass() / m0 - 1.0).abs() < 1e-14);
    let h_wall = h_max_history[steps - 1];
    let h_before = h_max_history[steps - 1 - 144];
    eprintln!("pile-up: h_max {h_wall:.3} m (12 h earlier {h_before:.3} m)");
    assert!(h_wall > 0.12, "no thickening: {h_wall}");
    assert!((h_wall / h_before - 1.0).abs() < 0.02, "not steady");
    let tau = params.rho_air * params.c_air * wind * wind;
    let (sin_phi, cos_phi) = params.friction_angle_deg.to_radians().sin_cos();
    let sigma_p = params.p_star;
    let cohesion = sigma_p * (1.0 - sin_phi) / (2.0 * cos_phi);
    let sigma_max = sigma_p * (1.0 + sin_phi) + cohesion * cos_phi;
    // The fetch is the ice's extent along the channel once it has compacted.
    let x_lo = parts.x.iter().copied().fold(f64::MAX, f64::min);
    let x_hi = parts.x.iter().copied().fold(f64::MIN, f64::max);
    let fetch = x_hi - x_lo + d;
    let mut profile = vec![(0.0, 0usize); 40];
    for k in 0..parts.len() {
        let b = ((parts.x[k] / 1000.0).floor().max(0.0) as usize).min(39);
        profile[b].0 += parts.thickness[k];
        profile[b].1 += 1;
    }
    let prof: Vec<String> = profile
        .iter()
        .enumerate()
        .filter(|(_, p)| p.1 > 0)
        .map(|(b, p)| format!("{b}:{:.3}", p.0 / p.1 as f64))
        .collect();
    eprintln!(
        "pile-up: fetch {fetch:.0} m; mean thickness per km: {}",
        prof.join(" ")
    );
    let h_needed = tau * fetch / sigma_max;
    eprintln!("pile-up: strength needs h_wall ≥ {h_needed:.3} m");
    assert!(h_wall >= h_needed, "{h_wall} < {h_needed}");
}

/// The same run on 1 and on 2 threads gives bit-identical particles (a compressing patch with
/// active stresses, coasts and a tide).
#[test]
fn one_and_two_threads_give_identical_bits() {
    one_and_two_threads_give_identical_bits_with(1.0);
    one_and_two_threads_give_identical_bits_with(3.0);
}

/// [`one_and_two_threads_give_identical_bits`] with kernels of axis ratio up to `aspect`.
fn one_and_two_threads_give_identical_bits_with(aspect: f64) {
    let run = |threads: usize| {
        common::with_threads(threads, || {
            let params = DynParams {
                sml_aspect_max: aspect,
                ..DynParams::default()
            };
            let mut parts = patch(40, 30, 1000.0, 0.2, 0.95, &params);
            let mut rng = 3u64;
            for k in 0..parts.len() {
                parts.u[k] = 0.2 * (lcg(&mut rng) - 0.5);
                parts.v[k] = 0.2 * (lcg(&mut rng) - 0.5);
            }
            // Land east of x = 41 km and south of y = −1.5 km on cells of 500 m: the wind and
            // the current push the patch onto both coasts (the wall's terms and the kinematic
            // backstop); the box's other edges are open.
            let c = 500.0;
            let domain =
                common::mask_domain((-5e3, -5e3), c, (110, 80), |x, y| x > 41e3 || y < -1.5e3);
            let mut d = Dynamics::new(params, domain).unwrap();
            let f = Uniform(Sample {
                wind: [12.0, -4.0],
                current: [0.1, 0.05],
                slope: [1e-7, 0.0],
            });
            let mut contacts = 0;
            for s in 0..48 {
                contacts += d
                    .step(&mut parts, &f, s as f64 * 600.0, 600.0)
                    .unwrap()
                    .coast_contacts;
            }
            (parts, contacts)
        })
    };
    let ((a, contacts), (b, _)) = (run(1), run(2));
    assert!(contacts > 0, "the patch must reach the coasts");
    assert!(a.stress.iter().any(|s| s[0] != 0.0));
    assert_eq!(a.len(), b.len());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.x), bits(&b.x));
    assert_eq!(bits(&a.y), bits(&b.y));
    assert_eq!(bits(&a.u), bits(&b.u));
    assert_eq!(bits(&a.v), bits(&b.v));
    assert_eq!(bits(&a.thickness), bits(&b.thickness));
    assert_eq!(a.stress, b.stress);
    assert_eq!(a.shape, b.shape);
    if aspect > 1.0 {
        // The ice pushed onto the coasts has turned its kernels into ellipses.
        let widest = a
            .shape
            .iter()
            .map(|&s| {
                let (lo, hi) = ice_component::sph::shape::axes(s);
                hi / lo
            })
            .fold(1.0, f64::max);
        assert!(widest > 1.1, "axis ratio at most {widest}");
    }
}

/// A stress that varies along a straight coast is felt in full next to it (the coast's
/// renormalisation, `wall::with_land`). Land south of y = 0 on cells of 250 m; particles on a
/// 1-km lattice from y = 0.5 km, at rest, uniform N h, holding σxx = σ0 + b x and a uniform
/// σyy (inside the yield surface), σxy = 0. The exact internal acceleration is
/// a_x = N h b / M = b/ρ_i everywhere, a_y = 0 (the coast is free-slip, and the uniform σyy
/// pushes on it without pulling the ice).
///
/// Checked on the lattice's middle columns and its 10 rows next to the coast (more than 3 h
/// from its free edges, where the concentration reads low and the ice yields): a_x within 2 % of b/ρ_i
/// in every row, the row next to the coast included. The tolerance is about twice the sum of
/// the interior rows' own discretisation error (0.44 %, measured: the lattice and the cut
/// kernel) and the mask's quadrature of Γ (within 0.005 of the half-plane integral, `wall`'s
/// unit test), which at Γ ≈ 0.24 (the first row, d = h/2) is 0.7 % of 1 − Γ; measured: 0.14 %
/// in the first row, 0.73 % in the second. The pair sum with the mirror term but without the
/// division recovers only the ice's share of the kernel: 23.7 % short in the first row (2.4 %
/// in the second), which this fails.
///
/// And a_y: the truncated pair sum pulls the first row toward the coast by 2 σyy/ρ_i ∂Γ/∂y
/// (∂Γ/∂y at d = h/2), which the mirror term must cancel. The residual in every row is allowed
/// 5 % of that pull: the quadrature's bound on ∂Γ/∂y is 1.1 % of it, and the lattice's row sum
/// of a kernel cut by the coast differs from the integral (measured: 2.6 % in the first two
/// rows, 0.2 % in the third). Without the mirror term the residual would be the whole pull,
/// ≈ 35 b/ρ_i in the first row.
#[test]
fn a_stress_gradient_along_a_coast_is_felt_in_full() {
    let params = DynParams::default();
    let c = 250.0;
    let domain = common::mask_domain((-5000.0, -5000.0), c, (200, 80), |_, y| y < 0.0);
    let (nx, ny, d) = (40usize, 18usize, 1000.0);
    let mut parts =
        Particles::seed_lattice(0.5 * d, 0.5 * d, nx, ny, d, 1.0, params.rho_ice, &|_, _| {
            Some((0.2, 0.95))
        });
    initialise(&mut parts, params.kernel.build().as_ref());
    // Pa, Pa/m: σxx from −2 to −4 kPa over 40 km; σ_P(0.95) = 10.1 kPa.
    let (sigma0, b, syy) = (-2000.0, -0.05, -1500.0);
    for k in 0..parts.len() {
        parts.elastic[k] = [sigma0 + b * parts.x[k], syy, 0.0];
    }
    let mut dynamics = Dynamics::new(params.clone(), domain).unwrap();
    dynamics.neighbours(&parts);
    dynamics.coast(&parts);
    dynamics.density(&mut parts);
    // The lattice's free edges read a low concentration and may yield; the particles checked
    // must hold the stress they were given.
    dynamics.velocity_gradient_and_stress(&mut parts, 1.0);
    dynamics.force(&parts);
    let acc = dynamics.internal_accelerations();
    let want = b / params.rho_ice;
    let mut worst_row = vec![0.0_f64; 10];
    let mut worst_y = vec![0.0_f64; 10];
    for (k, a) in acc.iter().enumerate() {
        if !(15_000.0..25_000.0).contains(&parts.x[k]) || parts.y[k] > 10_000.0 {
            continue;
        }
        let given = [sigma0 + b * parts.x[k], syy, 0.0];
        assert_eq!(parts.stress[k], given, "particle {k} yielded");
        let row = (parts.y[k] / d) as usize;
        let e = (a[0] / want - 1.0).abs();
        worst_row[row] = worst_row[row].max(e);
        worst_y[row] = worst_y[row].max(a[1].abs() / want.abs());
        // The pull of the uniform σyy that the mirror term must cancel in the first row,
        // 2 σyy/ρ_i ∂Γ/∂y with the half-plane ∂Γ/∂y = e^{−d²/h²}/(√π h) at d = h/2.
        let h = parts.sml[k];
        let pull = 2.0 * syy.abs() / params.rho_ice * (-0.25_f64).exp()
            / (std::f64::consts::PI.sqrt() * h);
        assert!(
            a[1].abs() < 0.05 * pull,
            "particle at ({}, {}): a_y {} against the mirror's pull {pull} and a_x {want}",
            parts.x[k],
            parts.y[k],
            a[1]
        );
    }
    eprintln!("largest |a_y| / |b/ρ_i| per row from the coast: {worst_y:.4?}");
    eprintln!("worst relative error of a_x per row from the coast: {worst_row:.4?}");
    for (row, e) in worst_row.iter().enumerate() {
        assert!(
            *e < 0.02,
            "row {row} ({} km from the coast): a_x off by {:.2} %",
            row as f64 + 0.5,
            100.0 * e
        );
    }
}

/// The gridded output next to a straight coast (land south of y = 0): a uniform lattice (500 m,
/// h = 1 km) whose first row is half a spacing from the coast, so the land's mirror image of
/// the ice continues the lattice. At every sea node from the coastline to 6 km out, M and N
/// come back uniform within 1.5 %: the land fraction's quadrature is within 0.005 of the
/// kernel (`wall.rs`), ≤ 0.8 % of the ice's share 1 − Γ ≥ 0.64 at the nodes off the
/// coastline, and the lattice's rows sample the kernel cut by the coast with the midpoint
/// rule's error, (Δ²/24) of its slope there, ≈ 0.5 % at Δ = h/2 (measured worst: 0.46 %, at
/// 500 m). Summed without the coast (`project`), the node half a smoothing length out reads
/// a quarter short (Γ = ½ erfc(½) = 0.24), which the test checks too; land nodes are left as
/// summed. The particles' volumes m/M are the model's, from its density stage. Freshly
/// seeded (M the bare sum, before any density stage) only M is divided, and N is as summed;
/// with `coast_wall = false` nothing is.
#[test]
fn the_gridded_cover_is_uniform_up_to_a_coast() {
    use ice_component::sph::interpolate::{Grid2, project};
    let params = DynParams::default();
    let c = 250.0;
    let domain = common::mask_domain((-5000.0, -5000.0), c, (200, 80), |_, y| y < 0.0);
    let (nx, ny, d, h, n) = (80usize, 36usize, 500.0, 0.2, 0.95);
    let mut parts =
        Particles::seed_lattice(0.5 * d, 0.5 * d, nx, ny, d, 2.0, params.rho_ice, &|_, _| {
            Some((h, n))
        });
    initialise(&mut parts, params.kernel.build().as_ref());
    let mut dynamics = Dynamics::new(params.clone(), domain.clone()).unwrap();
    let grid = Grid2 {
        x0: 15_000.0,
        y0: -1000.0,
        dx: 1300.0,
        dy: 250.0,
        nx: 8,
        ny: 29,
    };
    // Freshly seeded, M is the bare sum: N's weights m/M are already too large near the
    // coast by each particle's own share, so N is left as summed; M is divided.
    let seeded = dynamics.project(&parts, grid, 0.05);
    let seeded_raw = project(&parts, dynamics.kernel.as_ref(), grid, 0.05, params.n_max);
    // Without the wall the model's density is truncated too, and nothing is divided.
    let no_wall = DynParams {
        coast_wall: false,
        ..params.clone()
    };
    let bare = Dynamics::new(no_wall, domain)
        .unwrap()
        .project(&parts, grid, 0.05);
    assert_eq!(bare, seeded_raw, "coast_wall = false changed the gridding");
    // The model's own density, with the land's share: the particle volumes m/M the
    // interpolation weighs by.
    dynamics.neighbours(&parts);
    dynamics.coast(&parts);
    dynamics.density(&mut parts);
    let g = dynamics.project(&parts, grid, 0.05);
    let raw = project(&parts, dynamics.kernel.as_ref(), grid, 0.05, params.n_max);
    let (mut sea, mut worst) = (0, 0.0_f64);
    for j in 0..grid.ny {
        for i in 0..grid.nx {
            let q = j * grid.nx + i;
            let (x, y) = grid.node(i, j);
            if y < 0.0 {
                assert_eq!(
                    (g.mass[q], g.conc[q]),
                    (raw.mass[q], raw.conc[q]),
                    "land node"
                );
                continue;
            }
            sea += 1;
            assert_eq!(
                seeded.conc[q], seeded_raw.conc[q],
                "seeded N divided at ({x}, {y})"
            );
            let es = seeded.mass[q] / (params.rho_ice * n * h) - 1.0;
            assert!(
                es.abs() < 0.015,
                "seeded: node ({x}, {y}): M off by {:.2} %",
                100.0 * es
            );
            let em = g.mass[q] / (params.rho_ice * n * h) - 1.0;
            let en = g.conc[q] / n - 1.0;
            worst = worst.max(em.abs()).max(en.abs());
            assert!(
                em.abs() < 0.015 && en.abs() < 0.015,
                "node ({x}, {y}): M off by {:.2} %, N by {:.2} %",
                100.0 * em,
                100.0 * en
            );
            if y == 500.0 {
                let short = 1.0 - raw.conc[q] / n;
                assert!(
                    (short - 0.24).abs() < 0.02,
                    "summed without the coast, N at 500 m is {short:.3} short"
                );
            }
        }
    }
    eprintln!("{sea} sea nodes, worst relative error of M and N {worst:.2e}");
}
