//! The coast as a wall the ice can lean on (issue 13): the land under each particle's kernel.
//!
//! **Method** (a semi-analytic wall: Kulasegaram et al. 2004, Ferrand et al. 2013; equivalent to
//! mirror particles, Libersky et al. 1993, and to Adami et al. 2012's dummy particles with the
//! fluid's own state). Near a coast, part of a particle's kernel lies on land, where there is no
//! ice to sum over. That truncation has two effects that a purely kinematic coast leaves in
//! place:
//! - the density sum (eq. 15) misses the land's share, so the concentration at the coast is
//!   short and the strength, ∝ exp(−C(1 − N)), far too low: the coastal ice compacts and ridges
//!   until the sum alone reaches N_max;
//! - the symmetric stress divergence of a uniform compressive stress no longer sums to zero: it
//!   pulls the particle *into* the coast, which then has to stop it kinematically.
//!
//! The land is treated as ice in the particle's own state, mirrored across the coast. For the
//! land fraction Γ_i = ∫_land W(r_i − r, h_i) dA and its gradient ∇Γ_i (summed over the mask's
//! land cells, see [`CoastWall::land_under_kernel`]), and the mirror across the mask's coasts,
//! which are cell faces and so axis-aligned:
//! - **density**: M_i = (Σ_j m_j W_ij)/(1 − Γ_i), Γ_i capped at [`GAMMA_MAX`];
//! - **velocity gradient**: the mirrored velocity adds [−2u ∂Γ/∂x, 0, 0, −2v ∂Γ/∂y], so ice
//!   moving toward the coast is compressed by it (free slip: the tangential part is mirrored
//!   unchanged);
//! - **stress divergence**: the mirrored stress adds 2 M (s_xx ∂Γ/∂x, s_yy ∂Γ/∂y) (s = S/M²),
//!   which for a uniform normal stress cancels the truncated sum's pull exactly and passes no
//!   shear (a free-slip wall). (Holding the particle's whole stress instead, shear included,
//!   was tried: it piles ice into the channel's corners, 2.3 m against 0.22 m.)
//! - **artificial viscosity** (an option, [`crate::dynamics::params::DynParams::coast_viscosity`]):
//!   the mirror's share of Monaghan's viscosity damps a particle's approach to the coast,
//!   implicitly ([`viscosity_step`]);
//! - **renormalisation**: the internal acceleration, pair sum and mirror term together, is
//!   divided by 1 − Γ_i (Ferrand et al. 2013's γ_i), so a stress that varies along the coast
//!   is felt in full, not by the ice's share of the kernel only ([`with_land`]).
//!
//! The kinematic coast of [`super::boundary`] stays as the backstop that keeps every particle at
//! sea.

use super::boundary::LandMask;
use crate::sph::Kernel;

/// Largest land fraction used in the density correction and the force's renormalisation (a
/// particle in a one-cell inlet can have most of its kernel on land; the mirror assumption
/// there would multiply its density and its force by more than 1/(1 − 0.75) = 4).
pub const GAMMA_MAX: f64 = 0.75;

/// The ice's share of a kernel with the fraction Γ on land, 1 − min(Γ, [`GAMMA_MAX`]): what the
/// density sum and the force are divided by.
#[inline]
pub fn ice_share(fraction: f64) -> f64 {
    1.0 - fraction.min(GAMMA_MAX)
}

/// The land under one particle's kernel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LandUnder {
    /// Γ = ∫_land W dA, the fraction of the kernel on land.
    pub fraction: f64,
    /// ∇Γ with respect to the particle's position, 1/m (points toward land).
    pub gradient: [f64; 2],
}

/// A land mask prepared for [`CoastWall::land_under_kernel`]: the distance from each cell to the
/// nearest land cell, so particles far from any coast are skipped at once.
#[derive(Clone, Debug, PartialEq)]
pub struct CoastWall {
    /// Distance (m) from each cell's centre to the nearest land cell's centre, along 8-connected
    /// paths (at most 8.3 % longer than the straight line); infinite for a mask with no land.
    distance: Vec<f64>,
}

/// Chamfer paths through 8-connected cells are at most this factor longer than the straight line.
const CHAMFER_EXCESS: f64 = 1.0824;

