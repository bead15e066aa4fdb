//! Parameters of the column thermodynamics: every constant of the paper's Table 1 and every
//! choice between the paper's literal form and the corrected one (`PHYSICS.md` §3). Units SI,
//! temperatures in °C inside the column physics (the coupling layer converts from kelvin).

/// Latent heat used for growth and melt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LatentHeat {
    /// Energy of salty ice from its enthalpy (Bitz & Lipscomb 1999): less than ρL for salty ice.
    Enthalpy,
    /// The paper's eq. 18-19 literally: ρ_i L_i.
    PaperLiteral,
}

/// Surface albedo.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Albedo {
    /// A constant broadband albedo.
    Constant(f64),
    /// CCSM3 thin-ice form (CICE): α = α_ow + (α_ice − α_ow) min(atan(4h)/atan(1.2), 1).
    ThinIce {
        /// Open-water albedo (0.06).
        open_water: f64,
        /// Thick-ice albedo (broadband; 0.78 visible, 0.36 near-IR in CICE).
        thick_ice: f64,
    },
}

/// Downward longwave when the atmosphere does not provide it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Longwave {
    /// The paper's eq. 11: (1 + k C²) ε_a σ T_a⁴, C in tenths.
    Paper {
        /// Cloud coefficient k, per tenth² (PHYSICS.md: unconfirmed; 0.0017 gives +15 % at C = 3).
        k: f64,
        /// Atmospheric emissivity ε_a.
        emissivity_air: f64,
    },
    /// CICE/Rosati-Miyakoda form: σT_a⁴[1 − 0.261 exp(−7.77e−4 (273.15 − T_a)²)](1 + 0.275 C),
    /// C as a fraction.
    Cice,
}

/// Salinity profile of the ice, ppt.
#[derive(Clone, Debug, PartialEq)]
pub enum Salinity {
    /// The same salinity in every layer.
    Uniform(f64),
    /// Bitz-Lipscomb / Icepack profile S(z) = (S_max/2)[1 − cos(π z^{0.407/(z+0.573)})],
    /// z the normalised depth from the top.
    Bl99 {
        /// S_max, ppt (3.2).
        s_max: f64,
    },
    /// One value per layer, top to bottom (its length must equal the number of layers).
    PerLayer(Vec<f64>),
}

/// How the surface temperature is obtained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SurfaceTemperature {
    /// Solved from the surface energy balance, capped at the melting point.
    EnergyBalance,
    /// Prescribed, °C (Stefan-type tests, or an atmosphere that computes it).
    Prescribed(f64),
}

/// Every parameter of the column physics, with the paper's Table 1 as defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct ThermoParams {
    /// Number of layers; 0 selects the zero-layer model (linear profile, no heat capacity).
    pub layers: usize,
    /// Ice density ρ_i, kg/m³ (917).
    pub rho_ice: f64,
    /// Specific heat of pure ice c_i, J/(kg K) (2093).
    pub c_ice: f64,
    /// Latent heat of fusion L_i, J/kg (0.33e6).
    pub latent_fusion: f64,
    /// Latent heat of sublimation, J/kg (2.835e6).
    pub latent_sublimation: f64,
    /// Conductivity of pure ice k_i, W/(m K) (2.03).
    pub k_ice: f64,
    /// Brine conductivity coefficient β, W/(m ppt) (0.13, Icepack; 0.117 MU71).
    pub beta_brine: f64,
    /// Floor of the conductivity, W/(m K) (0.10, Icepack's kimin).
    pub k_min: f64,
    /// Liquidus slope μ, °C/ppt: melting point T_m = −μ S (0.054).
    pub mu_liquidus: f64,
    /// Salinity profile.
    pub salinity: Salinity,
    /// Salinity of newly grown basal ice, ppt (None: the profile's bottom value).
    pub new_ice_salinity: Option<f64>,
    /// Latent heat form.
    pub latent: LatentHeat,
    /// Surface emissivity ε_i (0.97).
    pub emissivity_ice: f64,
    /// Stefan-Boltzmann constant, W/(m² K⁴).
    pub stefan_boltzmann: f64,
    /// Bulk transfer coefficient of sensible heat C_H (1.75e-3).
    pub c_h: f64,
    /// Bulk transfer coefficient of latent heat C_E (1.75e-3).
    pub c_e: f64,
    /// Air density ρ_a, kg/m³ (1.29).
    pub rho_air: f64,
    /// Specific heat of air c_p, J/(kg K) (1005).
    pub cp_air: f64,
    /// Solar constant I_0, W/m² (1361).
    pub solar_constant: f64,
    /// Atmospheric transparency a of eq. 8 (0.83: the paper's Table 1 "m", read as a; PHYSICS.md).
    pub transparency: f64,
    /// Air mass: `None` uses m = 1/cos Z (PHYSICS.md's reading); `Some(m)` a constant exponent.
    pub air_mass: Option<f64>,
    /// Albedo.
    pub albedo: Albedo,
    /// Fraction of the absorbed shortwave that penetrates below the surface, i0 (0.17, MU71).
    pub penetrating_fraction: f64,
    /// Extinction coefficient γ_i, 1/m (1.5).
    pub extinction: f64,
    /// Downward longwave parameterisation.
    pub longwave: Longwave,
    /// Ocean heat flux Q_w used when the forcing gives none, W/m² (2.0).
    pub ocean_heat_flux: f64,
    /// Temperature of the ice base (freezing point of the sea water), °C (−1.73).
    pub base_temperature: f64,
    /// Surface temperature mode.
    pub surface: SurfaceTemperature,
    /// Below this thickness the layered column is replaced by the zero-layer model, m (0.01).
    pub min_layered_thickness: f64,
    /// Picard iterations at most (100) and tolerance on the flux, W/m² (1e-3).
    pub max_iterations: usize,
    /// Convergence tolerance of the conduction iteration on the surface flux, W/m².
    pub flux_tolerance: f64,
    /// The latent heat flux at the ice surface moves mass (PHYSICS.md §3.5, as CICE/Icepack):
    /// sublimation removes Q_e dt/(ρ_i L_sub) of ice from the top, deposition adds it (true).
    /// Only with the surface energy balance: a prescribed surface temperature has no latent
    /// flux of its own.
    pub sublimation: bool,
}

