//! One ice column: state, forcing, and the step that chains radiation, turbulent fluxes,
//! conduction, growth and melt (eq. 8-13, 18-20), with an energy budget checked every step.
//!
//! Regimes: open water (h = 0: nothing to do; new-ice formation belongs with the ocean
//! coupling), the zero-layer model (linear profile, no heat capacity) for h below
//! `min_layered_thickness` or when `layers = 0`, and the layered model. Changing regime keeps
//! the column's enthalpy: the thickness absorbs the difference.

use super::conduction::{NoConvergence, Top, conduct};
use super::enthalpy::{conductivity, enthalpy, melting_point, temperature, warmest};
use super::params::{LatentHeat, SurfaceTemperature, ThermoParams};
use super::radiation::{KELVIN, albedo, longwave_down, shortwave_down};
use super::turbulent::{dq_sat_ice, latent, sensible};

/// Thickness below which a column is open water, m.
pub const OPEN_WATER: f64 = 1e-9;

/// State of one column. Temperatures °C.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Column {
    /// Ice thickness, m (0: open water).
    pub h: f64,
    /// Surface temperature, °C.
    pub t_surface: f64,
    /// Layer temperatures, top to bottom, °C (empty for the zero-layer model and open water).
    pub t: Vec<f64>,
}

impl Column {
    /// A column of thickness `h` with a linear profile from `t_surface` to the base temperature.
    pub fn linear(p: &ThermoParams, h: f64, t_surface: f64) -> Column {
        let mut c = Column {
            h,
            t_surface,
            t: Vec::new(),
        };
        if p.layers > 0 && h >= p.min_layered_thickness {
            c.t = linear_profile(p, t_surface, p.layers);
        }
        c
    }

    /// Enthalpy of the column, J/m² (relative to melted ice at its melting point).
    pub fn enthalpy(&self, p: &ThermoParams) -> f64 {
        self.enthalpy_with(p, &p.layer_salinity(self.t.len()))
    }

    /// [`Column::enthalpy`] with the layer salinities already at hand.
    fn enthalpy_with(&self, p: &ThermoParams, s: &[f64]) -> f64 {
        if self.h <= OPEN_WATER {
            return 0.0;
        }
        if self.t.is_empty() {
            return -new_ice_energy(p) * self.h;
        }
        let dz = self.h / self.t.len() as f64;
        self.t
            .iter()
            .zip(s)
            .map(|(&t, &s)| enthalpy(p, t, s) * dz)
            .sum()
    }
}

fn linear_profile(p: &ThermoParams, t_surface: f64, n: usize) -> Vec<f64> {
    let s = p.layer_salinity(n);
    (0..n)
        .map(|k| {
            let z = (k as f64 + 0.5) / n as f64;
            (t_surface + z * (p.base_temperature - t_surface)).min(warmest(p, s[k]))
        })
        .collect()
}

/// Energy to form 1 m³ of new basal ice (or, in the paper's literal form, ρL), J/m³.
pub fn new_ice_energy(p: &ThermoParams) -> f64 {
    match p.latent {
        LatentHeat::Enthalpy => -enthalpy(
            p,
            p.base_temperature.min(warmest(p, p.basal_salinity())),
            p.basal_salinity(),
        ),
        LatentHeat::PaperLiteral => p.rho_ice * p.latent_fusion,
    }
}

/// Forcing of one column for one step. SI units, temperatures °C (the coupling layer converts
/// from kelvin).
#[derive(Clone, Debug, PartialEq)]
pub struct ColumnForcing {
    /// Model time at the start of the step, s since 1970-01-01 UTC.
    pub time_s: f64,
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// 10 m wind speed, m/s.
    pub wind: f64,
    /// Air temperature, °C.
    pub t_air: f64,
    /// Specific humidity, kg/kg.
    pub q_air: f64,
    /// Cloud cover fraction, 0-1 (the paper's tenths / 10).
    pub cloud: f64,
    /// Downward shortwave, W/m² (replaces the parameterisation when given).
    pub sw_down: Option<f64>,
    /// Downward longwave, W/m² (replaces the parameterisation when given).
    pub lw_down: Option<f64>,
    /// Ocean heat flux into the ice base, W/m² (default: the parameter).
    pub ocean_heat_flux: Option<f64>,
}

