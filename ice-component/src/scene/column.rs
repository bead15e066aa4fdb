//! Column scenes: one ice column at a location, forced by constant values or a CSV time series.

use std::path::{Path, PathBuf};

use forcing_mock::station::{self, BadWeather, CsvError, WeatherSeries, weather_checked};
use serde::Deserialize;

use super::{Ctx, KeyRange, RawHeader, SceneError, Timing, parse_toml, read_scene, timing};
use crate::thermo::column::ColumnForcing;
use crate::thermo::params::{
    Albedo, LatentHeat, Longwave, Salinity, SurfaceTemperature, ThermoParams, forcing_range,
};
use crate::thermo::radiation::KELVIN;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    scene: RawHeader,
    location: RawLocation,
    initial: RawInitial,
    #[serde(default)]
    physics: RawPhysics,
    forcing: RawForcing,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLocation {
    lon_deg: f64,
    lat_deg: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    thickness_m: f64,
    surface_temperature_k: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPhysics {
    layers: Option<usize>,
    rho_ice: Option<f64>,
    c_ice: Option<f64>,
    latent_fusion: Option<f64>,
    latent_sublimation: Option<f64>,
    /// Sublimation and deposition move mass (default true).
    sublimation: Option<bool>,
    k_ice: Option<f64>,
    beta_brine: Option<f64>,
    k_min: Option<f64>,
    mu_liquidus: Option<f64>,
    emissivity_ice: Option<f64>,
    c_h: Option<f64>,
    c_e: Option<f64>,
    rho_air: Option<f64>,
    cp_air: Option<f64>,
    solar_constant: Option<f64>,
    transparency: Option<f64>,
    air_mass: Option<f64>,
    penetrating_fraction: Option<f64>,
    extinction: Option<f64>,
    ocean_heat_flux: Option<f64>,
    base_temperature_k: Option<f64>,
    min_layered_thickness: Option<f64>,
    /// "enthalpy" (default) or "paper".
    latent: Option<String>,
    /// "energy-balance" (default) or a prescribed surface temperature in K.
    prescribed_surface_temperature_k: Option<f64>,
    new_ice_salinity: Option<f64>,
    salinity: Option<RawSalinity>,
    albedo: Option<RawAlbedo>,
    longwave: Option<RawLongwave>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSalinity {
    /// "uniform", "bl99" or "per-layer".
    kind: String,
    value: Option<f64>,
    s_max: Option<f64>,
    values: Option<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAlbedo {
    /// "constant" or "thin-ice".
    kind: String,
    value: Option<f64>,
    open_water: Option<f64>,
    thick_ice: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLongwave {
    /// "cice" or "paper".
    kind: String,
    k: Option<f64>,
    emissivity_air: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawForcing {
    /// "csv" or "constant".
    kind: String,
    file: Option<String>,
    wind_m_s: Option<f64>,
    t_air_k: Option<f64>,
    q_air_kg_kg: Option<f64>,
    cloud_fraction: Option<f64>,
    sw_down_w_m2: Option<f64>,
    lw_down_w_m2: Option<f64>,
    q_ocean_w_m2: Option<f64>,
}

/// Weather at one time (SI, air temperature °C for the physics): the station type of
/// `forcing_mock`, shared with the atmosphere process.
pub use forcing_mock::station::Weather;

/// Forcing of a column scene.
#[derive(Clone, Debug, PartialEq)]
pub enum ColumnForcingSeries {
    /// The same weather throughout.
    Constant(Weather),
    /// A time series (s since 1970-01-01 UTC, strictly increasing), interpolated linearly.
    Series(Vec<(f64, Weather)>),
}

impl ColumnForcingSeries {
    /// Weather at time `t` (linear interpolation; optional fields interpolate when both ends
    /// have them, else take the earlier value).
    pub fn at(&self, t: f64) -> Weather {
        match self {
            ColumnForcingSeries::Constant(w) => w.clone(),
            ColumnForcingSeries::Series(v) => station::interpolate(v, t),
        }
    }
}

/// A validated column scene.
#[derive(Clone, Debug, PartialEq)]
pub struct ColumnScene {
    /// Name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// Start, s since 1970-01-01 UTC.
    pub start_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Model time step, s.
    pub dt_s: f64,
    /// Output interval, s (a multiple of dt).
    pub output_interval_s: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Initial thickness, m.
    pub h0: f64,
    /// Initial surface temperature, °C.
    pub t_surface0_c: f64,
    /// Physics parameters.
    pub params: ThermoParams,
    /// Forcing.
    pub forcing: ColumnForcingSeries,
}

impl ColumnScene {
    /// Column forcing at model time `t`.
    pub fn forcing_at(&self, t: f64) -> ColumnForcing {
        let w = self.forcing.at(t);
        ColumnForcing {
            time_s: t,
            lat_deg: self.lat_deg,
            lon_deg: self.lon_deg,
            wind: w.wind,
            t_air: w.t_air_c,
            q_air: w.q_air,
            cloud: w.cloud,
            sw_down: w.sw_down,
            lw_down: w.lw_down,
            ocean_heat_flux: w.q_ocean,
        }
    }
}

/// Reads and validates a column scene file (the forcing CSV path is relative to the scene).
pub fn load_column_scene(path: &Path) -> Result<ColumnScene, SceneError> {
    let text = read_scene(path)?;
    parse_column_scene(&text, path)
}

/// Parses and validates scene text; `path` names it in errors and anchors relative files.
pub fn parse_column_scene(text: &str, path: &Path) -> Result<ColumnScene, SceneError> {
    let raw: RawScene = parse_toml(text, path)?;
    let c = Ctx { path };
    let Timing {
        start_s,
        duration_s,
        dt_s,
        output_interval_s,
    } = timing(
        &c,
        &raw.scene,
        "column",
        " (\"dynamics\" scenes have their own)",
        3600.0,
    )?;
    let lon_deg = c.range(
        "location.lon_deg",
        raw.location.lon_deg,
        -180.0,
        360.0,
        "degrees east",
    )?;
    let lat_deg = c.range(
        "location.lat_deg",
        raw.location.lat_deg,
        -90.0,
        90.0,
        "degrees north",
    )?;
    let h0 = c.range(
        "initial.thickness_m",
        raw.initial.thickness_m,
        0.0,
        20.0,
        "m",
    )?;
    let ts0 = c.range(
        "initial.surface_temperature_k",
        raw.initial.surface_temperature_k,
        180.0,
        KELVIN,
        "K",
    )? - KELVIN;
    let params = physics(&c, raw.physics)?;
    let forcing = forcing(&c, raw.forcing, start_s, start_s + duration_s)?;
    Ok(ColumnScene {
        name: raw.scene.name,
        description: raw.scene.description.unwrap_or_default(),
        start_s,
        duration_s,
        dt_s,
        output_interval_s,
        lon_deg,
        lat_deg,
        h0,
        t_surface0_c: ts0,
        params,
        forcing,
    })
}

/// Allowed range and unit of each numeric `[physics]` key of a column scene, as the user writes
/// it (temperatures in kelvin). Physically generous bounds: a value outside is a typo or a unit
/// mistake, not a regime the model should silently run.
pub const PHYSICS_RANGES: [KeyRange; 24] = [
    ("rho_ice", 700.0, 1000.0, "kg/m³"),
    ("c_ice", 1000.0, 5000.0, "J/(kg K)"),
    ("latent_fusion", 1e5, 5e5, "J/kg"),
    ("latent_sublimation", 2e6, 3.5e6, "J/kg"),
    ("k_ice", 0.5, 5.0, "W/(m K)"),
    ("beta_brine", 0.0, 1.0, "W/(m ppt)"),
    ("k_min", 0.01, 5.0, "W/(m K)"),
    ("mu_liquidus", 0.01, 0.1, "°C/ppt"),
    ("emissivity_ice", 0.5, 1.0, ""),
    ("c_h", 0.0, 0.01, ""),
    ("c_e", 0.0, 0.01, ""),
    ("rho_air", 0.5, 2.0, "kg/m³"),
    ("cp_air", 900.0, 1100.0, "J/(kg K)"),
    ("solar_constant", 0.0, 1500.0, "W/m²"),
    ("transparency", 0.0, 1.0, ""),
    ("air_mass", 1.0, 40.0, ""),
    ("penetrating_fraction", 0.0, 1.0, ""),
    ("extinction", 0.1, 100.0, "1/m"),
    (
        "ocean_heat_flux",
        forcing_range::OCEAN_HEAT_FLUX_W_M2.0,
        forcing_range::OCEAN_HEAT_FLUX_W_M2.1,
        "W/m²",
    ),
    ("base_temperature_k", 268.15, KELVIN, "K"),
    ("min_layered_thickness", 0.001, 0.5, "m"),
    ("prescribed_surface_temperature_k", 193.15, KELVIN, "K"),
    ("new_ice_salinity", 0.0, 40.0, "ppt"),
    ("layers", 0.0, 200.0, "layers"),
];

/// Allowed ice salinity, ppt (sea water is ≈ 35; ice holds less).
const SALINITY: (f64, f64) = (0.0, 40.0);

fn physics_range(c: &Ctx<'_>, key: &str, v: f64) -> Result<f64, SceneError> {
    c.keyed_range(&PHYSICS_RANGES, "physics", key, v)
}

pub(crate) fn physics(c: &Ctx<'_>, r: RawPhysics) -> Result<ThermoParams, SceneError> {
    let mut p = ThermoParams::default();
    macro_rules! set {
        ($($f:ident),*) => { $( if let Some(v) = r.$f {
            p.$f = physics_range(c, stringify!($f), v)?;
        } )* };
    }
    set!(
        rho_ice,
        c_ice,
        latent_fusion,
        latent_sublimation,
        k_ice,
        beta_brine,
        k_min,
        mu_liquidus,
        emissivity_ice,
        c_h,
        c_e,
        rho_air,
        cp_air,
        solar_constant,
        transparency,
        penetrating_fraction,
        extinction,
        ocean_heat_flux,
        min_layered_thickness
    );
    if let Some(n) = r.layers {
        physics_range(c, "layers", n as f64)?;
        p.layers = n;
    }
    if let Some(m) = r.air_mass {
        p.air_mass = Some(physics_range(c, "air_mass", m)?);
    }
    if let Some(s) = r.new_ice_salinity {
        p.new_ice_salinity = Some(physics_range(c, "new_ice_salinity", s)?);
    }
    if let Some(t) = r.base_temperature_k {
        p.base_temperature = physics_range(c, "base_temperature_k", t)? - KELVIN;
    }
    if let Some(b) = r.sublimation {
        p.sublimation = b;
    }
    if let Some(t) = r.prescribed_surface_temperature_k {
        p.surface = SurfaceTemperature::Prescribed(
            physics_range(c, "prescribed_surface_temperature_k", t)? - KELVIN,
        );
    }
    match r.latent.as_deref() {
        None | Some("enthalpy") => p.latent = LatentHeat::Enthalpy,
        Some("paper") => p.latent = LatentHeat::PaperLiteral,
        Some(other) => return Err(c.field("physics.latent", other, "\"enthalpy\" or \"paper\"")),
    }
    if let Some(s) = r.salinity {
        let need = |v: Option<f64>, name: &str| {
            v.ok_or_else(|| {
                c.field(
                    &format!("physics.salinity.{name}"),
                    "missing",
                    "required for this kind",
                )
            })
        };
        p.salinity = match s.kind.as_str() {
            "uniform" => Salinity::Uniform(c.range(
                "physics.salinity.value",
                need(s.value, "value")?,
                SALINITY.0,
                SALINITY.1,
                "ppt",
            )?),
            "bl99" => Salinity::Bl99 {
                s_max: c.range(
                    "physics.salinity.s_max",
                    need(s.s_max, "s_max")?,
                    SALINITY.0,
                    SALINITY.1,
                    "ppt",
                )?,
            },
            "per-layer" => {
                let values = s.values.ok_or_else(|| {
                    c.field(
                        "physics.salinity.values",
                        "missing",
                        "required for kind \"per-layer\"",
                    )
                })?;
                for (k, &v) in values.iter().enumerate() {
                    c.range(
                        &format!("physics.salinity.values[{k}]"),
                        v,
                        SALINITY.0,
                        SALINITY.1,
                        "ppt",
                    )?;
                }
                Salinity::PerLayer(values)
            }
            other => {
                return Err(c.field(
                    "physics.salinity.kind",
                    other,
                    "\"uniform\", \"bl99\" or \"per-layer\"",
                ));
            }
        };
    }
    if let Some(a) = r.albedo {
        let d = (0.06, 0.57);
        p.albedo = match a.kind.as_str() {
            "constant" => Albedo::Constant(c.range(
                "physics.albedo.value",
                a.value.ok_or_else(|| {
                    c.field(
                        "physics.albedo.value",
                        "missing",
                        "required for kind \"constant\"",
                    )
                })?,
                0.0,
                1.0,
                "",
            )?),
            "thin-ice" => Albedo::ThinIce {
                open_water: c.range(
                    "physics.albedo.open_water",
                    a.open_water.unwrap_or(d.0),
                    0.0,
                    1.0,
                    "",
                )?,
                thick_ice: c.range(
                    "physics.albedo.thick_ice",
                    a.thick_ice.unwrap_or(d.1),
                    0.0,
                    1.0,
                    "",
                )?,
            },
            other => {
                return Err(c.field("physics.albedo.kind", other, "\"constant\" or \"thin-ice\""));
            }
        };
    }
    if let Some(l) = r.longwave {
        p.longwave = match l.kind.as_str() {
            "cice" => Longwave::Cice,
            "paper" => Longwave::Paper {
                k: c.range(
                    "physics.longwave.k",
                    l.k.unwrap_or(0.0017),
                    0.0,
                    0.05,
                    "per tenth²",
                )?,
                emissivity_air: c.range(
                    "physics.longwave.emissivity_air",
                    l.emissivity_air.unwrap_or(0.765),
                    0.0,
                    1.0,
                    "",
                )?,
            },
            other => return Err(c.field("physics.longwave.kind", other, "\"cice\" or \"paper\"")),
        };
    }
    p.validate().map_err(|e| match e.name {
        // Names the validation uses for what the user writes under other keys or in kelvin.
        "salinity (per layer)" => c.field(
            "physics.salinity.values",
            e.value,
            &format!("{} (one value per layer: {})", e.allowed, p.layers),
        ),
        "surface (prescribed)" => c.field(
            "physics.prescribed_surface_temperature_k",
            e.value + KELVIN,
            "must lie in [193.15, 273.15] K",
        ),
        "base_temperature" => c.field(
            "physics.base_temperature_k",
            e.value + KELVIN,
            "must lie in [268.15, 273.15] K",
        ),
        name => c.field(&format!("physics.{name}"), e.value, e.allowed),
    })?;
    Ok(p)
}

fn forcing(
    c: &Ctx<'_>,
    r: RawForcing,
    start: f64,
    end: f64,
) -> Result<ColumnForcingSeries, SceneError> {
    match r.kind.as_str() {
        "constant" => {
            let need = |v: Option<f64>, name: &str| {
                v.ok_or_else(|| {
                    c.field(
                        &format!("forcing.{name}"),
                        "missing",
                        "required for kind \"constant\"",
                    )
                })
            };
            let w = weather_checked(
                need(r.wind_m_s, "wind_m_s")?,
                need(r.t_air_k, "t_air_k")?,
                need(r.q_air_kg_kg, "q_air_kg_kg")?,
                need(r.cloud_fraction, "cloud_fraction")?,
                r.sw_down_w_m2,
                r.lw_down_w_m2,
                r.q_ocean_w_m2,
            )
            .map_err(
                |BadWeather {
                     name,
                     value,
                     allowed,
                 }| { c.field(&format!("forcing.{name}"), value, &allowed) },
            )?;
            Ok(ColumnForcingSeries::Constant(w))
        }
        "csv" => {
            let file = r
                .file
                .ok_or_else(|| c.field("forcing.file", "missing", "required for kind \"csv\""))?;
            let base = c.path.parent().unwrap_or(Path::new("."));
            let csv_path: PathBuf = base.join(&file);
            let text = std::fs::read_to_string(&csv_path).map_err(|source| {
                c.referenced(
                    "forcing.file",
                    Path::new(&file),
                    SceneError::Read {
                        path: csv_path.clone(),
                        source,
                    },
                )
            })?;
            let (series, row_lines) = parse_weather_csv_lines(&text, &csv_path)?;
            let (first, last) = (series[0].0, series[series.len() - 1].0);
            if first > start || last < end {
                // Point at the row that falls short: the first if the series starts late, else
                // the last.
                let line = if first > start {
                    row_lines[0]
                } else {
                    row_lines[row_lines.len() - 1]
                };
                return Err(SceneError::Csv {
                    path: csv_path,
                    line,
                    message: format!(
                        "the series covers {} to {}, but the run needs {} to {}",
                        super::time::format_utc(first),
                        super::time::format_utc(last),
                        super::time::format_utc(start),
                        super::time::format_utc(end)
                    ),
                });
            }
            Ok(ColumnForcingSeries::Series(series))
        }
        other => Err(c.field("forcing.kind", other, "\"csv\" or \"constant\"")),
    }
}

/// Columns of a weather CSV file; the first non-comment line is the header.
pub use forcing_mock::station::CSV_COLUMNS;

/// Parses a weather series: `#` comment lines, a header naming the columns (the first five of
/// [`CSV_COLUMNS`] required, the rest optional), one row per time, times in UTC ISO 8601 and
/// strictly increasing (the parser of `forcing_mock::station`; `path` names the file in errors).
pub fn parse_weather_csv(text: &str, path: &Path) -> Result<Vec<(f64, Weather)>, SceneError> {
    parse_weather_csv_lines(text, path).map(|(series, _)| series)
}

/// [`parse_weather_csv`], also giving the 1-based file line of each row.
fn parse_weather_csv_lines(
    text: &str,
    path: &Path,
) -> Result<(WeatherSeries, Vec<usize>), SceneError> {
    station::parse_weather_csv_lines(text).map_err(|CsvError { line, message }| SceneError::Csv {
        path: path.to_path_buf(),
        line,
        message,
    })
}
