//! SPH forms of the momentum equation's internal terms (PHYSICS.md §2):
//!
//! - velocity gradient (∇V)_i = Σ_j (m_j/M_j)(V_j − V_i) ⊗ ∇_i W_ij;
//! - internal stress divergence in the symmetric, momentum-conserving form
//!   dV_i/dt|int = Σ_j m_j (S_i/M_i² + S_j/M_j²) · ∇_i W_ij, with S = N h σ (N/m).
//!
//! Kernel values and gradients are evaluated once per pair (in the neighbour list); particle i
//! receives +m_j a_ij and j receives −m_i a_ij exactly, so Σ m_k dV_k/dt = 0 up to the round-off
//! of the sums.

use rayon::prelude::*;

use crate::sph::{PairList, Particles};

/// Velocity gradient [∂u/∂x, ∂u/∂y, ∂v/∂x, ∂v/∂y] of every particle, 1/s, given each
/// particle's volume `vol` = m/M (m²).
pub fn velocity_gradient(p: &Particles, pairs: &PairList, vol: &[f64], out: &mut Vec<[f64; 4]>) {
    out.resize(p.len(), [0.0; 4]);
    out.par_iter_mut()
        .enumerate()
        .with_min_len(1024)
        .for_each(|(k, g)| {
            let (xk, yk, uk, vk) = (p.x[k], p.y[k], p.u[k], p.v[k]);
            *g = pairs.sum_of(k, |pair, o| {
                let (gx, gy) = (pair.f * (xk - p.x[o]), pair.f * (yk - p.y[o]));
                let (du, dv) = (vol[o] * (p.u[o] - uk), vol[o] * (p.v[o] - vk));
                [du * gx, du * gy, dv * gx, dv * gy]
            });
        });
}

/// S/M² = N h σ/M² of one particle, N m³/kg².
#[inline]
pub fn stress_over_m2(conc: f64, thickness: f64, dens: f64, stress: [f64; 3]) -> [f64; 3] {
    let c = conc * thickness / (dens * dens);
    [c * stress[0], c * stress[1], c * stress[2]]
}

/// Acceleration from the internal stress of every particle, m/s², given S/M² per particle
/// ([`stress_over_m2`]).
///
/// Each particle gathers over its pairs; the pair term t = (S_i/M_i² + S_j/M_j²) is formed
/// with the same two operands on both sides (IEEE addition commutes) and the gradients
/// F (r_i − r_j) and F (r_j − r_i) are exact negatives, so i receives exactly the opposite of
/// what j receives, per pair.
pub fn internal_acceleration(
    p: &Particles,
    pairs: &PairList,
    sm: &[[f64; 3]],
    out: &mut Vec<[f64; 2]>,
) {
    out.resize(p.len(), [0.0; 2]);
    out.par_iter_mut()
        .enumerate()
        .with_min_len(1024)
        .for_each(|(k, acc)| {
            let mine = sm[k];
            let (xk, yk) = (p.x[k], p.y[k]);
            *acc = pairs.sum_of(k, |pair, o| {
                let theirs = sm[o];
                let t = [
                    mine[0] + theirs[0],
                    mine[1] + theirs[1],
                    mine[2] + theirs[2],
                ];
                let m = p.mass[o];
                let (gx, gy) = (m * pair.f * (xk - p.x[o]), m * pair.f * (yk - p.y[o]));
                [t[0] * gx + t[2] * gy, t[2] * gx + t[1] * gy]
            });
        });
}
