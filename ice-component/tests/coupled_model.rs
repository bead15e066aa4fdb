//! The coupled model's own physics, without processes (issue 10):
//!
//! - new ice in a cold open-water box: the frazil made in an hour equals the open water's heat
//!   loss / (ρ_i L) (the paper's literal latent heat) or / q_new (the brine-pocket enthalpy of
//!   new ice), with the heat loss computed here from the bulk formulas of PHYSICS.md §3.2/3.5;
//! - water above its freezing point makes no frazil;
//! - sublimation removes ice from the top at Q_e/(ρ_i L_sub) and the column's energy budget
//!   still closes;
//! - the mass budget closes to round-off while frazil seeds new particles.

use ice_component::dynamics::boundary::Domain;
use ice_component::dynamics::forcing::GridField;
use ice_component::dynamics::geo::LocalProjection;
use ice_component::dynamics::params::DynParams;
use ice_component::model::{
    AtmosphereFields, Forcing, FrazilNodes, IceModel, ModelSettings, NewIceParams, OceanFields,
};
use ice_component::sph::Particles;
use ice_component::sph::interpolate::Grid2;
use ice_component::thermo::params::LatentHeat;
use ice_component::thermo::{Column, ColumnForcing, ThermoParams};

mod common;

const KELVIN: f64 = 273.15;
/// 2000-01-24T16:40:00Z: local night at 121°E (no sun whatever the cloud).
const NIGHT: f64 = common::CASE + 16.0 * 3600.0;

fn uniform(v: f64) -> Option<GridField> {
    Some(GridField {
        grid: Grid2 {
            x0: -100e3,
            y0: -100e3,
            dx: 100e3,
            dy: 100e3,
            nx: 3,
            ny: 3,
        },
        values: vec![v; 9],
        valid: vec![true; 9],
    })
}

/// Cold, windy, dark: −20 °C air at 5 m/s, dry, downward longwave 200 W/m², no sun.
fn cold_box_forcing(sst: Option<f64>) -> Forcing {
    let mut f = Forcing::default();
    (f.atmosphere, f.ocean) = (
        AtmosphereFields {
            wind_u: uniform(3.0),
            wind_v: uniform(-4.0),
            t_air_k: uniform(253.15),
            q_air: uniform(5e-4),
            cloud: uniform(0.0),
            sw_down: uniform(0.0),
            lw_down: uniform(200.0),
        },
        OceanFields {
            sst: sst.and_then(uniform),
            ..OceanFields::default()
        },
    );
    f.seal();
    f
}

/// A model of open water only: 5 × 5 nodes 2 km apart, no particles.
fn open_box(latent: LatentHeat) -> IceModel {
    let spacing = 2000.0;
    let proj = LocalProjection {
        lon0: 121.0,
        lat0: 40.5,
    };
    let nodes: Vec<(f64, f64)> = (0..25)
        .map(|k| ((k % 5) as f64 * spacing, (k / 5) as f64 * spacing))
        .collect();
    let thermo = ThermoParams {
        latent,
        ..ThermoParams::default()
    };
    IceModel::new(
        ModelSettings {
            dynamics: false,
            thermodynamics: true,
            dt_s: 600.0,
            thermo_dt_s: 600.0,
            ocean_heat_flux: Some(2.0),
            new_ice: NewIceParams::default(),
            spacing_m: spacing,
            sml_factor: 1.0,
        },
        thermo,
        DynParams::default(),
        Domain::open(-50e3, 50e3, -50e3, 50e3),
        proj,
        Particles::default(),
        -10.0,
        FrazilNodes::new(&nodes, &proj, spacing * spacing),
    )
    .unwrap()
}

/// Net heat gain of open water at T_f (W/m²), written out from PHYSICS.md §3.2 and §3.5.
fn q_open_water(t_f_c: f64) -> f64 {
    let (rho_a, cp, ch, ce, l_sub, eps, sigma) = (
        1.29,
        1005.0,
        1.75e-3,
        1.75e-3,
        2.835e6,
        0.97,
        5.670_374_419e-8,
    );
    let wind: f64 = 5.0; // |(3, −4)|
    let (t_a, q_a, lw) = (253.15 - KELVIN, 5e-4, 200.0);
    let t_fk = t_f_c + KELVIN;
    let q_s = 1.16378e7 / rho_a * (-5897.8 / t_fk).exp();
    let sensible = rho_a * cp * ch * wind * (t_a - t_f_c);
    let latent = rho_a * l_sub * ce * wind * (q_a - q_s);
    eps * lw - eps * sigma * t_fk.powi(4) + sensible + latent
}

