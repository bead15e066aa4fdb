//! The atmosphere mock: 10 m wind, 2 m air temperature and specific humidity, cloud and,
//! optionally, downward shortwave and longwave, on any grid, as a pure function of node position
//! and model time. Configured by the `[atmosphere]` table of a scene file
//! ([`AtmosphereConfig`], validated into an [`Atmosphere`]).
//!
//! ## Modes
//! - `constant`: the same values everywhere and always (`wind_east_ms`, `wind_north_ms`,
//!   `t_air_k`, `q_air_kg_kg`, `cloud_fraction`; with `radiation = true` also `sw_down_w_m2`
//!   and `lw_down_w_m2`, published as `sw_down`/`lw_down`).
//! - `station`: a station series (the CSV format of [`crate::station`], e.g.
//!   `scenes/jz20-2-weather.csv`), interpolated linearly in time ([`station::interpolate`], the
//!   same code as the ice's column scenes) and applied uniformly over the grid, as Wang et al.
//!   (2007) applied the JZ20-2 record over the bay. The CSV gives the wind speed `s` only; it
//!   blows from `wind_from_deg` (degrees clockwise from north, default 0 = northerly):
//!   `u = −s sin(dir)`, `v = −s cos(dir)` (for dir = 0, `hypot(u, v) == s` exactly).
//!   `sw_down`/`lw_down` are published when every row of the file gives them; the
//!   `q_ocean_w_m2` column is the ocean's business and is ignored here.
//! - `analytic-winter`: a mid-winter weather for Liaodong Bay, designed for the paper's case
//!   (2000-01-24 08:40 Beijing time = 00:40 UTC = t₀, 48 h). With λ, φ the node longitude and
//!   latitude in degrees, τ = t − t₀, the local solar hour `h = (UTC hour + λ/15) mod 24`:
//!   - diurnal shape, minimum at 06 and maximum at 14 local solar time, C¹-continuous
//!     (a half cosine warming over 8 h, a half cosine cooling over 16 h), with
//!     `h' = (h − 6) mod 24`: `D = −cos(π h'/8)` for `h' < 8`, else `D = cos(π (h' − 8)/16)`;
//!   - air temperature `T = 263.15 K + 4 K · D − 1 K/° · clamp(φ − 40.5°, −2°, 2°)` (mean
//!     −10 °C, ±4 K, colder towards the land at the bay head);
//!   - wind of speed `S = 4.5 + 1.5 sin(2π τ/48 h) + 0.5 tanh((40.5° − φ)/0.5°)` m/s
//!     (2.5-6.5 m/s; stronger towards the open sea in the south) from the direction
//!     `dir = 90° sin(2π τ/48 h)` (a synoptic swing N → E → N → W → N: the wind drift goes back
//!     and forth as well, with a net southward drift of ≈ 0.05 m/s);
//!     `u = −S sin(dir)`, `v = −S cos(dir)`;
//!   - specific humidity at 70 % relative humidity over ice,
//!     `q = 0.7 · (1.16378e7/ρ_a) exp(−5897.8/T)`, ρ_a = 1.29 kg/m³ (PHYSICS.md §3.2;
//!     at −10 °C: 0.7 × 1.67e-3 = 1.17e-3 kg/kg);
//!   - cloud 0.3 (the paper's 3 tenths);
//!   - no `sw_down`/`lw_down`: the ice parameterises radiation as the paper does.
//!
//! Every value stays inside the catalogue ranges of `interfaces`.

use std::path::{Path, PathBuf};

use interfaces::{Direction, Field, FieldSet, Grid, catalogue};
use serde::Deserialize;

use crate::config::{ConfigError, GRID_SPACING_DEG, in_range, required, unused};
use crate::grids::{GridError, covering_grid, node_lon_lat};
use crate::ranges as r;
use crate::station::{self, WeatherSeries};

const TABLE: &str = "atmosphere";

