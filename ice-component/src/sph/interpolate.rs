//! SPH interpolation of particle fields onto a regular grid (eq. 2 and 15), for output (the
//! ice→ocean feedback is a conservative deposit instead, `coupling::regrid::Deposit`):
//!
//! - ice mass per unit area M(r) = Σ_j m_j W(r − r_j, h_j) (eq. 15), kg/m²;
//! - concentration N(r) = Σ_j (m_j/M_j) N_j W (eq. 2), capped at `n_max` (where particles are
//!   irregularly packed — against a coast, in a ridge — Σ (m_j/M_j) W departs from 1 by a few
//!   per cent and the sum alone could exceed N_max);
//! - thickness and velocity as Shepard-normalised averages Σ (m_j/M_j) f_j W / Σ (m_j/M_j) W,
//!   defined where the ice cover is (that sum ≥ `min_cover`), `None` elsewhere.
//!
//! Near a coast part of a node's kernel lies on land, where no particle is, and the sums of M
//! and N miss that share: a uniform cover would read short by the land fraction Γ (a quarter at
//! half a smoothing length from a straight coast). [`project_with_coast`] divides them by the
//! ice's share 1 − Γ the caller gives for each node, as the model's own density does
//! ([`crate::dynamics::wall`]: the land counts as ice in the local state); the Shepard averages
//! need no correction. N's weights m_j/M_j take the particles' M as it is: if it is a bare sum
//! (truncated itself), N is left undivided.

use rayon::prelude::*;

use super::kernel::Kernel;
use super::neighbours::CellList;
use super::particles::Particles;
use super::shape;

/// A regular grid in local metres: node (i, j) at (x0 + i dx, y0 + j dy), row-major from the south.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Grid2 {
    /// West node, m.
    pub x0: f64,
    /// South node, m.
    pub y0: f64,
    /// Spacing east, m.
    pub dx: f64,
    /// Spacing north, m.
    pub dy: f64,
    /// Nodes east.
    pub nx: usize,
    /// Nodes north.
    pub ny: usize,
}

impl Grid2 {
    /// Position of node (i, j).
    pub fn node(&self, i: usize, j: usize) -> (f64, f64) {
        (self.x0 + i as f64 * self.dx, self.y0 + j as f64 * self.dy)
    }
}

/// Particle fields on a grid (row-major, index j·nx + i).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gridded {
    /// The grid.
    pub grid: Grid2,
    /// Ice mass per unit area, kg/m².
    pub mass: Vec<f64>,
    /// Concentration, 0-1.
    pub conc: Vec<f64>,
    /// Thickness, m.
    pub thickness: Vec<Option<f64>>,
    /// Velocity east, m/s.
    pub u: Vec<Option<f64>>,
    /// Velocity north, m/s.
    pub v: Vec<Option<f64>>,
}

/// Projects the particles onto `grid`, with no coast (every node's kernel wholly at sea).
pub fn project(
    p: &Particles,
    kernel: &dyn Kernel,
    grid: Grid2,
    min_cover: f64,
    n_max: f64,
) -> Gridded {
    project_with_coast(p, kernel, grid, min_cover, n_max, &|_, _, _| 1.0, false)
}

/// W of particle `k`'s kernel at separation (dx, dy) from it, zero beyond its support: round
/// kernels by W(r, h), shaped ones ([`crate::sph::shape`]) by their tensor.
#[inline]
pub fn weight(p: &Particles, kernel: &dyn Kernel, k: usize, dx: f64, dy: f64) -> f64 {
    let s = p.shape[k];
    if s == shape::ROUND {
        let r2 = dx * dx + dy * dy;
        let reach = kernel.support() * p.sml[k];
        if r2 < reach * reach {
            kernel.value_and_factor(r2, p.sml[k]).0
        } else {
            0.0
        }
    } else {
        shape::value_and_gradient(kernel, dx, dy, shape::tensor(p.sml[k], s)).0
    }
}

/// The farthest any particle's kernel reaches, in units of the support (m).
pub fn longest_reach(p: &Particles) -> f64 {
    (0..p.len())
        .map(|k| shape::reach_length(p.sml[k], p.shape[k]))
        .fold(0.0, f64::max)
}

