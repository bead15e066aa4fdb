//! Ice mass per unit area (eq. 15), concentration and thickness (eq. 16-17) and the variable
//! smoothing length (eq. 7).

use rayon::prelude::*;

use super::kernel::Kernel;
use super::neighbours::PairList;
use super::particles::Particles;

/// M_i = m_i W(0, h_i) + Σ_j m_j W(r_ij, h_ij), kg/m², into `p.dens`.
pub fn mass_density(p: &mut Particles, pairs: &PairList, kernel: &dyn Kernel) {
    let (mass, sml) = (&p.mass, &p.sml);
    p.dens.par_iter_mut().enumerate().for_each(|(k, d)| {
        let mut m = mass[k] * kernel.self_value(sml[k]);
        pairs.for_each_of(k, |_, pair, other, _| m += mass[other] * pair.w);
        *d = m;
    });
}

/// Eq. 16-17: N = M/(ρ_i h); where N would exceed `n_max` it is capped and the thickness grows
/// to M/(ρ_i N_max) (ridging: the particle keeps that thickness).
pub fn concentration_and_thickness(p: &mut Particles, rho_ice: f64, n_max: f64) {
    let dens = &p.dens;
    p.conc
        .par_iter_mut()
        .zip(p.thickness.par_iter_mut())
        .enumerate()
        .for_each(|(k, (n, h))| {
            let n_free = dens[k] / (rho_ice * *h);
            if n_free > n_max {
                *n = n_max;
                *h = dens[k] / (rho_ice * n_max);
            } else {
                *n = n_free;
            }
        });
}

/// Eq. 7 in 2-D: h_i → h0_i (M0_i/M_i)^{1/2}, held within [h0/r, h0·r] for r = `ratio_max`
/// (an isolated particle would otherwise grow its smoothing length without bound), and
/// relaxed toward that target by the factor `relax` per update (geometric mean:
/// h ← h^{1−θ} target^θ). θ = 1 is eq. 7 literally; at the edge of the ice cover M depends
/// on h strongly enough (d ln M/d ln h up to ≈ +6 for a corner particle) that the literal
/// lagged update oscillates with growing amplitude, while θ ≤ 0.25 is stable for
/// d ln M/d ln h < 14.
pub fn smoothing_length(p: &mut Particles, ratio_max: f64, relax: f64) {
    let (dens, dens0, sml0) = (&p.dens, &p.dens0, &p.sml0);
    p.sml.par_iter_mut().enumerate().for_each(|(k, h)| {
        let r = (dens0[k] / dens[k]).sqrt();
        let target = sml0[k] * r.clamp(1.0 / ratio_max, ratio_max);
        *h = if relax == 1.0 {
            target
        } else {
            *h * (target / *h).powf(relax)
        };
    });
}

/// First density of freshly seeded particles: M with the seeding smoothing length, taken as
/// the M0 of eq. 7; concentration and thickness keep their seeded values.
pub fn initialise(p: &mut Particles, kernel: &dyn Kernel) {
    let pairs = PairList::build(&p.x, &p.y, &p.sml, kernel);
    mass_density(p, &pairs, kernel);
    p.dens0.clone_from(&p.dens);
}
