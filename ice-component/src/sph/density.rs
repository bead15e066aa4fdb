//! Ice mass per unit area (eq. 15), concentration and thickness (eq. 16-17) and the variable
//! smoothing length (eq. 7).

use std::ops::Range;

use super::kernel::Kernel;
use super::neighbours::PairList;
use super::particles::Particles;
use super::sweep;

/// M_i = m_i W(0, h_i) + Σ_j m_j W(r_ij, h_ij), kg/m², into `p.dens`, from the kernel values
/// stored in `pairs` (summed in the order of [`crate::sph::sweep`], as the step does).
pub fn mass_density(p: &mut Particles, pairs: &PairList, kernel: &dyn Kernel) {
    let n = p.len();
    let ranges = sweep::ranges(n);
    let mut acc = vec![[0.0]; n];
    let (mass, sml) = (&p.mass, &p.sml);
    let pieces: Vec<_> = ranges
        .iter()
        .cloned()
        .zip(sweep::split(&mut p.dens, &ranges))
        .zip(sweep::split(&mut acc, &ranges))
        .collect();
    sweep::sum_pieces(pieces, |((r, dens), acc)| {
        mass_sweep(pairs, mass, r, acc, |o, k, sum| {
            dens[o] = mass[k] * kernel.self_value(sml[k]) + sum;
        });
        0
    });
}

/// Sweeps Σ_j m_j W_ij (the pair part of eq. 15) over the particles `r` with the kernel
/// values stored in `pairs`, calling `finish(o, k, sum)` for each k = `r.start + o` in order.
#[inline]
fn mass_sweep(
    pairs: &PairList,
    mass: &[f64],
    r: Range<usize>,
    acc: &mut [[f64; 1]],
    mut finish: impl FnMut(usize, usize, f64),
) {
    sweep::sweep(
        pairs,
        r,
        acc,
        |q, _| [mass[pairs.i[q] as usize] * pairs.w[q]],
        |q| {
            let (i, j, w) = (pairs.i[q] as usize, pairs.j[q] as usize, pairs.w[q]);
            ([mass[j] * w], [mass[i] * w])
        },
        |o, k, [sum]| finish(o, k, sum),
    );
}

/// (N, h) of eq. 16-17 for mass density `m` and thickness `h`: N = M/(ρ_i h); where N would
/// exceed `n_max` it is capped and the thickness grows (ridging: the particle keeps that
/// thickness). Only plastic convergence ridges: the thickness grows to M_u/(ρ_i N_max), with
/// M_u = M (1 + p_e/K_b) ≤ M the density the ice would have unloaded of its elastic
/// compression (p_e the mean elastic stress, < 0 in compression; `unload` = 1 + p_e/K_b,
/// 1 without elasticity). Ice held compressed elastically beyond N_max keeps N = N_max and its
/// thickness, and gives the compression back when unloaded.
#[inline]
fn capped(m: f64, h: f64, rho_ice: f64, n_max: f64, unload: f64) -> (f64, f64) {
    let n_free = m / (rho_ice * h);
    if n_free <= n_max {
        return (n_free, h);
    }
    let m_plastic = m * unload;
    let h = if m_plastic > rho_ice * n_max * h {
        m_plastic / (rho_ice * n_max)
    } else {
        h
    };
    (n_max, h)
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

/// The constants of the density stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DensityParams {
    /// Ice density ρ_i, kg/m³.
    pub rho_ice: f64,
    /// Largest concentration N_max.
    pub n_max: f64,
    /// Bound of h/h0 in eq. 7.
    pub sml_ratio_max: f64,
    /// Relaxation θ of eq. 7 per update.
    pub sml_relaxation: f64,
    /// Elastic bulk modulus K_b, Pa, for the unloaded density of the ridging rule (0: no
    /// elasticity, every compression beyond N_max ridges).
    pub bulk_modulus: f64,
}

/// Work arrays of the density stage, kept between steps.
#[derive(Clone, Debug, Default)]
pub struct DensityScratch {
    sml: Vec<f64>,
    acc: Vec<[f64; 1]>,
}