/// Fluxes of one step, W/m², positive into the ice unless named "up".
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fluxes {
    /// Downward shortwave at the surface.
    pub sw_down: f64,
    /// Shortwave absorbed at the surface (not penetrating).
    pub sw_absorbed_surface: f64,
    /// Shortwave absorbed inside the ice.
    pub sw_absorbed_internal: f64,
    /// Shortwave passing through the base to the ocean.
    pub sw_transmitted: f64,
    /// Albedo used.
    pub albedo: f64,
    /// Downward longwave (before emissivity).
    pub lw_down: f64,
    /// Emitted longwave, up.
    pub lw_up: f64,
    /// Sensible heat into the surface.
    pub sensible: f64,
    /// Latent heat into the surface.
    pub latent: f64,
    /// Net atmospheric flux into the surface (absorbed SW at the surface + ε LW↓ − LW↑ + Q_c + Q_e).
    pub net_surface: f64,
    /// Conductive flux from the surface into the ice.
    pub cond_top: f64,
    /// Conductive flux from the base into the ice (up).
    pub cond_base: f64,
    /// Ocean heat flux into the base.
    pub ocean: f64,
}

/// What a column step did.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepReport {
    /// Fluxes.
    pub fluxes: Fluxes,
    /// Thickness change at the surface, m (≤ 0: melt).
    pub dh_top: f64,
    /// Thickness change at the base, m (> 0 growth, < 0 melt).
    pub dh_bottom: f64,
    /// Thickness change at the top from sublimation (< 0) or deposition (> 0), m
    /// (Q_e dt/(ρ_i L_sub); zero when [`ThermoParams::sublimation`] is off).
    pub dh_sublimation: f64,
    /// Enthalpy the sublimated or deposited ice brought into the column, J/m²: that of the ice
    /// deposited, or minus that of the ice sublimated (> 0, as ice enthalpy is negative).
    pub sublimation_enthalpy: f64,
    /// Heat passed to the ocean because the ice melted out, W/m² averaged over the step.
    pub to_ocean: f64,
    /// Energy residual, W/m² averaged over the step: (Δ(enthalpy) − enthalpy of the ice
    /// sublimated or deposited)/dt − (net surface flux + internally absorbed shortwave + ocean
    /// flux − heat passed on to the ocean).
    pub energy_residual: f64,
    /// Conduction iterations.
    pub iterations: usize,
    /// The column is open water after the step.
    pub open_water: bool,
    /// The surface was at its melting point.
    pub surface_melting: bool,
}

/// A column step that could not be done.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ThermoError {
    /// The conduction iteration did not converge.
    #[error(transparent)]
    NoConvergence(#[from] NoConvergence),
    /// A forcing value is not acceptable.
    #[error("column forcing {name} = {value}: {allowed}")]
    Forcing {
        /// Field.
        name: &'static str,
        /// Value.
        value: f64,
        /// Range.
        allowed: String,
    },
    /// The time step is not acceptable.
    #[error("time step {0} s: must be finite and > 0")]
    TimeStep(f64),
    /// A non-finite value appeared in the state (reported, never propagated).
    #[error("non-finite {what} after the step (h = {h} m)")]
    NonFinite {
        /// What.
        what: &'static str,
        /// Thickness.
        h: f64,
    },
}

fn check_forcing(f: &ColumnForcing) -> Result<(), ThermoError> {
    use super::params::forcing_range as r;
    let bad = |name, value: f64, (lo, hi): (f64, f64), unit: &'static str| {
        if value.is_finite() && (lo..=hi).contains(&value) {
            Ok(())
        } else {
            Err(ThermoError::Forcing {
                name,
                value,
                allowed: format!("must lie in [{lo}, {hi}] {unit}"),
            })
        }
    };
    bad("wind", f.wind, r::WIND_M_S, "m/s")?;
    bad("t_air (K)", f.t_air + KELVIN, r::T_AIR_K, "K")?;
    bad("q_air", f.q_air, r::Q_AIR_KG_KG, "kg/kg")?;
    bad("cloud", f.cloud, r::CLOUD, "")?;
    bad("time_s", f.time_s, (f64::MIN, f64::MAX), "s")?;
    bad("lat_deg", f.lat_deg, (-90.0, 90.0), "degrees north")?;
    bad("lon_deg", f.lon_deg, (-360.0, 360.0), "degrees east")?;
    if let Some(v) = f.sw_down {
        bad("sw_down", v, r::SW_DOWN_W_M2, "W/m²")?;
    }
    if let Some(v) = f.lw_down {
        bad("lw_down", v, r::LW_DOWN_W_M2, "W/m²")?;
    }
    if let Some(v) = f.ocean_heat_flux {
        bad("ocean_heat_flux", v, r::OCEAN_HEAT_FLUX_W_M2, "W/m²")?;
    }
    Ok(())
}

