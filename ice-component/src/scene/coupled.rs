//! Coupled scenes: the SPH ice with a column per particle in a longitude/latitude box cut from
//! a land/sea mask, forced over the bus by the processes the scene needs (an atmosphere, an
//! ocean). Parsed, then validated (two stages); errors name the file, the field, the value and
//! what is allowed.
//!
//! Tables: `[scene]` (timing), `[model]` (which physics, the thermodynamic step), `[coupling]`
//! (interval, checkpoint cadence), `[domain]` (mask, coast, box), `[ice]` (lattice and initial ice), `[station]`
//! (the point whose column is written as a series), `[output]`, `[thermodynamics]` (the column
//! physics keys of a column scene's `[physics]`), `[dynamics]` (the keys of a dynamics scene's
//! `[physics]`), `[new_ice]`, and `[atmosphere]` / `[ocean]` (read by those processes: see
//! `forcing-mock`).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::dynamics::{Box2, RawDomain, domain_box};
use super::grid_file::read_grid;
use super::{Ctx, RawHeader, SceneError, Timing, parse_toml, read_scene, timing};
use crate::dynamics::boundary::Domain;
use crate::dynamics::geo::LocalProjection;
use crate::dynamics::params::DynParams;
use crate::model::{FrazilNodes, ModelSettings, NewIceParams};
use crate::sph::Particles;
use crate::sph::density::initialise;
use crate::sph::interpolate::Grid2;
use crate::thermo::ThermoParams;
use crate::thermo::radiation::KELVIN;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    scene: RawHeader,
    #[serde(default)]
    model: RawModel,
    #[serde(default)]
    coupling: RawCoupling,
    domain: RawDomain,
    ice: RawIce,
    station: Option<RawStation>,
    #[serde(default)]
    output: RawOutput,
    #[serde(default)]
    thermodynamics: super::column::RawPhysics,
    #[serde(default)]
    dynamics: super::dynamics::RawPhysics,
    #[serde(default)]
    new_ice: RawNewIce,
    atmosphere: Option<toml::Table>,
    ocean: Option<toml::Table>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    /// `"fast"`, `"balanced"` or `"accurate"` (scene::preset).
    preset: Option<String>,
    dynamics: Option<bool>,
    thermodynamics: Option<bool>,
    thermo_dt_s: Option<f64>,
    ocean_heat_flux_w_m2: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCoupling {
    interval_s: Option<f64>,
    checkpoint_every: Option<i64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIce {
    spacing_m: Option<f64>,
    smoothing_factor: Option<f64>,
    /// "synthetic" (the default), "uniform", "point" or "files".
    initial: Option<String>,
    thickness_m: Option<f64>,
    concentration: Option<f64>,
    lon_min: Option<f64>,
    lon_max: Option<f64>,
    lat_min: Option<f64>,
    lat_max: Option<f64>,
    lon_deg: Option<f64>,
    lat_deg: Option<f64>,
    thickness_file: Option<PathBuf>,
    concentration_file: Option<PathBuf>,
    netcdf_file: Option<PathBuf>,
    surface_temperature_k: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStation {
    name: String,
    lon_deg: f64,
    lat_deg: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    grid_spacing_deg: Option<f64>,
    particles: Option<bool>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNewIce {
    enabled: Option<bool>,
    h_new_m: Option<f64>,
    seed_volume_m: Option<f64>,
    albedo_water: Option<f64>,
    capture_spacings: Option<f64>,
}

/// The point whose column is written as a station series.
#[derive(Clone, Debug, PartialEq)]
pub struct Station {
    /// Name, e.g. "JZ20-2".
    pub name: String,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// Latitude, degrees north.
    pub lat_deg: f64,
}

/// A regular longitude/latitude grid (nodes at lon0 + i dlon, lat0 + j dlat) and the same
/// nodes on the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LonLatNodes {
    /// Longitude of node (0, 0), degrees east.
    pub lon0: f64,
    /// Latitude of node (0, 0), degrees north.
    pub lat0: f64,
    /// Spacing, degrees.
    pub dlon: f64,
    /// Spacing, degrees.
    pub dlat: f64,
    /// Nodes east.
    pub nx: usize,
    /// Nodes north.
    pub ny: usize,
    /// The nodes on the plane.
    pub plane: Grid2,
}

/// A validated coupled scene.
#[derive(Debug)]
pub struct CoupledScene {
    /// The scene file.
    pub path: PathBuf,
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Start, s since 1970-01-01 UTC.
    pub start_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Coupling interval, s.
    pub coupling_interval_s: f64,
    /// Output interval, s (a multiple of the coupling interval).
    pub output_interval_s: f64,
    /// The ice writes a checkpoint after every this many coupling steps (`None`: never);
    /// `[coupling] checkpoint_every`.
    pub checkpoint_every: Option<u64>,
    /// What runs and how often.
    pub settings: ModelSettings,
    /// Column physics.
    pub thermo: ThermoParams,
    /// Dynamics parameters.
    pub dyn_params: DynParams,
    /// West, east, south, north, degrees.
    pub bounds_deg: [f64; 4],
    /// The plane.
    pub projection: LocalProjection,
    /// Coasts.
    pub domain: Domain,
    /// The initial particles (densities initialised).
    pub particles: Particles,
    /// Initial surface temperature, °C.
    pub t_surface0_c: f64,
    /// Open-water nodes.
    pub nodes: FrazilNodes,
    /// The station.
    pub station: Option<Station>,
    /// Output grid.
    pub output_grid: LonLatNodes,
    /// Write the particles at every output time.
    pub write_particles: bool,
    /// Shorelines on the plane, m.
    pub coastline: Vec<Vec<(f64, f64)>>,
    /// The `[atmosphere]` table (validated by the atmosphere process's reader).
    pub atmosphere: Option<toml::Table>,
    /// The `[ocean]` table.
    pub ocean: Option<toml::Table>,
    /// The mask: land at a lon/lat point (for the peers' grids).
    pub mask: super::grid_file::LonLatGrid,
    /// The `[model] preset` the scene names (its keys already applied).
    pub preset: Option<super::preset::Preset>,
}

impl CoupledScene {
    /// True if (lon, lat) is land (or lake) in the scene's mask, or outside it.
    pub fn is_land(&self, lon: f64, lat: f64) -> bool {
        let g = &self.mask;
        let i = ((lon - g.lon0) / g.dlon + 0.5).floor();
        let j = ((lat - g.lat0) / g.dlat + 0.5).floor();
        if !(i >= 0.0 && j >= 0.0 && i < g.nx as f64 && j < g.ny as f64) {
            return true;
        }
        g.values[j as usize * g.nx + i as usize] != 1.0
    }

    /// Coupling steps of the run.
    pub fn steps(&self) -> u64 {
        (self.duration_s / self.coupling_interval_s).round() as u64
    }
}

/// The synthetic initial ice resembling Fig. 1 of the paper (satellite ice of 2000-01-24 that
/// we do not have): ice over northern Liaodong Bay north of 39.9°N, thickest at the north
/// coast. With s = (lat − 39.9)/(40.9 − 39.9) clamped to [0, 1]:
/// h = 0.05 + 0.25 s m (0.30 m at the bay head) and N = 0.3 + 0.6 s (0.9 at the bay head,
/// 0.3 at the ice edge); west of 120.3°E (Bohai Bay side) there is none.
pub fn synthetic_fig1(lon: f64, lat: f64) -> Option<(f64, f64)> {
    if lat < 39.9 || lon < 120.3 {
        return None;
    }
    let s = ((lat - 39.9) / 1.0).clamp(0.0, 1.0);
    Some((0.05 + 0.25 * s, 0.3 + 0.6 * s))
}

/// Initial ice read from a NetCDF file: thickness and concentration on a regular lon/lat grid.
struct InitialGrid {
    lon: Vec<f64>,
    lat: Vec<f64>,
    h: Vec<f64>,
    n: Vec<f64>,
}

impl InitialGrid {
    /// Thickness and concentration of the nearest node, `None` outside the grid or where a
    /// value is missing (fill value, NaN).
    fn at(&self, lon: f64, lat: f64) -> Option<(f64, f64)> {
        let near = |v: &[f64], x: f64| -> Option<usize> {
            let (first, last) = (*v.first()?, *v.last()?);
            let d = if v.len() > 1 {
                (last - first) / (v.len() - 1) as f64
            } else {
                1.0
            };
            let i = ((x - first) / d).round();
            (i >= 0.0 && i < v.len() as f64).then_some(i as usize)
        };
        let (i, j) = (near(&self.lon, lon)?, near(&self.lat, lat)?);
        let k = j * self.lon.len() + i;
        let ok = |v: f64| v.is_finite() && v.abs() < 1e30;
        (ok(self.h[k]) && ok(self.n[k])).then(|| (self.h[k], self.n[k]))
    }
}

/// Reads `lon`, `lat`, `sea_ice_thickness` (m) and `sea_ice_area_fraction` from a CF NetCDF
/// file (classic or 64-bit offset), on (lat, lon) or (time, lat, lon) — the last time is taken,
/// so an `ice.nc` of a previous run can start a new one. Values are checked (0-20 m, 0-1).
fn read_initial_netcdf(path: &Path) -> Result<InitialGrid, String> {
    let mut r = netcdf3::FileReader::open(path)
        .map_err(|e| format!("cannot read {}: {e:?}", path.display()))?;
    let mut read = |name: &str| {
        r.read_var_f64(name)
            .map_err(|e| format!("variable {name:?}: {e:?}"))
    };
    let (lon, lat) = (read("lon")?, read("lat")?);
    let (h, n) = (read("sea_ice_thickness")?, read("sea_ice_area_fraction")?);
    let plane = lon.len() * lat.len();
    if plane == 0 || h.len() % plane != 0 || n.len() != h.len() {
        return Err(format!(
            "sea_ice_thickness ({}) and sea_ice_area_fraction ({}) must be lat × lon ({} × {}) per time",
            h.len(),
            n.len(),
            lat.len(),
            lon.len()
        ));
    }
    let monotone = |v: &[f64]| v.windows(2).all(|w| w[1] > w[0]) && v.iter().all(|x| x.is_finite());
    if !monotone(&lon) || !monotone(&lat) {
        return Err("lon and lat must be finite and increasing".into());
    }
    let last = h.len() / plane - 1;
    let (h, n) = (h[last * plane..].to_vec(), n[last * plane..].to_vec());
    for (name, v, hi) in [
        ("sea_ice_thickness", &h, 20.0),
        ("sea_ice_area_fraction", &n, 1.0),
    ] {
        if let Some(k) = v
            .iter()
            .position(|x| x.is_finite() && x.abs() < 1e30 && !(0.0..=hi).contains(x))
        {
            return Err(format!(
                "{name} at lon {}, lat {} is {}: must lie in [0, {hi}]",
                lon[k % lon.len()],
                lat[k / lon.len()],
                v[k]
            ));
        }
    }
    Ok(InitialGrid { lon, lat, h, n })
}

/// Default coupling interval, s.
pub const DEFAULT_COUPLING_S: f64 = 3600.0;
/// Default thermodynamic step, s (docs/performance.md: the thickness at JZ20-2 after 48 h
/// differs from thermodynamics every 40 s step by far less than the forcing's uncertainty).
pub const DEFAULT_THERMO_DT_S: f64 = 600.0;

/// Reads and validates a coupled scene.
pub fn load_coupled_scene(path: &Path) -> Result<CoupledScene, SceneError> {
    let text = read_scene(path)?;
    parse_coupled_scene(&text, path)
}

/// Renames `physics.` in an error of a reused physics reader to the table it was read from.
fn in_table(e: SceneError, table: &str) -> SceneError {
    match e {
        SceneError::Field {
            path,
            field,
            value,
            allowed,
        } => SceneError::Field {
            path,
            field: match field.strip_prefix("physics") {
                Some(rest) => format!("{table}{rest}"),
                None => field,
            },
            value,
            allowed,
        },
        e => e,
    }
}

/// Parses and validates a coupled scene; `path` names it and anchors relative files.
pub fn parse_coupled_scene(text: &str, path: &Path) -> Result<CoupledScene, SceneError> {
    let mut raw: RawScene = parse_toml(text, path)?;
    let c = Ctx { path };
    let preset = match raw.model.preset.as_deref() {
        None => None,
        Some(name) => {
            let p = super::preset::find(name).ok_or_else(|| {
                c.field(
                    "model.preset",
                    format!("{name:?}"),
                    "must be \"fast\", \"balanced\" or \"accurate\" (docs/speed-accuracy.md)",
                )
            })?;
            // The preset's keys under the scene's own: parse again from the merged table (the
            // text parsed above, so its syntax and keys are known good).
            let mut table: toml::Table = parse_toml(text, path)?;
            p.apply(&mut table);
            raw = table
                .try_into()
                .map_err(|e: toml::de::Error| SceneError::Toml {
                    path: path.to_path_buf(),
                    message: format!("with preset {name:?}: {e}"),
                })?;
            Some(p)
        }
    };
    let Timing {
        start_s,
        duration_s,
        dt_s,
        output_interval_s,
    } = timing(&c, &raw.scene, "coupled", "", 3600.0)?;
    let m = &raw.model;
    let dynamics = m.dynamics.unwrap_or(true);
    let thermodynamics = m.thermodynamics.unwrap_or(true);
    if !dynamics && !thermodynamics {
        return Err(c.field(
            "model",
            "dynamics = false, thermodynamics = false",
            "at least one of the physics must run",
        ));
    }
    let coupling = c.range(
        "coupling.interval_s",
        raw.coupling.interval_s.unwrap_or(DEFAULT_COUPLING_S),
        dt_s,
        duration_s,
        "s",
    )?;
    let whole = |a: f64, b: f64| {
        let r = a / b;
        (r - r.round()).abs() <= 1e-9 * r.max(1.0) && r.round() >= 1.0
    };
    if !whole(coupling, dt_s) || !whole(duration_s, coupling) {
        return Err(c.field(
            "coupling.interval_s",
            coupling,
            &format!(
                "must be a whole multiple of scene.dt_s = {dt_s} s and divide the duration ({duration_s} s)"
            ),
        ));
    }
    if !whole(output_interval_s, coupling) {
        return Err(c.field(
            "scene.output_interval_s",
            output_interval_s,
            &format!("must be a whole multiple of coupling.interval_s = {coupling} s"),
        ));
    }
    let checkpoint_every = match raw.coupling.checkpoint_every {
        None => None,
        // Longer than the run: no checkpoint (a scene cut with --steps keeps its cadence).
        Some(k) if (1..=1_000_000).contains(&k) => Some(k as u64),
        Some(k) => {
            return Err(c.field(
                "coupling.checkpoint_every",
                k,
                "a whole number of coupling steps from 1 to 1000000",
            ));
        }
    };
    let thermo_dt = c.range(
        "model.thermo_dt_s",
        m.thermo_dt_s.unwrap_or(DEFAULT_THERMO_DT_S.min(coupling)),
        dt_s,
        coupling,
        "s",
    )?;
    if !whole(thermo_dt, dt_s) || !whole(coupling, thermo_dt) {
        return Err(c.field(
            "model.thermo_dt_s",
            thermo_dt,
            &format!(
                "must be a whole multiple of scene.dt_s = {dt_s} s and divide coupling.interval_s = {coupling} s"
            ),
        ));
    }
    let ocean_heat_flux = match m.ocean_heat_flux_w_m2 {
        Some(q) => Some(c.range(
            "model.ocean_heat_flux_w_m2",
            q,
            crate::thermo::params::forcing_range::OCEAN_HEAT_FLUX_W_M2.0,
            crate::thermo::params::forcing_range::OCEAN_HEAT_FLUX_W_M2.1,
            "W/m²",
        )?),
        None => None,
    };

    let d = &raw.domain;
    let lon_min = c.range("domain.lon_min", d.lon_min, -180.0, 360.0, "degrees east")?;
    let lon_max = c.range("domain.lon_max", d.lon_max, lon_min, 360.0, "degrees east")?;
    let lat_min = c.range("domain.lat_min", d.lat_min, -89.0, 89.0, "degrees north")?;
    let lat_max = c.range("domain.lat_max", d.lat_max, lat_min, 89.0, "degrees north")?;
    let thermo = super::column::physics(&c, raw.thermodynamics)
        .map_err(|e| in_table(e, "thermodynamics"))?;
    // One home per physical fact: the columns and the SPH share the ice and air densities,
    // set once in [thermodynamics].
    if let Some((key, v)) = raw.dynamics.shared_constant_set() {
        return Err(c.field(
            &format!("dynamics.{key}"),
            v,
            &format!("set {key} once, in [thermodynamics]: the columns and the SPH share it"),
        ));
    }
    let mut dyn_params = super::dynamics::physics(&c, raw.dynamics, 0.5 * (lat_min + lat_max))
        .map_err(|e| in_table(e, "dynamics"))?;
    dyn_params.rho_ice = thermo.rho_ice;
    dyn_params.rho_air = thermo.rho_air;

    let base = path.parent().unwrap_or(Path::new("."));
    let Box2 {
        bounds_deg,
        projection,
        domain,
    } = domain_box(&c, d, base, [lon_min, lon_max, lat_min, lat_max])?;
    let mask =
        read_grid(&base.join(&d.mask)).map_err(|e| c.referenced("domain.mask", &d.mask, e))?;

    // New ice.
    let ni = &raw.new_ice;
    let new_ice = NewIceParams {
        enabled: ni.enabled.unwrap_or(thermodynamics) && thermodynamics,
        h_new: c.range(
            "new_ice.h_new_m",
            ni.h_new_m.unwrap_or(0.05),
            0.005,
            1.0,
            "m",
        )?,
        seed_volume_m: c.range(
            "new_ice.seed_volume_m",
            ni.seed_volume_m.unwrap_or(0.005),
            1e-5,
            1.0,
            "m (volume per unit node area)",
        )?,
        albedo_water: c.range(
            "new_ice.albedo_water",
            ni.albedo_water.unwrap_or(0.06),
            0.0,
            1.0,
            "",
        )?,
        capture_spacings: c.range(
            "new_ice.capture_spacings",
            ni.capture_spacings.unwrap_or(1.0),
            0.0,
            5.0,
            "lattice spacings",
        )?,
    };

    // Ice.
    let ice = &raw.ice;
    let spacing = c.range(
        "ice.spacing_m",
        ice.spacing_m.ok_or_else(|| {
            c.field(
                "ice.spacing_m",
                "(missing)",
                "required (the particle spacing, m) unless [model] preset gives it",
            )
        })?,
        10.0,
        1e5,
        "m",
    )?;
    let sml_factor = c.range(
        "ice.smoothing_factor",
        ice.smoothing_factor.unwrap_or(1.0),
        0.5,
        3.0,
        "particle spacings",
    )?;
    let t_surface0_c = c.range(
        "ice.surface_temperature_k",
        ice.surface_temperature_k.unwrap_or(263.15),
        193.15,
        KELVIN,
        "K",
    )? - KELVIN;
    let width = domain.x_max - domain.x_min;
    let height = domain.y_max - domain.y_min;
    let nx = (width / spacing).floor() as usize;
    let ny = (height / spacing).floor() as usize;
    if nx == 0 || ny == 0 || nx.saturating_mul(ny) > 20_000_000 {
        return Err(c.field(
            "ice.spacing_m",
            spacing,
            &format!(
                "gives {nx} × {ny} lattice nodes in the {width:.0} m × {height:.0} m domain; between 1 and 2e7 are allowed"
            ),
        ));
    }
    let x0 = domain.x_min + 0.5 * (width - (nx - 1) as f64 * spacing);
    let y0 = domain.y_min + 0.5 * (height - (ny - 1) as f64 * spacing);
    let kind = ice.initial.as_deref().unwrap_or("synthetic");
    let n_max = dyn_params.n_max;
    let in_range =
        |key: &str, v: Option<f64>, lo: f64, hi: f64, unit: &str| -> Result<f64, SceneError> {
            match v {
                Some(v) => c.range(key, v, lo, hi, unit),
                None => Err(c.field(
                    key,
                    "(missing)",
                    &format!("ice.initial = \"{kind}\" needs it, in [{lo}, {hi}] {unit}"),
                )),
            }
        };
    let mut particles = match kind {
        "synthetic" => Particles::seed_lattice(
            x0,
            y0,
            nx,
            ny,
            spacing,
            sml_factor,
            thermo.rho_ice,
            &|x, y| {
                if domain.is_land(x, y) {
                    return None;
                }
                let (lon, lat) = projection.inverse(x, y);
                synthetic_fig1(lon, lat).map(|(h, n)| (h, n.min(n_max)))
            },
        ),
        "uniform" => {
            let h = in_range("ice.thickness_m", ice.thickness_m, 0.001, 20.0, "m")?;
            let n = in_range("ice.concentration", ice.concentration, 0.001, n_max, "")?;
            let region = [
                ice.lon_min.unwrap_or(bounds_deg[0]),
                ice.lon_max.unwrap_or(bounds_deg[1]),
                ice.lat_min.unwrap_or(bounds_deg[2]),
                ice.lat_max.unwrap_or(bounds_deg[3]),
            ];
            for (key, v) in ["ice.lon_min", "ice.lon_max", "ice.lat_min", "ice.lat_max"]
                .iter()
                .zip(region)
            {
                c.range(key, v, -180.0, 360.0, "degrees")?;
            }
            Particles::seed_lattice(
                x0,
                y0,
                nx,
                ny,
                spacing,
                sml_factor,
                thermo.rho_ice,
                &|x, y| {
                    let (lon, lat) = projection.inverse(x, y);
                    (!domain.is_land(x, y)
                        && lon >= region[0]
                        && lon <= region[1]
                        && lat >= region[2]
                        && lat <= region[3])
                        .then_some((h, n))
                },
            )
        }
        "point" => {
            let h = in_range("ice.thickness_m", ice.thickness_m, 0.001, 20.0, "m")?;
            let n = in_range("ice.concentration", ice.concentration, 0.001, n_max, "")?;
            let lon = in_range(
                "ice.lon_deg",
                ice.lon_deg,
                bounds_deg[0],
                bounds_deg[1],
                "degrees east (inside the domain)",
            )?;
            let lat = in_range(
                "ice.lat_deg",
                ice.lat_deg,
                bounds_deg[2],
                bounds_deg[3],
                "degrees north (inside the domain)",
            )?;
            let (x, y) = projection.forward(lon, lat);
            if domain.is_land(x, y) {
                return Err(c.field("ice.lon_deg", lon, "the point lies on land in the mask"));
            }
            let mut p = Particles::default();
            p.push(
                x,
                y,
                thermo.rho_ice * n * h * spacing * spacing,
                h,
                n,
                sml_factor * spacing,
            );
            p
        }
        "files" => {
            let read = |key: &str,
                        f: &Option<PathBuf>|
             -> Result<super::grid_file::LonLatGrid, SceneError> {
                let f = f.as_ref().ok_or_else(|| {
                    c.field(
                        key,
                        "(missing)",
                        "ice.initial = \"files\" needs a grid file (data/README.md format)",
                    )
                })?;
                read_grid(&base.join(f)).map_err(|e| c.referenced(key, f, e))
            };
            let hg = read("ice.thickness_file", &ice.thickness_file)?;
            let ng = read("ice.concentration_file", &ice.concentration_file)?;
            let sample = |g: &super::grid_file::LonLatGrid, lon: f64, lat: f64| -> Option<f64> {
                let i = ((lon - g.lon0) / g.dlon + 0.5).floor();
                let j = ((lat - g.lat0) / g.dlat + 0.5).floor();
                (i >= 0.0 && j >= 0.0 && i < g.nx as f64 && j < g.ny as f64)
                    .then(|| g.values[j as usize * g.nx + i as usize])
            };
            for (key, g, hi) in [
                ("ice.thickness_file", &hg, 20.0),
                ("ice.concentration_file", &ng, 1.0),
            ] {
                if let Some(k) = g
                    .values
                    .iter()
                    .position(|v| !(v.is_finite() && (0.0..=hi).contains(v)))
                {
                    return Err(SceneError::Csv {
                        path: base.join(if key == "ice.thickness_file" {
                            ice.thickness_file.clone().unwrap_or_default()
                        } else {
                            ice.concentration_file.clone().unwrap_or_default()
                        }),
                        line: g.row_lines[k / g.nx],
                        message: format!(
                            "column {}: {} is outside [0, {hi}] ({})",
                            k % g.nx + 1,
                            g.values[k],
                            if hi > 1.0 {
                                "thickness, m"
                            } else {
                                "concentration"
                            }
                        ),
                    });
                }
            }
            Particles::seed_lattice(
                x0,
                y0,
                nx,
                ny,
                spacing,
                sml_factor,
                thermo.rho_ice,
                &|x, y| {
                    if domain.is_land(x, y) {
                        return None;
                    }
                    let (lon, lat) = projection.inverse(x, y);
                    let h = sample(&hg, lon, lat)?;
                    let n = sample(&ng, lon, lat)?;
                    (h > 0.0 && n > 0.0).then_some((h, n.min(n_max)))
                },
            )
        }
        "netcdf" => {
            let f = ice.netcdf_file.as_ref().ok_or_else(|| {
                c.field(
                    "ice.netcdf_file",
                    "(missing)",
                    "ice.initial = \"netcdf\" needs a CF NetCDF file with lon, lat, sea_ice_thickness and sea_ice_area_fraction",
                )
            })?;
            let g = read_initial_netcdf(&base.join(f))
                .map_err(|e| c.field("ice.netcdf_file", f.display(), &e))?;
            Particles::seed_lattice(
                x0,
                y0,
                nx,
                ny,
                spacing,
                sml_factor,
                thermo.rho_ice,
                &|x, y| {
                    if domain.is_land(x, y) {
                        return None;
                    }
                    let (lon, lat) = projection.inverse(x, y);
                    let (h, n) = g.at(lon, lat)?;
                    (h > 0.0 && n > 0.0).then_some((h, n.min(n_max)))
                },
            )
        }
        other => {
            return Err(c.field(
                "ice.initial",
                other,
                "must be \"synthetic\" (Fig. 1-like), \"uniform\", \"point\", \"files\" or \"netcdf\"",
            ));
        }
    };
    if !particles.is_empty() {
        initialise(&mut particles, dyn_params.kernel.build().as_ref());
    }
    let mut node_xy = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = (x0 + i as f64 * spacing, y0 + j as f64 * spacing);
            if !domain.is_land(x, y) {
                node_xy.push((x, y));
            }
        }
    }
    let nodes = FrazilNodes::new(&node_xy, &projection, spacing * spacing);

    let station = match &raw.station {
        None => None,
        Some(s) => {
            let lon = c.range(
                "station.lon_deg",
                s.lon_deg,
                bounds_deg[0],
                bounds_deg[1],
                "degrees east (inside the domain)",
            )?;
            let lat = c.range(
                "station.lat_deg",
                s.lat_deg,
                bounds_deg[2],
                bounds_deg[3],
                "degrees north (inside the domain)",
            )?;
            Some(Station {
                name: s.name.clone(),
                lon_deg: lon,
                lat_deg: lat,
            })
        }
    };

    let gs = c.range(
        "output.grid_spacing_deg",
        raw.output.grid_spacing_deg.unwrap_or(0.02),
        0.001,
        5.0,
        "degrees",
    )?;
    let gnx = (((bounds_deg[1] - bounds_deg[0]) / gs).floor() as usize).max(1);
    let gny = (((bounds_deg[3] - bounds_deg[2]) / gs).floor() as usize).max(1);
    if gnx.saturating_mul(gny) > 20_000_000 {
        return Err(c.field(
            "output.grid_spacing_deg",
            gs,
            &format!("gives {gnx} × {gny} nodes; at most 2e7 are allowed"),
        ));
    }
    let lon0 = bounds_deg[0] + 0.5 * (bounds_deg[1] - bounds_deg[0] - (gnx - 1) as f64 * gs);
    let lat0 = bounds_deg[2] + 0.5 * (bounds_deg[3] - bounds_deg[2] - (gny - 1) as f64 * gs);
    let (px0, py0) = projection.forward(lon0, lat0);
    let output_grid = LonLatNodes {
        lon0,
        lat0,
        dlon: gs,
        dlat: gs,
        nx: gnx,
        ny: gny,
        plane: Grid2 {
            x0: px0,
            y0: py0,
            dx: gs * projection.m_per_deg_lon(),
            dy: gs * projection.m_per_deg_lat(),
            nx: gnx,
            ny: gny,
        },
    };
    let coastline = super::dynamics::coastline_of(&c, d, base, &projection)?;
    if raw.atmosphere.is_none() {
        return Err(c.field(
            "atmosphere",
            "(missing)",
            "a coupled scene needs an [atmosphere] table (forcing-mock/README.md)",
        ));
    }
    let settings = ModelSettings {
        dynamics,
        thermodynamics,
        dt_s,
        thermo_dt_s: thermo_dt,
        ocean_heat_flux,
        new_ice,
        spacing_m: spacing,
        sml_factor,
    };
    Ok(CoupledScene {
        path: path.to_path_buf(),
        name: raw.scene.name,
        description: raw.scene.description.unwrap_or_default(),
        start_s,
        duration_s,
        coupling_interval_s: coupling,
        output_interval_s,
        checkpoint_every,
        settings,
        thermo,
        dyn_params,
        bounds_deg,
        projection,
        domain,
        particles,
        t_surface0_c,
        nodes,
        station,
        output_grid,
        write_particles: raw.output.particles.unwrap_or(false),
        coastline,
        atmosphere: raw.atmosphere,
        ocean: raw.ocean,
        mask,
        preset,
    })
}
