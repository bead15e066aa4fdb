//! Outputs of a coupled run: hourly CF-1.8 NetCDF grids on the scene's lon/lat output grid
//! (thickness, concentration, velocity, surface temperature, thermodynamic growth rate), an
//! optional particle file (a CF contiguous ragged array: positions, mass, thickness, velocity
//! per snapshot), and the thickness maps of the paper's Fig. 2.

use std::path::{Path, PathBuf};

use netcdf3::{DataSet, FileWriter, Version};

use super::netcdf::{FILL, NetcdfError};
use crate::driver::dynamics::Snapshot;
use crate::model::IceModel;
use crate::scene::coupled::CoupledScene;
use crate::sph::interpolate::project_values;
use crate::thermo::radiation::KELVIN;

/// Shepard weight below which an output node counts as ice-free.
pub const MIN_COVER: f64 = 0.05;

/// The state at one output time.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CoupledSnapshot {
    /// Thickness, concentration, mass, velocity on the output grid, and run totals.
    pub snap: Snapshot,
    /// Surface temperature, K.
    pub t_surface: Vec<Option<f64>>,
    /// Thermodynamic growth rate over the interval that ended here, m/s.
    pub growth: Vec<Option<f64>>,
    /// Particles: x, y (m), lon, lat (degrees), mass (kg), thickness (m), u, v (m/s).
    pub particles: Option<[Vec<f64>; 8]>,
}

/// Projects the model onto the scene's output grid; `interval_s` is the length of the
/// interval that ended (for the growth rate; 0 at the start).
pub fn snapshot(
    scene: &CoupledScene,
    model: &IceModel,
    time_s: f64,
    interval_s: f64,
    with_particles: bool,
) -> CoupledSnapshot {
    let p = &model.particles;
    let g = scene.output_grid.plane;
    let kernel = model.dynamics.kernel.as_ref();
    let gridded = if p.is_empty() {
        crate::sph::interpolate::Gridded {
            grid: g,
            mass: vec![0.0; g.nx * g.ny],
            conc: vec![0.0; g.nx * g.ny],
            thickness: vec![None; g.nx * g.ny],
            u: vec![None; g.nx * g.ny],
            v: vec![None; g.nx * g.ny],
        }
    } else {
        model.dynamics.project(p, g, MIN_COVER)
    };
    let ts: Vec<f64> = model.columns.iter().map(|c| c.t_surface + KELVIN).collect();
    let rate: Vec<f64> = model
        .diag
        .iter()
        .map(|d| {
            if interval_s > 0.0 {
                d.growth / interval_s
            } else {
                0.0
            }
        })
        .collect();
    let particles = with_particles.then(|| {
        let (lon, lat): (Vec<f64>, Vec<f64>) = (0..p.len())
            .map(|k| scene.projection.inverse(p.x[k], p.y[k]))
            .unzip();
        [
            p.x.clone(),
            p.y.clone(),
            lon,
            lat,
            p.mass.clone(),
            p.thickness.clone(),
            p.u.clone(),
            p.v.clone(),
        ]
    });
    CoupledSnapshot {
        snap: Snapshot {
            time_s,
            gridded,
            particles: p.len(),
            mass: p.total_mass(),
            outflow: model.budget.outflow,
            max_speed: (0..p.len())
                .map(|k| p.u[k].hypot(p.v[k]))
                .fold(0.0, f64::max),
            max_thickness: p.thickness.iter().copied().fold(0.0, f64::max),
            yielding: 0,
            substeps: 0,
        },
        t_surface: project_values(p, kernel, g, MIN_COVER, &ts),
        growth: project_values(p, kernel, g, MIN_COVER, &rate),
        particles,
    }
}

/// What defining a NetCDF variable or attribute returns.
pub(crate) type Def = Result<(), netcdf3::error::InvalidDataSet>;

