//! CF-1.8 NetCDF (classic format) of a column run: a single-station time series with the layer
//! temperatures as a (time, layer) variable. Readable by xarray, ncview, Panoply.
//! Interval quantities (fluxes, growth, residual) are means or sums over the interval ending at
//! each time; the initial record has none, and holds the fill value [`FILL`] there.

use std::path::{Path, PathBuf};

use netcdf3::{DataSet, FileWriter, Version};

use crate::driver::column::Record;
use crate::scene::column::ColumnScene;
use crate::thermo::column::Fluxes;
use crate::thermo::radiation::KELVIN;

/// A NetCDF write failure, with what was being written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: NetCDF {what}: {message}")]
pub struct NetcdfError {
    /// File.
    pub path: String,
    /// Stage.
    pub what: &'static str,
    /// Cause.
    pub message: String,
}

/// Turns a writer's error into a [`NetcdfError`] of one stage.
pub(crate) type ErrorOf = Box<dyn Fn(&dyn std::fmt::Debug) -> NetcdfError>;

impl NetcdfError {
    /// A maker of errors about `path`: `at(path)(stage)(cause)`.
    pub(crate) fn at(path: &Path) -> impl Fn(&'static str) -> ErrorOf {
        let p = path.display().to_string();
        move |what| {
            let p = p.clone();
            Box::new(move |e| NetcdfError {
                path: p.clone(),
                what,
                message: format!("{e:?}"),
            })
        }
    }
}

/// The bytes of a NetCDF file being written in memory: the `netcdf3` writer writes value by
/// value (one system call per number on an unbuffered file, 10 s for 50 MB here), so the file
/// is assembled in memory and written in one call, whose error is checked.
#[derive(Clone, Debug, Default)]
pub struct MemFile(std::rc::Rc<std::cell::RefCell<std::io::Cursor<Vec<u8>>>>);

impl std::io::Write for MemFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for MemFile {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.0.borrow_mut().seek(pos)
    }
}

impl MemFile {
    /// A writer of `path` into memory, and the memory.
    pub fn writer(path: &Path) -> (netcdf3::FileWriter<'static>, MemFile) {
        let mem = MemFile::default();
        let w = netcdf3::FileWriter::open_seek_write(
            &path.display().to_string(),
            Box::new(mem.clone()),
        );
        // open_seek_write cannot fail (it only stores the stream).
        (
            w.unwrap_or_else(|_| unreachable!("open_seek_write only stores the stream")),
            mem,
        )
    }

    /// Writes the bytes to `path` in one call.
    pub fn save(&self, path: &Path) -> Result<(), NetcdfError> {
        std::fs::write(path, self.0.borrow().get_ref()).map_err(|e| NetcdfError {
            path: path.display().to_string(),
            what: "write",
            message: e.to_string(),
        })
    }
}

/// A buffered file for the NetCDF writer, for outputs too large to assemble in memory: the
/// writer seeks and writes value by value, which the buffer turns into large writes; its
/// errors, and the final flush's, are kept and reported by [`FileStream::finish`] (a plain
/// `BufWriter` would drop the last one on the floor).
#[derive(Clone, Debug)]
pub struct FileStream(
    std::rc::Rc<std::cell::RefCell<std::io::BufWriter<std::fs::File>>>,
    PathBuf,
);

impl std::io::Write for FileStream {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.borrow_mut().flush()
    }
}

impl std::io::Seek for FileStream {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.0.borrow_mut().seek(pos)
    }
}

impl FileStream {
    /// A writer of a new file at `path`, and the stream to finish it with.
    pub fn writer(path: &Path) -> Result<(netcdf3::FileWriter<'static>, FileStream), NetcdfError> {
        let file = std::fs::File::create(path).map_err(|e| NetcdfError {
            path: path.display().to_string(),
            what: "create",
            message: e.to_string(),
        })?;
        let stream = FileStream(
            std::rc::Rc::new(std::cell::RefCell::new(std::io::BufWriter::with_capacity(
                1 << 20,
                file,
            ))),
            path.to_path_buf(),
        );
        let w = netcdf3::FileWriter::open_seek_write(
            &path.display().to_string(),
            Box::new(stream.clone()),
        );
        // open_seek_write cannot fail (it only stores the stream).
        Ok((
            w.unwrap_or_else(|_| unreachable!("open_seek_write only stores the stream")),
            stream,
        ))
    }

    /// Flushes what is buffered and syncs the file, reporting any failure.
    pub fn finish(self) -> Result<(), NetcdfError> {
        use std::io::Write;
        let fail = |e: std::io::Error| NetcdfError {
            path: self.1.display().to_string(),
            what: "write",
            message: e.to_string(),
        };
        let mut b = self.0.borrow_mut();
        b.flush().map_err(fail)?;
        b.get_ref().sync_all().map_err(fail)
    }
}

