//! Grids of the forcing processes: a lon/lat grid covering a box at a reanalysis-like spacing,
//! the geographic position of every node of any wire grid, and the area of every cell.

use interfaces::Grid;
use interfaces::grid::{EARTH_RADIUS_M, MAX_GRID_POINTS};
use thiserror::Error;

/// Why [`covering_grid`] refused its arguments.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum GridError {
    /// An argument is not finite, out of range or out of order.
    #[error("grid argument {name} = {value}: {allowed}")]
    Argument {
        /// Argument name (`west`, `east`, `south`, `north`, `spacing_deg`).
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: String,
    },
    /// The grid would have more nodes than a message may carry.
    #[error("a {nx} × {ny} grid has more than the {max} nodes a message may carry")]
    TooManyPoints {
        /// Columns.
        nx: u64,
        /// Rows.
        ny: u64,
        /// [`MAX_GRID_POINTS`].
        max: u64,
    },
}

/// First and count of the multiples of `d` whose hull contains `[lo, hi]`, with the node
/// positions computed as a consumer does (`first + i × d`).
fn covering_nodes(lo: f64, hi: f64, d: f64) -> (f64, u64) {
    let mut i0 = (lo / d).floor();
    // Correct a quotient rounded across an integer.
    if i0 * d > lo {
        i0 -= 1.0;
    }
    if (i0 + 1.0) * d <= lo {
        i0 += 1.0;
    }
    let first = i0 * d;
    let mut n = ((hi - first) / d).ceil().max(0.0) as u64 + 1;
    while n > 1 && first + (n - 2) as f64 * d >= hi {
        n -= 1;
    }
    while first + (n - 1) as f64 * d < hi {
        n += 1;
    }
    (first, n)
}

/// A [`Grid::LonLat`] whose nodes are multiples of `spacing_deg` (as reanalyses come, e.g.
/// 0.25°) and whose node hull contains the box `[west, east] × [south, north]` (degrees east and
/// north): `lon0 = floor(west/Δ)·Δ`, the last node `lon0 + (nx−1)·Δ ≥ east`, the same in
/// latitude. Bilinear interpolation from it is then defined everywhere in the box.
///
/// Requires finite values, `-180 ≤ west < east ≤ 360`, `-90 ≤ south < north ≤ 90`,
/// `0 < spacing_deg ≤ 10`, nodes within [-90, 90] in latitude, and at most
/// [`MAX_GRID_POINTS`] nodes.
pub fn covering_grid(
    west: f64,
    east: f64,
    south: f64,
    north: f64,
    spacing_deg: f64,
) -> Result<Grid, GridError> {
    let arg = |name, value, allowed: &str| GridError::Argument {
        name,
        value,
        allowed: allowed.to_owned(),
    };
    for (name, v) in [
        ("west", west),
        ("east", east),
        ("south", south),
        ("north", north),
        ("spacing_deg", spacing_deg),
    ] {
        if !v.is_finite() {
            return Err(arg(name, v, "must be finite"));
        }
    }
    if !(spacing_deg > 0.0 && spacing_deg <= 10.0) {
        return Err(arg(
            "spacing_deg",
            spacing_deg,
            "must lie in (0, 10] degrees",
        ));
    }
    if !(-180.0..=360.0).contains(&west) {
        return Err(arg("west", west, "must lie in [-180, 360] degrees east"));
    }
    if !(east > west && east <= 360.0) {
        return Err(arg(
            "east",
            east,
            &format!("must lie in ({west}, 360] degrees east (east of west)"),
        ));
    }
    if !(-90.0..=90.0).contains(&south) {
        return Err(arg("south", south, "must lie in [-90, 90] degrees north"));
    }
    if !(north > south && north <= 90.0) {
        return Err(arg(
            "north",
            north,
            &format!("must lie in ({south}, 90] degrees north (north of south)"),
        ));
    }
    let (lon0, nx) = covering_nodes(west, east, spacing_deg);
    let (lat0, ny) = covering_nodes(south, north, spacing_deg);
    if nx.saturating_mul(ny) > MAX_GRID_POINTS {
        return Err(GridError::TooManyPoints {
            nx,
            ny,
            max: MAX_GRID_POINTS,
        });
    }
    let lat_last = lat0 + (ny - 1) as f64 * spacing_deg;
    if lat0 < -90.0 {
        return Err(arg(
            "south",
            south,
            &format!("the covering node row {lat0}° lies south of the pole; move south north"),
        ));
    }
    if lat_last > 90.0 {
        return Err(arg(
            "north",
            north,
            &format!("the covering node row {lat_last}° lies north of the pole; move north south"),
        ));
    }
    Ok(Grid::LonLat {
        lon0_deg: lon0,
        lat0_deg: lat0,
        dlon_deg: spacing_deg,
        dlat_deg: spacing_deg,
        nx: nx as u32,
        ny: ny as u32,
    })
}

