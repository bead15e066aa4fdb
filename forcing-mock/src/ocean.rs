//! The ocean mock: a standing-wave tide along the axis of Liaodong Bay (M2 + K1) with the
//! sea-surface elevation linear continuity requires, a steady drift, a constant ocean heat flux
//! and the freezing point, on any grid, zero on land. Configured by the `[ocean]` table of a
//! scene file ([`OceanConfig`], validated into an [`Ocean`]).
//!
//! ## The tide
//! The bay is a channel of uniform depth H closed at its head (λ_h, φ_h) whose axis points
//! along the flood heading θ (degrees clockwise from north; default 30°, the bay runs SSW-NNE).
//! A node at (λ, φ) lies at `x = R cos φ_h (λ − λ_h)`, `y = R (φ − φ_h)` (radians, R the Earth
//! radius of `interfaces`) and at the distance `s = −(x sin θ + y cos θ)` seaward of the head.
//! For each constituent c (M2, K1) with frequency ω_c = 2π/T_c ([`crate::tides`]), shallow-water
//! wave number k_c = ω_c/√(gH) and phase `θ_c = ω_c (t − t_ref) − φ_c`, the flood current
//! (towards θ, into the bay) and the elevation are
//!
//! ```text
//! u_flood = Σ_c U_c sin(k_c s) cos θ_c
//! ξ       = Σ_c A_c cos(k_c s) sin θ_c,   A_c = U_c H k_c/ω_c = U_c √(H/g)
//! ```
//!
//! Derivation: the seaward current is `u_s = −u_flood`; linear continuity
//! `∂ξ/∂t = −H ∂u_s/∂s = H Σ U_c k_c cos(k_c s) cos θ_c` integrates in time to the ξ above.
//! The current vanishes at the closed head (s = 0), where ξ is largest; high water comes a
//! quarter period after the flood maximum, as in a standing wave. U_c is the largest current
//! amplitude along the axis (reached a quarter wavelength from the head, ≈ 157 km for M2 at
//! H = 20 m); the elevation amplitude at the head is `U √(H/g)` ≈ 0.71 m for U = 0.5 m/s and its
//! slope `∂ξ/∂s = −Σ A_c k_c sin(k_c s) sin θ_c` ≈ 7e-6 at most, which drives the ice's tilt
//! force. (A current proportional to s would give a spatially uniform ξ and no tilt force; the
//! standing wave is the simplest consistent form with a slope.) The current is rectilinear
//! along θ; the velocity is `drift + u_flood (sin θ, cos θ)` (east, north); the uniform drift is
//! divergence-free and does not enter continuity. t_ref is `tide_reference_utc` (default the
//! case start 2000-01-24T00:40:00Z); at t_ref + φ_c/ω_c the constituent's flood is largest.
//!
//! ## Other fields
//! `q_ocean` (W/m², positive warms the ice) the constant Q_w (Table 1: 2 W/m²); `t_freeze` and
//! `sst` the freezing point (the paper: −1.73 °C = 271.42 K). On land every field is zero,
//! except `t_freeze` and `sst`, which hold the freezing point (so they stay in range).

use interfaces::grid::EARTH_RADIUS_M;
use interfaces::{Direction, Field, FieldSet, Grid, catalogue};
use serde::Deserialize;

use crate::config::{ConfigError, GRID_SPACING_DEG, in_range};
use crate::grids::{GridError, covering_grid, node_lon_lat};
use crate::ranges as r;
use crate::tides::{K1_PERIOD_S, M2_PERIOD_S};

const TABLE: &str = "ocean";

/// Acceleration of gravity for the shallow-water wave speed, m/s².
pub const GRAVITY: f64 = 9.81;

/// Default tide reference time: the case start 2000-01-24T00:40:00Z, s since 1970-01-01 UTC.
pub const DEFAULT_TIDE_REFERENCE_S: f64 = 948_674_400.0;