/// Defines an f64 variable with its units, CF standard name (none if empty), long name and,
/// if `fill`, the fill value.
#[allow(clippy::too_many_arguments)] // a variable's attributes
pub(crate) fn var(
    ds: &mut DataSet,
    name: &str,
    dims: &[&str],
    units: &str,
    std: &str,
    long: &str,
    fill: bool,
) -> Def {
    ds.add_var_f64(name, dims)?;
    ds.add_var_attr_string(name, "units", units)?;
    if !std.is_empty() {
        ds.add_var_attr_string(name, "standard_name", std)?;
    }
    ds.add_var_attr_string(name, "long_name", long)?;
    if fill {
        ds.add_var_attr_f64(name, "_FillValue", vec![FILL])?;
    }
    Ok(())
}

fn globals(ds: &mut DataSet, scene: &CoupledScene, what: &str) -> Def {
    for (k, v) in [
        ("Conventions", "CF-1.8".to_owned()),
        ("title", format!("{}: {what}", scene.name)),
        ("summary", scene.description.clone()),
        (
            "source",
            format!(
                "seaice {} coupled SPH thermodynamic-dynamic sea-ice model (Wang et al. 2007, Adv. Water Sci. 18(4):523-530)",
                env!("CARGO_PKG_VERSION")
            ),
        ),
        (
            "coastline",
            "GSHHG 2.3.7 full resolution (Wessel & Smith 1996), LGPL-3+".to_owned(),
        ),
        (
            "grid",
            "regular longitude/latitude; the SPH plane is equirectangular about the domain centre"
                .to_owned(),
        ),
    ] {
        ds.add_global_attr_string(k, v)?;
    }
    Ok(())
}