#[test]
fn frazil_of_a_cold_open_box_is_its_heat_loss_over_rho_l() {
    let t_f = ThermoParams::default().base_temperature; // −1.73 °C
    let q_ow = q_open_water(t_f);
    assert!(
        (-450.0..-350.0).contains(&q_ow),
        "a −20 °C, 5 m/s night takes ≈ 400 W/m² from open water: {q_ow}"
    );
    // Energy of 1 m³ of new ice: ρ_i L (paper) or −e(T_f, S = 5 ppt) of the brine-pocket
    // enthalpy e(T, S) = ρ_i [c_i (T − T_m) − L (1 − T_m/T)], T_m = −0.054 S (PHYSICS.md §3.3).
    let (rho, c_i, l) = (917.0, 2093.0, 0.33e6);
    let t_m = -0.054 * 5.0;
    let q_enthalpy = -rho * (c_i * (t_f - t_m) - l * (1.0 - t_m / t_f));
    for (latent, q_new) in [
        (LatentHeat::PaperLiteral, rho * l),
        (LatentHeat::Enthalpy, q_enthalpy),
    ] {
        let mut m = open_box(latent);
        let f = cold_box_forcing(None);
        // Half an hour (three column steps) makes ≈ 3 mm, less than the 5 mm that seeds a
        // particle, so all of it waits at the nodes.
        let span = 1800.0;
        let rep = m.step(&f, NIGHT, NIGHT + span).unwrap();
        assert_eq!(
            rep.new_particles, 0,
            "half an hour makes less than the seed volume"
        );
        let made = m.nodes.pooled();
        let expected = -q_ow * span / q_new * 25.0 * 4e6;
        let rel = (made - expected) / expected;
        // The bar of the issue is 1 %; the model uses these very formulas, so only round-off
        // separates them.
        assert!(
            rel.abs() < 1e-9,
            "{latent:?}: {made} m³ vs {expected} m³ ({rel:e})"
        );
        assert!(
            (m.budget.new_ice - rho * made).abs() <= 1e-12 * rho * made,
            "the new ice enters the budget"
        );
    }
}

#[test]
fn water_above_freezing_makes_no_frazil_and_water_at_freezing_does() {
    let t_f = ThermoParams::default().base_temperature + KELVIN;
    let mut warm = open_box(LatentHeat::Enthalpy);
    warm.step(&cold_box_forcing(Some(t_f + 0.5)), NIGHT, NIGHT + 3600.0)
        .unwrap();
    assert_eq!(warm.nodes.pooled(), 0.0);
    assert_eq!(warm.budget.new_ice, 0.0);
    let mut cold = open_box(LatentHeat::Enthalpy);
    cold.step(&cold_box_forcing(Some(t_f)), NIGHT, NIGHT + 3600.0)
        .unwrap();
    assert!(cold.budget.new_ice > 0.0, "{:?}", cold.budget);
}

#[test]
fn frazil_seeds_particles_and_the_mass_budget_closes() {
    let mut m = open_box(LatentHeat::Enthalpy);
    let f = cold_box_forcing(None);
    let mut formed = 0;
    for h in 0..6 {
        let t0 = NIGHT + h as f64 * 3600.0;
        let rep = m.step(&f, t0, t0 + 3600.0).unwrap();
        formed += rep.new_particles;
        // The model fails the step beyond 1e-10; the residual is round-off.
        assert!(rep.mass_residual.abs() < 1e-12, "{}", rep.mass_residual);
    }
    // ≈ 6 mm/h of frazil: every node seeds within the first hour; afterwards the new
    // particles cover the box and take the frazil of their nodes (lateral growth).
    assert_eq!(formed, 25, "every node seeds one particle");
    assert_eq!(m.particles.len(), 25);
    assert_eq!(m.columns.len(), 25);
    let b = m.budget;
    let held = m.particles.total_mass() + 917.0 * m.nodes.pooled();
    let booked = b.initial + b.basal + b.new_ice - b.surface_melt - b.sublimation - b.outflow;
    assert!((held - booked).abs() < 1e-12 * held, "{held} vs {booked}");
    assert!(
        b.new_ice > 0.0 && b.basal > 0.0,
        "frazil, then basal growth: {b:?}"
    );
}