/// The atmosphere seen by the surface: everything that does not depend on T_s, and the flux
/// function of T_s.
struct Surface<'a> {
    p: &'a ThermoParams,
    sw_surface: f64,
    lw_absorbed: f64,
    wind: f64,
    t_air: f64,
    q_air: f64,
}

impl Surface<'_> {
    /// Net flux into the surface at T (°C) and its derivative.
    fn flux(&self, t: f64) -> (f64, f64) {
        let p = self.p;
        let tk = t + KELVIN;
        let eps_sigma = p.emissivity_ice * p.stefan_boltzmann;
        let f = self.sw_surface + self.lw_absorbed - eps_sigma * tk.powi(4)
            + sensible(p, self.wind, self.t_air, t)
            + latent(p, self.wind, self.q_air, t);
        let df = -4.0 * eps_sigma * tk.powi(3)
            - p.rho_air * p.cp_air * p.c_h * self.wind
            - p.rho_air * p.latent_sublimation * p.c_e * self.wind * dq_sat_ice(p, t);
        (f, df)
    }
}

/// Advances one column by `dt` seconds.
pub fn step(
    p: &ThermoParams,
    col: &mut Column,
    f: &ColumnForcing,
    dt: f64,
) -> Result<StepReport, ThermoError> {
    check_forcing(f)?;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ThermoError::TimeStep(dt));
    }
    if col.h <= OPEN_WATER {
        col.h = 0.0;
        col.t.clear();
        return Ok(StepReport {
            open_water: true,
            ..StepReport::default()
        });
    }
    let s_layers = p.layer_salinity(p.layers);
    let s_of = |n: usize| -> std::borrow::Cow<'_, [f64]> {
        if n == s_layers.len() {
            std::borrow::Cow::Borrowed(&s_layers[..])
        } else {
            std::borrow::Cow::Owned(p.layer_salinity(n))
        }
    };
    let e_before = col.enthalpy_with(p, &s_of(col.t.len()));
    let q_w = f.ocean_heat_flux.unwrap_or(p.ocean_heat_flux);
    let sw = f
        .sw_down
        .unwrap_or_else(|| shortwave_down(p, f.lat_deg, f.lon_deg, f.time_s, 10.0 * f.cloud));
    let lw = f
        .lw_down
        .unwrap_or_else(|| longwave_down(p, f.t_air, f.cloud));
    let alpha = albedo(p, col.h);
    let absorbed = (1.0 - alpha) * sw;
    let layered = !col.t.is_empty();
    let i0 = if layered { p.penetrating_fraction } else { 0.0 };
    let surf = Surface {
        p,
        sw_surface: (1.0 - i0) * absorbed,
        lw_absorbed: p.emissivity_ice * lw,
        wind: f.wind,
        t_air: f.t_air,
        q_air: f.q_air,
    };
    let mut fl = Fluxes {
        sw_down: sw,
        sw_absorbed_surface: surf.sw_surface,
        albedo: alpha,
        lw_down: lw,
        ocean: q_w,
        ..Fluxes::default()
    };
    let mut rep = StepReport::default();
    let q_new = new_ice_energy(p);

    // Heat given to melting at the surface and to the base budget, J/m².
    let (melt_top_energy, base_net, net_surface);
    if layered {
        let n = col.t.len();
        let s = s_of(n);
        let dz = col.h / n as f64;
        let pen = i0 * absorbed;
        // Beer's law: layer k absorbs pen (e^{-κ z_k} - e^{-κ z_{k+1}}); the attenuation over
        // one layer is the same factor for every layer.
        let per_layer = (-p.extinction * dz).exp();
        let mut above = 1.0;
        let source: Vec<f64> = (0..n)
            .map(|_| {
                let below = above * per_layer;
                let absorbed = pen * (above - below);
                above = below;
                absorbed
            })
            .collect();
        fl.sw_absorbed_internal = source.iter().sum();
        fl.sw_transmitted = pen * above;
        let flux = |t: f64| surf.flux(t);
        let top = match p.surface {
            SurfaceTemperature::EnergyBalance => Top::Free {
                flux: &flux,
                t_melt: melting_point(p, s[0]),
            },
            SurfaceTemperature::Prescribed(t) => Top::Fixed(t.min(melting_point(p, s[0]))),
        };
        let c = conduct(
            p,
            col.h,
            &mut col.t,
            &s,
            p.base_temperature,
            &source,
            top,
            dt,
        )?;
        col.t_surface = c.t_surface;
        rep.iterations = c.iterations;
        rep.surface_melting = c.capped;
        fl.cond_top = c.cond_top_down;
        fl.cond_base = c.cond_base_up;
        net_surface = match p.surface {
            SurfaceTemperature::EnergyBalance => surf.flux(c.t_surface).0,
            // A prescribed surface takes whatever the conduction needs.
            SurfaceTemperature::Prescribed(_) => c.cond_top_down,
        };
        melt_top_energy = (c.surface_melt_flux + c.internal_melt_flux) * dt;
        base_net = (c.cond_base_up - q_w) * dt;
    } else {
        // Zero-layer model: linear profile, no heat capacity, all shortwave at the surface.
        let s_mean = p.basal_salinity();
        let t_melt = melting_point(p, s_mean);
        let k_of = |ts: f64| conductivity(p, 0.5 * (ts + p.base_temperature), s_mean);
        let ts = match p.surface {
            SurfaceTemperature::Prescribed(t) => t.min(t_melt),
            SurfaceTemperature::EnergyBalance => {
                let mut ts = col.t_surface.min(t_melt);
                for _ in 0..p.max_iterations {
                    let g = k_of(ts) / col.h;
                    let (fa, dfa) = surf.flux(ts);
                    let r = fa + g * (p.base_temperature - ts);
                    let next = ts - r / (dfa - g);
                    if (next - ts).abs() < 1e-10 {
                        ts = next;
                        break;
                    }
                    ts = next;
                }
                ts.min(t_melt)
            }
        };
        col.t_surface = ts;
        let fc = k_of(ts) / col.h * (p.base_temperature - ts);
        fl.cond_top = -fc;
        fl.cond_base = fc;
        net_surface = match p.surface {
            SurfaceTemperature::EnergyBalance => surf.flux(ts).0,
            SurfaceTemperature::Prescribed(_) => -fc,
        };
        let melt = (net_surface + fc).max(0.0);
        rep.surface_melting = melt > 0.0 && ts >= t_melt;
        melt_top_energy = if rep.surface_melting { melt * dt } else { 0.0 };
        base_net = (fc - q_w) * dt;
    }
    fl.net_surface = net_surface;
    fl.lw_up = p.emissivity_ice * p.stefan_boltzmann * (col.t_surface + KELVIN).powi(4);
    fl.sensible = sensible(p, f.wind, f.t_air, col.t_surface);
    fl.latent = latent(p, f.wind, f.q_air, col.t_surface);

    let s_now = s_of(col.t.len());
    // Only with the surface energy balance: a prescribed surface temperature takes whatever
    // the conduction needs, and the atmosphere's latent flux is not part of it.
    let sublimated = if p.sublimation && p.surface == SurfaceTemperature::EnergyBalance {
        fl.latent * dt / (p.rho_ice * p.latent_sublimation)
    } else {
        0.0
    };
    let to_ocean = grow_and_melt(
        p,
        col,
        (&s_now[..], &s_layers[..]),
        (melt_top_energy, sublimated),
        base_net,
        q_new,
        &mut rep,
    );
    rep.to_ocean = to_ocean / dt;
    rep.open_water = col.h <= OPEN_WATER;
    let e_after = col.enthalpy_with(p, &s_of(col.t.len()));
    rep.energy_residual = (e_after - e_before - rep.sublimation_enthalpy) / dt
        - (net_surface + fl.sw_absorbed_internal + q_w - rep.to_ocean);
    rep.fluxes = fl;
    if !col.h.is_finite() || !col.t_surface.is_finite() || col.t.iter().any(|t| !t.is_finite()) {
        return Err(ThermoError::NonFinite {
            what: "column state",
            h: col.h,
        });
    }
    Ok(rep)
}