/// Writes the gridded snapshots to `path`.
pub fn write_grids(
    path: &Path,
    scene: &CoupledScene,
    snaps: &[CoupledSnapshot],
) -> Result<(), NetcdfError> {
    let err = NetcdfError::at(path);
    let og = &scene.output_grid;
    let mut ds = DataSet::new();
    let def = |r: Def| r.map_err(|e| err("definition")(&e));
    def(ds.add_fixed_dim("time", snaps.len()))?;
    def(ds.add_fixed_dim("lat", og.ny))?;
    def(ds.add_fixed_dim("lon", og.nx))?;
    let tyx = ["time", "lat", "lon"];
    def(var(
        &mut ds,
        "time",
        &["time"],
        "seconds since 1970-01-01 00:00:00",
        "time",
        "model time (UTC)",
        false,
    ))?;
    def(ds.add_var_attr_string("time", "calendar", "standard"))?;
    def(var(
        &mut ds,
        "lon",
        &["lon"],
        "degrees_east",
        "longitude",
        "longitude",
        false,
    ))?;
    def(var(
        &mut ds,
        "lat",
        &["lat"],
        "degrees_north",
        "latitude",
        "latitude",
        false,
    ))?;
    def(var(
        &mut ds,
        "land",
        &["lat", "lon"],
        "1",
        "land_binary_mask",
        "1 where the node lies on land (GSHHG mask)",
        false,
    ))?;
    let fields: [(&str, &str, &str, &str, bool); 8] = [
        (
            "sea_ice_thickness",
            "m",
            "sea_ice_thickness",
            "ice thickness (SPH, Shepard-normalised)",
            true,
        ),
        (
            "sea_ice_area_fraction",
            "1",
            "sea_ice_area_fraction",
            "ice concentration (SPH interpolation, eq. 2)",
            false,
        ),
        (
            "sea_ice_amount",
            "kg m-2",
            "sea_ice_amount",
            "ice mass per unit area (eq. 15)",
            false,
        ),
        (
            "eastward_sea_ice_velocity",
            "m s-1",
            "eastward_sea_ice_velocity",
            "ice velocity east",
            true,
        ),
        (
            "northward_sea_ice_velocity",
            "m s-1",
            "northward_sea_ice_velocity",
            "ice velocity north",
            true,
        ),
        (
            "sea_ice_surface_temperature",
            "K",
            "sea_ice_surface_temperature",
            "ice surface temperature",
            true,
        ),
        (
            "tendency_of_sea_ice_thickness_due_to_thermodynamics",
            "m s-1",
            "tendency_of_sea_ice_thickness_due_to_thermodynamics",
            "thermodynamic thickness change over the interval ending at each time (growth > 0)",
            true,
        ),
        (
            "ice_mass",
            "kg",
            "",
            "total ice mass in the domain (particle sum)",
            false,
        ),
    ];
    for (name, units, std, long, fill) in fields {
        let dims: &[&str] = if name == "ice_mass" { &["time"] } else { &tyx };
        def(var(&mut ds, name, dims, units, std, long, fill))?;
    }
    def(var(
        &mut ds,
        "particles",
        &["time"],
        "1",
        "",
        "particles in the domain",
        false,
    ))?;
    def(globals(&mut ds, scene, "hourly ice fields"))?;
    let (mut w, mem) = super::netcdf::MemFile::writer(path);
    w.set_def(&ds, Version::Offset64Bit, 0)
        .map_err(|e| err("header")(&e))?;
    let put = |w: &mut FileWriter, name: &str, data: &[f64]| {
        w.write_var_f64(name, data).map_err(|e| err("data")(&e))
    };
    put(
        &mut w,
        "time",
        &snaps.iter().map(|s| s.snap.time_s).collect::<Vec<_>>(),
    )?;
    put(
        &mut w,
        "lon",
        &(0..og.nx)
            .map(|i| og.lon0 + i as f64 * og.dlon)
            .collect::<Vec<_>>(),
    )?;
    put(
        &mut w,
        "lat",
        &(0..og.ny)
            .map(|j| og.lat0 + j as f64 * og.dlat)
            .collect::<Vec<_>>(),
    )?;
    let land: Vec<f64> = (0..og.ny)
        .flat_map(|j| (0..og.nx).map(move |i| (i, j)))
        .map(|(i, j)| {
            f64::from(u8::from(scene.is_land(
                og.lon0 + i as f64 * og.dlon,
                og.lat0 + j as f64 * og.dlat,
            )))
        })
        .collect();
    put(&mut w, "land", &land)?;
    let opt = |v: &[Option<f64>]| v.iter().map(|x| x.unwrap_or(FILL)).collect::<Vec<_>>();
    let all =
        |f: &dyn Fn(&CoupledSnapshot) -> Vec<f64>| snaps.iter().flat_map(f).collect::<Vec<_>>();
    put(
        &mut w,
        "sea_ice_thickness",
        &all(&|s| opt(&s.snap.gridded.thickness)),
    )?;
    put(
        &mut w,
        "sea_ice_area_fraction",
        &all(&|s| s.snap.gridded.conc.clone()),
    )?;
    put(
        &mut w,
        "sea_ice_amount",
        &all(&|s| s.snap.gridded.mass.clone()),
    )?;
    put(
        &mut w,
        "eastward_sea_ice_velocity",
        &all(&|s| opt(&s.snap.gridded.u)),
    )?;
    put(
        &mut w,
        "northward_sea_ice_velocity",
        &all(&|s| opt(&s.snap.gridded.v)),
    )?;
    put(
        &mut w,
        "sea_ice_surface_temperature",
        &all(&|s| opt(&s.t_surface)),
    )?;
    put(
        &mut w,
        "tendency_of_sea_ice_thickness_due_to_thermodynamics",
        &all(&|s| opt(&s.growth)),
    )?;
    put(
        &mut w,
        "ice_mass",
        &snaps.iter().map(|s| s.snap.mass).collect::<Vec<_>>(),
    )?;
    put(
        &mut w,
        "particles",
        &snaps
            .iter()
            .map(|s| s.snap.particles as f64)
            .collect::<Vec<_>>(),
    )?;
    w.close().map_err(|e| err("close")(&e))?;
    mem.save(path)?;
    Ok(())
}