/// The `[ocean]` table of a scene file, as written (validated by [`Self::validate`]). Every key
/// is optional; the defaults are for Liaodong Bay.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OceanConfig {
    /// Spacing of the published lon/lat grid, degrees (default 1/30).
    pub grid_spacing_deg: Option<f64>,
    /// Largest M2 current amplitude along the axis, m/s (default 0.5; 0-2).
    pub tide_m2_amplitude_ms: Option<f64>,
    /// Largest K1 current amplitude along the axis, m/s (default 0.1; 0-2).
    pub tide_k1_amplitude_ms: Option<f64>,
    /// Flood direction (towards), degrees clockwise from north (default 30).
    pub tide_heading_deg: Option<f64>,
    /// M2 phase lag φ, degrees (default 0: flood maximum at the reference time).
    pub tide_phase_deg: Option<f64>,
    /// K1 phase lag, degrees (default 0).
    pub tide_k1_phase_deg: Option<f64>,
    /// Reference time of the phases, UTC ISO 8601 (default `2000-01-24T00:40:00Z`).
    pub tide_reference_utc: Option<String>,
    /// Steady drift, eastward, m/s (default 0).
    pub drift_east_ms: Option<f64>,
    /// Steady drift, northward, m/s (default −0.02).
    pub drift_north_ms: Option<f64>,
    /// Ocean heat flux into the ice base Q_w, W/m² (default 2.0, Table 1).
    pub heat_flux_w_m2: Option<f64>,
    /// Freezing point of the surface water, K (default 271.42 = −1.73 °C, the paper).
    pub freezing_point_k: Option<f64>,
    /// Mean depth H of the bay for the tide, m (default 20).
    pub depth_m: Option<f64>,
    /// Longitude of the bay head, degrees east (default 122.2).
    pub bay_head_lon: Option<f64>,
    /// Latitude of the bay head, degrees north (default 40.9).
    pub bay_head_lat: Option<f64>,
    /// Distance seaward of the bay head along the axis within which the surface water is at
    /// its freezing point, km (default 110: about the 39.9°N ice edge of the default scene).
    pub sst_freezing_distance_km: Option<f64>,
    /// Rise of the sea-surface temperature above the freezing point per 100 km beyond that
    /// distance, K (default 1.0; 0 keeps the whole sea at the freezing point).
    pub sst_rise_k_per_100km: Option<f64>,
}

/// One tidal constituent.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Constituent {
    amplitude_ms: f64,
    omega: f64,
    k: f64,
    phase_rad: f64,
}

/// A validated ocean.
#[derive(Clone, Debug, PartialEq)]
pub struct Ocean {
    grid_spacing_deg: f64,
    tides: [Constituent; 2],
    heading_rad: f64,
    reference_s: f64,
    drift: (f64, f64),
    heat_flux_w_m2: f64,
    freezing_point_k: f64,
    depth_m: f64,
    head: (f64, f64),
    sst_freezing_m: f64,
    sst_rise_k_per_m: f64,
}