/// Melts `energy` (J/m²) worth of ice from the top (`from_top`) or the bottom slab by slab,
/// `cost(e)` being the energy to melt 1 m³ of ice of enthalpy `e`; returns the thickness melted
/// and the energy left over when no ice remains.
fn melt_end(
    slabs: &mut Vec<(f64, f64)>,
    mut energy: f64,
    from_top: bool,
    cost: &dyn Fn(f64) -> f64,
) -> (f64, f64) {
    let mut melted = 0.0;
    while energy > 0.0 {
        let Some(k) = (if from_top {
            (!slabs.is_empty()).then_some(0)
        } else {
            slabs.len().checked_sub(1)
        }) else {
            return (melted, energy);
        };
        let slab = &mut slabs[k];
        let c = cost(slab.1).max(1.0);
        if c * slab.0 <= energy {
            energy -= c * slab.0;
            melted += slab.0;
            slabs.remove(k);
        } else {
            melted += energy / c;
            slab.0 -= energy / c;
            energy = 0.0;
        }
    }
    (melted, 0.0)
}

/// Removes `thickness` m of ice from the top slabs; returns the thickness removed and its
/// enthalpy, J/m².
fn remove_top(slabs: &mut Vec<(f64, f64)>, mut thickness: f64) -> (f64, f64) {
    let (mut removed, mut enthalpy) = (0.0, 0.0);
    while thickness > 0.0 && !slabs.is_empty() {
        let slab = &mut slabs[0];
        let take = slab.0.min(thickness);
        removed += take;
        enthalpy += take * slab.1;
        thickness -= take;
        if take >= slab.0 {
            slabs.remove(0);
        } else {
            slab.0 -= take;
        }
    }
    (removed, enthalpy)
}

