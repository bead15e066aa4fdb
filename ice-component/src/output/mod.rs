//! Output writers (the only file I/O of the library besides reading scenes): CSV series now;
//! NetCDF and PNG figures follow.

pub mod csv;
