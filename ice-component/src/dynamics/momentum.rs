//! SPH forms of the momentum equation's internal terms (PHYSICS.md §2):
//!
//! - velocity gradient (∇V)_i = Σ_j (m_j/M_j)(V_j − V_i) ⊗ ∇_i W_ij;
//! - internal stress divergence in the symmetric, momentum-conserving form
//!   dV_i/dt|int = Σ_j m_j (S_i/M_i² + S_j/M_j²) · ∇_i W_ij, with S = N h σ (N/m).
//!
//! Kernel values and gradients are evaluated once per pair (in the neighbour list) and each
//! pair's interaction is computed once for both particles ([`crate::sph::sweep`]): particle i
//! receives +m_j b_ij and j receives −m_i b_ij, so Σ m_k dV_k/dt = 0 up to the round-off of
//! the products and sums.

use std::ops::Range;

use crate::sph::{PairList, Particles, sweep};

/// Velocities of the particles: what the velocity gradient reads besides the pairs' kernel
/// gradients (a view, so the stress arrays of the same particle set can be written in the
/// same pass).
#[derive(Clone, Copy, Debug)]
pub struct Kinematics<'a> {
    /// Velocities, m/s.
    pub u: &'a [f64],
    /// Velocities, m/s.
    pub v: &'a [f64],
}

/// The velocity-gradient terms [∂u/∂x, ∂u/∂y, ∂v/∂x, ∂v/∂y] (1/s) of pair q = (i, j): (for i,
/// for j). With ΔV = V_j − V_i and g = ∇_i W_ij, i receives vol_j ΔV ⊗ g and j receives
/// vol_i (−ΔV) ⊗ (−g), the same product scaled by vol_i.
#[inline(always)]
fn gradient_terms(p: Kinematics, pairs: &PairList, vol: &[f64], q: usize) -> ([f64; 4], [f64; 4]) {
    let (i, j) = (pairs.i[q] as usize, pairs.j[q] as usize);
    let (gx, gy) = (pairs.gx[q], pairs.gy[q]);
    let (du, dv) = (p.u[j] - p.u[i], p.v[j] - p.v[i]);
    let b = [du * gx, du * gy, dv * gx, dv * gy];
    let (vi, vj) = (vol[i], vol[j]);
    (
        [vj * b[0], vj * b[1], vj * b[2], vj * b[3]],
        [vi * b[0], vi * b[1], vi * b[2], vi * b[3]],
    )
}

/// Sweeps the velocity gradients of the particles `r` given each particle's volume `vol` =
/// m/M (m²), calling `finish(o, k, gradient)` for each k = `r.start + o` of `r` in order as
/// soon as its gradient is complete (so the stress update can follow in the same pass). `acc` is scratch of
/// `r.len()` entries.
pub fn velocity_gradient_sweep(
    p: Kinematics,
    pairs: &PairList,
    vol: &[f64],
    r: Range<usize>,
    acc: &mut [[f64; 4]],
    finish: impl FnMut(usize, usize, [f64; 4]),
) {
    sweep::sweep(
        pairs,
        r,
        acc,
        |q, _| gradient_terms(p, pairs, vol, q).1,
        |q| gradient_terms(p, pairs, vol, q),
        finish,
    );
}

/// S/M² = N h σ/M² of one particle, N m³/kg².
#[inline]
pub fn stress_over_m2(conc: f64, thickness: f64, dens: f64, stress: [f64; 3]) -> [f64; 3] {
    let c = conc * thickness / (dens * dens);
    [c * stress[0], c * stress[1], c * stress[2]]
}

/// The internal accelerations (m/s²) of pair q = (i, j) given S/M² per particle: (for i,
/// for j). The pair term t = S_i/M_i² + S_j/M_j² − Π_ij I and b = t · ∇_i W_ij are formed
/// once; i receives m_j b and j receives −m_i b. Π_ij is Monaghan's (1992) artificial
/// viscosity, acting only between approaching particles: Π = −`av` μ/M̄ with
/// μ = h̄ (V_i − V_j)·(r_i − r_j)/(r² + 0.01 h̄²) and `av` = α c (m/s; 0: none).
#[inline(always)]
fn force_terms(
    p: &Particles,
    pairs: &PairList,
    sm: &[[f64; 3]],
    av: f64,
    q: usize,
) -> ([f64; 2], [f64; 2]) {
    let (i, j) = (pairs.i[q] as usize, pairs.j[q] as usize);
    let (si, sj) = (sm[i], sm[j]);
    let (rx, ry) = (p.x[i] - p.x[j], p.y[i] - p.y[j]);
    let vr = (p.u[i] - p.u[j]) * rx + (p.v[i] - p.v[j]) * ry;
    // Π enters as a pressure, so with tension positive it is subtracted from the diagonal.
    let pi = if av > 0.0 && vr < 0.0 {
        let h = 0.5 * (p.sml[i] + p.sml[j]);
        let mu = h * vr / (rx * rx + ry * ry + 0.01 * h * h);
        -av * mu / (0.5 * (p.dens[i] + p.dens[j]))
    } else {
        0.0
    };
    let t = [si[0] + sj[0] - pi, si[1] + sj[1] - pi, si[2] + sj[2]];
    let (gx, gy) = (pairs.gx[q], pairs.gy[q]);
    let b = [t[0] * gx + t[2] * gy, t[2] * gx + t[1] * gy];
    let (mi, mj) = (p.mass[i], p.mass[j]);
    ([mj * b[0], mj * b[1]], [-mi * b[0], -mi * b[1]])
}

/// Acceleration from the internal stress of every particle, m/s², given S/M² per particle
/// ([`stress_over_m2`]) and artificial viscosity `av` = α c (m/s, 0: none; [`force_terms`]);
/// `scratch` is work space kept between calls.
pub fn internal_acceleration(
    p: &Particles,
    pairs: &PairList,
    sm: &[[f64; 3]],
    av: f64,
    out: &mut Vec<[f64; 2]>,
    scratch: &mut Vec<[f64; 2]>,
) {
    let n = p.len();
    out.resize(n, [0.0; 2]);
    scratch.resize(n, [0.0; 2]);
    let ranges = sweep::ranges(n);
    let pieces: Vec<_> = ranges
        .iter()
        .cloned()
        .zip(sweep::split(out, &ranges))
        .zip(sweep::split(scratch, &ranges))
        .collect();
    sweep::sum_pieces(pieces, |((r, out), acc)| {
        sweep::sweep(
            pairs,
            r,
            acc,
            |q, _| force_terms(p, pairs, sm, av, q).1,
            |q| force_terms(p, pairs, sm, av, q),
            |o, _, a| out[o] = a,
        );
        0
    });
}