type FluxGetter = fn(&Fluxes) -> f64;

/// The NetCDF default fill value of doubles (NaN as a fill value would be the CF-friendlier
/// choice, but the writer compares attributes for equality, which NaN defeats).
pub const FILL: f64 = 9.969_209_968_386_869e36;

/// (name, units, CF standard name or "", long name, getter) of every flux variable.
const FLUXES: [(&str, &str, &str, &str, FluxGetter); 13] = [
    (
        "sw_down",
        "W m-2",
        "surface_downwelling_shortwave_flux_in_air",
        "downward shortwave at the surface",
        |f| f.sw_down,
    ),
    (
        "sw_absorbed_surface",
        "W m-2",
        "",
        "shortwave absorbed at the surface (not penetrating)",
        |f| f.sw_absorbed_surface,
    ),
    (
        "sw_absorbed_internal",
        "W m-2",
        "",
        "shortwave absorbed inside the ice",
        |f| f.sw_absorbed_internal,
    ),
    (
        "sw_transmitted",
        "W m-2",
        "",
        "shortwave transmitted through the ice base",
        |f| f.sw_transmitted,
    ),
    (
        "albedo",
        "1",
        "surface_albedo",
        "broadband surface albedo",
        |f| f.albedo,
    ),
    (
        "lw_down",
        "W m-2",
        "surface_downwelling_longwave_flux_in_air",
        "downward longwave (before emissivity)",
        |f| f.lw_down,
    ),
    (
        "lw_up",
        "W m-2",
        "surface_upwelling_longwave_flux_in_air",
        "emitted longwave",
        |f| f.lw_up,
    ),
    (
        "sensible",
        "W m-2",
        "surface_downward_sensible_heat_flux",
        "sensible heat into the surface",
        |f| f.sensible,
    ),
    (
        "latent",
        "W m-2",
        "surface_downward_latent_heat_flux",
        "latent heat into the surface",
        |f| f.latent,
    ),
    (
        "net_surface",
        "W m-2",
        "",
        "net atmospheric heat flux into the surface",
        |f| f.net_surface,
    ),
    (
        "conductive_top",
        "W m-2",
        "",
        "conductive heat flux from the surface into the ice",
        |f| f.cond_top,
    ),
    (
        "conductive_base",
        "W m-2",
        "",
        "conductive heat flux from the base into the ice (upward)",
        |f| f.cond_base,
    ),
    (
        "ocean",
        "W m-2",
        "upward_sea_water_heat_flux_at_ice_base",
        "ocean heat flux into the ice base",
        |f| f.ocean,
    ),
];