/// Projects the particles onto `grid`; `ice_share(x, y, H)` is the share of a kernel of
/// smoothing tensor H ([h_xx, h_xy, h_yy], m; h I for a round kernel) centred on the node
/// (x, y) that lies at sea (1 away from land, and where
/// the node itself is on land if the caller wants it left as summed). M and N at each node are
/// divided by it, with H the Shepard average of the smoothing tensors of the particles that
/// reach the node; N, and the weight sum that decides whether the ice covers the node, only if
/// `volumes_have_land` (the particles' M = m/volume was summed with the land's share, as the
/// model's density stage does; a bare sum is short near the coast by the particle's own share,
/// which already offsets the node's).
pub fn project_with_coast(
    p: &Particles,
    kernel: &dyn Kernel,
    grid: Grid2,
    min_cover: f64,
    n_max: f64,
    ice_share: &(dyn Fn(f64, f64, [f64; 3]) -> f64 + Sync),
    volumes_have_land: bool,
) -> Gridded {
    let cells = CellList::build(&p.x, &p.y, kernel.support() * longest_reach(p));
    // Per node: the sums [M, N, Σ vol, Σ vol h_thick, Σ vol u, Σ vol v] and the weight that
    // decides the cover.
    let rows: Vec<Vec<([f64; 6], f64)>> = (0..grid.ny)
        .into_par_iter()
        .map(|j| {
            (0..grid.nx)
                .map(|i| {
                    let (gx, gy) = grid.node(i, j);
                    let mut acc = [0.0; 6];
                    if p.is_empty() {
                        return (acc, 0.0);
                    }
                    let mut sml = [0.0; 3];
                    cells.for_each_near(gx, gy, |k| {
                        let w = weight(p, kernel, k, gx - p.x[k], gy - p.y[k]);
                        if w > 0.0 {
                            let vol = p.mass[k] / p.dens[k] * w;
                            acc[0] += p.mass[k] * w;
                            acc[1] += vol * p.conc[k];
                            acc[2] += vol;
                            acc[3] += vol * p.thickness[k];
                            acc[4] += vol * p.u[k];
                            acc[5] += vol * p.v[k];
                            let hm = shape::tensor(p.sml[k], p.shape[k]);
                            for (a, b) in sml.iter_mut().zip(hm) {
                                *a += vol * b;
                            }
                        }
                    });
                    let mut cover = acc[2];
                    let share = if acc[2] > 0.0 {
                        ice_share(gx, gy, sml.map(|v| v / acc[2]))
                    } else {
                        1.0
                    };
                    if share < 1.0 {
                        acc[0] /= share;
                        if volumes_have_land {
                            acc[1] /= share;
                            cover /= share;
                        }
                    }
                    (acc, cover)
                })
                .collect()
        })
        .collect();
    let mut g = Gridded {
        grid,
        mass: Vec::with_capacity(grid.nx * grid.ny),
        conc: Vec::with_capacity(grid.nx * grid.ny),
        thickness: Vec::with_capacity(grid.nx * grid.ny),
        u: Vec::with_capacity(grid.nx * grid.ny),
        v: Vec::with_capacity(grid.nx * grid.ny),
    };
    for (a, cover) in rows.into_iter().flatten() {
        g.mass.push(a[0]);
        g.conc.push(a[1].min(n_max));
        let covered = cover >= min_cover;
        g.thickness.push(covered.then(|| a[3] / a[2]));
        g.u.push(covered.then(|| a[4] / a[2]));
        g.v.push(covered.then(|| a[5] / a[2]));
    }
    g
}

/// Shepard-normalised SPH averages Σ (m_j/M_j) f_j W / Σ (m_j/M_j) W of per-particle values
/// `f` on `grid`, `None` where that weight sum is below `min_cover` (no ice).
pub fn project_values(
    p: &Particles,
    kernel: &dyn Kernel,
    grid: Grid2,
    min_cover: f64,
    f: &[f64],
) -> Vec<Option<f64>> {
    if p.is_empty() {
        return vec![None; grid.nx * grid.ny];
    }
    let cells = CellList::build(&p.x, &p.y, kernel.support() * longest_reach(p));
    (0..grid.ny)
        .into_par_iter()
        .flat_map_iter(|j| {
            let cells = &cells;
            (0..grid.nx).map(move |i| {
                let (gx, gy) = grid.node(i, j);
                let (mut wsum, mut fsum) = (0.0, 0.0);
                cells.for_each_near(gx, gy, |k| {
                    let w = weight(p, kernel, k, gx - p.x[k], gy - p.y[k]);
                    if w > 0.0 {
                        let w = w * p.mass[k] / p.dens[k];
                        wsum += w;
                        fsum += w * f[k];
                    }
                });
                (wsum >= min_cover).then(|| fsum / wsum)
            })
        })
        .collect()
}