#[test]
fn sublimation_takes_ice_from_the_top_at_q_e_over_rho_l_sub() {
    // Dry air over cold ice: the latent flux is a loss, and it takes mass.
    let forcing = |t: f64| ColumnForcing {
        time_s: t,
        lat_deg: 40.5,
        lon_deg: 121.35,
        wind: 8.0,
        t_air: -15.0,
        q_air: 1e-4,
        cloud: 0.3,
        sw_down: None,
        lw_down: None,
        ocean_heat_flux: None,
    };
    let on = ThermoParams::default();
    let off = ThermoParams {
        sublimation: false,
        ..ThermoParams::default()
    };
    let (mut a, mut b) = (
        Column::linear(&on, 0.2, -12.0),
        Column::linear(&off, 0.2, -12.0),
    );
    let (mut expected, mut booked) = (0.0, 0.0);
    let dt = 600.0;
    for k in 0..144 {
        let t = common::CASE + k as f64 * dt;
        let ra = ice_component::thermo::step(&on, &mut a, &forcing(t), dt).unwrap();
        ice_component::thermo::step(&off, &mut b, &forcing(t), dt).unwrap();
        assert!(
            ra.energy_residual.abs() < 1e-3,
            "step {k}: {}",
            ra.energy_residual
        );
        assert!(ra.fluxes.latent < 0.0, "dry air: sublimation");
        expected += ra.fluxes.latent * dt / (on.rho_ice * on.latent_sublimation);
        booked += ra.dh_sublimation;
    }
    assert!((booked - expected).abs() < 1e-12, "{booked} vs {expected}");
    // A day of −15 °C, 8 m/s, very dry air (q = 0.1 g/kg against ≈ 1.2 g/kg saturation at the
    // surface) loses Q_e ≈ 55 W/m²: ≈ 1.8 mm of ice a day.
    assert!((-3e-3..-1e-3).contains(&expected), "{expected}");
    // The ice without sublimation is thicker by that much, up to the small change of growth a
    // thinner slab brings (≤ 5 % of the sublimated thickness over a day).
    let diff = a.h - b.h;
    assert!(
        (diff - expected).abs() < 0.05 * expected.abs(),
        "{diff} vs {expected}"
    );
}

/// A 6 × 6 lattice of 2 km particles of `h` m at N = 0.8 over the open box's nodes.
fn ice_box(h: f64, latent: LatentHeat) -> IceModel {
    let mut m = open_box(latent);
    let mut p = Particles::default();
    for k in 0..36 {
        let (x, y) = (
            (k % 6) as f64 * 2000.0 - 1000.0,
            (k / 6) as f64 * 2000.0 - 1000.0,
        );
        p.push(x, y, 917.0 * 0.8 * h * 4e6, h, 0.8, 2000.0);
    }
    ice_component::sph::density::initialise(&mut p, m.dynamics.kernel.as_ref());
    let thermo = m.thermo.clone();
    m.columns = p
        .thickness
        .iter()
        .map(|&h| Column::linear(&thermo, h, -10.0))
        .collect();
    m.last = vec![Default::default(); p.len()];
    m.diag = vec![Default::default(); p.len()];
    m.budget.initial = p.total_mass();
    m.particles = p;
    m
}

/// Σ over the grid of a rate field × cell area × interval.
fn grid_total(set: &interfaces::FieldSet, name: &str, cell: f64, interval: f64) -> f64 {
    set.get(name).unwrap().data.iter().sum::<f64>() * cell * interval
}