/// Start of the analytic winter: 2000-01-24T00:40:00Z, s since 1970-01-01 UTC.
pub const WINTER_START_S: f64 = 948_674_400.0;
/// Mean air temperature of the analytic winter, K (−10 °C).
pub const WINTER_T_MEAN_K: f64 = 263.15;
/// Half the diurnal range of the analytic winter, K.
pub const WINTER_T_DIURNAL_K: f64 = 4.0;
/// Local solar hour of the daily minimum / maximum air temperature.
pub const WINTER_T_MIN_HOUR: f64 = 6.0;
/// See [`WINTER_T_MIN_HOUR`].
pub const WINTER_T_MAX_HOUR: f64 = 14.0;
/// Relative humidity over ice of the analytic winter.
pub const WINTER_RELATIVE_HUMIDITY: f64 = 0.7;
/// Cloud fraction of the analytic winter (3 tenths).
pub const WINTER_CLOUD: f64 = 0.3;
/// Air density of the saturation formula, kg/m³ (Table 1 of the paper).
pub const RHO_AIR: f64 = 1.29;

/// Saturation specific humidity over ice at `t_k` (PHYSICS.md §3.2, CICE).
pub fn q_sat_ice(t_k: f64) -> f64 {
    (1.163_78e7 / RHO_AIR) * (-5897.8 / t_k).exp()
}

/// The `[atmosphere]` table of a scene file, as written (validated by [`Self::validate`]).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AtmosphereConfig {
    /// `"constant"`, `"station"` or `"analytic-winter"`.
    pub mode: String,
    /// Spacing of the published lon/lat grid, degrees (default 0.25, as reanalyses come).
    pub grid_spacing_deg: Option<f64>,
    /// Constant mode: eastward wind, m/s.
    pub wind_east_ms: Option<f64>,
    /// Constant mode: northward wind, m/s.
    pub wind_north_ms: Option<f64>,
    /// Constant mode: air temperature, K.
    pub t_air_k: Option<f64>,
    /// Constant mode: specific humidity, kg/kg.
    pub q_air_kg_kg: Option<f64>,
    /// Constant mode: cloud fraction (0-1).
    pub cloud_fraction: Option<f64>,
    /// Constant mode: publish `sw_down`/`lw_down` (default: when both values are given).
    pub radiation: Option<bool>,
    /// Constant mode: downward shortwave, W/m².
    pub sw_down_w_m2: Option<f64>,
    /// Constant mode: downward longwave, W/m².
    pub lw_down_w_m2: Option<f64>,
    /// Station mode: the CSV file, relative to the scene's folder.
    pub file: Option<String>,
    /// Station mode: direction the wind blows from, degrees clockwise from north (default 0).
    pub wind_from_deg: Option<f64>,
}

/// A validated atmosphere.
#[derive(Clone, Debug, PartialEq)]
pub struct Atmosphere {
    grid_spacing_deg: f64,
    kind: Kind,
}

#[derive(Clone, Debug, PartialEq)]
enum Kind {
    Constant {
        u: f64,
        v: f64,
        t_k: f64,
        q: f64,
        cloud: f64,
        radiation: Option<(f64, f64)>,
    },
    Station {
        series: WeatherSeries,
        wind_from_deg: f64,
        sw: bool,
        lw: bool,
    },
    AnalyticWinter,
}

/// Weather at one node and time, SI, air temperature in K.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeWeather {
    /// Eastward wind, m/s.
    pub u_wind: f64,
    /// Northward wind, m/s.
    pub v_wind: f64,
    /// Air temperature, K.
    pub t_air: f64,
    /// Specific humidity, kg/kg.
    pub q_air: f64,
    /// Cloud fraction.
    pub cloud: f64,
    /// Downward shortwave, W/m², when published.
    pub sw_down: Option<f64>,
    /// Downward longwave, W/m², when published.
    pub lw_down: Option<f64>,
}

