//! The forcing of one coupling interval on the SPH plane: the peers' fields as land-aware
//! bilinear grids ([`GridField`]), held constant over the interval (lagged coupling), sampled
//! at particles for the dynamics ([`DynForcing`]) and the columns ([`Forcing::column_at`]).
//!
//! Every field is optional: a scene without dynamics gets no currents, a scene whose ocean
//! heat flux is a constant gets no ocean at all. What is absent falls back to what the scene
//! says (zero wind or current, the parameter's ocean heat flux); the coupling layer makes sure
//! the physics that runs has every field it needs.

use crate::dynamics::forcing::{DynForcing, GridField, Sample};
use crate::thermo::ColumnForcing;
use crate::thermo::radiation::KELVIN;

/// The atmosphere's fields, SI; air temperature in kelvin as on the wire.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AtmosphereFields {
    /// 10 m wind east, m/s.
    pub wind_u: Option<GridField>,
    /// 10 m wind north, m/s.
    pub wind_v: Option<GridField>,
    /// Air temperature, K.
    pub t_air_k: Option<GridField>,
    /// Specific humidity, kg/kg.
    pub q_air: Option<GridField>,
    /// Cloud fraction, 0-1.
    pub cloud: Option<GridField>,
    /// Downward shortwave, W/m² (replaces the parameterisation when present).
    pub sw_down: Option<GridField>,
    /// Downward longwave, W/m² (replaces the parameterisation when present).
    pub lw_down: Option<GridField>,
}

/// The ocean's fields, SI.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OceanFields {
    /// Surface current east, m/s.
    pub u: Option<GridField>,
    /// Surface current north, m/s.
    pub v: Option<GridField>,
    /// Sea-surface elevation, m (its gradient is the tilt).
    pub ssh: Option<GridField>,
    /// Ocean heat flux into the ice base, W/m².
    pub q_ocean: Option<GridField>,
    /// Sea-surface temperature, K (new ice forms only where it is at the freezing point).
    pub sst: Option<GridField>,
    /// Freezing point of the surface water, K (the open water's reference for `sst`; the
    /// column's base temperature when absent).
    pub t_freeze: Option<GridField>,
}

/// All forcing of one interval.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Forcing {
    /// Atmosphere.
    pub atmosphere: AtmosphereFields,
    /// Ocean.
    pub ocean: OceanFields,
    /// Set by [`Forcing::seal`]: the wind components share one grid and valid nodes.
    wind_shared: bool,
    /// Set by [`Forcing::seal`]: the current components and the elevation share one grid and
    /// valid nodes.
    ocean_shared: bool,
}

fn at(f: &Option<GridField>, x: f64, y: f64) -> Result<Option<f64>, ()> {
    match f {
        None => Ok(None),
        Some(g) => g.bilinear(x, y).map(|v| Some(v.0)).ok_or(()),
    }
}

/// Why a column's forcing could not be sampled.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SampleError {
    /// The point lies outside a field's grid or among its invalid nodes only.
    #[error("no {field} at x = {x:.0} m, y = {y:.0} m (outside the grid or on land)")]
    Outside {
        /// The field.
        field: &'static str,
        /// Position, m.
        x: f64,
        /// Position, m.
        y: f64,
    },
    /// A field the thermodynamics needs is absent.
    #[error("the thermodynamics needs {0}, which no peer provides")]
    Missing(&'static str),
}

impl Forcing {
    /// Notes which fields share a stencil, so the dynamics computes it once per field group
    /// (the same bits either way). Call after setting the fields.
    pub fn seal(&mut self) {
        let a = &self.atmosphere;
        self.wind_shared =
            matches!((&a.wind_u, &a.wind_v), (Some(u), Some(v)) if u.same_support(v));
        let o = &self.ocean;
        self.ocean_shared = matches!((&o.u, &o.v, &o.ssh), (Some(u), Some(v), Some(e)) if u.same_support(v) && u.same_support(e));
    }

    /// Column forcing at (x, y) m, (lon, lat) degrees and time `t_s` (s since 1970 UTC).
    /// `ocean_heat_flux` is the scene's value used when the ocean gives none.
    pub fn column_at(
        &self,
        x: f64,
        y: f64,
        lon_lat: (f64, f64),
        t_s: f64,
        ocean_heat_flux: Option<f64>,
    ) -> Result<ColumnForcing, SampleError> {
        let a = &self.atmosphere;
        let get = |f: &Option<GridField>, field: &'static str| {
            at(f, x, y).map_err(|()| SampleError::Outside { field, x, y })
        };
        let need = |v: Option<f64>, field: &'static str| v.ok_or(SampleError::Missing(field));
        let u = need(get(&a.wind_u, "u_wind")?, "u_wind")?;
        let v = need(get(&a.wind_v, "v_wind")?, "v_wind")?;
        let t_air = need(get(&a.t_air_k, "t_air")?, "t_air")? - KELVIN;
        let q_air = need(get(&a.q_air, "q_air")?, "q_air")?;
        let cloud = need(get(&a.cloud, "cloud")?, "cloud")?;
        let q_ocean = get(&self.ocean.q_ocean, "q_ocean")?.or(ocean_heat_flux);
        Ok(ColumnForcing {
            time_s: t_s,
            lon_deg: lon_lat.0,
            lat_deg: lon_lat.1,
            wind: u.hypot(v),
            t_air,
            q_air,
            cloud,
            sw_down: get(&a.sw_down, "sw_down")?,
            lw_down: get(&a.lw_down, "lw_down")?,
            ocean_heat_flux: q_ocean,
        })
    }
}

impl DynForcing for Forcing {
    fn sample(&self, x: f64, y: f64, _t: f64) -> Option<Sample> {
        if self.wind_shared && self.ocean_shared {
            let a = &self.atmosphere;
            let (wu, wv) = (a.wind_u.as_ref()?, a.wind_v.as_ref()?);
            let sw = wu.stencil(x, y)?;
            let o = &self.ocean;
            let (cu, cv, e) = (o.u.as_ref()?, o.v.as_ref()?, o.ssh.as_ref()?);
            let so = cu.stencil(x, y)?;
            return Some(Sample {
                wind: [wu.apply(&sw).0, wv.apply(&sw).0],
                current: [cu.apply(&so).0, cv.apply(&so).0],
                slope: e.apply(&so).1,
            });
        }
        let pair = |u: &Option<GridField>, v: &Option<GridField>| -> Option<[f64; 2]> {
            Some([
                at(u, x, y).ok()?.unwrap_or(0.0),
                at(v, x, y).ok()?.unwrap_or(0.0),
            ])
        };
        let slope = match &self.ocean.ssh {
            Some(e) => e.bilinear(x, y)?.1,
            None => [0.0, 0.0],
        };
        Some(Sample {
            wind: pair(&self.atmosphere.wind_u, &self.atmosphere.wind_v)?,
            current: pair(&self.ocean.u, &self.ocean.v)?,
            slope,
        })
    }
}
