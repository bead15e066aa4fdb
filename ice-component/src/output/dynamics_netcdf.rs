//! CF-1.8 NetCDF (classic) snapshots of a dynamics run on the output grid: thickness,
//! concentration, ice mass per unit area and velocity per (time, y, x), with the grid's local
//! coordinates (m), longitude and latitude, the land mask and the mass budget per snapshot.
//! Thickness and velocity hold the fill value [`FILL`] where there is no ice.

use std::path::Path;

use netcdf3::{DataSet, FileWriter, Version};

use super::netcdf::{FILL, FileStream, NetcdfError};
use crate::driver::dynamics::{DynRun, Snapshot};
use crate::scene::dynamics::DynScene;

/// Writes the snapshots of `run` (all of them: [`crate::driver::dynamics::run_dynamics_until`])
/// to `path`.
pub fn write_dynamics_netcdf(
    path: &Path,
    scene: &DynScene,
    run: &DynRun,
) -> Result<(), NetcdfError> {
    let mut snaps = run.snapshots.iter().map(|s| Ok(s.clone()));
    write_dynamics_netcdf_streamed(path, scene, run.snapshots.len(), &mut snaps)
}

/// Writes `count` snapshots, taken one at a time from `snaps`, to `path`: time is the record
/// (unlimited) dimension, so each snapshot is written as it is read and memory holds one.
pub fn write_dynamics_netcdf_streamed(
    path: &Path,
    scene: &DynScene,
    count: usize,
    snaps: &mut dyn Iterator<Item = Result<Snapshot, NetcdfError>>,
) -> Result<(), NetcdfError> {
    let err = NetcdfError::at(path);
    let g = scene.grid;
    let mut ds = DataSet::new();
    let def = |r: Result<(), netcdf3::error::InvalidDataSet>| r.map_err(|e| err("definition")(&e));
    def(ds.set_unlimited_dim("time", count))?;
    def(ds.add_fixed_dim("y", g.ny))?;
    def(ds.add_fixed_dim("x", g.nx))?;
    use super::coupled::var;
    let tyx = ["time", "y", "x"];
    def(var(
        &mut ds,
        "time",
        &["time"],
        "seconds since 1970-01-01 00:00:00",
        "time",
        "model time",
        false,
    ))?;
    def(ds.add_var_attr_string("time", "calendar", "standard"))?;
    def(var(
        &mut ds,
        "x",
        &["x"],
        "m",
        "projection_x_coordinate",
        "distance east of the projection centre",
        false,
    ))?;
    def(var(
        &mut ds,
        "y",
        &["y"],
        "m",
        "projection_y_coordinate",
        "distance north of the projection centre",
        false,
    ))?;
    def(var(
        &mut ds,
        "lon",
        &["x"],
        "degrees_east",
        "longitude",
        "longitude of the grid column",
        false,
    ))?;
    def(var(
        &mut ds,
        "lat",
        &["y"],
        "degrees_north",
        "latitude",
        "latitude of the grid row",
        false,
    ))?;
    def(var(
        &mut ds,
        "land",
        &["y", "x"],
        "1",
        "land_binary_mask",
        "1 where the node lies on land (GSHHG mask)",
        false,
    ))?;
    def(var(
        &mut ds,
        "sea_ice_thickness",
        &tyx,
        "m",
        "sea_ice_thickness",
        "ice thickness (SPH, Shepard-normalised)",
        true,
    ))?;
    def(var(
        &mut ds,
        "sea_ice_area_fraction",
        &tyx,
        "1",
        "sea_ice_area_fraction",
        "ice concentration (SPH interpolation, eq. 2)",
        false,
    ))?;
    def(var(
        &mut ds,
        "sea_ice_amount",
        &tyx,
        "kg m-2",
        "sea_ice_amount",
        "ice mass per unit area (eq. 15)",
        false,
    ))?;
    def(var(
        &mut ds,
        "sea_ice_x_velocity",
        &tyx,
        "m s-1",
        "sea_ice_x_velocity",
        "ice velocity east",
        true,
    ))?;
    def(var(
        &mut ds,
        "sea_ice_y_velocity",
        &tyx,
        "m s-1",
        "sea_ice_y_velocity",
        "ice velocity north",
        true,
    ))?;
    def(var(
        &mut ds,
        "ice_mass",
        &["time"],
        "kg",
        "",
        "total ice mass in the domain (particle sum)",
        false,
    ))?;
    def(var(
        &mut ds,
        "outflow_mass",
        &["time"],
        "kg",
        "",
        "ice mass that left through open boundaries since the start",
        false,
    ))?;
    def(var(
        &mut ds,
        "particles",
        &["time"],
        "1",
        "",
        "particles in the domain",
        false,
    ))?;
    let proj = format!(
        "equirectangular about {:.4} E, {:.4} N: x = R cos(lat0) (lon - lon0), y = R (lat - lat0), R = 6371000 m",
        scene.projection.lon0, scene.projection.lat0
    );
    for (k, v) in [
        ("Conventions", "CF-1.8".to_owned()),
        ("title", scene.name.clone()),
        ("summary", scene.description.clone()),
        ("projection", proj),
        (
            "source",
            format!(
                "seaice {} SPH ice dynamics (Wang et al. 2007, Adv. Water Sci. 18(4):523-530), dynamics only",
                env!("CARGO_PKG_VERSION")
            ),
        ),
        (
            "coastline",
            "GSHHG 2.3.7 full resolution (Wessel & Smith 1996), LGPL-3+".to_owned(),
        ),
    ] {
        def(ds.add_global_attr_string(k, v))?;
    }
    let (mut w, stream) = FileStream::writer(path)?;
    w.set_def(&ds, Version::Classic, 0)
        .map_err(|e| err("header")(&e))?;
    let put = |w: &mut FileWriter, name: &str, data: &[f64]| {
        w.write_var_f64(name, data).map_err(|e| err("data")(&e))
    };
    let xs: Vec<f64> = (0..g.nx).map(|i| g.node(i, 0).0).collect();
    let ys: Vec<f64> = (0..g.ny).map(|j| g.node(0, j).1).collect();
    put(&mut w, "x", &xs)?;
    put(&mut w, "y", &ys)?;
    put(
        &mut w,
        "lon",
        &xs.iter()
            .map(|&x| scene.projection.inverse(x, 0.0).0)
            .collect::<Vec<_>>(),
    )?;
    put(
        &mut w,
        "lat",
        &ys.iter()
            .map(|&y| scene.projection.inverse(0.0, y).1)
            .collect::<Vec<_>>(),
    )?;
    let land: Vec<f64> = (0..g.ny)
        .flat_map(|j| (0..g.nx).map(move |i| (i, j)))
        .map(|(i, j)| {
            let (x, y) = g.node(i, j);
            f64::from(u8::from(scene.domain.is_land(x, y)))
        })
        .collect();
    put(&mut w, "land", &land)?;
    let opt = |v: &[Option<f64>]| v.iter().map(|x| x.unwrap_or(FILL)).collect::<Vec<_>>();
    let short = |message: String| NetcdfError {
        path: path.display().to_string(),
        what: "data",
        message,
    };
    let mut written = 0;
    for k in 0..count {
        let s = snaps
            .next()
            .unwrap_or_else(|| Err(short(format!("{count} snapshots announced, {k} given"))))?;
        let mut rec = |name: &str, data: &[f64]| {
            w.write_record_f64(name, k, data)
                .map_err(|e| err("data")(&e))
        };
        rec("time", &[s.time_s])?;
        rec("sea_ice_thickness", &opt(&s.gridded.thickness))?;
        rec("sea_ice_area_fraction", &s.gridded.conc)?;
        rec("sea_ice_amount", &s.gridded.mass)?;
        rec("sea_ice_x_velocity", &opt(&s.gridded.u))?;
        rec("sea_ice_y_velocity", &opt(&s.gridded.v))?;
        rec("ice_mass", &[s.mass])?;
        rec("outflow_mass", &[s.outflow])?;
        rec("particles", &[s.particles as f64])?;
        written += 1;
    }
    if snaps.next().is_some() {
        return Err(short(format!("more than the {count} snapshots announced")));
    }
    debug_assert_eq!(written, count);
    w.close().map_err(|e| err("close")(&e))?;
    stream.finish()
}
