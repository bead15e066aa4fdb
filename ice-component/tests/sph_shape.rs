//! Ellipsoidal kernels (`sph::shape`, ASPH) against an analytic reference: the SPH density of
//! a lattice compacted along one axis.

use ice_component::sph::kernel::{Gaussian, Kernel};
use ice_component::sph::{PairList, Particles, shape};

/// Particles of mass `m` on a lattice of spacings (`dx`, `dy`), 41 × 21, with smoothing length
/// `h` and shape `s`.
fn lattice(dx: f64, dy: f64, h: f64, s: [f64; 3], m: f64) -> Particles {
    let mut p = Particles::default();
    for j in 0..21 {
        for i in 0..41 {
            p.push(i as f64 * dx, j as f64 * dy, m, 0.2, 0.9, h);
            *p.shape.last_mut().unwrap() = s;
        }
    }
    p
}

/// The mass density Σ m W at the lattice's centre particle, with the pairs of `pairs`.
fn centre_density(p: &Particles, pairs: &PairList, k: &dyn Kernel) -> f64 {
    let c = 10 * 41 + 20;
    let sum = pairs.sum_of(c, |pr, o| [p.mass[o] * pr.w])[0];
    p.mass[c] * k.self_value(p.sml[c]) + sum
}

/// A lattice three times denser along x than across (333 m by 1 km, the spacing of ice
/// compacted against a coast across its rows) has mass density m/(Δx Δy). By Poisson
/// summation the Gaussian exp(−x²/h_x² − y²/h_y²)/(π h_x h_y) sums on a lattice to that value
/// times (1 + 2 Σ_k e^{−π² k² h_x²/Δx²})(1 + 2 Σ_k e^{−π² k² h_y²/Δy²}), less its truncation.
/// The kernel is cut at 3.5 smoothing lengths here, which no lattice point sits on (at 3 the
/// points (±3Δx, 0) and (0, ±3Δy) lie exactly on the cut, and round-off decides which count).
///
/// - The ellipse with axes Δx and Δy (h = √(Δx Δy), S = diag(1/√3, √3)): (1 + 2e^{−π²})² − 1 =
///   2.069e-4 of aliasing, less the mass beyond the cut, e^{−12.25} = 4.8e-6: 2.02e-4 high.
///   Checked to ±1.5e-5 (the lattice's sum of the cut tail differs from its integral by less).
/// - A round kernel of the same area (h = 577 m, what eq. 7 gives an isotropic kernel): across,
///   h/Δy = 0.577 aliases by 2e^{−π²/3} = 7.45 % (along, h/Δx = 1.73: 2e^{−3π²}, nothing), so
///   the density reads 7.35-7.55 % high. The test fails if the two kernels are the same.
#[test]
fn an_ellipse_fitted_to_a_compacted_lattice_gives_its_density() {
    let (dx, dy, m): (f64, f64, f64) = (1000.0 / 3.0, 1000.0, 1.0e7);
    let exact = m / (dx * dy);
    let k = Gaussian::new(3.5);
    let h = (dx * dy).sqrt();
    let s = [1.0 / 3f64.sqrt(), 0.0, 3f64.sqrt()];
    let ellipse = lattice(dx, dy, h, s, m);
    let pairs = PairList::build_shaped(
        &ellipse.x,
        &ellipse.y,
        &ellipse.sml,
        &ellipse.shape,
        &k,
        0.0,
    );
    let e_ellipse = centre_density(&ellipse, &pairs, &k) / exact - 1.0;
    let round = lattice(dx, dy, h, shape::ROUND, m);
    let pairs = PairList::build(&round.x, &round.y, &round.sml, &k);
    let e_round = centre_density(&round, &pairs, &k) / exact - 1.0;
    let pi2 = std::f64::consts::PI.powi(2);
    let want = (1.0 + 2.0 * (-pi2).exp()).powi(2) - 1.0 - (-12.25f64).exp();
    eprintln!(
        "density error: ellipse {e_ellipse:.4e} (Poisson summation {want:.4e}), round {e_round:.4} ({:.4})",
        2.0 * (-pi2 / 3.0).exp()
    );
    assert!((e_ellipse - want).abs() < 1.5e-5, "ellipse: {e_ellipse:e}");
    assert!((0.0735..0.0755).contains(&e_round), "round: {e_round}");
}

/// W of a rotated ellipse at known points: with S = R(θ) diag(a, 1/a) R(θ)ᵀ ([`shape::along`]), a point at
/// distance d along the long axis has |H⁻¹ r| = d/(h a), one along the short axis d a/h; so
/// W = e^{−η²}/(π h²) there (to 1e-14). The mirror-image ellipse (θ → −θ, the sign of s_xy)
/// would swap the two.
#[test]
fn a_rotated_ellipse_has_its_axes_where_its_shape_says() {
    let k = Gaussian::new(3.0);
    let (h, a, th, d) = (600.0f64, 1.5f64, 0.6f64, 700.0);
    let (c, sn) = (th.cos(), th.sin());
    let hm = shape::tensor(h, shape::along(a, th));
    for (r, eta) in [
        ((d * c, d * sn), d / (h * a)),
        ((-d * sn, d * c), d * a / h),
    ] {
        let (w, _) = shape::value_and_gradient(&k, r.0, r.1, hm);
        let want = (-eta * eta).exp() / (std::f64::consts::PI * h * h);
        assert!((w / want - 1.0).abs() < 1e-14, "{r:?}: {w} vs {want}");
    }
}

/// The shaped pair list agrees with a direct evaluation of every pair, finds every pair within
/// the support (none is missed for an ellipse whose long axis is not along a lattice axis), and a
/// refresh at the same positions reproduces the build's bits.
#[test]
fn the_shaped_pair_list_holds_every_pair_within_the_support() {
    let k = Gaussian::new(3.0);
    let p = lattice(400.0, 700.0, 600.0, shape::along(2f64.sqrt(), 0.6), 1.0e7);
    let mut pairs = PairList::build_shaped(&p.x, &p.y, &p.sml, &p.shape, &k, 0.0);
    let mut found = 0;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let hm = shape::pair_tensor(p.sml[i], p.shape[i], p.sml[j], p.shape[j]);
            let (w, _) = shape::value_and_gradient(&k, p.x[i] - p.x[j], p.y[i] - p.y[j], hm);
            found += usize::from(w > 0.0);
        }
    }
    assert_eq!(pairs.inside(), found);
    for q in 0..pairs.len() {
        let (i, j) = (pairs.i[q] as usize, pairs.j[q] as usize);
        let hm = shape::pair_tensor(p.sml[i], p.shape[i], p.sml[j], p.shape[j]);
        let (w, g) = shape::value_and_gradient(&k, p.x[i] - p.x[j], p.y[i] - p.y[j], hm);
        assert_eq!((pairs.w[q], pairs.gx[q], pairs.gy[q]), (w, g[0], g[1]));
    }
    let (w, gx, gy) = (pairs.w.clone(), pairs.gx.clone(), pairs.gy.clone());
    pairs.refresh_shaped(&p.x, &p.y, &p.sml, &p.shape, &k);
    assert_eq!((&pairs.w, &pairs.gx, &pairs.gy), (&w, &gx, &gy));
}