impl AtmosphereConfig {
    /// Validates the table; `base_dir` is the folder of the scene file (station CSV paths are
    /// relative to it). Errors name the key (`atmosphere.<key>`), the value and what is allowed.
    pub fn validate(&self, base_dir: &Path) -> Result<Atmosphere, ConfigError> {
        let grid_spacing_deg = in_range(
            TABLE,
            "grid_spacing_deg",
            self.grid_spacing_deg.unwrap_or(0.25),
            GRID_SPACING_DEG,
            "degrees",
        )?;
        let mode = self.mode.as_str();
        let kind = match mode {
            "constant" => {
                unused(TABLE, "file", &self.file, mode)?;
                unused(TABLE, "wind_from_deg", &self.wind_from_deg, mode)?;
                let wind = (-r::WIND_M_S.1, r::WIND_M_S.1);
                let u = in_range(
                    TABLE,
                    "wind_east_ms",
                    required(TABLE, "wind_east_ms", self.wind_east_ms, mode)?,
                    wind,
                    "m/s",
                )?;
                let v = in_range(
                    TABLE,
                    "wind_north_ms",
                    required(TABLE, "wind_north_ms", self.wind_north_ms, mode)?,
                    wind,
                    "m/s",
                )?;
                let speed = u.hypot(v);
                if speed > r::WIND_M_S.1 {
                    return Err(ConfigError::field(
                        "atmosphere.wind_east_ms, atmosphere.wind_north_ms",
                        format!("{u}, {v} (speed {speed})"),
                        format!("the speed must not exceed {} m/s", r::WIND_M_S.1),
                    ));
                }
                let t_k = in_range(
                    TABLE,
                    "t_air_k",
                    required(TABLE, "t_air_k", self.t_air_k, mode)?,
                    r::T_AIR_K,
                    "K",
                )?;
                let q = in_range(
                    TABLE,
                    "q_air_kg_kg",
                    required(TABLE, "q_air_kg_kg", self.q_air_kg_kg, mode)?,
                    r::Q_AIR_KG_KG,
                    "kg/kg",
                )?;
                let cloud = in_range(
                    TABLE,
                    "cloud_fraction",
                    required(TABLE, "cloud_fraction", self.cloud_fraction, mode)?,
                    r::CLOUD,
                    "",
                )?;
                let both = self.sw_down_w_m2.is_some() && self.lw_down_w_m2.is_some();
                let radiation = match self.radiation.unwrap_or(both) {
                    true => {
                        let need =
                            |key, v| required(TABLE, key, v, "constant\" with \"radiation = true");
                        Some((
                            in_range(
                                TABLE,
                                "sw_down_w_m2",
                                need("sw_down_w_m2", self.sw_down_w_m2)?,
                                r::SW_DOWN_W_M2,
                                "W/m²",
                            )?,
                            in_range(
                                TABLE,
                                "lw_down_w_m2",
                                need("lw_down_w_m2", self.lw_down_w_m2)?,
                                r::LW_DOWN_W_M2,
                                "W/m²",
                            )?,
                        ))
                    }
                    false => {
                        for (key, v) in [
                            ("sw_down_w_m2", self.sw_down_w_m2),
                            ("lw_down_w_m2", self.lw_down_w_m2),
                        ] {
                            if let Some(v) = v {
                                return Err(ConfigError::field(
                                    &format!("atmosphere.{key}"),
                                    v,
                                    "only with radiation = true (give both sw_down_w_m2 and \
                                     lw_down_w_m2, or neither)",
                                ));
                            }
                        }
                        None
                    }
                };
                Kind::Constant {
                    u,
                    v,
                    t_k,
                    q,
                    cloud,
                    radiation,
                }
            }
            "station" => {
                self.refuse_constant_keys(mode)?;
                let file = required(TABLE, "file", self.file.as_ref(), mode)?;
                let wind_from_deg = in_range(
                    TABLE,
                    "wind_from_deg",
                    self.wind_from_deg.unwrap_or(0.0),
                    (-360.0, 360.0),
                    "degrees clockwise from north",
                )?;
                let path: PathBuf = base_dir.join(file);
                let text = std::fs::read_to_string(&path).map_err(|source| ConfigError::Read {
                    field: "atmosphere.file".into(),
                    path: path.clone(),
                    source,
                })?;
                let series = station::parse_weather_csv(&text).map_err(|e| ConfigError::Csv {
                    path: path.clone(),
                    line: e.line,
                    message: e.message,
                })?;
                let sw = series.iter().all(|(_, w)| w.sw_down.is_some());
                let lw = series.iter().all(|(_, w)| w.lw_down.is_some());
                Kind::Station {
                    series,
                    wind_from_deg,
                    sw,
                    lw,
                }
            }
            "analytic-winter" => {
                self.refuse_constant_keys(mode)?;
                unused(TABLE, "file", &self.file, mode)?;
                unused(TABLE, "wind_from_deg", &self.wind_from_deg, mode)?;
                Kind::AnalyticWinter
            }
            other => {
                return Err(ConfigError::field(
                    "atmosphere.mode",
                    format!("{other:?}"),
                    "\"constant\", \"station\" or \"analytic-winter\"",
                ));
            }
        };
        Ok(Atmosphere {
            grid_spacing_deg,
            kind,
        })
    }

