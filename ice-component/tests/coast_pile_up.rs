//! Ice pushed onto a straight coast (issue 13): the steady pack against the analytic balance of
//! wind stress and confined yield strength (`common::pile_up`), for winds of 5-25 m/s arriving
//! suddenly or ramped over 12 h.
//!
//! Issue 13's bar: the thickness profile (mean N h per 1-km bin along the channel, outside the
//! free edge's kernel width) within 10 % of the reference, the pack length within 10 %, each
//! row across the channel within 5 % of the cross-channel mean; no particle faster than 1.1 ×
//! the free drift at its thickness; a settled pack's particles slower than 1 mm/s; mass
//! conserved to round-off. What is asserted, and what is not yet met, is on the matrix test.

mod common;

use common::pile_up::{self, Reference, Wind};
use ice_component::dynamics::forcing::{Sample, Uniform};
use ice_component::dynamics::params::DynParams;
use ice_component::pipeline::{DynReport, Dynamics};

/// The reference checked against the closed form where the pack ridges: the load grows as
/// N τ0 per metre, so the lead-closing zone holds h0 ΔS/τ0 of ice volume whatever its shape,
/// the seeded zone is S_y(N0, h0)/(N0 τ0) long, and in the ridged zone h rises linearly at
/// τ0/(σ_c P*) — so the ridged length L_c solves h0 L_c + k L_c²/2 = V − V_a − V_b, and the
/// wall thickness is h0 + k L_c. The quadrature must agree to 0.1 %.
#[test]
fn the_reference_matches_the_closed_form_where_the_pack_ridges() {
    let p = pile_up::params();
    for u in [15.0, 20.0, 25.0] {
        let r = Reference::new(&p, u);
        let tau0 = p.rho_air * p.c_air * u * u;
        let sc = 0.5 * (3.0 + p.friction_angle_deg.to_radians().sin()) * p.p_star;
        let (n0, h0) = (pile_up::N0, pile_up::H0);
        let s_a = n0 * h0 * sc * (-p.c_strength * (1.0 - n0)).exp();
        let s_b = h0 * sc;
        let volume = n0 * h0 * pile_up::NX as f64 * pile_up::D;
        let v_a = n0 * h0 * s_a / (n0 * tau0);
        let v_b = h0 * (s_b - s_a) / tau0;
        let k = tau0 / sc;
        let rest = volume - v_a - v_b;
        assert!(rest > 0.0, "{u} m/s does not ridge");
        let l_c = (-h0 + (h0 * h0 + 2.0 * k * rest).sqrt()) / k;
        let h_wall = h0 + k * l_c;
        let got = *r.thickness.last().unwrap();
        assert!(
            (got / h_wall - 1.0).abs() < 1e-3,
            "{u} m/s: {got} vs {h_wall}"
        );
        eprintln!(
            "reference {u} m/s: pack {:.0} m, wall thickness {h_wall:.4} m, ridged zone {l_c:.0} m",
            r.length
        );
    }
}