#[test]
fn the_feedback_to_the_ocean_holds_the_particles_fresh_water_to_round_off() {
    use ice_component::coupling::coupled_loop::feedback;
    use ice_component::coupling::peers::Role;
    use ice_component::coupling::regrid::PeerGrid;
    let wire = interfaces::Grid::LonLat {
        lon0_deg: 120.8,
        lat0_deg: 40.3,
        dlon_deg: 1.0 / 30.0,
        dlat_deg: 1.0 / 30.0,
        nx: 12,
        ny: 12,
    };
    // Freezing: basal growth and frazil (joining the particles and pooling at far nodes).
    let mut m = ice_box(0.05, LatentHeat::Enthalpy);
    let g = PeerGrid::new(&wire, &m.projection, &|_, _| true).unwrap();
    let f = cold_box_forcing(None);
    let span = 3600.0;
    m.step(&f, NIGHT, NIGHT + span).unwrap();
    let fb = feedback(&m, &f, Role::Ocean, &g, span);
    let fw = grid_total(&fb, "fw_flux", g.cell_area, span);
    let b = m.budget;
    let taken = b.basal - b.surface_melt + b.new_ice - 917.0 * m.nodes.pooled();
    assert!(taken > 0.0);
    assert!(
        (fw + taken).abs() < 1e-9 * taken,
        "grid {fw} kg vs particles −{taken} kg"
    );
    // Melting out: thin ice under hot, humid air and sun melts away within the hour; the
    // particles that left still deliver their melt water.
    let hot = {
        let mut h = cold_box_forcing(None);
        h.atmosphere.t_air_k = uniform(300.0);
        h.atmosphere.q_air = uniform(0.02);
        h.atmosphere.sw_down = uniform(800.0);
        h.atmosphere.lw_down = uniform(400.0);
        h.seal();
        h
    };
    // ≈ 1.5 kW/m² into 1 cm of ice (3 MJ/m² to melt): gone within the two hours.
    let mut m = ice_box(0.01, LatentHeat::Enthalpy);
    m.settings.new_ice.enabled = false;
    let span = 2.0 * span;
    m.step(&hot, NIGHT, NIGHT + span).unwrap();
    assert!(
        m.particles.len() < 36,
        "some particles melt out: {}",
        m.particles.len()
    );
    assert!(!m.departed.is_empty());
    let fb = feedback(&m, &hot, Role::Ocean, &g, span);
    let fw = grid_total(&fb, "fw_flux", g.cell_area, span);
    let b = m.budget;
    let given = b.surface_melt - b.basal;
    assert!(given > 0.0);
    assert!(
        (fw - given).abs() < 1e-9 * given,
        "grid {fw} kg vs particles {given} kg"
    );
    // The next interval's feedback holds that interval's exchange only: the particles that left
    // in the first were fed back with it (they used to be counted again in every later one).
    // All 36 melted out, so nothing is left to give fresh water.
    assert!(
        m.particles.is_empty(),
        "{} particles left",
        m.particles.len()
    );
    let first = given;
    m.step(&hot, NIGHT + span, NIGHT + 2.0 * span).unwrap();
    let fb = feedback(&m, &hot, Role::Ocean, &g, span);
    let fw = grid_total(&fb, "fw_flux", g.cell_area, span);
    assert!(
        fw.abs() < 1e-9 * first,
        "second interval: grid {fw} kg from an empty box (the first gave {first} kg)"
    );
}

#[test]
fn particles_that_leave_through_open_boundaries_take_their_columns_with_them() {
    // A 6 × 6 pack at the east edge of an open box, blown east at 20 m/s: part of it leaves.
    let mut m = ice_box(0.2, LatentHeat::Enthalpy);
    m.settings.dynamics = true;
    m.settings.dt_s = 60.0;
    m.dynamics.domain = Domain::open(-50e3, 10.5e3, -50e3, 50e3);
    let mut f = cold_box_forcing(None);
    f.atmosphere.wind_u = uniform(20.0);
    f.atmosphere.wind_v = uniform(0.0);
    f.seal();
    let ids_before = m.particles.id.clone();
    m.step(&f, NIGHT, NIGHT + 3600.0).unwrap();
    let left = m.budget.outflow;
    assert!(left > 0.0, "some ice leaves");
    assert!(!m.departed.is_empty());
    assert_eq!(m.columns.len(), m.particles.len());
    assert_eq!(m.diag.len(), m.particles.len());
    // The particles that stay keep their order and their columns (seeded frazil particles
    // come after them).
    let stayed: Vec<u64> = m
        .particles
        .id
        .iter()
        .copied()
        .filter(|id| ids_before.contains(id))
        .collect();
    assert!(stayed.windows(2).all(|w| w[0] < w[1]));
    assert!(stayed.len() < ids_before.len());
}