impl OceanConfig {
    /// Validates the table. Errors name the key (`ocean.<key>`), the value and what is allowed.
    pub fn validate(&self) -> Result<Ocean, ConfigError> {
        let key = |k: &str, v: Option<f64>, d: f64, range: (f64, f64), unit: &str| {
            in_range(TABLE, k, v.unwrap_or(d), range, unit)
        };
        let grid_spacing_deg = key(
            "grid_spacing_deg",
            self.grid_spacing_deg,
            1.0 / 30.0,
            GRID_SPACING_DEG,
            "degrees",
        )?;
        let m2 = key(
            "tide_m2_amplitude_ms",
            self.tide_m2_amplitude_ms,
            0.5,
            (0.0, 2.0),
            "m/s",
        )?;
        let k1 = key(
            "tide_k1_amplitude_ms",
            self.tide_k1_amplitude_ms,
            0.1,
            (0.0, 2.0),
            "m/s",
        )?;
        let angle = (-360.0, 360.0);
        let heading = key(
            "tide_heading_deg",
            self.tide_heading_deg,
            30.0,
            angle,
            "degrees clockwise from north",
        )?;
        let m2_phase = key("tide_phase_deg", self.tide_phase_deg, 0.0, angle, "degrees")?;
        let k1_phase = key(
            "tide_k1_phase_deg",
            self.tide_k1_phase_deg,
            0.0,
            angle,
            "degrees",
        )?;
        let reference_s = match &self.tide_reference_utc {
            None => DEFAULT_TIDE_REFERENCE_S,
            Some(s) => crate::time::parse_utc(s)
                .map_err(|e| ConfigError::field("ocean.tide_reference_utc", format!("{s:?}"), e))?,
        };
        let drift = (-2.0, 2.0);
        let drift_east = key("drift_east_ms", self.drift_east_ms, 0.0, drift, "m/s")?;
        let drift_north = key("drift_north_ms", self.drift_north_ms, -0.02, drift, "m/s")?;
        let heat_flux_w_m2 = key(
            "heat_flux_w_m2",
            self.heat_flux_w_m2,
            2.0,
            r::OCEAN_HEAT_FLUX_W_M2,
            "W/m²",
        )?;
        let t_freeze = catalogue::lookup(Direction::OceanToIce, "t_freeze")
            .map(|q| (q.min, q.max))
            .unwrap_or((250.0, 275.0));
        let freezing_point_k = key(
            "freezing_point_k",
            self.freezing_point_k,
            273.15 - 1.73,
            t_freeze,
            "K",
        )?;
        let depth_m = key("depth_m", self.depth_m, 20.0, (1.0, 200.0), "m")?;
        let lon = key(
            "bay_head_lon",
            self.bay_head_lon,
            122.2,
            (-180.0, 360.0),
            "degrees east",
        )?;
        let lat = key(
            "bay_head_lat",
            self.bay_head_lat,
            40.9,
            (-89.0, 89.0),
            "degrees north",
        )?;
        let sst_freezing_km = key(
            "sst_freezing_distance_km",
            self.sst_freezing_distance_km,
            110.0,
            (0.0, 1e4),
            "km",
        )?;
        let sst_rise = key(
            "sst_rise_k_per_100km",
            self.sst_rise_k_per_100km,
            1.0,
            (0.0, 20.0),
            "K per 100 km",
        )?;
        let c = (GRAVITY * depth_m).sqrt();
        let constituent = |amplitude_ms: f64, period: f64, phase_deg: f64| {
            let omega = crate::tides::angular_speed(period);
            Constituent {
                amplitude_ms,
                omega,
                k: omega / c,
                phase_rad: phase_deg.to_radians(),
            }
        };
        Ok(Ocean {
            grid_spacing_deg,
            tides: [
                constituent(m2, M2_PERIOD_S, m2_phase),
                constituent(k1, K1_PERIOD_S, k1_phase),
            ],
            heading_rad: heading.to_radians(),
            reference_s,
            drift: (drift_east, drift_north),
            heat_flux_w_m2,
            freezing_point_k,
            depth_m,
            head: (lon, lat),
            sst_freezing_m: sst_freezing_km * 1e3,
            sst_rise_k_per_m: sst_rise / 1e5,
        })
    }
}

impl Ocean {
    /// Spacing of the lon/lat grid this ocean publishes on, degrees.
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

    /// Mean depth H of the tide, m.
    pub fn depth_m(&self) -> f64 {
        self.depth_m
    }

