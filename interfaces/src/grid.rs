//! Grid descriptions carried by field messages.
//!
//! Values of a field are stored row by row, **south to north**, and within a row **west to east**
//! (`index = j * nx + i`, `i` the column from the west, `j` the row from the south), the same
//! order as the Bohai data files.

use serde::{Deserialize, Serialize};

use crate::error::ValidationError;

pub use crate::limits::MAX_GRID_POINTS;

/// Mean Earth radius used by the local Cartesian projection, m.
pub const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// A regular grid on which a producer's fields live.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Grid {
    /// Regular longitude/latitude grid. `(lon0_deg, lat0_deg)` is the centre of the south-west
    /// cell; point `(i, j)` is at `lon0 + i*dlon`, `lat0 + j*dlat`. Degrees east / north.
    LonLat {
        /// Longitude of the south-west cell centre, degrees east.
        lon0_deg: f64,
        /// Latitude of the south-west cell centre, degrees north.
        lat0_deg: f64,
        /// Spacing in longitude, degrees (> 0).
        dlon_deg: f64,
        /// Spacing in latitude, degrees (> 0).
        dlat_deg: f64,
        /// Number of columns (west→east).
        nx: u32,
        /// Number of rows (south→north).
        ny: u32,
    },
    /// Regular grid in a local Cartesian plane, metres. The plane is the equirectangular
    /// projection about `(origin_lon_deg, origin_lat_deg)`:
    /// `x = R cos(origin_lat) (lon - origin_lon)`, `y = R (lat - origin_lat)` (angles in radians,
    /// `R` = [`EARTH_RADIUS_M`]); `x` points east, `y` north. Point `(i, j)` is at
    /// `x0 + i*dx`, `y0 + j*dy`.
    Cartesian {
        /// Longitude of the projection origin, degrees east.
        origin_lon_deg: f64,
        /// Latitude of the projection origin, degrees north.
        origin_lat_deg: f64,
        /// x of point (0, 0), m.
        x0_m: f64,
        /// y of point (0, 0), m.
        y0_m: f64,
        /// Spacing in x, m (> 0).
        dx_m: f64,
        /// Spacing in y, m (> 0).
        dy_m: f64,
        /// Number of columns (x).
        nx: u32,
        /// Number of rows (y).
        ny: u32,
    },
}

impl Grid {
    /// The grid's bytes as they appear in a message body (wire-format.md, `Grid`): the kind as
    /// a `u32`, then the parameters in order, all little-endian.
    pub fn wire_bytes(&self) -> Vec<u8> {
        let (kind, params, nx, ny): (u32, Vec<f64>, u32, u32) = match *self {
            Grid::LonLat {
                lon0_deg,
                lat0_deg,
                dlon_deg,
                dlat_deg,
                nx,
                ny,
            } => (0, vec![lon0_deg, lat0_deg, dlon_deg, dlat_deg], nx, ny),
            Grid::Cartesian {
                origin_lon_deg,
                origin_lat_deg,
                x0_m,
                y0_m,
                dx_m,
                dy_m,
                nx,
                ny,
            } => (
                1,
                vec![origin_lon_deg, origin_lat_deg, x0_m, y0_m, dx_m, dy_m],
                nx,
                ny,
            ),
        };
        let mut b = kind.to_le_bytes().to_vec();
        for p in params {
            b.extend_from_slice(&p.to_le_bytes());
        }
        b.extend_from_slice(&nx.to_le_bytes());
        b.extend_from_slice(&ny.to_le_bytes());
        b
    }

    /// The grid's id, a header's `grid_id`: FNV-1a 64 of [`Grid::wire_bytes`].
    pub fn id(&self) -> u64 {
        crate::limits::fnv1a64(&self.wire_bytes())
    }

    /// Number of columns and rows.
    pub fn shape(&self) -> (u32, u32) {
        match *self {
            Grid::LonLat { nx, ny, .. } | Grid::Cartesian { nx, ny, .. } => (nx, ny),
        }
    }

    /// Number of points (`nx * ny`).
    pub fn len(&self) -> usize {
        let (nx, ny) = self.shape();
        nx as usize * ny as usize
    }

