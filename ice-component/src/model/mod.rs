//! The coupled ice model of the paper: SPH particles for the dynamics, each carrying a full
//! column for the thermodynamics, stepped over one coupling interval by [`IceModel::step`]:
//!
//! 1. **columns** — sample the atmosphere (and the ocean heat flux) at every particle and step
//!    its column (eq. 8-13, 18-20; rayon, one column per task), every `thermo_dt_s`;
//! 2. **mass** — each particle's mass follows its column: m ← m h_new/h_old (its ice area is
//!    kept), so the SPH mass density, concentration and smoothing length follow in the next
//!    density stage; melted-out particles leave; sublimation and deposition move mass too;
//! 3. **new ice** — open water losing heat below freezing makes frazil ([`new_ice`]), joining
//!    nearby particles or forming new ones;
//! 4. **dynamics** — the SPH pipeline ([`crate::pipeline::Dynamics::step`]) in steps of
//!    `dt_s`, sub-cycled by its own limits; the columns follow outflow and ridging;
//! 5. **budget** — the mass budget is closed after every interval.
//!
//! The projection of the result onto the peers' grids is the coupling layer's job
//! ([`crate::coupling::regrid`]); the model hands it per-particle means over the interval
//! ([`IceModel::diag`]). No I/O, no clock beyond the stage timers.

pub mod budget;
pub mod forcing;
pub mod new_ice;
pub mod state;

use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::dynamics::boundary::Domain;
use crate::dynamics::geo::LocalProjection;
use crate::dynamics::params::DynParams;
use crate::pipeline::{DynError, DynReport, Dynamics};
use crate::sph::Particles;
use crate::sph::neighbours::CellList;
use crate::thermo::column::{OPEN_WATER, add_new_ice, new_ice_energy};
use crate::thermo::{Column, StepReport, ThermoError, ThermoParams};

pub use budget::MassBudget;
pub use forcing::{AtmosphereFields, Forcing, OceanFields, SampleError};
pub use new_ice::{FrazilNodes, NewIceParams};
pub use state::{ModelState, StateMismatch};

/// What runs and how often.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelSettings {
    /// SPH dynamics on.
    pub dynamics: bool,
    /// Column thermodynamics on.
    pub thermodynamics: bool,
    /// Dynamics step, s (sub-cycled by the stability limits).
    pub dt_s: f64,
    /// Thermodynamic step, s: a whole number of dynamics steps that divides the coupling
    /// interval.
    pub thermo_dt_s: f64,
    /// Ocean heat flux when no ocean provides one, W/m² (None: the column parameter).
    pub ocean_heat_flux: Option<f64>,
    /// New ice.
    pub new_ice: NewIceParams,
    /// Lattice spacing of the particles (and the open-water nodes), m.
    pub spacing_m: f64,
    /// Smoothing length of a new particle, in spacings.
    pub sml_factor: f64,
}

/// Why a step failed.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The dynamics refused a step.
    #[error("dynamics at t = {time_s} s: {source}")]
    Dynamics {
        /// Model time, s since 1970 UTC.
        time_s: f64,
        /// Cause.
        source: DynError,
    },
    /// A column step failed.
    #[error(
        "column of particle {particle} (lon {lon:.4}, lat {lat:.4}) at t = {time_s} s: {source}"
    )]
    Column {
        /// Particle index.
        particle: usize,
        /// Longitude.
        lon: f64,
        /// Latitude.
        lat: f64,
        /// Model time.
        time_s: f64,
        /// Cause.
        source: ThermoError,
    },
    /// Forcing could not be sampled.
    #[error("forcing of {what} at t = {time_s} s: {source}")]
    Forcing {
        /// Particle or node.
        what: String,
        /// Model time.
        time_s: f64,
        /// Cause.
        source: SampleError,
    },
    /// The interval is not a whole number of steps.
    #[error("interval {t0} → {t1} s is not a positive whole number of {dt} s steps")]
    Interval {
        /// Start.
        t0: f64,
        /// End.
        t1: f64,
        /// Step.
        dt: f64,
    },
    /// A column step did not conserve energy.
    #[error(
        "column of particle {particle} at t = {time_s} s: energy residual {residual:e} W/m² exceeds {MAX_ENERGY_RESIDUAL:e} W/m²"
    )]
    Energy {
        /// Particle.
        particle: usize,
        /// Residual, W/m².
        residual: f64,
        /// Model time.
        time_s: f64,
    },
    /// The dynamics and the columns were given different values of one physical constant.
    #[error("{name}: the dynamics have {dynamics} and the columns {thermo}; one value serves both")]
    Inconsistent {
        /// The constant.
        name: &'static str,
        /// The dynamics' value.
        dynamics: f64,
        /// The columns' value.
        thermo: f64,
    },
    /// The mass budget does not close.
    #[error("mass budget residual {residual:e} (relative) at t = {time_s} s exceeds {limit:e}")]
    Budget {
        /// Relative residual.
        residual: f64,
        /// Limit.
        limit: f64,
        /// Model time.
        time_s: f64,
    },
}

