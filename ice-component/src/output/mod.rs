//! Output writers (the only file I/O of the library besides reading scenes): CSV and CF NetCDF series, PNG figures.

pub mod coupled;
pub mod csv;
pub mod dynamics_figure;
pub mod dynamics_netcdf;
pub mod figures;
pub mod netcdf;
pub mod spool;
pub mod stream_netcdf;