    fn refuse_constant_keys(&self, mode: &str) -> Result<(), ConfigError> {
        unused(TABLE, "wind_east_ms", &self.wind_east_ms, mode)?;
        unused(TABLE, "wind_north_ms", &self.wind_north_ms, mode)?;
        unused(TABLE, "t_air_k", &self.t_air_k, mode)?;
        unused(TABLE, "q_air_kg_kg", &self.q_air_kg_kg, mode)?;
        unused(TABLE, "cloud_fraction", &self.cloud_fraction, mode)?;
        unused(TABLE, "radiation", &self.radiation, mode)?;
        unused(TABLE, "sw_down_w_m2", &self.sw_down_w_m2, mode)?;
        unused(TABLE, "lw_down_w_m2", &self.lw_down_w_m2, mode)
    }
}

/// The diurnal shape of the analytic winter at local solar hour `h`: −1 at 06, +1 at 14.
pub fn winter_diurnal_shape(h: f64) -> f64 {
    let hp = (h - WINTER_T_MIN_HOUR).rem_euclid(24.0);
    let warm = WINTER_T_MAX_HOUR - WINTER_T_MIN_HOUR;
    if hp < warm {
        -(std::f64::consts::PI * hp / warm).cos()
    } else {
        (std::f64::consts::PI * (hp - warm) / (24.0 - warm)).cos()
    }
}

/// The analytic winter at `(lon_deg, lat_deg)` and `t_s` (formulas in the module doc).
pub fn analytic_winter(lon_deg: f64, lat_deg: f64, t_s: f64) -> NodeWeather {
    use std::f64::consts::PI;
    let tau = t_s - WINTER_START_S;
    let utc_hour = t_s.rem_euclid(86_400.0) / 3600.0;
    let solar_hour = (utc_hour + lon_deg / 15.0).rem_euclid(24.0);
    let t_air = WINTER_T_MEAN_K + WINTER_T_DIURNAL_K * winter_diurnal_shape(solar_hour)
        - 1.0 * (lat_deg - 40.5).clamp(-2.0, 2.0);
    let synoptic = 2.0 * PI * tau / (48.0 * 3600.0);
    let speed = 4.5 + 1.5 * synoptic.sin() + 0.5 * ((40.5 - lat_deg) / 0.5).tanh();
    let dir = (90.0 * synoptic.sin()).to_radians();
    NodeWeather {
        u_wind: -speed * dir.sin(),
        v_wind: -speed * dir.cos(),
        t_air,
        q_air: WINTER_RELATIVE_HUMIDITY * q_sat_ice(t_air),
        cloud: WINTER_CLOUD,
        sw_down: None,
        lw_down: None,
    }
}

impl Atmosphere {
    /// Spacing of the lon/lat grid this atmosphere publishes on, degrees.
    pub fn grid_spacing_deg(&self) -> f64 {
        self.grid_spacing_deg
    }

    /// The grid to publish on for a domain box: [`covering_grid`] at [`Self::grid_spacing_deg`].
    pub fn grid_for(
        &self,
        west: f64,
        east: f64,
        south: f64,
        north: f64,
    ) -> Result<Grid, GridError> {
        covering_grid(west, east, south, north, self.grid_spacing_deg)
    }

