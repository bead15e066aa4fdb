//! Wire grids ↔ the SPH plane.
//!
//! - **In**: a peer's regular lon/lat grid is a regular grid on the model's equirectangular
//!   plane ([`crate::dynamics::geo`]), so its fields become [`GridField`]s sampled bilinearly
//!   at the particles. For ocean fields only sea nodes (by the scene's mask) are used; land
//!   nodes next to the sea take the mean of their sea neighbours (a few passes of "creep
//!   fill"), so a particle at the coast between sea and land nodes gets sea values.
//! - **Out**: each particle's quantity is spread over the peer's grid nodes within its kernel
//!   support with weights W(r, h) normalised to 1 over the valid nodes (the nearest valid node
//!   when none is within reach): what a particle holds lands on the grid in full, so areas and
//!   area-integrated fluxes are conserved exactly in the plane's metric (the plane's cell area
//!   dx·dy differs from the sphere's by at most 2 % over the bay).

use interfaces::{FieldSet, Grid};

use crate::dynamics::forcing::GridField;
use crate::dynamics::geo::LocalProjection;
use crate::sph::Kernel;
use crate::sph::Particles;
use crate::sph::interpolate::Grid2;

/// Why a grid cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RegridError {
    /// A Cartesian grid about another origin than the ice's plane.
    #[error(
        "a Cartesian grid about ({lon}°, {lat}°) differs from the ice's plane about ({lon0}°, {lat0}°); send a lon/lat grid or use the ice's origin"
    )]
    OtherPlane {
        /// Grid origin.
        lon: f64,
        /// Grid origin.
        lat: f64,
        /// Ice origin.
        lon0: f64,
        /// Ice origin.
        lat0: f64,
    },
}

/// A peer's grid as the ice uses it.
#[derive(Clone, Debug, PartialEq)]
pub struct PeerGrid {
    /// As on the wire.
    pub wire: Grid,
    /// The nodes on the plane.
    pub plane: Grid2,
    /// Node longitudes/latitudes (row-major).
    pub lon_lat: Vec<(f64, f64)>,
    /// Nodes whose values are used and which receive feedback (sea nodes for the ocean).
    pub valid: Vec<bool>,
    /// Area of a cell on the plane, m².
    pub cell_area: f64,
}

impl PeerGrid {
    /// The grid on the plane of `proj`; `valid(lon, lat)` says which nodes count.
    pub fn new(
        wire: &Grid,
        proj: &LocalProjection,
        valid: &dyn Fn(f64, f64) -> bool,
    ) -> Result<PeerGrid, RegridError> {
        let plane = match *wire {
            Grid::LonLat {
                lon0_deg,
                lat0_deg,
                dlon_deg,
                dlat_deg,
                nx,
                ny,
            } => {
                let (x0, y0) = proj.forward(lon0_deg, lat0_deg);
                Grid2 {
                    x0,
                    y0,
                    dx: dlon_deg * proj.m_per_deg_lon(),
                    dy: dlat_deg * proj.m_per_deg_lat(),
                    nx: nx as usize,
                    ny: ny as usize,
                }
            }
            Grid::Cartesian {
                origin_lon_deg,
                origin_lat_deg,
                x0_m,
                y0_m,
                dx_m,
                dy_m,
                nx,
                ny,
            } => {
                if (origin_lon_deg - proj.lon0).abs() > 1e-9
                    || (origin_lat_deg - proj.lat0).abs() > 1e-9
                {
                    return Err(RegridError::OtherPlane {
                        lon: origin_lon_deg,
                        lat: origin_lat_deg,
                        lon0: proj.lon0,
                        lat0: proj.lat0,
                    });
                }
                Grid2 {
                    x0: x0_m,
                    y0: y0_m,
                    dx: dx_m,
                    dy: dy_m,
                    nx: nx as usize,
                    ny: ny as usize,
                }
            }
        };
        let mut lon_lat = Vec::with_capacity(plane.nx * plane.ny);
        for j in 0..plane.ny {
            for i in 0..plane.nx {
                let (x, y) = plane.node(i, j);
                lon_lat.push(proj.inverse(x, y));
            }
        }
        let valid = lon_lat.iter().map(|&(lo, la)| valid(lo, la)).collect();
        Ok(PeerGrid {
            wire: wire.clone(),
            cell_area: plane.dx * plane.dy,
            plane,
            lon_lat,
            valid,
        })
    }

