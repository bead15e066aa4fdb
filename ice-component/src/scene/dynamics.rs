//! Dynamics-only scenes: SPH ice in a longitude/latitude box cut from a land/sea mask, driven
//! by a constant wind, a uniform tidal current and a constant sea-surface slope (no
//! thermodynamics). Parsed, then validated (two stages); errors name the file, the field, the
//! value and what is allowed.
//!
//! The particles live on the local plane of [`crate::dynamics::geo::LocalProjection`] about the
//! centre of the box; the mask's cells map onto a regular grid of rectangles there.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::grid_file::{read_coastline, read_grid};
use super::{Ctx, KeyRange, RawHeader, SceneError, Timing, parse_toml, read_scene, timing};
use crate::dynamics::boundary::{Domain, LandMask};
use crate::dynamics::forcing::Tidal;
use crate::dynamics::geo::LocalProjection;
use crate::dynamics::params::{DynParams, OMEGA, WindStress, coriolis_at};
use crate::sph::density::initialise;
use crate::sph::interpolate::Grid2;
use crate::sph::{KernelChoice, Particles};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    scene: RawHeader,
    domain: RawDomain,
    ice: RawIce,
    #[serde(default)]
    forcing: RawForcing,
    #[serde(default)]
    output: RawOutput,
    #[serde(default)]
    physics: RawPhysics,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawDomain {
    pub(crate) mask: PathBuf,
    pub(crate) coastline: Option<PathBuf>,
    pub(crate) lon_min: f64,
    pub(crate) lon_max: f64,
    pub(crate) lat_min: f64,
    pub(crate) lat_max: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIce {
    spacing_m: f64,
    thickness_m: f64,
    concentration: f64,
    smoothing_factor: Option<f64>,
    lon_min: Option<f64>,
    lon_max: Option<f64>,
    lat_min: Option<f64>,
    lat_max: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawForcing {
    wind_east_ms: Option<f64>,
    wind_north_ms: Option<f64>,
    tide_amplitude_ms: Option<f64>,
    tide_direction_deg: Option<f64>,
    tide_period_s: Option<f64>,
    tide_phase_deg: Option<f64>,
    tide_reference_utc: Option<String>,
    slope_east: Option<f64>,
    slope_north: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    grid_spacing_m: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPhysics {
    rho_ice: Option<f64>,
    rho_air: Option<f64>,
    c_air: Option<f64>,
    rho_water: Option<f64>,
    c_water: Option<f64>,
    coriolis: Option<f64>,
    gravity: Option<f64>,
    wind_stress: Option<String>,
    n_max: Option<f64>,
    p_star: Option<f64>,
    c_strength: Option<f64>,
    friction_angle_deg: Option<f64>,
    shear_modulus: Option<f64>,
    bulk_modulus: Option<f64>,
    shear_viscosity: Option<f64>,
    bulk_viscosity: Option<f64>,
    kernel: Option<String>,
    kernel_cutoff: Option<f64>,
    sml_ratio_max: Option<f64>,
    sml_aspect_max: Option<f64>,
    sml_relaxation: Option<f64>,
    neighbour_skin: Option<f64>,
    cfl: Option<f64>,
    subcycle: Option<bool>,
    enforce_limits: Option<bool>,
    max_substeps: Option<usize>,
    coast_slip: Option<f64>,
    coast_wall: Option<bool>,
    artificial_viscosity: Option<f64>,
    coast_viscosity: Option<f64>,
}

/// Most lattice or output-grid nodes a scene may ask for (memory stays within a few GB).
const MAX_NODES: usize = 20_000_000;

/// A validated dynamics scene, ready to run.
#[derive(Debug)]
pub struct DynScene {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Start, s since 1970-01-01 UTC.
    pub start_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Step, s.
    pub dt_s: f64,
    /// Snapshot interval, s (a whole number of steps).
    pub output_interval_s: f64,
    /// The local plane.
    pub projection: LocalProjection,
    /// Longitude/latitude box actually used (snapped to mask cell edges): west, east, south, north.
    pub bounds_deg: [f64; 4],
    /// Coasts and open boundaries.
    pub domain: Domain,
    /// Seeded, initialised particles.
    pub particles: Particles,
    /// Parameters.
    pub params: DynParams,
    /// Forcing.
    pub forcing: Tidal,
    /// Output grid.
    pub grid: Grid2,
    /// Shorelines projected onto the plane (for figures), m.
    pub coastline: Vec<Vec<(f64, f64)>>,
    /// Particle spacing, m.
    pub spacing_m: f64,
}

/// Reads and validates a dynamics scene (mask and coastline paths are relative to the scene).
pub fn load_dynamics_scene(path: &Path) -> Result<DynScene, SceneError> {
    let text = read_scene(path)?;
    parse_dynamics_scene(&text, path)
}

/// Parses and validates scene text; `path` names it and anchors relative files.
pub fn parse_dynamics_scene(text: &str, path: &Path) -> Result<DynScene, SceneError> {
    let raw: RawScene = parse_toml(text, path)?;
    let c = Ctx { path };
    let Timing {
        start_s,
        duration_s,
        dt_s,
        output_interval_s,
    } = timing(&c, &raw.scene, "dynamics", "", 3.0 * 3600.0)?;
    // Domain first: the Coriolis parameter's default comes from its latitudes.
    let d = &raw.domain;
    let lon_min = c.range("domain.lon_min", d.lon_min, -180.0, 360.0, "degrees east")?;
    let lon_max = c.range("domain.lon_max", d.lon_max, lon_min, 360.0, "degrees east")?;
    let lat_min = c.range("domain.lat_min", d.lat_min, -89.0, 89.0, "degrees north")?;
    let lat_max = c.range("domain.lat_max", d.lat_max, lat_min, 89.0, "degrees north")?;
    let params = physics(&c, raw.physics, 0.5 * (lat_min + lat_max))?;

    let base = path.parent().unwrap_or(Path::new("."));
    let Box2 {
        bounds_deg,
        projection,
        domain,
    } = domain_box(&c, d, base, [lon_min, lon_max, lat_min, lat_max])?;

    // Ice.
    let ice = &raw.ice;
    let spacing = c.range("ice.spacing_m", ice.spacing_m, 10.0, 1e5, "m")?;
    let thickness = c.range("ice.thickness_m", ice.thickness_m, 0.001, 20.0, "m")?;
    let conc = c.range(
        "ice.concentration",
        ice.concentration,
        0.001,
        params.n_max,
        "",
    )?;
    let sml_factor = c.range(
        "ice.smoothing_factor",
        ice.smoothing_factor.unwrap_or(1.0),
        0.5,
        3.0,
        "particle spacings",
    )?;
    let region = [
        c.range(
            "ice.lon_min",
            ice.lon_min.unwrap_or(bounds_deg[0]),
            -180.0,
            360.0,
            "degrees east",
        )?,
        c.range(
            "ice.lon_max",
            ice.lon_max.unwrap_or(bounds_deg[1]),
            -180.0,
            360.0,
            "degrees east",
        )?,
        c.range(
            "ice.lat_min",
            ice.lat_min.unwrap_or(bounds_deg[2]),
            -90.0,
            90.0,
            "degrees north",
        )?,
        c.range(
            "ice.lat_max",
            ice.lat_max.unwrap_or(bounds_deg[3]),
            -90.0,
            90.0,
            "degrees north",
        )?,
    ];
    let width = domain.x_max - domain.x_min;
    let height = domain.y_max - domain.y_min;
    let nx = (width / spacing).floor() as usize;
    let ny = (height / spacing).floor() as usize;
    if nx == 0 || ny == 0 {
        return Err(c.field(
            "ice.spacing_m",
            spacing,
            &format!(
                "is wider than the domain ({width:.0} m × {height:.0} m): no lattice node fits"
            ),
        ));
    }
    if nx.saturating_mul(ny) > MAX_NODES {
        return Err(c.field(
            "ice.spacing_m",
            spacing,
            &format!("gives {nx} × {ny} lattice nodes; at most 2e7 are allowed"),
        ));
    }
    let x0 = domain.x_min + 0.5 * (width - (nx - 1) as f64 * spacing);
    let y0 = domain.y_min + 0.5 * (height - (ny - 1) as f64 * spacing);
    let in_region = |x: f64, y: f64| {
        let (lon, lat) = projection.inverse(x, y);
        lon >= region[0] && lon <= region[1] && lat >= region[2] && lat <= region[3]
    };
    let mut particles = Particles::seed_lattice(
        x0,
        y0,
        nx.max(1),
        ny.max(1),
        spacing,
        sml_factor,
        params.rho_ice,
        &|x, y| (in_region(x, y) && !domain.is_land(x, y)).then_some((thickness, conc)),
    );
    if particles.is_empty() {
        return Err(c.field(
            "ice",
            format!("{region:?}"),
            "the ice region holds no sea point of the lattice",
        ));
    }
    initialise(&mut particles, params.kernel.build().as_ref());

    // Forcing.
    let f = &raw.forcing;
    let wind_e = c.range(
        "forcing.wind_east_ms",
        f.wind_east_ms.unwrap_or(0.0),
        -60.0,
        60.0,
        "m/s",
    )?;
    let wind_n = c.range(
        "forcing.wind_north_ms",
        f.wind_north_ms.unwrap_or(0.0),
        -60.0,
        60.0,
        "m/s",
    )?;
    let forcing = Tidal {
        wind: [wind_e, wind_n],
        amplitude: c.range(
            "forcing.tide_amplitude_ms",
            f.tide_amplitude_ms.unwrap_or(0.0),
            0.0,
            5.0,
            "m/s",
        )?,
        direction_deg: c.range(
            "forcing.tide_direction_deg",
            f.tide_direction_deg.unwrap_or(0.0),
            -360.0,
            360.0,
            "degrees clockwise from north",
        )?,
        period_s: c.range(
            "forcing.tide_period_s",
            f.tide_period_s.unwrap_or(forcing_mock::tides::M2_PERIOD_S),
            60.0,
            1e7,
            "s",
        )?,
        phase: c
            .range(
                "forcing.tide_phase_deg",
                f.tide_phase_deg.unwrap_or(0.0),
                -360.0,
                360.0,
                "degrees",
            )?
            .to_radians(),
        reference_s: match &f.tide_reference_utc {
            None => start_s,
            Some(s) => super::time::parse_utc(s)
                .map_err(|e| c.field("forcing.tide_reference_utc", format!("{s:?}"), &e))?,
        },
        slope: [
            c.range(
                "forcing.slope_east",
                f.slope_east.unwrap_or(0.0),
                -1e-3,
                1e-3,
                "",
            )?,
            c.range(
                "forcing.slope_north",
                f.slope_north.unwrap_or(0.0),
                -1e-3,
                1e-3,
                "",
            )?,
        ],
    };

    // Output grid: nodes at cell centres of squares of the given spacing.
    let gs = c.range(
        "output.grid_spacing_m",
        raw.output.grid_spacing_m.unwrap_or(2.0 * spacing),
        spacing.min(1000.0),
        1e6,
        "m",
    )?;
    let (gnx, gny) = (
        ((width / gs).floor() as usize).max(1),
        ((height / gs).floor() as usize).max(1),
    );
    if gnx.saturating_mul(gny) > MAX_NODES {
        return Err(c.field(
            "output.grid_spacing_m",
            gs,
            &format!("gives {gnx} × {gny} grid nodes; at most 2e7 are allowed"),
        ));
    }
    let grid = Grid2 {
        x0: domain.x_min + 0.5 * (width - (gnx - 1) as f64 * gs),
        y0: domain.y_min + 0.5 * (height - (gny - 1) as f64 * gs),
        dx: gs,
        dy: gs,
        nx: gnx,
        ny: gny,
    };
    let coastline = coastline_of(&c, d, base, &projection)?;
    Ok(DynScene {
        name: raw.scene.name,
        description: raw.scene.description.unwrap_or_default(),
        start_s,
        duration_s,
        dt_s,
        output_interval_s,
        projection,
        bounds_deg,
        domain,
        particles,
        params,
        forcing,
        grid,
        coastline,
        spacing_m: spacing,
    })
}

/// The longitude/latitude box of a scene snapped to its mask, its plane and its coasts.
pub(crate) struct Box2 {
    /// West, east, south, north, degrees (snapped outward to mask cell edges).
    pub(crate) bounds_deg: [f64; 4],
    /// The plane about the box centre.
    pub(crate) projection: LocalProjection,
    /// Coasts and open boundaries.
    pub(crate) domain: Domain,
}

/// Reads the mask of `[domain]` and cuts the box `[lon_min, lon_max, lat_min, lat_max]` from it.
pub(crate) fn domain_box(
    c: &Ctx<'_>,
    d: &RawDomain,
    base: &Path,
    [lon_min, lon_max, lat_min, lat_max]: [f64; 4],
) -> Result<Box2, SceneError> {
    // The box snapped outward to the mask's cell edges.
    let mask_path = base.join(&d.mask);
    let g = read_grid(&mask_path).map_err(|e| c.referenced("domain.mask", &d.mask, e))?;
    let (west, south) = (g.lon0 - 0.5 * g.dlon, g.lat0 - 0.5 * g.dlat);
    let i0 = ((lon_min - west) / g.dlon + 1e-6).floor();
    let i1 = ((lon_max - west) / g.dlon - 1e-6).ceil();
    let j0 = ((lat_min - south) / g.dlat + 1e-6).floor();
    let j1 = ((lat_max - south) / g.dlat - 1e-6).ceil();
    let (east, north) = (west + g.nx as f64 * g.dlon, south + g.ny as f64 * g.dlat);
    let outside = |key: &str, v: f64| {
        c.field(
            key,
            v,
            &format!(
                "the box must lie inside the mask {}: {west:.4}-{east:.4} E, {south:.4}-{north:.4} N, and be at least one cell wide",
                mask_path.display(),
            ),
        )
    };
    if i0 < 0.0 {
        return Err(outside("domain.lon_min", lon_min));
    }
    if i1 > g.nx as f64 || i1 <= i0 {
        return Err(outside("domain.lon_max", lon_max));
    }
    if j0 < 0.0 {
        return Err(outside("domain.lat_min", lat_min));
    }
    if j1 > g.ny as f64 || j1 <= j0 {
        return Err(outside("domain.lat_max", lat_max));
    }
    let (i0, i1, j0, j1) = (i0 as usize, i1 as usize, j0 as usize, j1 as usize);
    let bounds_deg = [
        west + i0 as f64 * g.dlon,
        west + i1 as f64 * g.dlon,
        south + j0 as f64 * g.dlat,
        south + j1 as f64 * g.dlat,
    ];
    let projection = LocalProjection {
        lon0: 0.5 * (bounds_deg[0] + bounds_deg[1]),
        lat0: 0.5 * (bounds_deg[2] + bounds_deg[3]),
    };
    let (x_west, y_south) = projection.forward(bounds_deg[0], bounds_deg[2]);
    let (mnx, mny) = (i1 - i0, j1 - j0);
    let mut land = Vec::with_capacity(mnx * mny);
    for j in j0..j1 {
        for i in i0..i1 {
            let v = g.values[j * g.nx + i];
            if v != 0.0 && v != 1.0 && v != 2.0 {
                return Err(SceneError::Csv {
                    path: mask_path.clone(),
                    line: g.row_lines[j],
                    message: format!(
                        "column {} (cell i = {i}, j = {j}) holds {v}: a mask holds 1 (sea), 0 (land) or 2 (lake)",
                        i + 1
                    ),
                });
            }
            land.push(v != 1.0); // lakes count as land for sea ice
        }
    }
    let mask = LandMask {
        x_west,
        y_south,
        dx: g.dlon * projection.m_per_deg_lon(),
        dy: g.dlat * projection.m_per_deg_lat(),
        nx: mnx,
        ny: mny,
        land,
    };
    let domain = Domain::of_mask(mask);
    Ok(Box2 {
        bounds_deg,
        projection,
        domain,
    })
}

/// The shorelines of `[domain] coastline` on the plane (none when not given), m.
pub(crate) fn coastline_of(
    c: &Ctx<'_>,
    d: &RawDomain,
    base: &Path,
    projection: &LocalProjection,
) -> Result<Vec<Vec<(f64, f64)>>, SceneError> {
    Ok(match &d.coastline {
        Some(p) => read_coastline(&base.join(p))
            .map_err(|e| c.referenced("domain.coastline", p, e))?
            .into_iter()
            .map(|seg| {
                seg.into_iter()
                    .map(|(lon, lat)| projection.forward(lon, lat))
                    .collect()
            })
            .collect(),
        None => Vec::new(),
    })
}

/// Allowed range and unit of each numeric `[physics]` key of a dynamics scene. Physically
/// generous bounds: a value outside is a typo or a unit mistake.
pub const PHYSICS_RANGES: [KeyRange; 25] = [
    ("rho_ice", 700.0, 1000.0, "kg/m³"),
    ("rho_air", 0.5, 2.0, "kg/m³"),
    ("c_air", 0.0, 0.01, ""),
    ("rho_water", 990.0, 1050.0, "kg/m³"),
    ("c_water", 0.0, 0.05, ""),
    ("coriolis", -2.0 * OMEGA, 2.0 * OMEGA, "1/s"),
    ("gravity", 9.0, 10.0, "m/s²"),
    ("n_max", 0.5, 1.0, ""),
    ("p_star", 0.0, 1e6, "N/m²"),
    ("c_strength", 0.0, 100.0, ""),
    ("friction_angle_deg", 1.0, 89.0, "degrees"),
    ("shear_modulus", 0.0, 1e10, "Pa"),
    ("bulk_modulus", 0.0, 1e10, "Pa"),
    ("shear_viscosity", 0.0, 1e13, "Pa s"),
    ("bulk_viscosity", 0.0, 1e13, "Pa s"),
    ("kernel_cutoff", 1.0, 6.0, "smoothing lengths"),
    ("sml_ratio_max", 1.0, 100.0, ""),
    ("sml_aspect_max", 1.0, 16.0, ""),
    ("sml_relaxation", 1e-6, 1.0, ""),
    ("neighbour_skin", 0.0, 3.0, "smoothing lengths"),
    ("cfl", 1e-3, 1.0, ""),
    ("max_substeps", 1.0, 1e6, "sub-steps"),
    ("coast_slip", 0.0, 1.0, ""),
    ("artificial_viscosity", 0.0, 10.0, ""),
    ("coast_viscosity", 0.0, 10.0, ""),
];

fn physics_range(c: &Ctx<'_>, key: &str, v: f64) -> Result<f64, SceneError> {
    c.keyed_range(&PHYSICS_RANGES, "physics", key, v)
}

impl RawPhysics {
    /// The first key given that a coupled scene takes from `[thermodynamics]` instead.
    pub(crate) fn shared_constant_set(&self) -> Option<(&'static str, f64)> {
        match (self.rho_ice, self.rho_air) {
            (Some(v), _) => Some(("rho_ice", v)),
            (None, Some(v)) => Some(("rho_air", v)),
            (None, None) => None,
        }
    }
}

pub(crate) fn physics(c: &Ctx<'_>, r: RawPhysics, lat_deg: f64) -> Result<DynParams, SceneError> {
    let mut p = DynParams {
        coriolis: coriolis_at(lat_deg),
        ..DynParams::default()
    };
    macro_rules! set {
        ($($f:ident),*) => {$(
            if let Some(v) = r.$f {
                p.$f = physics_range(c, stringify!($f), v)?;
            }
        )*};
    }
    set!(
        rho_ice,
        rho_air,
        c_air,
        rho_water,
        c_water,
        coriolis,
        gravity,
        n_max,
        p_star,
        c_strength,
        friction_angle_deg,
        shear_modulus,
        bulk_modulus,
        shear_viscosity,
        bulk_viscosity,
        sml_ratio_max,
        sml_aspect_max,
        sml_relaxation,
        neighbour_skin,
        cfl,
        coast_slip,
        artificial_viscosity,
        coast_viscosity
    );
    if let Some(b) = r.subcycle {
        p.subcycle = b;
    }
    if let Some(b) = r.enforce_limits {
        if !b && p.subcycle {
            return Err(c.field(
                "physics.enforce_limits",
                b,
                "false applies only with physics.subcycle = false (a stability experiment)",
            ));
        }
        p.enforce_limits = b;
    }
    if let Some(b) = r.coast_wall {
        p.coast_wall = b;
    }
    if let Some(n) = r.max_substeps {
        physics_range(c, "max_substeps", n as f64)?;
        p.max_substeps = n;
    }
    if let Some(k) = r.kernel_cutoff {
        physics_range(c, "kernel_cutoff", k)?;
    }
    if let Some(w) = r.wind_stress {
        p.wind_stress = match w.as_str() {
            "absolute" => WindStress::Absolute,
            "relative" => WindStress::Relative,
            _ => {
                return Err(c.field(
                    "physics.wind_stress",
                    &w,
                    "must be \"absolute\" (the paper) or \"relative\"",
                ));
            }
        };
    }
    let cutoff = r.kernel_cutoff.unwrap_or(3.0);
    p.kernel = match r.kernel.as_deref().unwrap_or("gaussian") {
        "gaussian" => KernelChoice::Gaussian { cutoff },
        "wendland_c2" => {
            if r.kernel_cutoff.is_some() {
                return Err(c.field(
                    "physics.kernel_cutoff",
                    cutoff,
                    "applies to the Gaussian only (Wendland C2 has support 2h)",
                ));
            }
            KernelChoice::WendlandC2
        }
        k => {
            return Err(c.field(
                "physics.kernel",
                k,
                "must be \"gaussian\" or \"wendland_c2\"",
            ));
        }
    };
    p.validate().map_err(|e| {
        let name = if e.name == "kernel.cutoff" {
            "kernel_cutoff"
        } else {
            e.name
        };
        c.field(&format!("physics.{name}"), e.value, e.allowed)
    })?;
    Ok(p)
}