impl CoastWall {
    /// Prepares `mask` (two chamfer passes over its cells).
    pub fn new(mask: &LandMask) -> CoastWall {
        let (nx, ny) = (mask.nx, mask.ny);
        let (dx, dy) = (mask.dx, mask.dy);
        let dd = dx.hypot(dy);
        let mut d: Vec<f64> = mask
            .land
            .iter()
            .map(|&l| if l { 0.0 } else { f64::INFINITY })
            .collect();
        let idx = |i: usize, j: usize| j * nx + i;
        for j in 0..ny {
            for i in 0..nx {
                let mut v = d[idx(i, j)];
                if i > 0 {
                    v = v.min(d[idx(i - 1, j)] + dx);
                }
                if j > 0 {
                    v = v.min(d[idx(i, j - 1)] + dy);
                    if i > 0 {
                        v = v.min(d[idx(i - 1, j - 1)] + dd);
                    }
                    if i + 1 < nx {
                        v = v.min(d[idx(i + 1, j - 1)] + dd);
                    }
                }
                d[idx(i, j)] = v;
            }
        }
        for j in (0..ny).rev() {
            for i in (0..nx).rev() {
                let mut v = d[idx(i, j)];
                if i + 1 < nx {
                    v = v.min(d[idx(i + 1, j)] + dx);
                }
                if j + 1 < ny {
                    v = v.min(d[idx(i, j + 1)] + dy);
                    if i + 1 < nx {
                        v = v.min(d[idx(i + 1, j + 1)] + dd);
                    }
                    if i > 0 {
                        v = v.min(d[idx(i - 1, j + 1)] + dd);
                    }
                }
                d[idx(i, j)] = v;
            }
        }
        CoastWall { distance: d }
    }

    /// Γ and ∇Γ for a particle at (x, y) with smoothing length h: the kernel's integral over the
    /// land cells within its support, by the midpoint rule on each cell, each cell split into
    /// k × k parts with k = ⌈2 · cell / h⌉ so the parts are at most h/2 across (the rule's error
    /// is then below 1 % of the land's share). Zero far from land, and outside the mask (not
    /// land, [`LandMask::is_land`]).
    pub fn land_under_kernel<K: Kernel + ?Sized>(
        &self,
        mask: &LandMask,
        kernel: &K,
        x: f64,
        y: f64,
        h: f64,
    ) -> LandUnder {
        let reach = kernel.support() * h;
        self.land_under(mask, x, y, reach, h, |rx, ry| {
            let r2 = rx * rx + ry * ry;
            if r2 < reach * reach {
                let (w, f) = kernel.value_and_factor(r2, h);
                (w, f * rx, f * ry)
            } else {
                (0.0, 0.0, 0.0)
            }
        })
    }

    /// [`CoastWall::land_under_kernel`] for a kernel of smoothing tensor `hm`
    /// ([`crate::sph::shape`]; a round one, h I, is [`CoastWall::land_under_kernel`] itself): the
    /// parts are at most half the shorter axis across.
    pub fn land_under_tensor<K: Kernel + ?Sized>(
        &self,
        mask: &LandMask,
        kernel: &K,
        x: f64,
        y: f64,
        hm: [f64; 3],
    ) -> LandUnder {
        if hm[1] == 0.0 && hm[0] == hm[2] {
            return self.land_under_kernel(mask, kernel, x, y, hm[0]);
        }
        let (short, long) = crate::sph::shape::axes(hm);
        let reach = kernel.support() * long;
        self.land_under(mask, x, y, reach, short, |rx, ry| {
            let (w, g) = crate::sph::shape::value_and_gradient(kernel, rx, ry, hm);
            (w, g[0], g[1])
        })
    }