    /// Field `name` of `set` as a bilinear field on the plane (None if the set lacks it).
    /// Invalid nodes are filled from valid neighbours (`fill_passes` passes).
    pub fn field(&self, set: &FieldSet, name: &str, fill_passes: usize) -> Option<GridField> {
        let f = set.get(name)?;
        let mut values = f.data.clone();
        let mut valid = self.valid.clone();
        let (nx, ny) = (self.plane.nx, self.plane.ny);
        for _ in 0..fill_passes {
            let before = valid.clone();
            let mut changed = false;
            for j in 0..ny {
                for i in 0..nx {
                    let k = j * nx + i;
                    if before[k] {
                        continue;
                    }
                    let (mut sum, mut n) = (0.0, 0);
                    for (di, dj) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                        let (ii, jj) = (i as i64 + di, j as i64 + dj);
                        if ii < 0 || jj < 0 || ii >= nx as i64 || jj >= ny as i64 {
                            continue;
                        }
                        let kk = jj as usize * nx + ii as usize;
                        if before[kk] {
                            sum += values[kk];
                            n += 1;
                        }
                    }
                    if n > 0 {
                        values[k] = sum / n as f64;
                        valid[k] = true;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        Some(GridField {
            grid: self.plane,
            values,
            valid,
        })
    }
}

/// Each particle's share of every grid node it reaches (weights summing to 1 per particle),
/// in particle order (compressed rows).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Deposit {
    /// Start of each particle's entries; `start[k]..start[k+1]`.
    pub start: Vec<usize>,
    /// Node index.
    pub node: Vec<u32>,
    /// Weight.
    pub weight: Vec<f64>,
    /// Area of a cell, m².
    pub cell_area: f64,
    /// Nodes of the grid.
    pub nodes: usize,
}

impl Deposit {
    /// The weights of `p` on `g` with `kernel`.
    pub fn new(p: &Particles, kernel: &dyn Kernel, g: &PeerGrid) -> Deposit {
        let gp = &g.plane;
        let support = kernel.support();
        let mut d = Deposit {
            start: Vec::with_capacity(p.len() + 1),
            cell_area: g.cell_area,
            nodes: gp.nx * gp.ny,
            ..Deposit::default()
        };
        d.start.push(0);
        for k in 0..p.len() {
            let (x, y) = (p.x[k], p.y[k]);
            let reach = support * crate::sph::shape::reach_length(p.sml[k], p.shape[k]);
            let i0 = ((x - reach - gp.x0) / gp.dx).ceil().max(0.0) as usize;
            let i1 = ((x + reach - gp.x0) / gp.dx)
                .floor()
                .min(gp.nx as f64 - 1.0);
            let j0 = ((y - reach - gp.y0) / gp.dy).ceil().max(0.0) as usize;
            let j1 = ((y + reach - gp.y0) / gp.dy)
                .floor()
                .min(gp.ny as f64 - 1.0);
            let first = d.node.len();
            let mut sum = 0.0;
            if i1 >= 0.0 && j1 >= 0.0 {
                for j in j0..=(j1 as usize) {
                    for i in i0..=(i1 as usize) {
                        let n = j * gp.nx + i;
                        if !g.valid[n] {
                            continue;
                        }
                        let (nx, ny) = gp.node(i, j);
                        let r2 = (nx - x).powi(2) + (ny - y).powi(2);
                        if r2 >= reach * reach {
                            continue;
                        }
                        let w = crate::sph::interpolate::weight(p, kernel, k, nx - x, ny - y);
                        if w > 0.0 {
                            d.node.push(n as u32);
                            d.weight.push(w);
                            sum += w;
                        }
                    }
                }
            }
            if sum > 0.0 {
                for w in &mut d.weight[first..] {
                    *w /= sum;
                }
            } else if let Some(n) = nearest_valid(g, x, y) {
                d.node.push(n as u32);
                d.weight.push(1.0);
            }
            d.start.push(d.node.len());
        }
        d
    }

    /// Σ_k w_kn q_k for every node n (in particle order, so the same bits every run).
    pub fn sum(&self, q: impl Fn(usize) -> f64) -> Vec<f64> {
        let mut out = vec![0.0; self.nodes];
        for k in 0..self.start.len().saturating_sub(1) {
            let v = q(k);
            for e in self.start[k]..self.start[k + 1] {
                out[self.node[e] as usize] += self.weight[e] * v;
            }
        }
        out
    }
}

/// The valid node nearest to (x, y) (lowest index on ties).
fn nearest_valid(g: &PeerGrid, x: f64, y: f64) -> Option<usize> {
    let gp = &g.plane;
    let mut best: Option<(f64, usize)> = None;
    for j in 0..gp.ny {
        for i in 0..gp.nx {
            let n = j * gp.nx + i;
            if !g.valid[n] {
                continue;
            }
            let (nx, ny) = gp.node(i, j);
            let r2 = (nx - x).powi(2) + (ny - y).powi(2);
            if best.is_none_or(|b| r2 < b.0) {
                best = Some((r2, n));
            }
        }
    }
    best.map(|b| b.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::kernel::Gaussian;

    #[test]
    fn deposit_conserves_what_particles_hold() {
        let proj = LocalProjection {
            lon0: 121.0,
            lat0: 40.0,
        };
        let wire = Grid::LonLat {
            lon0_deg: 120.5,
            lat0_deg: 39.5,
            dlon_deg: 1.0 / 30.0,
            dlat_deg: 1.0 / 30.0,
            nx: 30,
            ny: 30,
        };
        // Land west of 120.8°E.
        let g = PeerGrid::new(&wire, &proj, &|lon, _| lon > 120.8).unwrap();
        let mut p = Particles::default();
        for k in 0..50 {
            let (x, y) = proj.forward(120.6 + 0.016 * k as f64, 39.7 + 0.01 * k as f64);
            p.push(x, y, 1.0, 0.2, 0.9, 2000.0);
        }
        let d = Deposit::new(&p, &Gaussian::new(3.0), &g);
        let q: Vec<f64> = (0..p.len()).map(|k| 1.0 + k as f64).collect();
        let on_grid = d.sum(|k| q[k]);
        let total: f64 = on_grid.iter().sum();
        let want: f64 = q.iter().sum();
        assert!((total - want).abs() < 1e-12 * want, "{total} vs {want}");
        for (n, v) in on_grid.iter().enumerate() {
            if !g.valid[n] {
                assert_eq!(*v, 0.0, "land node {n} got {v}");
            }
        }
    }
}