/// Largest energy residual of a column step accepted (enthalpy form), W/m² (issue 3's bar).
pub const MAX_ENERGY_RESIDUAL: f64 = 1e-3;

/// Relative mass-budget residual accepted after an interval.
pub const MAX_MASS_RESIDUAL: f64 = 1e-10;

/// Per-particle sums over the current coupling interval (for the feedback), SI. The exchange
/// terms are extensive — integrated over the particle's ice area at each step and over time
/// (J, kg, m² s) — so the projection onto a peer's grid conserves them whatever the area does
/// in between (growth, new ice, ridging).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ParticleDiag {
    /// Seconds of thermodynamics summed.
    pub seconds: f64,
    /// Ice area × seconds, m² s (the weight of the means over the ice).
    pub area_seconds: f64,
    /// Upward sensible heat, J.
    pub sensible_up: f64,
    /// Upward latent heat, J.
    pub latent_up: f64,
    /// Upward longwave, J.
    pub lw_up: f64,
    /// Albedo × m² s.
    pub albedo: f64,
    /// Heat into the ocean, J.
    pub heat_to_ocean: f64,
    /// Fresh water into the ocean (negative while freezing), kg.
    pub fresh_water: f64,
    /// Thickness change, m.
    pub growth: f64,
    /// Surface melt over the interval, m (≤ 0).
    pub dh_top: f64,
    /// Basal change over the interval, m.
    pub dh_bottom: f64,
    /// Every column flux × s (divide by `seconds` for the mean).
    pub fluxes: crate::thermo::column::Fluxes,
    /// Largest |energy residual| of a step, W/m².
    pub max_residual: f64,
}

/// A particle that left during the interval, where it was, and what it exchanged.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Departed {
    /// Last position east, m.
    pub x: f64,
    /// Last position north, m.
    pub y: f64,
    /// Smoothing length, m.
    pub sml: f64,
    /// Its sums over the interval.
    pub diag: ParticleDiag,
}

/// Wall time of each stage, summed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Column thermodynamics (with the forcing sampling and the mass update).
    pub thermodynamics: Duration,
    /// New ice.
    pub new_ice: Duration,
    /// SPH dynamics.
    pub dynamics: Duration,
}

/// What one interval did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IntervalReport {
    /// Dynamics sub-steps.
    pub substeps: usize,
    /// Thermodynamic steps.
    pub thermo_steps: usize,
    /// Particles at the end.
    pub particles: usize,
    /// Particles formed from frazil.
    pub new_particles: usize,
    /// Largest |energy residual| of any column step, W/m².
    pub max_energy_residual: f64,
    /// Relative mass-budget residual at the end.
    pub mass_residual: f64,
}

/// The model state and its machinery.
#[derive(Debug)]
pub struct IceModel {
    /// What runs.
    pub settings: ModelSettings,
    /// Column physics.
    pub thermo: ThermoParams,
    /// SPH dynamics (also gives the density stage and the kernel when the dynamics is off).
    pub dynamics: Dynamics,
    /// The plane.
    pub projection: LocalProjection,
    /// Particles.
    pub particles: Particles,
    /// One column per particle, same order.
    pub columns: Vec<Column>,
    /// The last column step of each particle (default before the first).
    pub last: Vec<StepReport>,
    /// Sums over the current interval, per particle.
    pub diag: Vec<ParticleDiag>,
    /// Particles that left in the current interval (melted out), with their sums.
    pub departed: Vec<Departed>,
    /// Open-water nodes.
    pub nodes: FrazilNodes,
    /// Mass budget.
    pub budget: MassBudget,
    /// Stage timers.
    pub times: StageTimes,
}