    /// The midpoint sums of [`CoastWall::land_under_kernel`] for a kernel reaching `reach` (m)
    /// whose shortest length is `h`, `eval(rx, ry)` = (W, ∂W/∂x, ∂W/∂y) at separation r (zero
    /// beyond the support).
    fn land_under(
        &self,
        mask: &LandMask,
        x: f64,
        y: f64,
        reach: f64,
        h: f64,
        eval: impl Fn(f64, f64) -> (f64, f64, f64),
    ) -> LandUnder {
        let mut out = LandUnder::default();
        let fi = (x - mask.x_west) / mask.dx;
        let fj = (y - mask.y_south) / mask.dy;
        if !(fi >= 0.0 && fj >= 0.0 && fi < mask.nx as f64 && fj < mask.ny as f64) {
            // Outside the mask: its land, if any, is still within reach of the box below.
        } else {
            let near = self.distance[fj as usize * mask.nx + fi as usize];
            let cell_diag = mask.dx.hypot(mask.dy);
            if near / CHAMFER_EXCESS > reach + cell_diag {
                return out;
            }
        }
        let i0 = ((x - reach - mask.x_west) / mask.dx).floor().max(0.0) as usize;
        let j0 = ((y - reach - mask.y_south) / mask.dy).floor().max(0.0) as usize;
        let i1 = (((x + reach - mask.x_west) / mask.dx).floor() + 1.0).min(mask.nx as f64);
        let j1 = (((y + reach - mask.y_south) / mask.dy).floor() + 1.0).min(mask.ny as f64);
        if i1 <= 0.0 || j1 <= 0.0 {
            return out;
        }
        let (i1, j1) = (i1 as usize, j1 as usize);
        let k = (2.0 * mask.dx.max(mask.dy) / h).ceil().max(1.0) as usize;
        let (sx, sy) = (mask.dx / k as f64, mask.dy / k as f64);
        let area = sx * sy;
        let (mut g, mut gx, mut gy) = (0.0, 0.0, 0.0);
        for j in j0..j1 {
            let row = &mask.land[j * mask.nx..(j + 1) * mask.nx];
            for (i, _) in row.iter().enumerate().take(i1).skip(i0).filter(|c| *c.1) {
                for b in 0..k {
                    let ry = y - (mask.y_south + j as f64 * mask.dy + (b as f64 + 0.5) * sy);
                    for a in 0..k {
                        let rx = x - (mask.x_west + i as f64 * mask.dx + (a as f64 + 0.5) * sx);
                        let (w, wx, wy) = eval(rx, ry);
                        g += w;
                        gx += wx;
                        gy += wy;
                    }
                }
            }
        }
        out.fraction = g * area;
        out.gradient = [gx * area, gy * area];
        out
    }
}

/// The mirror term of the velocity gradient [∂u/∂x, ∂u/∂y, ∂v/∂x, ∂v/∂y] (1/s) for velocity
/// `vel` and land gradient `grad` = ∇Γ (1/m). The mask's coasts are cell faces, so its mirrors are axis-aligned: the
/// land across an east or west face mirrors u, across a north or south face v, and the
/// mirrored velocity V_w − V = (−2u, 0) or (0, −2v) times ∇Γ gives [−2u ∂Γ/∂x, 0, 0, −2v ∂Γ/∂y]
/// (each face's land is what makes that component of ∇Γ).
#[inline]
pub fn velocity_gradient_term(vel: [f64; 2], grad: [f64; 2]) -> [f64; 4] {
    let [gx, gy] = grad;
    [-2.0 * vel[0] * gx, 0.0, 0.0, -2.0 * vel[1] * gy]
}

