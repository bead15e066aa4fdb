//! Time-step limits of the explicit parts, computed every sub-step (PHYSICS.md §2):
//!
//! - **elastic**: the elastic wave c_e = √((K_b + G)/ρ_i) may cross at most one smoothing
//!   length: dt ≤ h_min/c_e;
//! - **viscous**: explicit viscosity ν = (η + ζ)/ρ_i needs dt ≤ h_min²/(8ν);
//! - **advection**: a particle may move at most a quarter smoothing length (and less than one
//!   coast cell) per sub-step: dt ≤ min(h_min/4, cell/2)/|V|_max.
//!
//! Water drag and Coriolis are implicit and do not limit the step; the drag time scale
//! ρ_i h/(ρ_w c_w |ΔV|) is reported for information. Every limit is multiplied by `cfl`.

use super::params::DynParams;
use crate::sph::Particles;

/// The limits of one sub-step, s (`f64::INFINITY` when a limit does not apply).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Elastic-wave limit.
    pub elastic: f64,
    /// Viscous limit.
    pub viscous: f64,
    /// Advection limit.
    pub advection: f64,
    /// Shortest water-drag time scale (not enforced: drag is implicit).
    pub drag_time_scale: f64,
}

impl Limits {
    /// The binding limit: its name and value (s).
    pub fn governing(&self) -> (&'static str, f64) {
        let mut best = ("elastic wave", self.elastic);
        if self.viscous < best.1 {
            best = ("viscous", self.viscous);
        }
        if self.advection < best.1 {
            best = ("advection", self.advection);
        }
        best
    }
}

/// The limits for the particles as they are; `coast_cell` is the mask cell size, if any.
pub fn limits(p: &DynParams, particles: &Particles, coast_cell: Option<f64>) -> Limits {
    let n = particles.len();
    let ranges = crate::sph::sweep::ranges(n);
    let (sml, shape, u, v) = (&particles.sml, &particles.shape, &particles.u, &particles.v);
    let (h_min, v2_max) = crate::sph::sweep::reduce_pieces(
        ranges,
        || (f64::INFINITY, 0.0),
        |r| {
            r.fold((f64::INFINITY, 0.0f64), |(h, w), k| {
                // The kernel's shorter axis (h itself for a round kernel).
                let short = sml[k] * crate::sph::shape::axes(shape[k]).0;
                (h.min(short), w.max(u[k] * u[k] + v[k] * v[k]))
            })
        },
        |a, b| (a.0.min(b.0), a.1.max(b.1)),
    );
    let v_max = v2_max.sqrt();
    let wave = ((p.bulk_modulus + p.shear_modulus) / p.rho_ice).sqrt();
    let nu = (p.shear_viscosity + p.bulk_viscosity) / p.rho_ice;
    let reach = (0.25 * h_min).min(coast_cell.map_or(f64::INFINITY, |c| 0.5 * c));
    let lim = |x: f64| {
        if x.is_finite() {
            p.cfl * x
        } else {
            f64::INFINITY
        }
    };
    Limits {
        elastic: lim(if wave > 0.0 {
            h_min / wave
        } else {
            f64::INFINITY
        }),
        viscous: lim(if nu > 0.0 {
            h_min * h_min / (8.0 * nu)
        } else {
            f64::INFINITY
        }),
        advection: lim(if v_max > 0.0 {
            reach / v_max
        } else {
            f64::INFINITY
        }),
        drag_time_scale: f64::INFINITY,
    }
}
