//! CF-1.8 NetCDF (classic) snapshots of a dynamics run on the output grid: thickness,
//! concentration, ice mass per unit area and velocity per (time, y, x), with the grid's local
//! coordinates (m), longitude and latitude, the land mask and the mass budget per snapshot.
//! Thickness and velocity hold the fill value [`FILL`] where there is no ice.

use std::path::Path;

use netcdf3::{DataSet, FileWriter, Version};

use super::netcdf::{FILL, NetcdfError};
use crate::driver::dynamics::DynRun;
use crate::scene::dynamics::DynScene;

/// Writes the snapshots of `run` to `path`.
pub fn write_dynamics_netcdf(
    path: &Path,
    scene: &DynScene,
    run: &DynRun,
) -> Result<(), NetcdfError> {
    let err = NetcdfError::at(path);
    let g = scene.grid;
    let nt = run.snapshots.len();
    let mut ds = DataSet::new();
    let def = |r: Result<(), netcdf3::error::InvalidDataSet>| r.map_err(|e| err("definition")(&e));
    def(ds.add_fixed_dim("time", nt))?;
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
    let (mut w, mem) = super::netcdf::MemFile::writer(path);
    w.set_def(&ds, Version::Classic, 0)
        .map_err(|e| err("header")(&e))?;
    let put = |w: &mut FileWriter, name: &str, data: &[f64]| {
        w.write_var_f64(name, data).map_err(|e| err("data")(&e))
    };
    let snaps = &run.snapshots;
    put(
        &mut w,
        "time",
        &snaps.iter().map(|s| s.time_s).collect::<Vec<_>>(),
    )?;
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
    let thick: Vec<f64> = snaps
        .iter()
        .flat_map(|s| opt(&s.gridded.thickness))
        .collect();
    put(&mut w, "sea_ice_thickness", &thick)?;
    let conc: Vec<f64> = snaps.iter().flat_map(|s| s.gridded.conc.clone()).collect();
    put(&mut w, "sea_ice_area_fraction", &conc)?;
    let mass: Vec<f64> = snaps.iter().flat_map(|s| s.gridded.mass.clone()).collect();
    put(&mut w, "sea_ice_amount", &mass)?;
    let u: Vec<f64> = snaps.iter().flat_map(|s| opt(&s.gridded.u)).collect();
    put(&mut w, "sea_ice_x_velocity", &u)?;
    let v: Vec<f64> = snaps.iter().flat_map(|s| opt(&s.gridded.v)).collect();
    put(&mut w, "sea_ice_y_velocity", &v)?;
    put(
        &mut w,
        "ice_mass",
        &snaps.iter().map(|s| s.mass).collect::<Vec<_>>(),
    )?;
    put(
        &mut w,
        "outflow_mass",
        &snaps.iter().map(|s| s.outflow).collect::<Vec<_>>(),
    )?;
    put(
        &mut w,
        "particles",
        &snaps.iter().map(|s| s.particles as f64).collect::<Vec<_>>(),
    )?;
    w.close().map_err(|e| err("close")(&e))?;
    mem.save(path)?;
    Ok(())
}
