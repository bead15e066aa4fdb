//! SPH forms of the momentum equation's internal terms (PHYSICS.md §2):
//!
//! - velocity gradient (∇V)_i = Σ_j (m_j/M_j)(V_j − V_i) ⊗ ∇_i W_ij;
//! - internal stress divergence in the symmetric, momentum-conserving form
//!   dV_i/dt|int = Σ_j m_j (S_i/M_i² + S_j/M_j²) · ∇_i W_ij, with S = N h σ (N/m).
//!
//! The pair term of the force is computed once per pair; particle i receives +m_j a_ij and j
//! receives −m_i a_ij, so Σ m_k dV_k/dt = 0 up to round-off.

use rayon::prelude::*;

use crate::sph::{PairList, Particles};

/// Velocity gradient [∂u/∂x, ∂u/∂y, ∂v/∂x, ∂v/∂y] of every particle, 1/s.
pub fn velocity_gradient(p: &Particles, pairs: &PairList, out: &mut Vec<[f64; 4]>) {
    out.resize(p.len(), [0.0; 4]);
    out.par_iter_mut().enumerate().for_each(|(k, g)| {
        let mut a = [0.0; 4];
        pairs.for_each_of(k, |_, pair, o, sign| {
            let vol = p.mass[o] / p.dens[o];
            let (gx, gy) = (sign * pair.f * pair.dx, sign * pair.f * pair.dy);
            let (du, dv) = (p.u[o] - p.u[k], p.v[o] - p.v[k]);
            a[0] += vol * du * gx;
            a[1] += vol * du * gy;
            a[2] += vol * dv * gx;
            a[3] += vol * dv * gy;
        });
        *g = a;
    });
}

/// Acceleration from the internal stress of every particle, m/s²; `pair_terms` is scratch.
pub fn internal_acceleration(
    p: &Particles,
    pairs: &PairList,
    pair_terms: &mut Vec<[f64; 2]>,
    out: &mut Vec<[f64; 2]>,
) {
    // S/M² per particle, N m³/kg².
    let s_over_m2 = |k: usize| {
        let c = p.conc[k] * p.thickness[k] / (p.dens[k] * p.dens[k]);
        let s = p.stress[k];
        [c * s[0], c * s[1], c * s[2]]
    };
    pairs
        .pairs
        .par_iter()
        .map(|pair| {
            let (a, b) = (s_over_m2(pair.i as usize), s_over_m2(pair.j as usize));
            let t = [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
            let (gx, gy) = (pair.f * pair.dx, pair.f * pair.dy);
            [t[0] * gx + t[2] * gy, t[2] * gx + t[1] * gy]
        })
        .collect_into_vec(pair_terms);
    out.resize(p.len(), [0.0; 2]);
    let terms = &*pair_terms;
    out.par_iter_mut().enumerate().for_each(|(k, acc)| {
        let mut a = [0.0; 2];
        pairs.for_each_of(k, |q, _, o, sign| {
            let m = sign * p.mass[o];
            a[0] += m * terms[q][0];
            a[1] += m * terms[q][1];
        });
        *acc = a;
    });
}