/// Longitude and latitude (degrees) of every node of `grid`, row-major south→north, west→east
/// (the wire order). A Cartesian grid is unprojected with the inverse of its equirectangular
/// projection (see [`Grid::Cartesian`]).
pub fn node_lon_lat(grid: &Grid) -> Vec<(f64, f64)> {
    let (nx, ny) = grid.shape();
    let mut out = Vec::with_capacity(grid.len());
    for j in 0..ny {
        for i in 0..nx {
            out.push(match *grid {
                Grid::LonLat {
                    lon0_deg,
                    lat0_deg,
                    dlon_deg,
                    dlat_deg,
                    ..
                } => (
                    lon0_deg + f64::from(i) * dlon_deg,
                    lat0_deg + f64::from(j) * dlat_deg,
                ),
                Grid::Cartesian {
                    origin_lon_deg,
                    origin_lat_deg,
                    x0_m,
                    y0_m,
                    dx_m,
                    dy_m,
                    ..
                } => {
                    let x = x0_m + f64::from(i) * dx_m;
                    let y = y0_m + f64::from(j) * dy_m;
                    let coslat = origin_lat_deg.to_radians().cos();
                    (
                        origin_lon_deg + (x / (EARTH_RADIUS_M * coslat)).to_degrees(),
                        origin_lat_deg + (y / EARTH_RADIUS_M).to_degrees(),
                    )
                }
            });
        }
    }
    out
}

