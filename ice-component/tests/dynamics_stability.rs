//! Stability of the dynamics at the extremes (issue 4; matrix and outcomes in
//! docs/stability.md): every case runs to the end with finite particles and conserved mass,
//! or stops with the named error it is meant to produce.

use ice_component::dynamics::boundary::Domain;
use ice_component::dynamics::forcing::{DynForcing, Sample, Uniform};
use ice_component::dynamics::params::DynParams;
use ice_component::pipeline::{DynError, DynReport, Dynamics};
use ice_component::sph::Particles;
use ice_component::sph::density::initialise;

struct Case {
    params: DynParams,
    parts: Particles,
    forcing: Sample,
    dt: f64,
    steps: usize,
}

fn lattice(n: usize, d: f64, h: f64, c: f64, p: &DynParams) -> Particles {
    let mut parts =
        Particles::seed_lattice(0.0, 0.0, n, n, d, 1.1, p.rho_ice, &|_, _| Some((h, c)));
    initialise(&mut parts, p.kernel.build().as_ref());
    parts
}

fn wind(u: f64, v: f64) -> Sample {
    Sample {
        wind: [u, v],
        ..Sample::default()
    }
}

/// Runs a case; returns the last report and the particles, checking finiteness and mass.
fn run(case: Case) -> (DynReport, Particles) {
    let mut d = Dynamics::new(case.params, Domain::open(-1e9, 1e9, -1e9, 1e9)).unwrap();
    let mut parts = case.parts;
    let m0 = parts.total_mass();
    let f = Uniform(case.forcing);
    let mut last = DynReport::default();
    let mut substeps = 0;
    for s in 0..case.steps {
        last = d
            .step(&mut parts, &f, s as f64 * case.dt, case.dt)
            .unwrap_or_else(|e| panic!("step {s}: {e}"));
        substeps += last.substeps;
    }
    for k in 0..parts.len() {
        for v in [
            parts.x[k],
            parts.y[k],
            parts.u[k],
            parts.v[k],
            parts.thickness[k],
        ] {
            assert!(v.is_finite());
        }
        assert!(parts.conc[k] >= 0.0 && parts.conc[k] <= 1.0);
        assert!(parts.thickness[k] > 0.0);
    }
    assert!((parts.total_mass() / m0 - 1.0).abs() < 1e-14);
    let vmax = (0..parts.len())
        .map(|k| parts.u[k].hypot(parts.v[k]))
        .fold(0.0, f64::max);
    eprintln!(
        "  {} particles, {} sub-steps in {} steps, last limit {:?} {:.1} s, max speed {vmax:.3} m/s, {} yielding",
        parts.len(),
        substeps,
        case.steps,
        last.governing_limit,
        last.limit_s,
        last.yielding
    );
    (last, parts)
}

fn base() -> Case {
    let params = DynParams::default();
    Case {
        parts: lattice(10, 1000.0, 0.3, 0.9, &params),
        params,
        forcing: wind(10.0, 0.0),
        dt: 600.0,
        steps: 36,
    }
}

#[test]
fn zero_and_storm_winds() {
    for w in [0.0, 40.0] {
        eprintln!("wind {w} m/s");
        let (_, p) = run(Case {
            forcing: wind(w, 0.0),
            ..base()
        });
        if w == 0.0 {
            assert!(
                p.u.iter().chain(&p.v).all(|v| *v == 0.0),
                "ice at rest stays at rest"
            );
        }
    }
}

#[test]
fn strong_current() {
    eprintln!("current 3 m/s");
    let (_, p) = run(Case {
        forcing: Sample {
            current: [3.0, 0.0],
            ..Sample::default()
        },
        ..base()
    });
    // Drag toward the current: the ice approaches 3 m/s (minus inertial turning).
    assert!(p.u.iter().all(|u| *u > 1.0 && *u <= 3.0 + 1e-9));
}