    /// Names of the fields it publishes: every ocean→ice field of the catalogue.
    pub fn provides(&self) -> Vec<&'static str> {
        catalogue::fields_of(Direction::OceanToIce)
            .map(|q| q.name)
            .collect()
    }

    /// Distance s of `(lon_deg, lat_deg)` seaward of the bay head along the axis, m.
    pub fn axis_distance_m(&self, lon_deg: f64, lat_deg: f64) -> f64 {
        let (lon_h, lat_h) = self.head;
        let x = EARTH_RADIUS_M * lat_h.to_radians().cos() * (lon_deg - lon_h).to_radians();
        let y = EARTH_RADIUS_M * (lat_deg - lat_h).to_radians();
        -(x * self.heading_rad.sin() + y * self.heading_rad.cos())
    }

    /// The tide at axis distance `s_m` and time `t_s`: (flood current towards the heading, m/s;
    /// elevation ξ, m). Formulas in the module doc.
    pub fn tide_at(&self, s_m: f64, t_s: f64) -> (f64, f64) {
        let mut flood = 0.0;
        let mut xi = 0.0;
        for c in &self.tides {
            let theta = crate::tides::phase(c.omega, t_s, self.reference_s, c.phase_rad);
            let ks = c.k * s_m;
            flood += c.amplitude_ms * ks.sin() * theta.cos();
            xi += c.amplitude_ms * self.depth_m * c.k / c.omega * ks.cos() * theta.sin();
        }
        (flood, xi)
    }

    /// The published fields on `grid` at model time `t_s`; `land[i]` is true where node `i`
    /// (row-major south→north, west→east) is land. Every field is zero on land except
    /// `t_freeze`/`sst` (the freezing point).
    ///
    /// # Panics
    /// When `land.len() != grid.len()` (a caller's bug).
    pub fn fields(&self, grid: &Grid, land: &[bool], t_s: f64) -> FieldSet {
        assert_eq!(
            land.len(),
            grid.len(),
            "the land mask has {} nodes, the grid {}",
            land.len(),
            grid.len()
        );
        let n = grid.len();
        let (mut u, mut v, mut ssh) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut sst = vec![self.freezing_point_k; n];
        let (sin_h, cos_h) = self.heading_rad.sin_cos();
        for (i, (lon, lat)) in node_lon_lat(grid).into_iter().enumerate() {
            if land[i] {
                continue;
            }
            let s_m = self.axis_distance_m(lon, lat);
            sst[i] = self.freezing_point_k
                + self.sst_rise_k_per_m * (s_m - self.sst_freezing_m).max(0.0);
            let (flood, xi) = self.tide_at(s_m, t_s);
            u[i] = self.drift.0 + flood * sin_h;
            v[i] = self.drift.1 + flood * cos_h;
            ssh[i] = xi;
        }
        let sea = |x: f64| -> Vec<f64> { land.iter().map(|&l| if l { 0.0 } else { x }).collect() };
        let fields = catalogue::fields_of(Direction::OceanToIce)
            .map(|q| Field {
                name: q.name.to_owned(),
                unit: q.unit.to_owned(),
                data: match q.name {
                    "u_ocean" => std::mem::take(&mut u),
                    "v_ocean" => std::mem::take(&mut v),
                    "ssh" => std::mem::take(&mut ssh),
                    "q_ocean" => sea(self.heat_flux_w_m2),
                    "sst" => std::mem::take(&mut sst),
                    // t_freeze: the freezing point everywhere.
                    _ => vec![self.freezing_point_k; n],
                },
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

    fn parse(text: &str) -> OceanConfig {
        #[derive(Deserialize)]
        struct Scene {
            ocean: OceanConfig,
        }
        toml::from_str::<Scene>(text).unwrap().ocean
    }

    fn bay() -> Grid {
        covering_grid(119.5, 122.6, 38.5, 41.2, 1.0 / 30.0).unwrap()
    }

    fn assert_valid(set: FieldSet) {
        let msg = Message::new(
            &RunId::new("t").unwrap(),
            &ComponentName::ocean(),
            0,
            DEFAULT_TIDE_REFERENCE_S,
            Body::OceanToIce(set),
        );
        codec::validate(&msg).unwrap();
    }

    /// Land: a strip of the grid north-east of the bay head, and every third node elsewhere.
    fn land_of(o: &Ocean, g: &Grid) -> Vec<bool> {
        node_lon_lat(g)
            .iter()
            .enumerate()
            .map(|(i, &(lon, lat))| o.axis_distance_m(lon, lat) < 0.0 || i % 3 == 0)
            .collect()
    }

    #[test]
    fn defaults_are_those_of_liaodong_bay_and_fields_validate() {
        let o = parse("[ocean]\n").validate().unwrap();
        assert_eq!(o, OceanConfig::default().validate().unwrap());
        assert_eq!(o.grid_spacing_deg(), 1.0 / 30.0);
        assert_eq!(
            o.provides(),
            ["u_ocean", "v_ocean", "ssh", "q_ocean", "sst", "t_freeze"]
        );
        let g = bay();
        let land = land_of(&o, &g);
        for k in 0..=48 {
            let set = o.fields(&g, &land, DEFAULT_TIDE_REFERENCE_S + f64::from(k) * 3600.0);
            assert_valid(set);
        }
        // Elevation amplitude at the head: U sqrt(H/g) for M2 plus K1.
        let amp = (0.5 + 0.1) * (20.0 / GRAVITY).sqrt();
        let xi_max = (0..2000)
            .map(|m| o.tide_at(0.0, f64::from(m) * 97.0).1.abs())
            .fold(0.0, f64::max);
        assert!(
            xi_max <= amp + 1e-12 && xi_max > 0.9 * amp,
            "{xi_max} {amp}"
        );
    }

    #[test]
    fn every_field_is_zero_on_land_except_the_freezing_point() {
        let o = OceanConfig::default().validate().unwrap();
        let g = bay();
        let land = land_of(&o, &g);
        let set = o.fields(&g, &land, DEFAULT_TIDE_REFERENCE_S + 7_000.0);
        let t_f = 273.15 - 1.73;
        for f in &set.fields {
            for (i, &x) in f.data.iter().enumerate() {
                match (land[i], f.name.as_str()) {
                    (_, "t_freeze") | (true, "sst") => assert_eq!(x, t_f),
                    (false, "sst") => {
                        // At freezing within 110 km of the bay head along the axis, then 1 K
                        // per 100 km warmer.
                        let (lon, lat) = crate::grids::node_lon_lat(&g)[i];
                        let s = o.axis_distance_m(lon, lat);
                        let want = t_f + 1e-5 * (s - 110e3).max(0.0);
                        assert!((x - want).abs() < 1e-9, "{x} vs {want} at s = {s} m");
                    }
                    (true, _) => assert_eq!(x, 0.0, "{} on land", f.name),
                    (false, "q_ocean") => assert_eq!(x, 2.0),
                    _ => {}
                }
            }
        }
        let u = &set.get("u_ocean").unwrap().data;
        assert!(u.iter().zip(&land).any(|(x, l)| !l && *x != 0.0));
    }

    #[test]
    fn m2_reverses_after_half_a_period() {
        let o = parse("[ocean]\ntide_k1_amplitude_ms = 0.0\ndrift_north_ms = 0.0\n")
            .validate()
            .unwrap();
        let g = bay();
        let land = vec![false; g.len()];
        let t0 = DEFAULT_TIDE_REFERENCE_S + 1234.5;
        let a = o.fields(&g, &land, t0);
        let b = o.fields(&g, &land, t0 + M2_PERIOD_S / 2.0);
        for name in ["u_ocean", "v_ocean", "ssh"] {
            let (x, y) = (&a.get(name).unwrap().data, &b.get(name).unwrap().data);
            for i in 0..g.len() {
                assert!((x[i] + y[i]).abs() < 1e-9, "{name} {} {}", x[i], y[i]);
            }
        }
        // Flood at the reference time: towards the heading (30°), largest a quarter wavelength
        // from the head, where it equals the amplitude.
        let quarter = std::f64::consts::FRAC_PI_2 * (GRAVITY * 20.0).sqrt() * M2_PERIOD_S
            / (2.0 * std::f64::consts::PI);
        let (flood, xi) = o.tide_at(quarter, DEFAULT_TIDE_REFERENCE_S);
        assert!(
            (flood - 0.5).abs() < 1e-12 && xi.abs() < 1e-12,
            "{flood} {xi}"
        );
    }

    #[test]
    fn elevation_and_current_satisfy_linear_continuity() {
        // dxi/dt = -H d(u_s)/ds with u_s = -u_flood, by central differences at interior points
        // of the bay (s from 10 to 250 km, over two days). Central-difference error:
        // (k ds)^2/6 and (omega dt)^2/6, both < 1e-9 here; tolerance 1e-6 of the scale
        // H U k = A omega.
        let o = OceanConfig::default().validate().unwrap();
        let h = o.depth_m();
        let (ds, dt) = (50.0, 5.0);
        let scale = h * 0.5 * o.tides[0].k;
        let mut worst: f64 = 0.0;
        for i in 0..25 {
            let s = 10_000.0 + f64::from(i) * 10_000.0;
            for k in 0..48 {
                let t = DEFAULT_TIDE_REFERENCE_S + f64::from(k) * 3600.0 + 321.0;
                let dxi_dt = (o.tide_at(s, t + dt).1 - o.tide_at(s, t - dt).1) / (2.0 * dt);
                let du_s_ds = (-o.tide_at(s + ds, t).0 + o.tide_at(s - ds, t).0) / (2.0 * ds);
                worst = worst.max((dxi_dt + h * du_s_ds).abs() / scale);
            }
        }
        assert!(worst < 1e-6, "continuity residual {worst:e} of the scale");
        // And the grid fields carry the same tide: the along-heading current of a node is the
        // flood at its axis distance (drift removed).
        let g = bay();
        let land = vec![false; g.len()];
        let t = DEFAULT_TIDE_REFERENCE_S + 3000.0;
        let set = o.fields(&g, &land, t);
        let (u, v) = (
            &set.get("u_ocean").unwrap().data,
            &set.get("v_ocean").unwrap().data,
        );
        let ssh = &set.get("ssh").unwrap().data;
        let (sh, ch) = 30f64.to_radians().sin_cos();
        for (i, (lon, lat)) in node_lon_lat(&g).into_iter().enumerate().step_by(97) {
            let (flood, xi) = o.tide_at(o.axis_distance_m(lon, lat), t);
            let along = u[i] * sh + (v[i] + 0.02) * ch;
            assert!((along - flood).abs() < 1e-12 && ssh[i] == xi);
        }
        // The slope is not zero: the tilt force exists.
        assert!(ssh.iter().any(|x| (x - ssh[0]).abs() > 1e-3));
    }

    #[test]
    fn config_errors_name_the_field_the_value_and_what_is_allowed() {
        let err = |text: &str| match parse(text).validate() {
            Err(ConfigError::Field {
                field,
                value,
                allowed,
            }) => (field, value, allowed),
            other => panic!("{other:?}"),
        };
        let (f, v, a) = err("[ocean]\ntide_m2_amplitude_ms = 3.0\n");
        assert_eq!(
            (f.as_str(), v.as_str()),
            ("ocean.tide_m2_amplitude_ms", "3")
        );
        assert_eq!(a, "must lie in [0, 2] m/s");
        let (f, _, a) = err("[ocean]\nfreezing_point_k = -1.73\n");
        assert_eq!(
            (f.as_str(), a.as_str()),
            ("ocean.freezing_point_k", "must lie in [250, 275] K")
        );
        let (f, v, _) = err("[ocean]\ndepth_m = nan\n");
        assert_eq!((f.as_str(), v.as_str()), ("ocean.depth_m", "NaN"));
        let (f, _, a) = err("[ocean]\ntide_reference_utc = \"yesterday\"\n");
        assert_eq!(f, "ocean.tide_reference_utc");
        assert!(a.contains("is not a UTC time"), "{a}");
        #[derive(Debug, Deserialize)]
        #[allow(dead_code)]
        struct Scene {
            ocean: OceanConfig,
        }
        assert!(toml::from_str::<Scene>("[ocean]\ntide_period_s = 1.0\n").is_err());
    }
}
