//! New ice in open water (PHYSICS.md §3.5; CICE's frzmlt and add_new_ice).
//!
//! Open water sits at the freezing point T_f (the ice base temperature). Its net heat gain is
//!
//!   Q_ow = (1 − α_w) SW↓ + ε LW↓ − ε σ T_f⁴ + Q_c(T_f) + Q_e(T_f)   (W/m², into the water)
//!
//! with the bulk formulas of the ice surface (eq. 12, saturation over ice at T_f) and α_w the
//! open-water albedo. Where Q_ow < 0 the water makes frazil: a volume per unit area of
//!
//!   dV = −Q_ow (1 − A) dt / q_new
//!
//! in a step, A the local ice concentration and q_new the energy to form 1 m³ of new ice
//! ([`crate::thermo::column::new_ice_energy`]: ρ_i L in the paper's literal form, the
//! brine-pocket enthalpy otherwise — the same as for basal growth).
//!
//! Where the ocean provides a sea-surface temperature above the freezing point (by more than
//! [`SST_TOLERANCE_K`]), the water is left to the ocean to cool and makes no frazil.
//!
//! The open water is sampled at the nodes of the seeding lattice that lie on sea. Each node's
//! frazil joins the nearest particle within the capture radius (lateral growth at the
//! thickness `h_new`, as CICE's hfrazilmin: the particle's ice area grows by V/h_new, its
//! thickness tends to h_new) or, where no particle is near, collects at the node until it
//! holds `seed_volume_m` per unit area, when it becomes a new particle there.

use crate::dynamics::geo::LocalProjection;
use crate::thermo::ThermoParams;
use crate::thermo::radiation::{KELVIN, longwave_down, shortwave_down};
use crate::thermo::turbulent::{latent, sensible};

use super::forcing::Forcing;

/// Sea-surface temperature above the freezing point (the ice base temperature) within which
/// open water makes frazil, K; warmer water must first cool, which is the ocean's business.
pub const SST_TOLERANCE_K: f64 = 0.01;

/// Parameters of new-ice formation, SI.
#[derive(Clone, Debug, PartialEq)]
pub struct NewIceParams {
    /// Form new ice at all (true).
    pub enabled: bool,
    /// Thickness at which frazil collects, m (0.05: CICE's hfrazilmin).
    pub h_new: f64,
    /// Frazil volume per unit node area that makes a new particle, m (0.005: a particle of
    /// concentration ≈ 0.1 at `h_new`).
    pub seed_volume_m: f64,
    /// Open-water albedo α_w (0.06).
    pub albedo_water: f64,
    /// Capture radius as a multiple of the lattice spacing (1.0).
    pub capture_spacings: f64,
}

impl Default for NewIceParams {
    fn default() -> Self {
        Self {
            enabled: true,
            h_new: 0.05,
            seed_volume_m: 0.005,
            albedo_water: 0.06,
            capture_spacings: 1.0,
        }
    }
}

/// Net heat gain of open water at the freezing point, W/m² (positive warms the water), and its
/// terms (shortwave absorbed, longwave net, sensible, latent).
#[allow(clippy::too_many_arguments)] // the atmosphere at a point
pub fn open_water_flux(
    p: &ThermoParams,
    albedo_water: f64,
    f: &crate::thermo::ColumnForcing,
) -> (f64, [f64; 4]) {
    let t_f = p.base_temperature;
    let sw = f
        .sw_down
        .unwrap_or_else(|| shortwave_down(p, f.lat_deg, f.lon_deg, f.time_s, 10.0 * f.cloud));
    let lw = f
        .lw_down
        .unwrap_or_else(|| longwave_down(p, f.t_air, f.cloud));
    let eps = p.emissivity_ice;
    let terms = [
        (1.0 - albedo_water) * sw,
        eps * lw - eps * p.stefan_boltzmann * (t_f + KELVIN).powi(4),
        sensible(p, f.wind, f.t_air, t_f),
        latent(p, f.wind, f.q_air, t_f),
    ];
    (terms.iter().sum(), terms)
}

/// The open-water nodes: the sea nodes of the seeding lattice and the frazil each holds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrazilNodes {
    /// Node east, m.
    pub x: Vec<f64>,
    /// Node north, m.
    pub y: Vec<f64>,
    /// Longitude, degrees east.
    pub lon: Vec<f64>,
    /// Latitude, degrees north.
    pub lat: Vec<f64>,
    /// Frazil waiting at the node, m³.
    pub pool: Vec<f64>,
    /// Area each node stands for, m² (the lattice cell).
    pub area: f64,
}

impl FrazilNodes {
    /// Nodes at the given positions, each standing for `area` m².
    pub fn new(nodes: &[(f64, f64)], projection: &LocalProjection, area: f64) -> FrazilNodes {
        let mut n = FrazilNodes {
            area,
            ..FrazilNodes::default()
        };
        for &(x, y) in nodes {
            let (lon, lat) = projection.inverse(x, y);
            n.x.push(x);
            n.y.push(y);
            n.lon.push(lon);
            n.lat.push(lat);
            n.pool.push(0.0);
        }
        n
    }

    /// Frazil waiting at all nodes, m³ (summed in node order).
    pub fn pooled(&self) -> f64 {
        self.pool.iter().sum()
    }
}

/// What the frazil of one node does in a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NodeFrazil {
    /// New ice volume, m³ (≥ 0).
    pub volume: f64,
    /// The particle (index) that takes it, if one is within the capture radius.
    pub joins: Option<usize>,
    /// Net heat gain of the open water, W/m².
    pub q_ow: f64,
    /// Local ice concentration.
    pub conc: f64,
}

/// Forcing for the open water at a node (the forcing of a column there).
pub fn node_forcing(
    forcing: &Forcing,
    nodes: &FrazilNodes,
    k: usize,
    t_s: f64,
) -> Result<crate::thermo::ColumnForcing, super::forcing::SampleError> {
    forcing.column_at(
        nodes.x[k],
        nodes.y[k],
        (nodes.lon[k], nodes.lat[k]),
        t_s,
        None,
    )
}