/// The matrix of winds, sudden and ramped, each run 2 days at full wind (the slowest, 5 m/s,
/// arrives and settles within the first day: its settled speed is checked over the last 12 h).
///
/// Asserted at issue 13's bar: mass to round-off, pack length within 10 %, the thickness
/// profile beyond the first kilometre from the coast within 10 %, no particle faster than
/// 1.1 × the free drift at its thickness, settled speeds below 1 mm/s; and the load the ice
/// within 2 km of the coast carries within 10 % of the wind's ([`WALL_LOAD`]: the coast takes
/// the pack's load; the printed strength ratio says the excess below is ice holding less than
/// the confined corner's strength). **Not yet at the bar**
/// (issue 13 stays open): the kilometre against the coast, too thick by 11-18 % at 15-25 m/s
/// (5 m/s is within 2 %; at 10 m/s the worst bin, 7-8 %, is 1.5 km out), and the rows across
/// the channel, which differ by up to 22 % (bins of 2 km hold 1-4 particles a row). These are held to two-sided regression
/// bounds — the profile 20 %, the rows 25 % — so a change that makes them worse fails here.
#[test]
fn a_pack_pushed_onto_a_coast_settles_at_the_balance_of_wind_and_strength() {
    let failures = matrix(&pile_up::params(), &Bounds::ROUND);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The matrix with ellipsoidal kernels (`sml_aspect_max` = 3) and the coast's share of the
/// artificial viscosity (`coast_viscosity` = 1), two options, off by default
/// (`docs/dynamics.md`, "Ellipsoidal kernels" and "The coast's artificial viscosity"), with
/// the same checks of mass, pack length, settled speed and the coast's load. Each
/// kernel follows the deformation, so the compacted pack's kernels still reach the next row
/// across; the mirror damps each particle's approach to the coast the wind drives it onto,
/// implicitly, so the first ice to arrive no longer outruns the free drift (1.005 × at most;
/// 1.22 × with ellipses alone). The kilometre against the coast is within 10 % in 8 of the 10
/// cases (16.0 % at 15 m/s ramped, 10.4 % at 25 m/s ramped), beyond it within 10.5 %; the rows
/// across differ by 5.0-28.5 %. So neither is the default yet. Held to the bounds it met (run
/// on 2026-12-24), so that the next change can be judged; about 12 minutes on two cores, so
/// not in the suite:
/// `cargo test --release -p ice-component --test coast_pile_up -- --ignored --nocapture`.
#[test]
#[ignore]
fn the_same_matrix_with_ellipsoidal_kernels_and_the_coasts_viscosity() {
    let p = DynParams {
        sml_aspect_max: 3.0,
        coast_viscosity: 1.0,
        ..pile_up::params()
    };
    let failures = matrix(&p, &Bounds::ELLIPSES);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// `coast_viscosity` in the integration stage, on the channel's particles at seeding (rows
/// 0.5 km from each side coast, the middle rows 3.5 km from land, beyond the kernel's 3 km),
/// one sub-step of 10 s without the Coriolis force (which would turn motion along the channel
/// toward a coast): the velocities with α_w = 1 and 2 against those with α_w = 0.
/// - Moving south before a south wind, onto the south coast: the row near it is slowed and
///   never turned back (0 < v_1/v_0 < 1), u is kept (to 1e-12 of the change in v), and the
///   damping is the implicit one of a rate proportional to α_w: v_0/v_α − 1 doubles from
///   α_w = 1 to 2 (to 1e-9), and α_w = 1 with α = 2 gives the bits of α_w = 2 with α = 1. The
///   middle rows and the row leaving the north coast get exactly nothing (bit-identical).
/// - Moving south as fast, but with the wind along the channel (the forcing drives no ice onto
///   the side coasts): nothing at all (bit-identical).
/// - Moving along the channel before a wind along it: nothing at all.
///
/// This would catch the damping applied explicitly, with the wrong sign, where the forcing
/// drives no ice onto the coast, or without α_w or α (the unit test in `wall.rs` checks the
/// tangential velocity at a coast and the rate's value).
#[test]
fn the_coasts_viscosity_damps_only_a_driven_approach_and_scales_with_its_coefficient() {
    let velocities_with = |alpha: f64, alpha_w: f64, vel: [f64; 2], wind: [f64; 2]| {
        let p = DynParams {
            artificial_viscosity: alpha,
            coast_viscosity: alpha_w,
            coriolis: 0.0,
            ..pile_up::params()
        };
        let mut parts = pile_up::seed(&p);
        parts.u.iter_mut().for_each(|u| *u = vel[0]);
        parts.v.iter_mut().for_each(|v| *v = vel[1]);
        let y = parts.y.clone();
        let mut d = Dynamics::new(p, pile_up::domain()).expect("valid parameters");
        let dt = 10.0;
        d.neighbours(&parts);
        d.coast(&parts);
        d.density(&mut parts);
        d.velocity_gradient_and_stress(&mut parts, dt);
        d.force(&parts);
        d.integrate(
            &mut parts,
            &Uniform(Sample {
                wind,
                ..Sample::default()
            }),
            0.0,
            dt,
            &mut DynReport::default(),
        )
        .expect("one sub-step");
        (y, parts.u.clone(), parts.v.clone())
    };
    let velocities =
        |alpha_w: f64, vel: [f64; 2], wind: [f64; 2]| velocities_with(1.0, alpha_w, vel, wind);
    let (south, southerly) = ([0.0, -0.3], [0.0, -10.0]);
    let (y, u0, v0) = velocities(0.0, south, southerly);
    let (_, u1, v1) = velocities(1.0, south, southerly);
    let (_, u2, v2) = velocities(2.0, south, southerly);
    let (mut damped, mut untouched) = (0, 0);
    for k in 0..y.len() {
        if y[k] < 1000.0 {
            let r = v1[k] / v0[k];
            assert!(
                v0[k] < 0.0 && r > 0.0 && r < 0.999,
                "{k}: {} {}",
                v0[k],
                v1[k]
            );
            let du = (u1[k] - u0[k]).abs().max((u2[k] - u0[k]).abs());
            assert!(du <= 1e-12 * (v1[k] - v0[k]).abs(), "{k}: {du:e}");
            let (g1, g2) = (v0[k] / v1[k] - 1.0, v0[k] / v2[k] - 1.0);
            assert!((g2 / g1 - 2.0).abs() < 1e-9, "{k}: {g1:e} {g2:e}");
            damped += 1;
        } else if (3000.0..5000.0).contains(&y[k]) || y[k] > 7000.0 {
            assert_eq!((u1[k], v1[k]), (u0[k], v0[k]), "{k} at y = {}", y[k]);
            assert_eq!((u2[k], v2[k]), (u0[k], v0[k]), "{k} at y = {}", y[k]);
            untouched += 1;
        }
    }
    assert_eq!((damped, untouched), (pile_up::NX, 3 * pile_up::NX));
    // The rate goes with the product α_w α: α = 2, α_w = 1 gives the bits of α = 1, α_w = 2
    // (the particles all move alike, so the pairs' own viscosity is zero either way).
    let (_, u21, v21) = velocities_with(2.0, 1.0, south, southerly);
    assert!(
        u21 == u2 && v21 == v2,
        "α = 2, α_w = 1 differs from α = 1, α_w = 2"
    );
    let westerly = [10.0, 0.0];
    for vel in [south, [0.3, 0.0]] {
        let (_, a0, b0) = velocities(0.0, vel, westerly);
        let (_, a1, b1) = velocities(1.0, vel, westerly);
        let changed = (0..a0.len()).find(|&k| (a1[k], b1[k]) != (a0[k], b0[k]));
        assert_eq!(changed, None, "moving {vel:?}: particle's velocity changed");
    }
}

/// What the matrix holds each case to: the profile's worst 1-km bin and beyond the first
/// kilometre, the rows across, the fastest particle against the free drift.
struct Bounds {
    profile: f64,
    beyond: f64,
    across: f64,
    speed: f64,
}

impl Bounds {
    /// The defaults: the bar where it is met, regression bounds where not.
    const ROUND: Bounds = Bounds {
        profile: 0.20,
        beyond: 0.10,
        across: 0.25,
        speed: 1.10,
    };
    /// Ellipsoidal kernels with the coast's viscosity: measured worst 16.0 %, 10.5 %, 28.5 %
    /// and 1.005 (2026-12-24); a margin of about 2 points on each, the fastest particle well
    /// inside the bar.
    const ELLIPSES: Bounds = Bounds {
        profile: 0.18,
        beyond: 0.12,
        across: 0.30,
        speed: 1.03,
    };
}

/// How far the load the ice within 2 km of the coast carries may stray from the wind stress
/// integrated over the pack upwind of it (`Comparison::wall_load`). At rest the balance is
/// exact for the pack as a whole (water drag and Coriolis vanish, the coast takes the rest).
/// The comparison samples it with the stress of some 16-72 particles in those 2 km at one
/// instant, whose loads scatter (0.3-1.4 × the reference's in a probe of two cases) and are
/// correlated over a kernel, so it is not exact there. Measured on 2026-12-24: 0.956-1.053
/// with the defaults, 0.971-1.047 with ellipses; the bound is about twice the largest
/// deviation. A wind stress off by a factor, or a coast that took part of the load outside
/// the particles' stress, would fail it; so does a NaN (no particle within 2 km).
const WALL_LOAD: f64 = 0.10;

/// Runs the ten cases with `p`; returns what missed `b` (mass is asserted to round-off).
fn matrix(p: &DynParams, b: &Bounds) -> Vec<String> {
    let mut failures = Vec::new();
    eprintln!(
        "wind  arrival | pack km model/ref | profile worst (at km; model/ref sums) | beyond 1 km | particle | wall N h model/ref | wall load/ref, /corner strength | across | max v/v_fd | settled mm/s"
    );
    for ramped in [false, true] {
        for u in [5.0, 10.0, 15.0, 20.0, 25.0] {
            let wind = Wind { speed: u, ramped };
            let o = pile_up::run(p, wind, 2.0);
            let r = Reference::new(p, u);
            let c = pile_up::compare(&o, &r, p);
            let arrival = if ramped { "ramped" } else { "sudden" };
            eprintln!(
                "{u:4.0}  {arrival} | {:6.2} / {:6.2} | {:5.1} % ({:4.1} km; {:.3}/{:.3}) | {:5.1} % | {:5.1} % | {:.3} / {:.3} | {:.3}, {:.3} | {:5.1} % | {:5.2} | {:6.2}",
                c.length.0 / 1e3,
                c.length.1 / 1e3,
                100.0 * c.nh_error,
                c.nh_worst.0 / 1e3,
                c.nh_worst.1,
                c.nh_worst.2,
                100.0 * c.nh_error_beyond_wall,
                100.0 * c.particle_error,
                c.wall_nh.0,
                c.wall_nh.1,
                c.wall_load,
                c.wall_confined,
                100.0 * c.across,
                o.max_speed_ratio,
                1e3 * o.settled_speed,
            );
            assert!((o.mass.1 / o.mass.0 - 1.0).abs() < 1e-13, "mass");
            let tag = format!("{u} m/s {arrival}");
            if (c.length.0 / c.length.1 - 1.0).abs() > 0.10 {
                failures.push(format!(
                    "{tag}: pack length {:.0} vs {:.0} m",
                    c.length.0, c.length.1
                ));
            }
            for (what, error, bound) in [
                (
                    "N h profile beyond 1 km off",
                    c.nh_error_beyond_wall,
                    b.beyond,
                ),
                ("N h profile off", c.nh_error, b.profile),
                ("rows differ", c.across, b.across),
            ] {
                if error > bound {
                    failures.push(format!(
                        "{tag}: {what} by {:.1} % (bound {:.0} %)",
                        100.0 * error,
                        100.0 * bound
                    ));
                }
            }
            if c.wall_load.is_nan() || (c.wall_load - 1.0).abs() > WALL_LOAD {
                failures.push(format!(
                    "{tag}: the ice against the coast carries {:.3} × the wind's load",
                    c.wall_load
                ));
            }
            if o.max_speed_ratio > b.speed {
                failures.push(format!(
                    "{tag}: speed {:.2} × free drift",
                    o.max_speed_ratio
                ));
            }
            if o.settled_speed > 1e-3 {
                failures.push(format!("{tag}: settled speed {:.2e} m/s", o.settled_speed));
            }
        }
    }
    failures
}