/// A particle's velocity after the mirror's artificial viscosity has acted for `dt` s
/// (backward Euler), for velocity `vel` (m/s) after the other forces of the sub-step, land
/// gradient `grad` = ∇Γ (1/m), ice share `share` = 1 − Γ ([`ice_share`]), smoothing length
/// `sml` (m), `av` = α_w α c (m/s; 0: none) and the forcing's driving stress `drive` (N/m²,
/// [`super::drag::driving_stress`]; only its direction counts).
///
/// Monaghan's viscosity acts between approaching particles as a pressure Π = −α c h̄ μ/M̄,
/// μ ≈ h̄ V_ij·r_ij/r², whose smooth limit is a bulk viscosity, Π ≈ −α c h ∇·V/M up to a
/// factor of order one (which the multiplier α_w takes up). The mask's coasts are cell faces:
/// the land across an east or west face mirrors u, across a north or south face v
/// ([`velocity_gradient_term`]), so the mirror's part of ∇·V from axis a is
/// D_a = −2 V_a ∂Γ/∂x_a, negative when the particle approaches that land. Then
/// Π_a = −α_w α c h D_a/M, and mirrored like the stress ([`acceleration_term`], axis by axis) and
/// divided by the ice's share like the rest of the internal force ([`with_land`]) it is the
/// acceleration −k_a V_a along that axis, with the rate k_a = 2 α_w α c h (∂Γ/∂x_a)²/(1 − Γ).
///
/// **Only where the forcing drives the ice onto that land**, k_a is scaled by the driving
/// stress τ_d's share along the axis, |τ_d,a|/|τ_d| ([`driven_share`]), and is zero where
/// the forcing points along the coast or off it. A particle squeezed between the pack and the coast is
/// driven onto it; one jostling toward a side coast the wind blows along is not, and there a
/// damping of the approach alone (the recession is free) ratchets the ice away from the coast:
/// in the pile-up channel, damping the side coasts too left the rows across the channel
/// 12.1 % apart at 10 m/s, against 6.7 % with the coast across the wind alone.
///
/// The rate is stiff: at a straight coast's face k dt reaches about 0.6 α_w α of a sub-step
/// with round kernels and 1.1 α_w α with ellipses of aspect 3, and no time-step limit covers
/// it (an explicit step above k dt = 1 would reverse the approach). So it is integrated
/// implicitly, like the water drag, after the sub-step's other forces (first-order operator
/// splitting): V_a ← V_a/(1 + k_a dt), the other component unchanged. The approach is slowed,
/// never reversed, whatever the coefficient. Zero when the particle moves along the coast or
/// away from it, and far from land (∇Γ = 0): free drift is untouched.
#[inline]
pub fn viscosity_step(
    vel: [f64; 2],
    grad: [f64; 2],
    share: f64,
    sml: f64,
    av: f64,
    drive: [f64; 2],
    dt: f64,
) -> [f64; 2] {
    let mut out = vel;
    if av <= 0.0 {
        return out;
    }
    let l = velocity_gradient_term(vel, grad);
    let norm = drive[0].hypot(drive[1]);
    // Each axis's faces mirror that axis's velocity: D_w's share −2 V_a ∂Γ/∂x_a.
    for (a, d_a) in [(0, l[0]), (1, l[3])] {
        let driven = driven_share(drive[a], norm, grad[a]);
        if d_a < 0.0 && driven > 0.0 {
            let kdt = 2.0 * av * driven * sml * grad[a] * grad[a] / share * dt;
            out[a] = vel[a] / (1.0 + kdt);
        }
    }
    out
}

/// The share of the forcing that drives a particle onto the land across one axis's faces:
/// |τ_d,a|/|τ_d| for the driving stress's component `drive_a` along that axis (of magnitude
/// `norm`, [`super::drag::driving_stress`]) where it points toward that land (the sign of
/// ∂Γ/∂x_a, `grad_a`); 0 where it points away from it, or either is zero.
#[inline]
pub fn driven_share(drive_a: f64, norm: f64, grad_a: f64) -> f64 {
    if drive_a * grad_a > 0.0 && norm > 0.0 {
        drive_a.abs() / norm
    } else {
        0.0
    }
}

/// The mirror term of the internal acceleration (m/s²) for a particle of mass density `dens`
/// (kg/m²) with S/M² = `sm` ([σxx, σyy, σxy] · N h / M², N m³/kg²) and land gradient `grad`
/// = ∇Γ (1/m). Mirrored
/// across an axis-aligned face, S + R S R = 2 diag(S) for either axis (the shear changes sign
/// and cancels), so the term is 2 M (s_xx ∂Γ/∂x, s_yy ∂Γ/∂y): at a straight coast it cancels the
/// truncated sum's pull of a uniform normal stress exactly and passes no shear (free slip), and
/// at a concave corner each face holds the stress normal to it.
#[inline]
pub fn acceleration_term(dens: f64, sm: [f64; 3], grad: [f64; 2]) -> [f64; 2] {
    let [gx, gy] = grad;
    let k = 2.0 * dens;
    [k * sm[0] * gx, k * sm[1] * gy]
}