impl Default for ThermoParams {
    fn default() -> Self {
        Self {
            layers: 10,
            rho_ice: crate::constants::RHO_ICE,
            c_ice: 2093.0,
            latent_fusion: 0.33e6,
            latent_sublimation: 2.835e6,
            k_ice: 2.03,
            beta_brine: 0.13,
            k_min: 0.10,
            mu_liquidus: 0.054,
            salinity: Salinity::Uniform(5.0),
            new_ice_salinity: None,
            latent: LatentHeat::Enthalpy,
            emissivity_ice: 0.97,
            stefan_boltzmann: 5.670_374_419e-8,
            c_h: 1.75e-3,
            c_e: 1.75e-3,
            rho_air: crate::constants::RHO_AIR,
            cp_air: 1005.0,
            solar_constant: 1361.0,
            transparency: 0.83,
            air_mass: None,
            albedo: Albedo::ThinIce {
                open_water: 0.06,
                thick_ice: 0.57,
            },
            penetrating_fraction: 0.17,
            extinction: 1.5,
            longwave: Longwave::Cice,
            ocean_heat_flux: 2.0,
            base_temperature: -1.73,
            surface: SurfaceTemperature::EnergyBalance,
            min_layered_thickness: 0.01,
            max_iterations: 100,
            flux_tolerance: 1e-3,
            sublimation: true,
        }
    }
}

/// Accepted range of each column forcing value, SI, the air temperature in kelvin as it crosses
/// interfaces: the one home of these bounds is `forcing_mock::ranges` (shared with the station
/// CSV and the atmosphere/ocean mocks); this path re-exports it for the column physics and the
/// scene readers, and a test checks it against the coupling catalogue of `interfaces`.
pub use forcing_mock::ranges as forcing_range;

/// A parameter outside its allowed range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("thermodynamics parameter {name} = {value}: {allowed}")]
pub struct ParamError {
    /// Parameter.
    pub name: &'static str,
    /// Value.
    pub value: f64,
    /// Allowed range, in words.
    pub allowed: &'static str,
}