/// One ice density for the SPH mass and the columns: a coupled scene sets it once, in
/// `[thermodynamics]` (both take it), refuses it in `[dynamics]` naming the key, and the model
/// refuses parameters in which the two differ.
#[test]
fn the_sph_and_the_columns_share_one_ice_density() {
    use ice_component::model::ModelError;
    use ice_component::scene::coupled::parse_coupled_scene;
    let path = common::repo().join("scenes/liaodong-bay.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let with = |table: &str, line: &str| {
        let header = format!("[{table}]\n");
        assert!(text.contains(&header));
        text.replace(&header, &format!("{header}{line}\n"))
    };
    let s = parse_coupled_scene(&with("thermodynamics", "rho_ice = 900.0"), &path).unwrap();
    assert_eq!((s.thermo.rho_ice, s.dyn_params.rho_ice), (900.0, 900.0));
    for (key, value) in [("rho_ice", "900.0"), ("rho_air", "1.2")] {
        let e = parse_coupled_scene(&with("dynamics", &format!("{key} = {value}")), &path)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!(
                "dynamics.{key} = {}",
                value.trim_end_matches(".0")
            )) && e.contains("once, in [thermodynamics]"),
            "{e}"
        );
    }
    let refused = IceModel::new(
        ModelSettings {
            dynamics: true,
            thermodynamics: true,
            dt_s: 600.0,
            thermo_dt_s: 600.0,
            ocean_heat_flux: Some(2.0),
            new_ice: NewIceParams::default(),
            spacing_m: 2000.0,
            sml_factor: 1.0,
        },
        ThermoParams {
            rho_ice: 900.0,
            ..ThermoParams::default()
        },
        DynParams::default(),
        Domain::open(-50e3, 50e3, -50e3, 50e3),
        LocalProjection {
            lon0: 121.0,
            lat0: 40.5,
        },
        Particles::default(),
        -10.0,
        FrazilNodes::new(
            &[],
            &LocalProjection {
                lon0: 121.0,
                lat0: 40.5,
            },
            4e6,
        ),
    );
    let Err(e) = refused else {
        panic!("different densities are refused")
    };
    assert!(
        matches!(
            e,
            ModelError::Inconsistent {
                name: "rho_ice",
                ..
            }
        ),
        "{e}"
    );
}