#[test]
fn thickness_one_centimetre_to_five_metres() {
    for h in [0.01, 5.0] {
        eprintln!("thickness {h} m");
        let params = DynParams::default();
        run(Case {
            parts: lattice(10, 1000.0, h, 0.9, &params),
            params,
            forcing: wind(20.0, 5.0),
            ..base()
        });
    }
}

#[test]
fn concentration_one_percent_to_full() {
    for c in [0.01, 1.0] {
        eprintln!("concentration {c}");
        let params = DynParams::default();
        run(Case {
            parts: lattice(10, 1000.0, 0.3, c, &params),
            params,
            forcing: wind(15.0, -10.0),
            ..base()
        });
    }
}

#[test]
fn a_single_isolated_particle_drifts_freely() {
    eprintln!("one particle");
    let params = DynParams::default();
    let (_, p) = run(Case {
        parts: lattice(1, 1000.0, 0.3, 0.9, &params),
        params,
        ..base()
    });
    assert_eq!(p.len(), 1);
    assert!(p.stress[0].iter().all(|s| *s == 0.0));
    // Its smoothing length is held within the bound of eq. 7.
    assert!(p.sml[0] <= 2.0 * p.sml0[0] && p.sml[0] >= 0.5 * p.sml0[0]);
}

#[test]
fn many_particles_in_one_cell() {
    eprintln!("400 particles within 20 m x 20 m");
    let params = DynParams::default();
    let mut parts =
        Particles::seed_lattice(0.0, 0.0, 20, 20, 1.0, 1000.0, params.rho_ice, &|_, _| {
            Some((0.3, 0.9))
        });
    initialise(&mut parts, params.kernel.build().as_ref());
    run(Case {
        parts,
        params,
        forcing: wind(10.0, 10.0),
        dt: 600.0,
        steps: 12,
    });
}

#[test]
fn step_beyond_the_stability_limit_subcycles() {
    eprintln!("dt 6 h with stiff rheology, sub-cycling on");
    let params = DynParams {
        shear_modulus: 1e6,
        bulk_modulus: 1e6,
        max_substeps: 10_000,
        ..DynParams::default()
    };
    let (rep, _) = run(Case {
        parts: lattice(10, 1000.0, 0.3, 0.9, &params),
        params,
        forcing: wind(15.0, 0.0),
        dt: 6.0 * 3600.0,
        steps: 2,
    });
    assert!(rep.substeps > 100, "{} sub-steps", rep.substeps);
    assert_eq!(rep.governing_limit, "elastic wave");
}