/// One range's share of the density sweep's outputs.
struct Piece<'a> {
    r: Range<usize>,
    dens: &'a mut [f64],
    conc: &'a mut [f64],
    thickness: &'a mut [f64],
    sml: &'a mut [f64],
    vol: &'a mut [f64],
    acc: &'a mut [[f64; 1]],
}

/// The density stage in one sweep over the pairs, with the kernel values the neighbour stage
/// left: per particle M (eq. 15), N and h (eq. 16-17), the smoothing length (eq. 7, relaxed:
/// `DynParams::sml_relaxation`) and the particle volume m/M into `vol`. Each particle's own
/// quantities depend only on its own M, so they are set as soon as its sum is complete; the new
/// smoothing lengths take effect after the sweep.
///
/// `share` is the ice's share of each particle's kernel where part of it lies on land (empty:
/// no coast; [`crate::dynamics::wall::ice_share`]): the sum misses the rest, so M = sum/share.
/// Eq. 7's smoothing length follows the sum itself, as its reference M0 was taken
/// ([`initialise`]): it sets the resolution, which the land does not change.
pub fn update<K: Kernel + ?Sized>(
    p: &mut Particles,
    pairs: &PairList,
    kernel: &K,
    c: &DensityParams,
    share: &[f64],
    vol: &mut Vec<f64>,
    scratch: &mut DensityScratch,
) {
    let n = p.len();
    vol.resize(n, 0.0);
    scratch.sml.resize(n, 0.0);
    scratch.acc.resize(n, [0.0]);
    let ranges = sweep::ranges(n);
    let pieces: Vec<Piece> = ranges
        .iter()
        .cloned()
        .zip(sweep::split(&mut p.dens, &ranges))
        .zip(sweep::split(&mut p.conc, &ranges))
        .zip(sweep::split(&mut p.thickness, &ranges))
        .zip(sweep::split(&mut scratch.sml, &ranges))
        .zip(sweep::split(vol, &ranges))
        .zip(sweep::split(&mut scratch.acc, &ranges))
        .map(
            |((((((r, dens), conc), thickness), sml), vol), acc)| Piece {
                r,
                dens,
                conc,
                thickness,
                sml,
                vol,
                acc,
            },
        )
        .collect();
    let (mass, sml, sml0, dens0, elastic) = (&p.mass, &p.sml, &p.sml0, &p.dens0, &p.elastic);
    sweep::sum_pieces(pieces, |pc| {
        mass_sweep(pairs, mass, pc.r, pc.acc, |o, k, sum| {
            let raw = mass[k] * kernel.self_value(sml[k]) + sum;
            let m = match share.get(k) {
                Some(&s) if s < 1.0 => raw / s,
                _ => raw,
            };
            pc.dens[o] = m;
            // The elastic volumetric strain p_e/K_b, held within (−1, 0]: tension unloads to
            // nothing denser, and a strain near −1 would be a broken state, not a ridge.
            let unload = match elastic.get(k) {
                Some(e) if c.bulk_modulus > 0.0 => {
                    (1.0 + 0.5 * (e[0] + e[1]) / c.bulk_modulus).clamp(0.5, 1.0)
                }
                _ => 1.0,
            };
            (pc.conc[o], pc.thickness[o]) = capped(m, pc.thickness[o], c.rho_ice, c.n_max, unload);
            pc.sml[o] = relaxed_sml(
                sml[k],
                sml0[k],
                dens0[k],
                raw,
                c.sml_ratio_max,
                c.sml_relaxation,
            );
            pc.vol[o] = mass[k] / m;
        });
        0
    });
    std::mem::swap(&mut p.sml, &mut scratch.sml);
}

/// First density of freshly seeded particles: M with the seeding smoothing length, taken as
/// the M0 of eq. 7; concentration and thickness keep their seeded values.
pub fn initialise(p: &mut Particles, kernel: &dyn Kernel) {
    let pairs = PairList::build(&p.x, &p.y, &p.sml, kernel);
    mass_density(p, &pairs, kernel);
    p.dens0.clone_from(&p.dens);
}