    /// Names of the fields it publishes (catalogue order): wind, air temperature, humidity and
    /// cloud always; `sw_down`/`lw_down` only when configured (constant mode with radiation, a
    /// station file that gives them in every row).
    pub fn provides(&self) -> Vec<&'static str> {
        let (sw, lw) = match &self.kind {
            Kind::Constant { radiation, .. } => (radiation.is_some(), radiation.is_some()),
            Kind::Station { sw, lw, .. } => (*sw, *lw),
            Kind::AnalyticWinter => (false, false),
        };
        catalogue::fields_of(Direction::AtmosphereToIce)
            .map(|q| q.name)
            .filter(|n| match *n {
                "sw_down" => sw,
                "lw_down" => lw,
                _ => true,
            })
            .collect()
    }

    /// The time span of the station series (s since 1970-01-01 UTC), to check it covers a run;
    /// `None` for the other modes, which cover any time. Outside the span the series holds its
    /// first/last row.
    pub fn time_span(&self) -> Option<(f64, f64)> {
        match &self.kind {
            Kind::Station { series, .. } => Some((series[0].0, series[series.len() - 1].0)),
            _ => None,
        }
    }

    /// The weather at one node and time.
    pub fn at(&self, lon_deg: f64, lat_deg: f64, t_s: f64) -> NodeWeather {
        match &self.kind {
            Kind::Constant {
                u,
                v,
                t_k,
                q,
                cloud,
                radiation,
            } => NodeWeather {
                u_wind: *u,
                v_wind: *v,
                t_air: *t_k,
                q_air: *q,
                cloud: *cloud,
                sw_down: radiation.map(|r| r.0),
                lw_down: radiation.map(|r| r.1),
            },
            Kind::Station {
                series,
                wind_from_deg,
                sw,
                lw,
            } => {
                let w = station::interpolate(series, t_s);
                let dir = wind_from_deg.to_radians();
                NodeWeather {
                    u_wind: -w.wind * dir.sin(),
                    v_wind: -w.wind * dir.cos(),
                    t_air: w.t_air_c + 273.15,
                    q_air: w.q_air,
                    cloud: w.cloud,
                    sw_down: w.sw_down.filter(|_| *sw),
                    lw_down: w.lw_down.filter(|_| *lw),
                }
            }
            Kind::AnalyticWinter => analytic_winter(lon_deg, lat_deg, t_s),
        }
    }

    /// The published fields on `grid` at model time `t_s` ([`Self::provides`], catalogue order,
    /// catalogue units).
    pub fn fields(&self, grid: &Grid, t_s: f64) -> FieldSet {
        let names = self.provides();
        let nodes: Vec<NodeWeather> = match self.kind {
            // Uniform modes: one evaluation.
            Kind::Constant { .. } | Kind::Station { .. } => {
                vec![self.at(0.0, 0.0, t_s); grid.len()]
            }
            Kind::AnalyticWinter => node_lon_lat(grid)
                .into_iter()
                .map(|(lon, lat)| self.at(lon, lat, t_s))
                .collect(),
        };
        let fields = names
            .iter()
            .map(|&name| {
                let q = catalogue::lookup(Direction::AtmosphereToIce, name)
                    .expect("provides() lists catalogue names");
                let get = |w: &NodeWeather| match name {
                    "u_wind" => w.u_wind,
                    "v_wind" => w.v_wind,
                    "t_air" => w.t_air,
                    "q_air" => w.q_air,
                    "cloud" => w.cloud,
                    "sw_down" => w.sw_down.unwrap_or(0.0),
                    _ => w.lw_down.unwrap_or(0.0),
                };
                Field {
                    name: name.to_owned(),
                    unit: q.unit.to_owned(),
                    data: nodes.iter().map(get).collect(),
                }
            })
            .collect();
        FieldSet {
            grid: grid.clone(),
            fields,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use interfaces::{Body, ComponentName, Message, RunId, codec};

    fn parse(text: &str) -> AtmosphereConfig {
        #[derive(Deserialize)]
        struct Scene {
            atmosphere: AtmosphereConfig,
        }
        toml::from_str::<Scene>(text).unwrap().atmosphere
    }

    fn scenes() -> &'static Path {
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes"))
    }

    fn bay() -> Grid {
        covering_grid(119.5, 122.6, 38.5, 41.2, 0.25).unwrap()
    }

    fn assert_valid(set: FieldSet) {
        let msg = Message::new(
            &RunId::new("t").unwrap(),
            &ComponentName::atmosphere(),
            0,
            WINTER_START_S,
            Body::AtmosphereToIce(set),
        );
        codec::validate(&msg).unwrap();
    }

    #[test]
    fn analytic_winter_stays_in_range_and_varies_over_the_bay() {
        let a = parse("[atmosphere]\nmode = \"analytic-winter\"\n")
            .validate(scenes())
            .unwrap();
        assert_eq!(
            a.provides(),
            ["u_wind", "v_wind", "t_air", "q_air", "cloud"]
        );
        assert_eq!(a.grid_spacing_deg(), 0.25);
        let g = bay();
        for k in 0..=48 {
            let t = WINTER_START_S + f64::from(k) * 3600.0;
            let set = a.fields(&g, t);
            for (lon, lat) in node_lon_lat(&g) {
                let w = a.at(lon, lat, t);
                let s = w.u_wind.hypot(w.v_wind);
                assert!((2.5..=6.5).contains(&s), "speed {s}");
                // From the northern half of the compass (N → E → N → W → N): never towards
                // the north.
                assert!(w.v_wind <= 1e-12, "{}", w.v_wind);
                assert!((255.0..=271.0).contains(&w.t_air), "{}", w.t_air);
                let rh = w.q_air / q_sat_ice(w.t_air);
                assert!((rh - 0.7).abs() < 1e-12);
                assert_eq!(w.cloud, 0.3);
            }
            let v = &set.get("v_wind").unwrap().data;
            assert!(v.iter().any(|x| *x != v[0]), "the wind is not uniform");
            assert_valid(set);
        }
        // At −10 °C the humidity is 70 % of 1.65e-3 (PHYSICS.md §3.2 quotes 1.65e-3).
        assert!((q_sat_ice(263.15) - 1.65e-3).abs() < 0.03e-3);
    }

    #[test]
    fn analytic_winter_diurnal_extremes_at_six_and_fourteen_local_solar_time() {
        let lon = 121.35;
        let solar = |t: f64| (t.rem_euclid(86_400.0) / 3600.0 + lon / 15.0).rem_euclid(24.0);
        // One day of minutes from the start.
        let (mut tmin, mut tmax) = ((f64::MAX, 0.0), (f64::MIN, 0.0));
        for m in 0..24 * 60 {
            let t = WINTER_START_S + f64::from(m) * 60.0;
            let w = analytic_winter(lon, 40.5, t);
            if w.t_air < tmin.0 {
                tmin = (w.t_air, t);
            }
            if w.t_air > tmax.0 {
                tmax = (w.t_air, t);
            }
        }
        // Two-sided: within one sample (1 min) of the stated hours.
        assert!(
            (solar(tmin.1) - 6.0).abs() <= 1.0 / 60.0,
            "{}",
            solar(tmin.1)
        );
        assert!(
            (solar(tmax.1) - 14.0).abs() <= 1.0 / 60.0,
            "{}",
            solar(tmax.1)
        );
        // A 1-minute sample misses the extremum by up to half a minute: 4 K (π δ/8)²/2 with
        // δ = 1/120 h is 2e-5 K near the minimum (and less near the maximum).
        assert!(
            (tmin.0 - (263.15 - 4.0)).abs() < 1e-4 && (tmax.0 - (263.15 + 4.0)).abs() < 1e-4,
            "{tmin:?} {tmax:?}"
        );
        // The case starts at 08:40 Beijing time = 00:40 UTC.
        assert!((solar(WINTER_START_S) - (40.0 / 60.0 + lon / 15.0)).abs() < 1e-9);
    }

    #[test]
    fn station_mode_applies_the_shipped_series_uniformly() {
        let a = parse("[atmosphere]\nmode = \"station\"\nfile = \"jz20-2-weather.csv\"\n")
            .validate(scenes())
            .unwrap();
        let text = std::fs::read_to_string(scenes().join("jz20-2-weather.csv")).unwrap();
        let series = station::parse_weather_csv(&text).unwrap();
        assert_eq!(
            a.provides(),
            ["u_wind", "v_wind", "t_air", "q_air", "cloud"]
        );
        let g = bay();
        let t = WINTER_START_S + 5_000.0;
        let w = station::interpolate(&series, t);
        let set = a.fields(&g, t);
        let u = &set.get("u_wind").unwrap().data;
        let v = &set.get("v_wind").unwrap().data;
        for i in 0..g.len() {
            assert_eq!(u[i].hypot(v[i]), w.wind);
            assert_eq!(v[i], -w.wind);
        }
        assert!(
            set.get("t_air")
                .unwrap()
                .data
                .iter()
                .all(|x| *x == w.t_air_c + 273.15)
        );
        assert_eq!(
            a.time_span(),
            Some((series[0].0, series[series.len() - 1].0))
        );
        assert_valid(set);
        // A westerly.
        let a = parse(
            "[atmosphere]\nmode = \"station\"\nfile = \"jz20-2-weather.csv\"\nwind_from_deg = 270\n",
        )
        .validate(scenes())
        .unwrap();
        let n = a.at(0.0, 0.0, t);
        assert!((n.u_wind - w.wind).abs() < 1e-12 && n.v_wind.abs() < 1e-12);
    }

    #[test]
    fn constant_mode_publishes_radiation_only_when_configured() {
        let base = "[atmosphere]\nmode = \"constant\"\nwind_east_ms = 3.0\nwind_north_ms = -4.0\n\
                    t_air_k = 263.15\nq_air_kg_kg = 0.001\ncloud_fraction = 0.3\n";
        let a = parse(base).validate(scenes()).unwrap();
        assert!(!a.provides().contains(&"sw_down"));
        let g = seaice_tests::testkit::cartesian_grid(3, 2);
        let set = a.fields(&g, 0.0);
        assert_eq!(set.get("u_wind").unwrap().data, vec![3.0; 6]);
        assert_valid(set);
        let a = parse(&format!(
            "{base}radiation = true\nsw_down_w_m2 = 100.0\nlw_down_w_m2 = 200.0\n"
        ))
        .validate(scenes())
        .unwrap();
        assert_eq!(
            a.provides(),
            [
                "u_wind", "v_wind", "t_air", "q_air", "cloud", "sw_down", "lw_down"
            ]
        );
        let set = a.fields(&g, 0.0);
        assert_eq!(set.get("lw_down").unwrap().data, vec![200.0; 6]);
        assert_valid(set);
    }

    #[test]
    fn config_errors_name_the_field_the_value_and_what_is_allowed() {
        let base = "[atmosphere]\nmode = \"constant\"\nwind_east_ms = 3.0\nwind_north_ms = -4.0\n\
                    q_air_kg_kg = 0.001\ncloud_fraction = 0.3\n";
        let err = |text: &str| match parse(text).validate(scenes()) {
            Err(ConfigError::Field {
                field,
                value,
                allowed,
            }) => (field, value, allowed),
            other => panic!("{other:?}"),
        };
        let (f, v, a) = err(&format!("{base}t_air_k = 400.0\n"));
        assert_eq!((f.as_str(), v.as_str()), ("atmosphere.t_air_k", "400"));
        assert_eq!(a, "must lie in [180, 330] K");
        let (f, v, a) = err(base);
        assert_eq!((f.as_str(), v.as_str()), ("atmosphere.t_air_k", "missing"));
        assert!(a.contains("required for mode \"constant\""), "{a}");
        let (f, _, a) = err(&format!(
            "{base}t_air_k = 263.0\nradiation = true\nsw_down_w_m2 = 1.0\n"
        ));
        assert_eq!(f, "atmosphere.lw_down_w_m2");
        assert!(a.contains("radiation = true"), "{a}");
        let (f, v, _) = err("[atmosphere]\nmode = \"windy\"\n");
        assert_eq!((f.as_str(), v.as_str()), ("atmosphere.mode", "\"windy\""));
        let (f, _, a) = err("[atmosphere]\nmode = \"analytic-winter\"\nt_air_k = 250.0\n");
        assert_eq!(f, "atmosphere.t_air_k");
        assert!(a.contains("not used in mode \"analytic-winter\""), "{a}");
        let (f, v, _) = err("[atmosphere]\nmode = \"analytic-winter\"\ngrid_spacing_deg = 0.0\n");
        assert_eq!(
            (f.as_str(), v.as_str()),
            ("atmosphere.grid_spacing_deg", "0")
        );
        // Unknown keys are refused by the parser.
        #[derive(Debug, Deserialize)]
        #[allow(dead_code)]
        struct Scene {
            atmosphere: AtmosphereConfig,
        }
        assert!(toml::from_str::<Scene>("[atmosphere]\nmode = \"constant\"\nwind = 3\n").is_err());
        // The CSV: a missing file names the key and the path; a bad row the line.
        match parse("[atmosphere]\nmode = \"station\"\nfile = \"nope.csv\"\n").validate(scenes()) {
            Err(e @ ConfigError::Read { .. }) => {
                assert!(
                    e.to_string().starts_with("atmosphere.file: cannot read"),
                    "{e}"
                );
                assert!(e.to_string().contains("nope.csv"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        let dir = std::env::temp_dir().join(format!("fm-atmos-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("w.csv"),
            "time,wind_m_s,t_air_k,q_air_kg_kg,cloud_fraction\n\
             2000-01-24T00:00:00Z,5,263,0.001,0.3\n2000-01-24T01:00:00Z,-5,263,0.001,0.3\n",
        )
        .unwrap();
        match parse("[atmosphere]\nmode = \"station\"\nfile = \"w.csv\"\n").validate(&dir) {
            Err(ConfigError::Csv {
                path,
                line,
                message,
            }) => {
                assert_eq!(path, dir.join("w.csv"));
                assert_eq!(line, 3);
                assert_eq!(message, "column wind_m_s = -5: must lie in [0, 100] m/s");
            }
            other => panic!("{other:?}"),
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