#[test]
fn step_beyond_the_stability_limit_without_subcycling_names_the_limit() {
    let params = DynParams {
        shear_modulus: 1e7,
        bulk_modulus: 1e7,
        subcycle: false,
        ..DynParams::default()
    };
    let mut parts = lattice(5, 1000.0, 0.3, 0.9, &params);
    let mut d = Dynamics::new(params.clone(), Domain::open(-1e9, 1e9, -1e9, 1e9)).unwrap();
    let before = parts.clone();
    let err = d
        .step(&mut parts, &Uniform(wind(10.0, 0.0)), 0.0, 600.0)
        .unwrap_err();
    // c_e = √(2e7/917) = 147.7 m/s; h = 1100 m; limit = cfl h/c_e = 3.72 s.
    let expected = 0.5 * 1100.0 / (2e7f64 / 917.0).sqrt();
    match &err {
        DynError::TimeStep { limit, dt, max_dt } => {
            assert_eq!(*limit, "elastic wave");
            assert_eq!(*dt, 600.0);
            assert!(
                (max_dt / expected - 1.0).abs() < 1e-9,
                "{max_dt} vs {expected}"
            );
        }
        e => panic!("wrong error {e}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains("elastic wave") && msg.contains("3.72"),
        "{msg}"
    );
    // Nothing moved.
    assert_eq!(parts.x, before.x);
    assert_eq!(parts.u, before.u);
}

/// The sub-step cap is checked against what the step needs before any sub-step runs: a step
/// that needs more is refused at once, naming the count, the cap and the limit, and nothing
/// moves (it used to run the cap's worth of sub-steps first).
#[test]
fn a_step_needing_more_substeps_than_the_cap_is_refused_before_it_runs() {
    let params = DynParams {
        shear_modulus: 1e7,
        bulk_modulus: 1e7,
        max_substeps: 50,
        ..DynParams::default()
    };
    let mut parts = lattice(5, 1000.0, 0.3, 0.9, &params);
    let mut d = Dynamics::new(params.clone(), Domain::open(-1e9, 1e9, -1e9, 1e9)).unwrap();
    let before = parts.clone();
    // Elastic limit 3.72 s (as above): 600 s need ceil(600 / 3.72) = 162 sub-steps > 50.
    let limit = 0.5 * 1100.0 / (2e7f64 / 917.0).sqrt();
    let expected = (600.0 / limit).ceil();
    let err = d
        .step(&mut parts, &Uniform(wind(10.0, 0.0)), 0.0, 600.0)
        .unwrap_err();
    match &err {
        DynError::TooManySubsteps {
            needed,
            max_substeps,
            limit: name,
            ..
        } => {
            assert_eq!(*needed, expected);
            assert_eq!(*max_substeps, 50);
            assert_eq!(*name, "elastic wave");
        }
        e => panic!("wrong error {e}"),
    }
    assert!(err.to_string().contains("162 sub-steps"), "{err}");
    assert_eq!(parts.x, before.x);
    assert_eq!(parts.u, before.u);
    assert_eq!(parts.thickness, before.thickness);
    // With room above what it needs (the limit moves a little as the particles do), the same
    // step runs, in about that many sub-steps.
    let params = DynParams {
        max_substeps: 2 * expected as usize,
        ..params
    };
    let mut d = Dynamics::new(params, Domain::open(-1e9, 1e9, -1e9, 1e9)).unwrap();
    let rep = d
        .step(&mut parts, &Uniform(wind(10.0, 0.0)), 0.0, 600.0)
        .unwrap();
    let n = rep.substeps as f64;
    assert!(
        n >= expected - 2.0 && n <= expected + 10.0,
        "{n} vs {expected}"
    );
}

/// A forcing that returns NaN wind for one particle: the step stops with the particle and the
/// field named before anything moves; it does not panic, carry NaN on, or lose the particle.
#[test]
fn nan_forcing_is_caught_at_the_chokepoint() {
    struct Poisoned;
    impl DynForcing for Poisoned {
        fn sample(&self, x: f64, y: f64, _: f64) -> Option<Sample> {
            Some(if x == 2000.0 && y == 3000.0 {
                wind(f64::NAN, 0.0)
            } else {
                wind(10.0, 0.0)
            })
        }
    }
    let params = DynParams::default();
    let mut parts = lattice(5, 1000.0, 0.3, 0.9, &params);
    let mut d = Dynamics::new(params, Domain::open(-1e9, 1e9, -1e9, 1e9)).unwrap();
    let before = parts.clone();
    let err = d.step(&mut parts, &Poisoned, 0.0, 600.0).unwrap_err();
    match &err {
        DynError::BadForcing {
            particle, field, ..
        } => {
            assert_eq!(*particle, 3 * 5 + 2);
            assert_eq!(*field, "wind");
        }
        e => panic!("wrong error {e}"),
    }
    assert!(err.to_string().contains("wind is NaN"), "{err}");
    assert_eq!(parts.len(), before.len());
    assert_eq!(parts.x, before.x);
}

#[test]
fn invalid_parameters_are_refused_by_name() {
    let params = DynParams {
        friction_angle_deg: 95.0,
        ..DynParams::default()
    };
    let err = Dynamics::new(params, Domain::open(0.0, 1.0, 0.0, 1.0)).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("friction_angle_deg = 95"), "{msg}");
}