impl IceModel {
    /// A model of `particles` (initialised densities) with linear-profile columns of their
    /// thickness from `t_surface` (°C) to the base; `nodes` are the open-water nodes.
    #[allow(clippy::too_many_arguments)] // the pieces of a model
    pub fn new(
        settings: ModelSettings,
        thermo: ThermoParams,
        dyn_params: DynParams,
        domain: Domain,
        projection: LocalProjection,
        particles: Particles,
        t_surface: f64,
        nodes: FrazilNodes,
    ) -> Result<IceModel, ModelError> {
        for (name, dynamics, thermo) in [
            ("rho_ice", dyn_params.rho_ice, thermo.rho_ice),
            ("rho_air", dyn_params.rho_air, thermo.rho_air),
        ] {
            if dynamics != thermo {
                return Err(ModelError::Inconsistent {
                    name,
                    dynamics,
                    thermo,
                });
            }
        }
        let dynamics =
            Dynamics::new(dyn_params, domain).map_err(|source| ModelError::Dynamics {
                time_s: f64::NAN,
                source,
            })?;
        let columns: Vec<Column> = particles
            .thickness
            .iter()
            .map(|&h| Column::linear(&thermo, h, t_surface.min(-0.01)))
            .collect();
        let n = particles.len();
        let budget = MassBudget {
            initial: particles.total_mass(),
            ..MassBudget::default()
        };
        Ok(IceModel {
            settings,
            thermo,
            dynamics,
            projection,
            particles,
            columns,
            last: vec![StepReport::default(); n],
            diag: vec![ParticleDiag::default(); n],
            departed: Vec::new(),
            nodes,
            budget,
            times: StageTimes::default(),
        })
    }

    /// Advances the model from `t0` to `t1` (s since 1970 UTC) under `forcing`.
    pub fn step(
        &mut self,
        forcing: &Forcing,
        t0: f64,
        t1: f64,
    ) -> Result<IntervalReport, ModelError> {
        let s = &self.settings;
        let dt = if s.dynamics { s.dt_s } else { s.thermo_dt_s };
        let steps = (t1 - t0) / dt;
        if !(steps >= 0.5 && (steps - steps.round()).abs() < 1e-9 * steps) {
            return Err(ModelError::Interval { t0, t1, dt });
        }
        let steps = steps.round() as usize;
        let per_thermo = if s.dynamics {
            ((s.thermo_dt_s / s.dt_s).round() as usize).max(1)
        } else {
            1
        };
        let (thermo_on, dyn_on) = (s.thermodynamics, s.dynamics);
        let thermo_dt = per_thermo as f64 * dt;
        let mut rep = IntervalReport::default();
        self.diag
            .iter_mut()
            .for_each(|d| *d = ParticleDiag::default());
        // Those that left in the previous interval were fed back with it.
        self.departed.clear();
        for n in 0..steps {
            let t = t0 + n as f64 * dt;
            if thermo_on && n % per_thermo == 0 {
                let clock = Instant::now();
                let worst = self.columns_step(forcing, t, thermo_dt)?; // 1-2
                rep.max_energy_residual = rep.max_energy_residual.max(worst);
                rep.thermo_steps += 1;
                self.times.thermodynamics += clock.elapsed();
                if self.settings.new_ice.enabled {
                    let clock = Instant::now();
                    rep.new_particles += self.new_ice(forcing, t, thermo_dt)?; // 3
                    self.times.new_ice += clock.elapsed();
                }
            }
            let clock = Instant::now();
            if dyn_on {
                let r = self.dynamics_step(forcing, t, dt)?; // 4
                rep.substeps += r.substeps;
            } else if thermo_on && n % per_thermo == 0 {
                // Without dynamics the density stage still turns mass into concentration.
                self.dynamics.neighbours(&self.particles);
                self.dynamics.density(&mut self.particles);
                self.follow_ridging();
            }
            self.times.dynamics += clock.elapsed();
        }
        // 5: the budget.
        let residual = self.budget.residual(
            self.particles.total_mass(),
            self.nodes.pooled() * self.thermo.rho_ice,
        );
        rep.mass_residual = residual;
        if residual.is_nan() || residual.abs() > MAX_MASS_RESIDUAL {
            return Err(ModelError::Budget {
                residual,
                limit: MAX_MASS_RESIDUAL,
                time_s: t1,
            });
        }
        rep.particles = self.particles.len();
        Ok(rep)
    }