/// Writes the particles of every snapshot to `path` (CF contiguous ragged array: `row_size`
/// particles per time, their values one after the other along `obs`).
pub fn write_particles(
    path: &Path,
    scene: &CoupledScene,
    snaps: &[CoupledSnapshot],
) -> Result<(), NetcdfError> {
    let err = NetcdfError::at(path);
    let parts: Vec<&[Vec<f64>; 8]> = snaps.iter().filter_map(|s| s.particles.as_ref()).collect();
    let times: Vec<f64> = snaps
        .iter()
        .filter(|s| s.particles.is_some())
        .map(|s| s.snap.time_s)
        .collect();
    let obs: usize = parts.iter().map(|p| p[0].len()).sum();
    let mut ds = DataSet::new();
    let def = |r: Def| r.map_err(|e| err("definition")(&e));
    def(ds.add_fixed_dim("time", times.len()))?;
    def(ds.add_fixed_dim("obs", obs.max(1)))?;
    def(var(
        &mut ds,
        "time",
        &["time"],
        "seconds since 1970-01-01 00:00:00",
        "time",
        "model time (UTC)",
        false,
    ))?;
    def(ds.add_var_f64("row_size", &["time"]))?;
    def(ds.add_var_attr_string("row_size", "long_name", "particles at this time"))?;
    def(ds.add_var_attr_string("row_size", "sample_dimension", "obs"))?;
    let names: [(&str, &str, &str, &str); 8] = [
        (
            "x",
            "m",
            "projection_x_coordinate",
            "distance east of the projection centre",
        ),
        (
            "y",
            "m",
            "projection_y_coordinate",
            "distance north of the projection centre",
        ),
        ("lon", "degrees_east", "longitude", "particle longitude"),
        ("lat", "degrees_north", "latitude", "particle latitude"),
        ("mass", "kg", "", "particle mass"),
        (
            "thickness",
            "m",
            "sea_ice_thickness",
            "particle ice thickness",
        ),
        (
            "u",
            "m s-1",
            "eastward_sea_ice_velocity",
            "particle velocity east",
        ),
        (
            "v",
            "m s-1",
            "northward_sea_ice_velocity",
            "particle velocity north",
        ),
    ];
    for (n, u, s, l) in names {
        def(var(&mut ds, n, &["obs"], u, s, l, false))?;
    }
    def(globals(&mut ds, scene, "SPH particles"))?;
    let (mut w, mem) = super::netcdf::MemFile::writer(path);
    w.set_def(&ds, Version::Offset64Bit, 0)
        .map_err(|e| err("header")(&e))?;
    let put = |w: &mut FileWriter, name: &str, data: &[f64]| {
        w.write_var_f64(name, data).map_err(|e| err("data")(&e))
    };
    put(&mut w, "time", &times)?;
    put(
        &mut w,
        "row_size",
        &parts.iter().map(|p| p[0].len() as f64).collect::<Vec<_>>(),
    )?;
    for (q, (n, ..)) in names.iter().enumerate() {
        let mut v: Vec<f64> = parts.iter().flat_map(|p| p[q].iter().copied()).collect();
        if v.is_empty() {
            v.push(FILL);
        }
        put(&mut w, n, &v)?;
    }
    w.close().map_err(|e| err("close")(&e))?;
    mem.save(path)?;
    Ok(())
}

/// Writes the paper's Fig. 2 analogue: thickness (colour), velocity vectors and the coast at
/// the given snapshots (e.g. 0/12/24/36/48 h), into `path`.
pub fn write_fig2(
    path: &Path,
    scene: &CoupledScene,
    snaps: &[&CoupledSnapshot],
) -> Result<PathBuf, super::figures::FigureError> {
    let frames: Vec<&Snapshot> = snaps.iter().map(|s| &s.snap).collect();
    super::dynamics_figure::write_map_panels(
        path,
        &scene.name,
        &scene.domain,
        &scene.coastline,
        scene.output_grid.plane.dx,
        &frames,
    )
}