/// A particle's internal acceleration with the land's share (m/s²): the pair sum `pairs` plus
/// the mirror term ([`acceleration_term`]), divided by the ice's share of the kernel, `share`
/// = 1 − Γ ([`ice_share`]).
///
/// The division is the renormalisation of semi-analytic walls (Ferrand et al. 2013, their
/// γ_i): the pair sum sees only the ice's share 1 − Γ of the kernel, so of a stress *gradient*
/// it recovers only (1 − Γ) ∇·S. The mirror term restores the uniform part of the stress (which
/// the division leaves at zero: pair sum and mirror cancel for a uniform stress), not its
/// gradient. Without the division, ice along a coast feels a weaker push from the pack behind
/// it than from the wind, and must pile up a steeper, thicker profile to hold it: in the
/// channel pile-ups, the stress a pack holds at rest exceeded the wind load over its fetch by
/// 4-16 %.
///
/// The same division applied to the velocity gradient was tried and dropped: it amplified the
/// arrival of fast ice at the coast, to 1.3 × free drift.
#[inline]
pub fn with_land(pairs: [f64; 2], dens: f64, sm: [f64; 3], share: f64, grad: [f64; 2]) -> [f64; 2] {
    let w = acceleration_term(dens, sm, grad);
    [(pairs[0] + w[0]) / share, (pairs[1] + w[1]) / share]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::kernel::Gaussian;

    /// Land east of x = 0 on cells of `c` m.
    fn half_plane(c: f64) -> LandMask {
        let (nx, ny) = (80, 80);
        let x_west = -40.0 * c;
        let land = (0..nx * ny)
            .map(|k| x_west + ((k % nx) as f64 + 0.5) * c > 0.0)
            .collect();
        LandMask {
            x_west,
            y_south: -40.0 * c,
            dx: c,
            dy: c,
            nx,
            ny,
            land,
        }
    }

    /// Next to a straight coast the land fraction of the Gaussian is ½ erfc(d/h) at distance d,
    /// and its gradient e^{−d²/h²}/(√π h) toward land (the kernel's 1-D marginal). The midpoint
    /// rule on parts at most h/2 across is within 0.005 of Γ (the kernel's whole integral is 1;
    /// the density correction 1/(1 − Γ) is then within 1 % for Γ ≤ 0.3) and within 0.005/h of
    /// its gradient (checked at d = 0.5, 1, 2 h; cells of 0.25 h and 1 h).
    #[test]
    fn a_straight_coast_gives_the_half_plane_integral() {
        let h = 1000.0;
        let k = Gaussian::new(3.0);
        for c in [250.0, 1000.0] {
            let mask = half_plane(c);
            let wall = CoastWall::new(&mask);
            for d in [0.5, 1.0, 2.0] {
                let l = wall.land_under_kernel(&mask, &k, -d * h, 0.0, h);
                let erfc = libm_erfc(d);
                let want = 0.5 * erfc;
                let want_g = (-d * d).exp() / (std::f64::consts::PI.sqrt() * h);
                assert!(
                    (l.fraction - want).abs() < 0.005,
                    "c {c} d {d}: {l:?} vs {want}"
                );
                assert!(
                    (l.gradient[0] - want_g).abs() * h < 0.005,
                    "c {c} d {d}: {l:?} vs {want_g}"
                );
                assert!(l.gradient[1].abs() < 1e-9 * want_g);
            }
            // Far from land (5 h with a 3 h kernel) nothing is summed.
            let far = wall.land_under_kernel(&mask, &k, -5.0 * h, 0.0, h);
            assert_eq!(far, LandUnder::default());
        }
    }

    /// erfc by its continued fraction-free series for small arguments (Abramowitz & Stegun
    /// 7.1.26 is too coarse for a 1 % check): erfc x = 1 − (2/√π) Σ (−1)^n x^{2n+1}/(n!(2n+1)).
    fn libm_erfc(x: f64) -> f64 {
        let mut sum = 0.0;
        let mut term = x;
        for n in 0..60 {
            sum += term / (2 * n + 1) as f64;
            term *= -x * x / (n + 1) as f64;
        }
        1.0 - 2.0 / std::f64::consts::PI.sqrt() * sum
    }

    /// A uniform stress next to a straight coast: the mirror holds the normal stress and passes
    /// no shear (free slip): for land to the east, S = [σxx, σyy, σxy] gives
    /// a = (2 M sxx ∂Γ/∂x, 0); the velocity's mirror compresses only the normal motion.
    #[test]
    fn the_mirror_holds_normal_stress_and_no_shear() {
        let l = [3e-4, 0.0];
        let a = acceleration_term(2.0, [-5.0, -1.0, 0.7], l);
        assert!((a[0] - 2.0 * 2.0 * -5.0 * 3e-4).abs() < 1e-15);
        assert!(a[1].abs() < 1e-15);
        // Moving toward the coast is compression; along it, nothing.
        let g = velocity_gradient_term([0.1, 0.3], l);
        assert!((g[0] - -2.0 * 0.1 * 3e-4).abs() < 1e-15);
        assert_eq!(&g[1..], &[0.0, 0.0, 0.0]);
    }

    /// The mirror's viscosity, for land east of the particle (∇Γ = (γ, 0)), ice share s: the
    /// normal velocity u becomes u/(1 + k dt) with k = 2 α c h γ²/s, the tangential one is
    /// kept; for a short step the change is the explicit acceleration α c h (−2 u γ) γ/s times
    /// dt, to first order in k dt; a huge coefficient stops the approach without reversing
    /// it; moving along the coast, away from it, far from land (∇Γ = 0) or with α = 0, the
    /// velocity is returned bit for bit; a south coast acts on v alone; at a corner
    /// (∇Γ = (γ, −γ)) each face damps its own component; and the rate is the share of the
    /// forcing that drives the ice onto the coast: none driven along or off it, half at 60°.
    #[test]
    fn the_mirror_damps_only_an_approach_to_the_coast() {
        let (av, h, gamma, share, dt) = (47.0, 900.0, 4e-4, 0.6, 10.0);
        let k = 2.0 * av * h * gamma * gamma / share;
        // The forcing drives the ice east, onto the coast.
        let east = [0.4, 0.0];
        let v = viscosity_step([0.3, 0.2], [gamma, 0.0], share, h, av, east, dt);
        let want = 0.3 / (1.0 + k * dt);
        assert!(
            (v[0] - want).abs() <= 1e-15 && v[0] < 0.3,
            "{v:?} vs {want}"
        );
        assert_eq!(v[1], 0.2);
        let short = 1e-3;
        let v = viscosity_step([0.3, 0.2], [gamma, 0.0], share, h, av, east, short);
        let explicit = av * h * (-2.0 * 0.3 * gamma) * gamma / share;
        let rate = (v[0] - 0.3) / short;
        assert!(
            (rate / explicit - 1.0).abs() < 2.0 * k * short,
            "{rate:e} vs {explicit:e}"
        );
        let v = viscosity_step([0.3, 0.2], [gamma, 0.0], share, h, 1e9 * av, east, dt);
        assert!(v[0] > 0.0 && v[0] < 1e-8, "{v:?}");
        for vel in [[0.0, 0.5], [-0.3, 0.2]] {
            assert_eq!(
                viscosity_step(vel, [gamma, 0.0], share, h, av, east, dt),
                vel
            );
        }
        assert_eq!(
            viscosity_step([0.3, 0.2], [0.0, 0.0], share, h, av, east, dt),
            [0.3, 0.2]
        );
        assert_eq!(
            viscosity_step([0.3, 0.2], [gamma, 0.0], share, h, 0.0, east, dt),
            [0.3, 0.2]
        );
        let south = viscosity_step([0.3, -0.2], [0.0, -gamma], share, h, av, [0.0, -2.0], dt);
        assert_eq!(south[0], 0.3);
        assert!(
            (south[1] - -0.2 / (1.0 + k * dt)).abs() <= 1e-15,
            "{south:?}"
        );
        // A concave corner, land east and south, driven onto both: each axis's faces damp
        // their own velocity component, each at the forcing's share along that axis.
        let corner = viscosity_step([0.3, -0.1], [gamma, -gamma], share, h, av, [1.0, -1.0], dt);
        let kc = k * 0.5_f64.sqrt();
        assert!(
            (corner[0] - 0.3 / (1.0 + kc * dt)).abs() <= 1e-15,
            "{corner:?}"
        );
        assert!(
            (corner[1] - -0.1 / (1.0 + kc * dt)).abs() <= 1e-15,
            "{corner:?}"
        );
        // Approaching the east face only (moving north, away from the south face).
        let corner = viscosity_step([0.3, 0.1], [gamma, -gamma], share, h, av, [1.0, -1.0], dt);
        assert_eq!(corner[1], 0.1);
        // Driven along the coast or off it, no damping; at 60° to the coast's normal, half.
        for drive in [[0.0, 0.4], [-0.4, 0.1], [0.0, 0.0]] {
            let v = viscosity_step([0.3, 0.2], [gamma, 0.0], share, h, av, drive, dt);
            assert_eq!(v, [0.3, 0.2], "{drive:?}");
        }
        let oblique = [0.5, 0.75_f64.sqrt()];
        let v = viscosity_step([0.3, 0.2], [gamma, 0.0], share, h, av, oblique, dt);
        assert!((v[0] - 0.3 / (1.0 + 0.5 * k * dt)).abs() <= 1e-14, "{v:?}");
        assert!((driven_share(oblique[0], 1.0, gamma) - 0.5).abs() < 1e-15);
        assert_eq!(driven_share(oblique[0], 1.0, -gamma), 0.0);
    }
}