    /// Stages 1-2: every column over `dt` from `t`, then each particle's mass and thickness.
    /// Returns the largest |energy residual|.
    fn columns_step(&mut self, forcing: &Forcing, t: f64, dt: f64) -> Result<f64, ModelError> {
        let p = &self.particles;
        let proj = self.projection;
        let q_w = self.settings.ocean_heat_flux;
        let forcings: Vec<_> = (0..p.len())
            .into_par_iter()
            .with_min_len(256)
            .map(|k| forcing.column_at(p.x[k], p.y[k], proj.inverse(p.x[k], p.y[k]), t, q_w))
            .collect();
        let forcings = forcings
            .into_iter()
            .enumerate()
            .map(|(k, f)| {
                f.map_err(|source| ModelError::Forcing {
                    what: format!("particle {k}"),
                    time_s: t,
                    source,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let thermo = &self.thermo;
        let results: Vec<Result<StepReport, ThermoError>> = self
            .columns
            .par_iter_mut()
            .with_min_len(16)
            .zip(&forcings)
            .map(|(col, f)| crate::thermo::step(thermo, col, f, dt))
            .collect();
        let mut worst: f64 = 0.0;
        let mut keep = Vec::with_capacity(results.len());
        let rho = self.thermo.rho_ice;
        for (k, r) in results.into_iter().enumerate() {
            let r = r.map_err(|source| {
                let (lon, lat) = proj.inverse(self.particles.x[k], self.particles.y[k]);
                ModelError::Column {
                    particle: k,
                    lon,
                    lat,
                    time_s: t,
                    source,
                }
            })?;
            worst = worst.max(r.energy_residual.abs());
            let closes = self.thermo.latent == crate::thermo::params::LatentHeat::PaperLiteral
                || r.energy_residual.abs() <= MAX_ENERGY_RESIDUAL;
            if !closes {
                return Err(ModelError::Energy {
                    particle: k,
                    residual: r.energy_residual,
                    time_s: t,
                });
            }
            let p = &mut self.particles;
            let (h_old, h_new) = (p.thickness[k], self.columns[k].h.max(0.0));
            let m = p.mass[k];
            let m_new = if h_new <= OPEN_WATER {
                0.0
            } else {
                m * (h_new / h_old)
            };
            let top = m * (r.dh_top / h_old);
            let sub = m * (r.dh_sublimation / h_old);
            self.budget.surface_melt -= top;
            self.budget.sublimation -= sub;
            self.budget.basal += (m_new - m) - top - sub;
            p.mass[k] = m_new;
            p.thickness[k] = if h_new <= OPEN_WATER { 0.0 } else { h_new };
            // Growth and melt change the mass, not the packing: the reference density of eq. 7
            // follows, so the smoothing length does not react to thermodynamics.
            if m > 0.0 {
                p.dens0[k] *= m_new / m;
            }
            let d = &mut self.diag[k];
            let fl = &r.fluxes;
            // The ice area over the step (kept by the column; m = ρ_i h × area).
            let area = m / (rho * h_old);
            let a_dt = area * dt;
            d.seconds += dt;
            d.area_seconds += a_dt;
            d.sensible_up -= fl.sensible * a_dt;
            d.latent_up -= fl.latent * a_dt;
            d.lw_up += fl.lw_up * a_dt;
            d.albedo += fl.albedo * a_dt;
            d.heat_to_ocean += (r.to_ocean + fl.sw_transmitted - fl.ocean) * a_dt;
            // Every mass change but sublimation is water taken from or given to the ocean.
            d.fresh_water -= (m_new - m) - sub;
            d.growth += h_new - h_old;
            d.dh_top += r.dh_top;
            d.dh_bottom += r.dh_bottom;
            d.max_residual = d.max_residual.max(r.energy_residual.abs());
            crate::driver::column::add(&mut d.fluxes, fl, dt);
            keep.push(h_new > OPEN_WATER);
            self.last[k] = r;
        }
        if keep.iter().any(|k| !k) {
            self.remove(&keep);
        }
        Ok(worst)
    }

    /// Removes the particles (and their columns) not kept; what they exchanged in this
    /// interval stays in [`IceModel::departed`] for the feedback.
    fn remove(&mut self, keep: &[bool]) {
        for (k, _) in keep.iter().enumerate().filter(|(_, k)| !**k) {
            let p = &self.particles;
            self.departed.push(Departed {
                x: p.x[k],
                y: p.y[k],
                sml: p.sml[k],
                diag: self.diag[k].clone(),
            });
        }
        self.dynamics.particles_changed();
        let mut it = keep.iter();
        self.columns.retain(|_| *it.next().unwrap_or(&true));
        let mut it = keep.iter();
        self.last.retain(|_| *it.next().unwrap_or(&true));
        let mut it = keep.iter();
        self.diag.retain(|_| *it.next().unwrap_or(&true));
        self.particles.retain(keep);
    }

    /// Stage 3: frazil in open water. Returns the number of particles formed.
    fn new_ice(&mut self, forcing: &Forcing, t: f64, dt: f64) -> Result<usize, ModelError> {
        let th = &self.thermo;
        let ni = self.settings.new_ice.clone();
        let q_new = new_ice_energy(th);
        let p = &self.particles;
        let kernel = self.dynamics.kernel.as_ref();
        let reach = kernel.support() * crate::sph::interpolate::longest_reach(p);
        let capture = ni.capture_spacings * self.settings.spacing_m;
        let cells = (!p.is_empty()).then(|| CellList::build(&p.x, &p.y, reach.max(capture)));
        let nodes = &self.nodes;
        let area = nodes.area;
        let per_node: Vec<Result<new_ice::NodeFrazil, ModelError>> = (0..nodes.x.len())
            .into_par_iter()
            .with_min_len(256)
            .map(|k| {
                let f = new_ice::node_forcing(forcing, nodes, k, t).map_err(|source| {
                    ModelError::Forcing {
                        what: format!("open-water node {k}"),
                        time_s: t,
                        source,
                    }
                })?;
                let (mut q_ow, _) = new_ice::open_water_flux(th, ni.albedo_water, &f);
                // Water above its freezing point cools first (the ocean's business): no frazil.
                let (x, y) = (nodes.x[k], nodes.y[k]);
                let outside = |field| ModelError::Forcing {
                    what: format!("open-water node {k}"),
                    time_s: t,
                    source: SampleError::Outside { field, x, y },
                };
                let t_f = match &forcing.ocean.t_freeze {
                    Some(g) => g.bilinear(x, y).ok_or_else(|| outside("t_freeze"))?.0,
                    None => th.base_temperature + crate::thermo::radiation::KELVIN,
                };
                if let Some(sst) = &forcing.ocean.sst
                    && sst.bilinear(x, y).ok_or_else(|| outside("sst"))?.0
                        > t_f + new_ice::SST_TOLERANCE_K
                {
                    q_ow = q_ow.max(0.0);
                }
                let mut conc = 0.0;
                let mut nearest: Option<(f64, usize)> = None;
                if let Some(cells) = &cells {
                    cells.for_each_near(x, y, |j| {
                        let (dx, dy) = (x - p.x[j], y - p.y[j]);
                        let r2 = dx * dx + dy * dy;
                        let w = crate::sph::interpolate::weight(p, kernel, j, dx, dy);
                        if w > 0.0 {
                            conc += p.mass[j] / p.dens[j] * p.conc[j] * w;
                        }
                        if r2 <= capture * capture && nearest.is_none_or(|(d, i)| (r2, j) < (d, i))
                        {
                            nearest = Some((r2, j));
                        }
                    });
                }
                let conc = conc.clamp(0.0, 1.0);
                let volume = if q_ow < 0.0 {
                    -q_ow * (1.0 - conc) * dt / q_new * area
                } else {
                    0.0
                };
                Ok(new_ice::NodeFrazil {
                    volume,
                    joins: nearest.map(|n| n.1),
                    q_ow,
                    conc,
                })
            })
            .collect();
        let rho = th.rho_ice;
        let mut formed = 0;
        for (k, r) in per_node.into_iter().enumerate() {
            let r = r?;
            if r.volume <= 0.0 {
                continue;
            }
            self.budget.new_ice += rho * r.volume;
            match r.joins {
                Some(j) => self.join(j, r.volume),
                None => {
                    self.nodes.pool[k] += r.volume;
                    if self.nodes.pool[k] >= ni.seed_volume_m * area {
                        let v = std::mem::take(&mut self.nodes.pool[k]);
                        self.seed(self.nodes.x[k], self.nodes.y[k], v);
                        formed += 1;
                    }
                }
            }
        }
        Ok(formed)
    }

    /// Adds `volume` m³ of new ice to particle `j` (lateral growth at the new-ice thickness).
    fn join(&mut self, j: usize, volume: f64) {
        let rho = self.thermo.rho_ice;
        let h_new = self.settings.new_ice.h_new;
        let p = &mut self.particles;
        let (m, h) = (p.mass[j], p.thickness[j]);
        let ice_volume = m / rho;
        let ice_area = ice_volume / h;
        let h_after = (ice_volume + volume) / (ice_area + volume / h_new);
        add_new_ice(
            &self.thermo,
            &mut self.columns[j],
            volume / ice_volume,
            h_after,
        );
        p.mass[j] = m + rho * volume;
        p.thickness[j] = h_after;
        // The particle grew sideways: its reference density of eq. 7 follows its mass.
        p.dens0[j] *= p.mass[j] / m;
        self.diag[j].fresh_water -= rho * volume;
    }

    /// A new particle of `volume` m³ of new ice at (x, y).
    fn seed(&mut self, x: f64, y: f64, volume: f64) {
        let rho = self.thermo.rho_ice;
        let s = &self.settings;
        let h = s.new_ice.h_new;
        let mass = rho * volume;
        let sml = s.sml_factor * s.spacing_m;
        let p = &mut self.particles;
        p.push(
            x,
            y,
            mass,
            h,
            (volume / h / (s.spacing_m * s.spacing_m)).min(1.0),
            sml,
        );
        // M0 of eq. 7: the density of a lattice of such particles.
        let k = p.len() - 1;
        p.dens0[k] = mass / (s.spacing_m * s.spacing_m);
        p.dens[k] = p.dens0[k];
        self.columns.push(Column::linear(
            &self.thermo,
            h,
            self.thermo.base_temperature,
        ));
        self.last.push(StepReport::default());
        self.diag.push(ParticleDiag {
            fresh_water: -mass,
            ..ParticleDiag::default()
        });
    }

    /// Stage 4: one dynamics step; the columns follow outflow and ridging.
    fn dynamics_step(
        &mut self,
        forcing: &Forcing,
        t: f64,
        dt: f64,
    ) -> Result<DynReport, ModelError> {
        let r = self
            .dynamics
            .step(&mut self.particles, forcing, t, dt)
            .map_err(|source| ModelError::Dynamics { time_s: t, source })?;
        self.budget.outflow += r.outflow_mass;
        if !r.outflow.is_empty() {
            // The columns are in the particles' order before the step: the ascending merge of
            // the identities still there and those that left.
            let (alive, left) = (&self.particles.id, &r.outflow);
            let (mut a, mut l) = (0, 0);
            let mut keep = Vec::with_capacity(alive.len() + left.len());
            while a < alive.len() || l < left.len() {
                if l < left.len() && (a == alive.len() || left[l].0 < alive[a]) {
                    let [x, y, sml] = left[l].1;
                    let diag = self.diag[keep.len()].clone();
                    self.departed.push(Departed { x, y, sml, diag });
                    keep.push(false);
                    l += 1;
                } else {
                    keep.push(true);
                    a += 1;
                }
            }
            let mut it = keep.iter();
            self.columns.retain(|_| *it.next().unwrap_or(&true));
            let mut it = keep.iter();
            self.last.retain(|_| *it.next().unwrap_or(&true));
            let mut it = keep.iter();
            self.diag.retain(|_| *it.next().unwrap_or(&true));
        }
        self.follow_ridging();
        Ok(r)
    }

    /// The density stage may thicken a particle (N capped at N_max): its column follows.
    fn follow_ridging(&mut self) {
        for (col, &h) in self.columns.iter_mut().zip(&self.particles.thickness) {
            if col.h != h && h > OPEN_WATER {
                col.h = h;
            }
        }
    }

    /// Index of the particle nearest to (x, y), if any (the lowest index on ties).
    pub fn nearest(&self, x: f64, y: f64) -> Option<usize> {
        let p = &self.particles;
        (0..p.len())
            .map(|k| ((p.x[k] - x).powi(2) + (p.y[k] - y).powi(2), k))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
            .map(|m| m.1)
    }
}