/// Area of the cell of each node row, m², south→north (every cell of a row has the same area).
///
/// Lon/lat: the cell of node `(i, j)` spans half a spacing either side, so its area on the sphere
/// of radius R = [`EARTH_RADIUS_M`] is `R² Δλ (sin φ_n − sin φ_s)`, with the edges `φ ± Δφ/2`
/// clipped to the poles and Δλ in radians. Cartesian: `dx · dy`.
pub fn row_cell_areas_m2(grid: &Grid) -> Vec<f64> {
    let (_, ny) = grid.shape();
    match *grid {
        Grid::LonLat {
            lat0_deg,
            dlon_deg,
            dlat_deg,
            ..
        } => (0..ny)
            .map(|j| {
                let lat = lat0_deg + f64::from(j) * dlat_deg;
                let s = (lat - dlat_deg / 2.0).clamp(-90.0, 90.0).to_radians();
                let n = (lat + dlat_deg / 2.0).clamp(-90.0, 90.0).to_radians();
                EARTH_RADIUS_M * EARTH_RADIUS_M * dlon_deg.to_radians() * (n.sin() - s.sin())
            })
            .collect(),
        Grid::Cartesian { dx_m, dy_m, .. } => vec![dx_m * dy_m; ny as usize],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hull(g: &Grid) -> (f64, f64, f64, f64) {
        let Grid::LonLat {
            lon0_deg,
            lat0_deg,
            dlon_deg,
            dlat_deg,
            nx,
            ny,
        } = *g
        else {
            panic!("not lon/lat")
        };
        (
            lon0_deg,
            lon0_deg + f64::from(nx - 1) * dlon_deg,
            lat0_deg,
            lat0_deg + f64::from(ny - 1) * dlat_deg,
        )
    }

    #[test]
    fn covering_grid_contains_the_box_on_multiples_of_the_spacing() {
        for (w, e, s, n, d) in [
            (119.5, 122.6, 38.5, 41.2, 0.25),
            (121.0, 122.0, 40.0, 41.0, 0.25),
            (117.5, 122.5, 37.0, 41.0, 1.0 / 30.0),
            (121.01, 121.02, 40.49, 40.51, 0.25),
            (-10.3, 10.3, -5.1, 5.1, 0.1),
        ] {
            let g = covering_grid(w, e, s, n, d).unwrap();
            g.validate().unwrap();
            let (lo, hi, la, lb) = hull(&g);
            assert!(lo <= w && hi >= e && la <= s && lb >= n, "{g:?}");
            // Tight: one node fewer on either side would not cover.
            assert!(
                lo + d > w && hi - d < e && la + d > s && lb - d < n,
                "{g:?}"
            );
            // Nodes are multiples of the spacing.
            for x in [lo, la] {
                assert!(((x / d) - (x / d).round()).abs() < 1e-9, "{x}");
            }
        }
        let g = covering_grid(121.0, 122.0, 40.0, 41.0, 0.25).unwrap();
        assert_eq!(g.shape(), (5, 5));
    }

    #[test]
    fn covering_grid_refuses_bad_arguments_by_name() {
        let name = |r: Result<Grid, GridError>| match r {
            Err(GridError::Argument { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        assert_eq!(name(covering_grid(f64::NAN, 1.0, 0.0, 1.0, 0.25)), "west");
        assert_eq!(name(covering_grid(2.0, 1.0, 0.0, 1.0, 0.25)), "east");
        assert_eq!(name(covering_grid(0.0, 1.0, 1.0, 1.0, 0.25)), "north");
        assert_eq!(name(covering_grid(0.0, 1.0, -91.0, 1.0, 0.25)), "south");
        assert_eq!(name(covering_grid(0.0, 1.0, 0.0, 1.0, 0.0)), "spacing_deg");
        assert_eq!(name(covering_grid(0.0, 1.0, 0.0, 1.0, -1.0)), "spacing_deg");
        assert_eq!(name(covering_grid(0.0, 1.0, 89.5, 89.9, 0.7)), "north");
        assert!(matches!(
            covering_grid(-180.0, 180.0, -89.0, 89.0, 0.01),
            Err(GridError::TooManyPoints { .. })
        ));
        let e = covering_grid(2.0, 1.0, 0.0, 1.0, 0.25)
            .unwrap_err()
            .to_string();
        assert!(e.contains("east = 1") && e.contains("east of west"), "{e}");
    }

    #[test]
    fn cell_areas_sum_to_the_analytic_area_of_the_box() {
        // The cells of a lon/lat grid tile the box between the outer cell edges exactly.
        let g = covering_grid(121.0, 122.0, 40.0, 41.0, 0.25).unwrap();
        let (nx, _) = g.shape();
        let total: f64 = row_cell_areas_m2(&g).iter().sum::<f64>() * f64::from(nx);
        let r = EARTH_RADIUS_M;
        let exact = r
            * r
            * (1.25f64).to_radians()
            * ((41.125f64).to_radians().sin() - (39.875f64).to_radians().sin());
        assert!((total - exact).abs() <= 1e-9 * exact, "{total} {exact}");
    }

    #[test]
    fn cartesian_nodes_unproject_to_the_origin() {
        let g = seaice_tests::testkit::cartesian_grid(3, 2);
        let p = node_lon_lat(&g);
        assert_eq!(p.len(), 6);
        assert_eq!(p[0], (121.35, 40.5));
        // 1 km north is 1000/R rad.
        assert!((p[3].1 - 40.5 - (1000.0 / EARTH_RADIUS_M).to_degrees()).abs() < 1e-12);
    }
}