    /// True when the grid has no points (never valid on the wire).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Checks sizes, finiteness and positive spacing.
    pub fn validate(&self) -> Result<(), ValidationError> {
        let (nx, ny) = self.shape();
        let points = u64::from(nx) * u64::from(ny);
        if points == 0 || points > MAX_GRID_POINTS {
            return Err(ValidationError::GridSize {
                nx,
                ny,
                max: MAX_GRID_POINTS,
            });
        }
        let numbers: [(&'static str, f64); 6] = match *self {
            Grid::LonLat {
                lon0_deg,
                lat0_deg,
                dlon_deg,
                dlat_deg,
                ..
            } => [
                ("lon0_deg", lon0_deg),
                ("lat0_deg", lat0_deg),
                ("dlon_deg", dlon_deg),
                ("dlat_deg", dlat_deg),
                ("dlon_deg", dlon_deg),
                ("dlat_deg", dlat_deg),
            ],
            Grid::Cartesian {
                origin_lon_deg,
                origin_lat_deg,
                x0_m,
                y0_m,
                dx_m,
                dy_m,
                ..
            } => [
                ("origin_lon_deg", origin_lon_deg),
                ("origin_lat_deg", origin_lat_deg),
                ("x0_m", x0_m),
                ("y0_m", y0_m),
                ("dx_m", dx_m),
                ("dy_m", dy_m),
            ],
        };
        for (name, v) in numbers {
            if !v.is_finite() {
                return Err(ValidationError::GridParameter {
                    name,
                    value: v,
                    reason: "must be finite",
                });
            }
        }
        // The last two entries are always the spacings.
        for (name, v) in &numbers[4..] {
            if *v <= 0.0 {
                return Err(ValidationError::GridParameter {
                    name,
                    value: *v,
                    reason: "spacing must be > 0",
                });
            }
        }
        let lat = match *self {
            Grid::LonLat {
                lat0_deg, dlat_deg, ..
            } => [lat0_deg, lat0_deg + dlat_deg * f64::from(ny - 1)],
            Grid::Cartesian { origin_lat_deg, .. } => [origin_lat_deg, origin_lat_deg],
        };
        for l in lat {
            if !(-90.0..=90.0).contains(&l) {
                return Err(ValidationError::GridParameter {
                    name: "latitude",
                    value: l,
                    reason: "grid latitudes must lie in [-90, 90] degrees",
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bohai() -> Grid {
        Grid::LonLat {
            lon0_deg: 117.504_166_666_667,
            lat0_deg: 37.004_166_666_667,
            dlon_deg: 1.0 / 120.0,
            dlat_deg: 1.0 / 120.0,
            nx: 600,
            ny: 480,
        }
    }

    #[test]
    fn bohai_grid_is_valid() {
        assert_eq!(bohai().len(), 288_000);
        bohai().validate().unwrap();
    }

    #[test]
    fn bad_grids_are_rejected_with_the_reason() {
        let mut g = bohai();
        if let Grid::LonLat { dlon_deg, .. } = &mut g {
            *dlon_deg = 0.0;
        }
        assert!(matches!(
            g.validate(),
            Err(ValidationError::GridParameter {
                name: "dlon_deg",
                ..
            })
        ));
        let g = Grid::Cartesian {
            origin_lon_deg: 121.0,
            origin_lat_deg: 40.0,
            x0_m: 0.0,
            y0_m: 0.0,
            dx_m: 1.0,
            dy_m: f64::NAN,
            nx: 2,
            ny: 2,
        };
        assert!(matches!(
            g.validate(),
            Err(ValidationError::GridParameter { name: "dy_m", .. })
        ));
        let g = Grid::Cartesian {
            origin_lon_deg: 121.0,
            origin_lat_deg: 40.0,
            x0_m: 0.0,
            y0_m: 0.0,
            dx_m: 1.0,
            dy_m: 1.0,
            nx: 1 << 13,
            ny: 1 << 13,
        };
        assert!(matches!(
            g.validate(),
            Err(ValidationError::GridSize { .. })
        ));
    }
}
