//! One recorded stream's fields as CF NetCDF (`seaice inspect RUN.mcap --export STREAM`): the
//! time series of every field of the stream's messages on their grid, as they crossed the bus.

use std::path::Path;

use interfaces::{Grid, Message, catalogue};
use netcdf3::{DataSet, FileWriter, Version};

use super::coupled::{Def, var};
use super::netcdf::{MemFile, NetcdfError};

/// A coordinate axis: values, units, CF standard name, long name.
type Axis = (Vec<f64>, &'static str, &'static str, &'static str);

fn refuse(path: &Path, message: String) -> NetcdfError {
    NetcdfError {
        path: path.display().to_string(),
        what: "export",
        message,
    }
}

/// Writes the field messages `msgs` of `topic` (one per step, all on one grid with the same
/// fields) to `path`: dimensions `time` and `lat`/`lon` (or `y`/`x` for a Cartesian grid),
/// `time` in s since 1970-01-01 UTC, `step`, and one variable per field with its catalogue unit,
/// CF standard name and meaning.
pub fn write_stream(path: &Path, topic: &str, msgs: &[Message]) -> Result<(), NetcdfError> {
    let err = NetcdfError::at(path);
    let Some((direction, first)) = msgs.first().and_then(|m| m.body.field_set()) else {
        return Err(refuse(path, format!("{topic}: no field message to export")));
    };
    let names: Vec<&str> = first.fields.iter().map(|f| f.name.as_str()).collect();
    for m in msgs {
        let Some((_, set)) = m.body.field_set() else {
            return Err(refuse(
                path,
                format!("{topic}: step {} is not a field message", m.header.step),
            ));
        };
        if set.grid != first.grid {
            return Err(refuse(
                path,
                format!(
                    "{topic}: step {} is on another grid than step {}",
                    m.header.step, msgs[0].header.step
                ),
            ));
        }
        let these: Vec<&str> = set.fields.iter().map(|f| f.name.as_str()).collect();
        if these != names {
            return Err(refuse(
                path,
                format!(
                    "{topic}: step {} has fields {these:?}, step {} has {names:?}",
                    m.header.step, msgs[0].header.step
                ),
            ));
        }
    }
    let (nx, ny) = first.grid.shape();
    let (nx, ny) = (nx as usize, ny as usize);
    // Coordinates of n nodes from `start`, `step` apart.
    let line = |n: usize, start: f64, step: f64| -> Vec<f64> {
        (0..n).map(|k| start + k as f64 * step).collect()
    };
    let (ydim, xdim, coords): (&str, &str, [Axis; 2]) = match &first.grid {
        Grid::LonLat {
            lon0_deg,
            lat0_deg,
            dlon_deg,
            dlat_deg,
            ..
        } => (
            "lat",
            "lon",
            [
                (
                    line(ny, *lat0_deg, *dlat_deg),
                    "degrees_north",
                    "latitude",
                    "latitude",
                ),
                (
                    line(nx, *lon0_deg, *dlon_deg),
                    "degrees_east",
                    "longitude",
                    "longitude",
                ),
            ],
        ),
        Grid::Cartesian {
            x0_m,
            y0_m,
            dx_m,
            dy_m,
            ..
        } => (
            "y",
            "x",
            [
                (
                    line(ny, *y0_m, *dy_m),
                    "m",
                    "projection_y_coordinate",
                    "northward distance from the projection origin",
                ),
                (
                    line(nx, *x0_m, *dx_m),
                    "m",
                    "projection_x_coordinate",
                    "eastward distance from the projection origin",
                ),
            ],
        ),
    };
    let mut ds = DataSet::new();
    let def = |r: Def| r.map_err(|e| err("definition")(&e));
    def(ds.add_fixed_dim("time", msgs.len()))?;
    def(ds.add_fixed_dim(ydim, ny))?;
    def(ds.add_fixed_dim(xdim, nx))?;
    def(var(
        &mut ds,
        "time",
        &["time"],
        "seconds since 1970-01-01 00:00:00",
        "time",
        "model time (UTC) of the message",
        false,
    ))?;
    def(ds.add_var_attr_string("time", "calendar", "standard"))?;
    def(var(
        &mut ds,
        "step",
        &["time"],
        "1",
        "",
        "coupling step of the message",
        false,
    ))?;
    for (dim, (_, units, std, long)) in [ydim, xdim].iter().zip(&coords) {
        def(var(&mut ds, dim, &[dim], units, std, long, false))?;
    }
    for name in &names {
        let q = catalogue::lookup(direction, name);
        def(var(
            &mut ds,
            name,
            &["time", ydim, xdim],
            q.map_or("1", |q| q.unit),
            q.map_or("", |q| q.standard_name),
            q.map_or("", |q| q.description),
            false,
        ))?;
    }
    for (k, v) in [
        ("Conventions", "CF-1.8".to_owned()),
        (
            "title",
            format!("{topic}: the fields of one recorded stream"),
        ),
        (
            "source",
            format!("seaice {} recording", env!("CARGO_PKG_VERSION")),
        ),
        ("grid", format!("{:?}", first.grid)),
    ] {
        def(ds.add_global_attr_string(k, v))?;
    }
    let (mut w, mem) = MemFile::writer(path);
    w.set_def(&ds, Version::Offset64Bit, 0)
        .map_err(|e| err("header")(&e))?;
    let put = |w: &mut FileWriter, name: &str, data: &[f64]| {
        w.write_var_f64(name, data).map_err(|e| err("data")(&e))
    };
    put(
        &mut w,
        "time",
        &msgs
            .iter()
            .map(|m| m.header.model_time_s)
            .collect::<Vec<_>>(),
    )?;
    put(
        &mut w,
        "step",
        &msgs
            .iter()
            .map(|m| m.header.step as f64)
            .collect::<Vec<_>>(),
    )?;
    for (dim, (values, ..)) in [ydim, xdim].iter().zip(&coords) {
        put(&mut w, dim, values)?;
    }
    for (k, name) in names.iter().enumerate() {
        let all: Vec<f64> = msgs
            .iter()
            .filter_map(|m| m.body.field_set())
            .flat_map(|(_, s)| s.fields[k].data.iter().copied())
            .collect();
        put(&mut w, name, &all)?;
    }
    w.close().map_err(|e| err("close")(&e))?;
    mem.save(path)
}