impl ThermoParams {
    /// Checks every value (second stage after parsing).
    pub fn validate(&self) -> Result<(), ParamError> {
        let pos = |name, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ParamError {
                    name,
                    value: v,
                    allowed: "must be finite and > 0",
                })
            }
        };
        let frac = |name, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(ParamError {
                    name,
                    value: v,
                    allowed: "must lie in [0, 1]",
                })
            }
        };
        pos("rho_ice", self.rho_ice)?;
        pos("c_ice", self.c_ice)?;
        pos("latent_fusion", self.latent_fusion)?;
        pos("latent_sublimation", self.latent_sublimation)?;
        pos("k_ice", self.k_ice)?;
        pos("k_min", self.k_min)?;
        pos("mu_liquidus", self.mu_liquidus)?;
        pos("stefan_boltzmann", self.stefan_boltzmann)?;
        pos("rho_air", self.rho_air)?;
        pos("cp_air", self.cp_air)?;
        pos("extinction", self.extinction)?;
        pos("min_layered_thickness", self.min_layered_thickness)?;
        pos("flux_tolerance", self.flux_tolerance)?;
        frac("emissivity_ice", self.emissivity_ice)?;
        frac("transparency", self.transparency)?;
        frac("penetrating_fraction", self.penetrating_fraction)?;
        if !(self.beta_brine.is_finite() && self.beta_brine >= 0.0) {
            return Err(ParamError {
                name: "beta_brine",
                value: self.beta_brine,
                allowed: "must be finite and ≥ 0",
            });
        }
        for (name, v) in [
            ("c_h", self.c_h),
            ("c_e", self.c_e),
            ("solar_constant", self.solar_constant),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError {
                    name,
                    value: v,
                    allowed: "must be finite and ≥ 0",
                });
            }
        }
        if !(self.base_temperature.is_finite() && (-5.0..=0.0).contains(&self.base_temperature)) {
            return Err(ParamError {
                name: "base_temperature",
                value: self.base_temperature,
                allowed: "must lie in [-5, 0] °C",
            });
        }
        if self.layers > 200 {
            return Err(ParamError {
                name: "layers",
                value: self.layers as f64,
                allowed: "must be 0 (zero-layer model) to 200",
            });
        }
        if self.max_iterations == 0 {
            return Err(ParamError {
                name: "max_iterations",
                value: 0.0,
                allowed: "must be ≥ 1",
            });
        }
        match &self.salinity {
            Salinity::Uniform(s) => check_salinity("salinity", *s)?,
            Salinity::Bl99 { s_max } => check_salinity("salinity.s_max", *s_max)?,
            Salinity::PerLayer(v) => {
                if v.len() != self.layers {
                    return Err(ParamError {
                        name: "salinity (per layer)",
                        value: v.len() as f64,
                        allowed: "needs exactly one value per layer",
                    });
                }
                for s in v {
                    check_salinity("salinity (per layer)", *s)?;
                }
            }
        }
        if let Some(s) = self.new_ice_salinity {
            check_salinity("new_ice_salinity", s)?;
        }
        match self.albedo {
            Albedo::Constant(a) => frac("albedo", a)?,
            Albedo::ThinIce {
                open_water,
                thick_ice,
            } => {
                frac("albedo.open_water", open_water)?;
                frac("albedo.thick_ice", thick_ice)?;
            }
        }
        if let Longwave::Paper { k, emissivity_air } = self.longwave {
            frac("longwave.emissivity_air", emissivity_air)?;
            if !(k.is_finite() && k >= 0.0) {
                return Err(ParamError {
                    name: "longwave.k",
                    value: k,
                    allowed: "must be finite and ≥ 0",
                });
            }
        }
        if let Some(m) = self.air_mass {
            pos("air_mass", m)?;
        }
        if let SurfaceTemperature::Prescribed(t) = self.surface
            && !(t.is_finite() && (-80.0..=0.0).contains(&t))
        {
            return Err(ParamError {
                name: "surface (prescribed)",
                value: t,
                allowed: "must lie in [-80, 0] °C",
            });
        }
        Ok(())
    }

    /// Salinity of each of `n` layers, top to bottom, ppt.
    pub fn layer_salinity(&self, n: usize) -> Vec<f64> {
        match &self.salinity {
            Salinity::Uniform(s) => vec![*s; n],
            Salinity::Bl99 { s_max } => (0..n)
                .map(|k| {
                    let z = (k as f64 + 0.5) / n as f64;
                    0.5 * s_max * (1.0 - (std::f64::consts::PI * z.powf(0.407 / (z + 0.573))).cos())
                })
                .collect(),
            Salinity::PerLayer(v) => v.clone(),
        }
    }

    /// Salinity of new basal ice, ppt.
    pub fn basal_salinity(&self) -> f64 {
        self.new_ice_salinity.unwrap_or_else(|| {
            let n = self.layers.max(1);
            *self.layer_salinity(n).last().unwrap_or(&0.0)
        })
    }
}

fn check_salinity(name: &'static str, s: f64) -> Result<(), ParamError> {
    if s.is_finite() && (0.0..=40.0).contains(&s) {
        Ok(())
    } else {
        Err(ParamError {
            name,
            value: s,
            allowed: "salinity must lie in [0, 40] ppt",
        })
    }
}