/// A model's state, through the checkpoint file's encoding, put into a fresh model of the same
/// set-up steps on to the same bits as the original (the basis of checkpoints): a moving,
/// growing pack whose pair list is carried over, with frazil at the open nodes. A state that
/// does not fit, or a pair list no build could make, is refused and leaves the model as it was.
#[test]
fn a_restored_state_steps_to_the_same_bits_and_a_misfit_is_refused() {
    use ice_component::app::checkpoint::{Checkpoint, OutputsState, decode, encode};
    use ice_component::model::ModelState;
    let setup = || {
        let mut m = ice_box(0.2, LatentHeat::Enthalpy);
        m.settings.dynamics = true;
        m.settings.dt_s = 60.0;
        m
    };
    let mut f = cold_box_forcing(None);
    f.atmosphere.wind_u = uniform(8.0);
    f.atmosphere.wind_v = uniform(-3.0);
    f.seal();
    let mut a = setup();
    a.step(&f, NIGHT, NIGHT + 3600.0).unwrap();
    let saved = a.state();
    let file = encode(&Checkpoint {
        scene: "box".into(),
        scene_hash: "0".into(),
        step: 1,
        time_s: NIGHT + 3600.0,
        model: saved.clone(),
        outputs: OutputsState {
            snaps: Vec::new(),
            station: Vec::new(),
            reached_s: NIGHT + 3600.0,
            worst_energy: 0.0,
            worst_mass: 0.0,
            substeps: 0,
            new_particles: 0,
            particles: saved.particles.len(),
        },
    });
    let read = decode(&file, std::path::Path::new("box.ckpt"))
        .unwrap()
        .model;
    let mut b = setup();
    b.restore(read).unwrap();
    let (ra, rb) = (
        a.step(&f, NIGHT + 3600.0, NIGHT + 7200.0).unwrap(),
        b.step(&f, NIGHT + 3600.0, NIGHT + 7200.0).unwrap(),
    );
    assert_eq!(ra, rb);
    let bits = |m: &IceModel| -> Vec<u64> {
        let p = &m.particles;
        let g = &m.budget;
        let arrays = [
            &p.x,
            &p.y,
            &p.u,
            &p.v,
            &p.mass,
            &p.thickness,
            &p.conc,
            &p.sml,
            &p.sml0,
            &p.dens,
            &p.dens0,
        ];
        let budget = [
            g.initial,
            g.basal,
            g.new_ice,
            g.surface_melt,
            g.sublimation,
            g.outflow,
        ];
        arrays
            .iter()
            .flat_map(|v| v.iter().copied())
            .chain(p.elastic.iter().chain(&p.stress).flatten().copied())
            .chain(
                m.columns
                    .iter()
                    .flat_map(|c| [c.h, c.t_surface].into_iter().chain(c.t.iter().copied())),
            )
            .chain(m.nodes.pool.iter().copied())
            .chain(budget)
            .map(f64::to_bits)
            .collect()
    };
    assert!(a.particles.len() > 30);
    assert!(
        bits(&a) == bits(&b),
        "the restored model steps to other bits"
    );
    assert_eq!(a.particles.id, b.particles.id);
    assert_eq!(a.particles.next_id, b.particles.next_id);
    assert_eq!(a.dynamics.rebuilds(), b.dynamics.rebuilds());

    let mut d = setup();
    let before = d.particles.clone();
    let mut misfit = saved.clone();
    misfit.columns.pop();
    let e = d.restore(misfit).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "the saved model state does not fit this model: columns is {}, expected {}",
            saved.particles.len() - 1,
            saved.particles.len()
        )
    );
    assert_eq!(d.particles, before);
    let mut pool = saved.clone();
    pool.pool.push(0.0);
    let e = d.restore(pool).unwrap_err();
    assert!(e.to_string().contains("pool is 26, expected 25"), "{e}");
    // Pair lists no build could make are refused, never indexed.
    let n = saved.particles.len() as u32;
    assert!(!saved.dynamics.pairs.i.is_empty());
    type Edit = Box<dyn Fn(&mut ModelState)>;
    let edits: [(&str, Edit); 4] = [
        ("range", Box::new(move |s| s.dynamics.pairs.j[0] = n)),
        ("order", Box::new(|s| s.dynamics.pairs.i.reverse())),
        (
            "length",
            Box::new(|s| {
                s.dynamics.pairs.w.pop();
            }),
        ),
        ("skin", Box::new(|s| s.dynamics.pairs.skin = f64::NAN)),
    ];
    for (what, edit) in edits {
        let mut bad = saved.clone();
        edit(&mut bad);
        let e = d.restore(bad).unwrap_err();
        assert!(e.to_string().contains("the neighbour list"), "{what}: {e}");
        assert_eq!(d.particles, before, "{what}");
    }
    // A kernel shape that is not an ellipse of determinant 1.
    for bad_shape in [[f64::NAN, 0.0, 1.0], [2.0, 0.0, 2.0], [-1.0, 0.0, -1.0]] {
        let mut bad = saved.clone();
        bad.particles.shape[0] = bad_shape;
        let e = d.restore(bad).unwrap_err();
        assert!(e.to_string().contains("kernel shape"), "{bad_shape:?}: {e}");
        assert_eq!(d.particles, before);
    }
    let mut ids = saved;
    ids.particles.next_id = 0;
    let e = d.restore(ids).unwrap_err();
    assert!(e.to_string().contains("identities"), "{e}");
}