/// Writes the run to `path`.
pub fn write_column_netcdf(
    path: &Path,
    scene: &ColumnScene,
    records: &[Record],
) -> Result<(), NetcdfError> {
    let err = NetcdfError::at(path);
    let nt = records.len();
    let nl = scene.params.layers.max(1);
    let mut ds = DataSet::new();
    let def = |r: Result<(), netcdf3::error::InvalidDataSet>| r.map_err(|e| err("definition")(&e));
    def(ds.add_fixed_dim("time", nt))?;
    def(ds.add_fixed_dim("layer", nl))?;
    def(ds.add_fixed_dim("station", 1))?;
    let attrs = |ds: &mut DataSet,
                 v: &str,
                 units: &str,
                 std: &str,
                 long: &str|
     -> Result<(), netcdf3::error::InvalidDataSet> {
        ds.add_var_attr_string(v, "units", units)?;
        if !std.is_empty() {
            ds.add_var_attr_string(v, "standard_name", std)?;
        }
        ds.add_var_attr_string(v, "long_name", long)
    };
    def(ds.add_var_f64("time", &["time"]))?;
    def(attrs(
        &mut ds,
        "time",
        "seconds since 1970-01-01 00:00:00",
        "time",
        "model time",
    ))?;
    def(ds.add_var_attr_string("time", "calendar", "standard"))?;
    def(ds.add_var_f64("lat", &["station"]))?;
    def(attrs(
        &mut ds,
        "lat",
        "degrees_north",
        "latitude",
        "latitude",
    ))?;
    def(ds.add_var_f64("lon", &["station"]))?;
    def(attrs(
        &mut ds,
        "lon",
        "degrees_east",
        "longitude",
        "longitude",
    ))?;
    def(ds.add_var_f64("layer_depth", &["layer"]))?;
    def(attrs(
        &mut ds,
        "layer_depth",
        "1",
        "",
        "depth of the layer centre as a fraction of the thickness (0 top, 1 base)",
    ))?;
    def(ds.add_var_f64("sea_ice_thickness", &["time"]))?;
    def(attrs(
        &mut ds,
        "sea_ice_thickness",
        "m",
        "sea_ice_thickness",
        "ice thickness",
    ))?;
    def(ds.add_var_f64("surface_temperature", &["time"]))?;
    def(attrs(
        &mut ds,
        "surface_temperature",
        "K",
        "sea_ice_surface_temperature",
        "ice surface temperature",
    ))?;
    def(ds.add_var_f64("ice_temperature", &["time", "layer"]))?;
    def(attrs(
        &mut ds,
        "ice_temperature",
        "K",
        "sea_ice_temperature",
        "temperature at the layer centres, top to bottom",
    ))?;
    def(ds.add_var_attr_f64("ice_temperature", "_FillValue", vec![FILL]))?;
    for (name, units, std, long, _) in FLUXES {
        def(ds.add_var_f64(name, &["time"]))?;
        def(attrs(&mut ds, name, units, std, long))?;
        def(ds.add_var_attr_string(name, "cell_methods", "time: mean (interval ending at time)"))?;
        def(ds.add_var_attr_f64(name, "_FillValue", vec![FILL]))?;
    }
    for (name, long) in [
        (
            "dh_top",
            "thickness change at the surface over the interval (negative: melt)",
        ),
        (
            "dh_bottom",
            "thickness change at the base over the interval (positive: growth)",
        ),
    ] {
        def(ds.add_var_f64(name, &["time"]))?;
        def(attrs(&mut ds, name, "m", "", long))?;
        def(ds.add_var_attr_string(name, "cell_methods", "time: sum (interval ending at time)"))?;
        def(ds.add_var_attr_f64(name, "_FillValue", vec![FILL]))?;
    }
    def(ds.add_var_f64("energy_residual", &["time"]))?;
    def(attrs(
        &mut ds,
        "energy_residual",
        "W m-2",
        "",
        "largest |energy residual| of a step in the interval",
    ))?;
    def(ds.add_var_attr_f64("energy_residual", "_FillValue", vec![FILL]))?;
    for (k, v) in [
        ("Conventions", "CF-1.8".to_owned()),
        ("featureType", "timeSeries".to_owned()),
        ("title", scene.name.clone()),
        ("summary", scene.description.clone()),
        (
            "source",
            format!(
                "seaice {} column thermodynamics (Wang et al. 2007, Adv. Water Sci. 18(4):523-530)",
                env!("CARGO_PKG_VERSION")
            ),
        ),
        (
            "references",
            "Wang G., Li H., Ji S., Yue Q., Lu H. (2007); Bitz & Lipscomb (1999) JGR 104(C7)"
                .to_owned(),
        ),
    ] {
        def(ds.add_global_attr_string(k, v))?;
    }

    let (mut w, mem) = MemFile::writer(path);
    w.set_def(&ds, Version::Classic, 0)
        .map_err(|e| err("header")(&e))?;
    let put = |w: &mut FileWriter, name: &str, data: &[f64]| {
        w.write_var_f64(name, data).map_err(|e| err("data")(&e))
    };
    put(
        &mut w,
        "time",
        &records.iter().map(|r| r.time_s).collect::<Vec<_>>(),
    )?;
    put(&mut w, "lat", &[scene.lat_deg])?;
    put(&mut w, "lon", &[scene.lon_deg])?;
    put(
        &mut w,
        "layer_depth",
        &(0..nl)
            .map(|k| (k as f64 + 0.5) / nl as f64)
            .collect::<Vec<_>>(),
    )?;
    put(
        &mut w,
        "sea_ice_thickness",
        &records.iter().map(|r| r.h).collect::<Vec<_>>(),
    )?;
    put(
        &mut w,
        "surface_temperature",
        &records
            .iter()
            .map(|r| r.t_surface_c + KELVIN)
            .collect::<Vec<_>>(),
    )?;
    let temps: Vec<f64> = records
        .iter()
        .flat_map(|r| (0..nl).map(move |k| r.t_layers_c.get(k).map_or(FILL, |t| t + KELVIN)))
        .collect();
    put(&mut w, "ice_temperature", &temps)?;
    let interval = |get: &dyn Fn(&Record) -> f64| -> Vec<f64> {
        records
            .iter()
            .enumerate()
            .map(|(i, r)| if i == 0 { FILL } else { get(r) })
            .collect()
    };
    for (name, _, _, _, get) in FLUXES {
        put(&mut w, name, &interval(&|r| get(&r.fluxes)))?;
    }
    put(&mut w, "dh_top", &interval(&|r| r.dh_top))?;
    put(&mut w, "dh_bottom", &interval(&|r| r.dh_bottom))?;
    put(&mut w, "energy_residual", &interval(&|r| r.max_residual))?;
    w.close().map_err(|e| err("close")(&e))?;
    mem.save(path)?;
    Ok(())
}