/// Applies surface melt (`top.0` J/m²), sublimation or deposition (`top.1` m of ice, < 0
/// removes), basal growth (`base_net` > 0, J/m²) or basal melt
/// (`base_net` < 0), remaps the layers to equal thickness conserving enthalpy, changes regime
/// when the thickness crosses `min_layered_thickness`. Returns heat left over when the ice
/// melted out (J/m²), which goes to the ocean.
///
/// `salinity` holds the layer salinities of the column as it is and of `p.layers` layers.
fn grow_and_melt(
    p: &ThermoParams,
    col: &mut Column,
    salinity: (&[f64], &[f64]),
    (melt_top, sublimated): (f64, f64),
    base_net: f64,
    q_new: f64,
    rep: &mut StepReport,
) -> f64 {
    let literal = p.latent == LatentHeat::PaperLiteral;
    // Piecewise-constant enthalpy profile: (thickness, enthalpy per volume), top to bottom.
    let mut slabs: Vec<(f64, f64)> = if col.t.is_empty() {
        vec![(col.h, -q_new)]
    } else {
        let n = col.t.len();
        let dz = col.h / n as f64;
        let mut slabs = Vec::with_capacity(n + 1);
        slabs.extend(
            col.t
                .iter()
                .zip(salinity.0)
                .map(|(&t, &s)| (dz, enthalpy(p, t, s))),
        );
        slabs
    };
    let melt_cost = |e: f64| {
        if literal {
            p.rho_ice * p.latent_fusion
        } else {
            -e
        }
    };
    // Surface melt from the top.
    let (melted_top, mut leftover) = melt_end(&mut slabs, melt_top, true, &melt_cost);
    rep.dh_top = -melted_top;
    // Sublimation takes the top ice with its enthalpy; deposition adds ice at the surface
    // temperature (with the salinity of the top layer, which the remap keeps).
    if sublimated < 0.0 {
        let (removed, e) = remove_top(&mut slabs, -sublimated);
        rep.dh_sublimation = -removed;
        rep.sublimation_enthalpy = -e;
    } else if sublimated > 0.0 && !slabs.is_empty() {
        let s_top = salinity
            .1
            .first()
            .copied()
            .unwrap_or_else(|| p.basal_salinity());
        let t = col.t_surface.min(warmest(p, s_top));
        // The zero-layer model's ice has the enthalpy of new ice by definition.
        let e = if col.t.is_empty() {
            -q_new
        } else {
            enthalpy(p, t, s_top)
        };
        slabs.insert(0, (sublimated, e));
        rep.dh_sublimation = sublimated;
        rep.sublimation_enthalpy = sublimated * e;
    }
    let mut dh_bottom = 0.0;
    if base_net >= 0.0 {
        if !slabs.is_empty() {
            dh_bottom = base_net / q_new;
            slabs.push((dh_bottom, -q_new));
        } else {
            leftover -= base_net;
        }
    } else {
        let (melted, rest) = melt_end(&mut slabs, -base_net, false, &melt_cost);
        dh_bottom = -melted;
        leftover += rest;
    }
    let h: f64 = slabs.iter().map(|s| s.0).sum();
    rep.dh_bottom = dh_bottom;
    let total_e: f64 = slabs.iter().map(|s| s.0 * s.1).sum();
    if h <= OPEN_WATER {
        col.h = 0.0;
        col.t.clear();
        // Whatever ice remained (≤ 1 nm) is counted as melted by the ocean.
        return leftover - total_e;
    }
    let n = p.layers;
    if n == 0 || h < p.min_layered_thickness {
        // Zero-layer model; keep the enthalpy: E = −q h.
        col.t.clear();
        col.h = -total_e / q_new;
        return leftover;
    }
    if col.t.is_empty() && h < 1.5 * p.min_layered_thickness {
        col.h = -total_e / q_new;
        return leftover;
    }
    let s = salinity.1;
    if col.t.is_empty() {
        // From the zero-layer model to layers: a linear profile, thickness chosen to keep E.
        let prof = linear_profile(p, col.t_surface, n);
        let mean_e: f64 = prof
            .iter()
            .zip(s)
            .map(|(&t, &s)| enthalpy(p, t, s))
            .sum::<f64>()
            / n as f64;
        col.h = total_e / mean_e;
        col.t = prof;
        return leftover;
    }
    // Conservative remap onto n equal layers.
    let dz = h / n as f64;
    let mut out = vec![0.0; n];
    let (mut k, mut z_in) = (0usize, 0.0f64);
    let mut slab_top = 0.0;
    let mut si = 0;
    while k < n && si < slabs.len() {
        let (thk, e) = slabs[si];
        let layer_bot = (k + 1) as f64 * dz;
        let slab_bot = slab_top + thk;
        let lo = z_in.max(slab_top);
        let hi = layer_bot.min(slab_bot);
        if hi > lo {
            out[k] += (hi - lo) * e;
        }
        if slab_bot <= layer_bot {
            si += 1;
            slab_top = slab_bot;
            z_in = slab_bot;
        } else {
            k += 1;
            z_in = layer_bot;
        }
    }
    col.h = h;
    col.t.clear();
    col.t.extend(
        out.iter()
            .zip(s)
            .map(|(&e_tot, &s)| temperature(p, e_tot / dz, s)),
    );
    // The inversion clamps at the melting point; report what that discarded as heat to the
    // ocean so the budget stays honest (it is zero unless a layer is fully melted).
    let e_new: f64 = col
        .t
        .iter()
        .zip(s)
        .map(|(&t, &s)| enthalpy(p, t, s) * dz)
        .sum();
    leftover + (total_e - e_new).max(0.0)
}

/// Merges new ice into a column (CICE's add_new_ice, one category): the column stands for ice
/// of thickness `col.h` over some area; `ratio` = V_new / (its volume) of new ice at the
/// enthalpy of new basal ice joins it, and the merged ice has thickness `h_after`. Each
/// layer's enthalpy per volume becomes the volume-weighted mean of the old layer and the new
/// ice (so the total enthalpy is conserved exactly); the layer temperatures follow.
pub fn add_new_ice(p: &ThermoParams, col: &mut Column, ratio: f64, h_after: f64) {
    if col.h <= OPEN_WATER {
        // Open water becomes new ice at the base temperature.
        *col = Column::linear(p, h_after, p.base_temperature);
        return;
    }
    if !col.t.is_empty() {
        let e_new = -new_ice_energy(p);
        let s = p.layer_salinity(col.t.len());
        for (t, &s) in col.t.iter_mut().zip(&s) {
            let e = (enthalpy(p, *t, s) + ratio * e_new) / (1.0 + ratio);
            *t = temperature(p, e, s);
        }
    }
    col.h = h_after;
}
