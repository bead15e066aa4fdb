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
        let [sum] = pairs.sum_of(k, |pair, other| [mass[other] * pair.w]);
        *d = mass[k] * kernel.self_value(sml[k]) + sum;
    });
}

/// (N, h) of eq. 16-17 for mass density `m` and thickness `h`: N = M/(ρ_i h); where N would
/// exceed `n_max` it is capped and the thickness grows to M/(ρ_i N_max) (ridging: the particle
/// keeps that thickness).
#[inline]
fn capped(m: f64, h: f64, rho_ice: f64, n_max: f64) -> (f64, f64) {
    let n_free = m / (rho_ice * h);
    if n_free > n_max {
        (n_max, m / (rho_ice * n_max))
    } else {
        (n_free, h)
    }
}

/// The smoothing length after one update of eq. 7 in 2-D: h_i → h0_i (M0_i/M_i)^{1/2}, held
/// within [h0/r, h0·r] for r = `ratio_max` (an isolated particle would otherwise grow its
/// smoothing length without bound), and
/// relaxed toward that target by the factor `relax` per update (geometric mean:
/// h ← h^{1−θ} target^θ). θ = 1 is eq. 7 literally; at the edge of the ice cover M depends
/// on h strongly enough (d ln M/d ln h up to ≈ +6 for a corner particle) that the literal
/// lagged update oscillates with growing amplitude, while θ ≤ 0.25 is stable for
/// d ln M/d ln h < 14.
#[inline]
fn relaxed_sml(h: f64, h0: f64, m0: f64, m: f64, ratio_max: f64, relax: f64) -> f64 {
    let target = h0 * (m0 / m).sqrt().clamp(1.0 / ratio_max, ratio_max);
    let ratio = target / h;
    // powf is the slowest call of the step; the usual relaxations need only square roots.
    h * if relax == 1.0 {
        ratio
    } else if relax == 0.5 {
        ratio.sqrt()
    } else if relax == 0.25 {
        ratio.sqrt().sqrt()
    } else {
        ratio.powf(relax)
    }
}

/// The density stage in one pass per particle (each of these depends only on the particle's
/// own M once the pair sums are done): M (eq. 15), N and h (eq. 16-17), the smoothing length
/// (eq. 7, relaxed: `DynParams::sml_relaxation`) and the particle volume m/M into `vol`.
#[allow(clippy::too_many_arguments)] // the stage's constants, each a parameter
pub fn update<K: Kernel + ?Sized>(
    p: &mut Particles,
    pairs: &PairList,
    kernel: &K,
    rho_ice: f64,
    n_max: f64,
    ratio_max: f64,
    relax: f64,
    vol: &mut Vec<f64>,
) {
    vol.resize(p.len(), 0.0);
    let (mass, dens0, sml0) = (&p.mass, &p.dens0, &p.sml0);
    p.dens
        .par_iter_mut()
        .zip(p.conc.par_iter_mut())
        .zip(p.thickness.par_iter_mut())
        .zip(p.sml.par_iter_mut().zip(vol.par_iter_mut()))
        .enumerate()
        .with_min_len(1024)
        .for_each(|(k, (((d, n), h), (s, v)))| {
            let [sum] = pairs.sum_of(k, |pair, other| [mass[other] * pair.w]);
            let m = mass[k] * kernel.self_value(*s) + sum;
            *d = m;
            (*n, *h) = capped(m, *h, rho_ice, n_max);
            *s = relaxed_sml(*s, sml0[k], dens0[k], m, ratio_max, relax);
            *v = mass[k] / m;
        });
}

/// First density of freshly seeded particles: M with the seeding smoothing length, taken as
/// the M0 of eq. 7; concentration and thickness keep their seeded values.
pub fn initialise(p: &mut Particles, kernel: &dyn Kernel) {
    let pairs = PairList::build(&p.x, &p.y, &p.sml, kernel);
    mass_density(p, &pairs, kernel);
    p.dens0.clone_from(&p.dens);
}
