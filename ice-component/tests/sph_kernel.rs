//! Kernel verification (PHYSICS.md §4): normalisation of W in the plane (to its truncation
//! error), particle-sum normalisation on a lattice, interpolation of a linear field and its
//! gradient, and the analytic gradient factor against a finite difference.

use ice_component::sph::density::mass_density;
use ice_component::sph::kernel::{Gaussian, Kernel, WendlandC2};
use ice_component::sph::{PairList, Particles};

/// (name, kernel, mass it keeps, first moment of the gradient it keeps). A Gaussian cut at
/// c h keeps 1 − e^{−c²} of its mass and 1 − (1 + c²) e^{−c²} of −∫ x ∂W/∂x dA (worked out in
/// polar coordinates: π ∫₀^{ch} r² W′ dr).
fn kernels() -> Vec<(&'static str, Box<dyn Kernel>, f64, f64)> {
    let cut = |c: f64| (1.0 - (-c * c).exp(), 1.0 - (1.0 + c * c) * (-c * c).exp());
    let (m3, g3) = cut(3.0);
    let (m2, g2) = cut(2.0);
    vec![
        ("gaussian 3h", Box::new(Gaussian::new(3.0)), m3, g3),
        ("gaussian 2h", Box::new(Gaussian::new(2.0)), m2, g2),
        ("wendland c2", Box::new(WendlandC2), 1.0, 1.0),
    ]
}

/// ∫W dA by the midpoint rule on a polar grid (2000 radial intervals): the quadrature error is
/// far below the 1e-6 tolerance.
#[test]
fn kernel_integrates_to_one_minus_truncation() {
    for (name, k, expected, _) in kernels() {
        let h = 1.7;
        let rmax = k.support() * h;
        let nr = 2000;
        let dr = rmax / nr as f64;
        let integral: f64 = (0..nr)
            .map(|i| {
                let r = (i as f64 + 0.5) * dr;
                k.value_and_factor(r * r, h).0 * 2.0 * std::f64::consts::PI * r * dr
            })
            .sum();
        assert!(
            (integral - expected).abs() < 1e-6,
            "{name}: ∫W = {integral}, want {expected}"
        );
    }
}

/// F against a central difference of W (relative 1e-6: the difference step is 1e-5 h).
#[test]
fn gradient_factor_matches_finite_difference() {
    for (name, k, _, _) in kernels() {
        let h = 2.3;
        for q in [0.1, 0.5, 1.0, 1.5, 1.9] {
            let r = q * h;
            let e = 1e-5 * h;
            let w = |r: f64| k.value_and_factor(r * r, h).0;
            let dwdr = (w(r + e) - w(r - e)) / (2.0 * e);
            let f = k.value_and_factor(r * r, h).1;
            assert!(
                (f * r - dwdr).abs() < 1e-6 * dwdr.abs().max(1e-12),
                "{name} q={q}: F r = {}, dW/dr = {dwdr}",
                f * r
            );
        }
    }
}

/// A square lattice of spacing Δ (h = Δ for the Gaussian, 2 Δ for the compact Wendland):
/// an interior particle must have M = m/Δ² and reproduce a linear field to the kernel's mass
/// truncation, and its SPH gradient Σ V_j (f_j − f_i) ∇W_ij must equal the exact gradient times
/// the kept first moment. On top of the truncation the lattice sum has an aliasing error; by
/// Poisson summation it is of order (k h)² Ŵ(k) at k = 2π/Δ, ≈ 2π² e^{−π²} ≈ 1e-3 per lattice
/// vector for the Gaussian at h = Δ: the bar is 5e-3.
#[test]
fn lattice_sums_reproduce_constant_and_linear_fields() {
    // The 2h Gaussian is left out: its cut falls on lattice points (r = 2Δ), where the lattice
    // sum of a discontinuous kernel has an O(1) error of its own.
    for (name, k, kept, grad_kept) in kernels().into_iter().filter(|k| k.0 != "gaussian 2h") {
        let spacing = 1000.0;
        let n = 30;
        let mass = 917.0 * 0.2 * spacing * spacing;
        let mut p = Particles::seed_lattice(0.0, 0.0, n, n, spacing, 1.0, 917.0, &|_, _| {
            Some((0.2, 1.0))
        });
        // The Wendland kernel has support 2h: use h = 2 Δ so an interior particle has enough
        // neighbours (a compact kernel needs a wider h for the same accuracy).
        let factor = if name.starts_with("wendland") {
            2.0
        } else {
            1.0
        };
        for s in &mut p.sml {
            *s = factor * spacing;
        }
        let pairs = PairList::build(&p.x, &p.y, &p.sml, k.as_ref());
        mass_density(&mut p, &pairs, k.as_ref());
        let f = |x: f64, y: f64| 3.0 + 2e-3 * x - 5e-4 * y;
        let centre = (n / 2) * n + n / 2;
        let m0 = mass / (spacing * spacing);
        let tol = 5e-3;
        assert!(
            (p.dens[centre] / (m0 * kept) - 1.0).abs() < tol,
            "{name}: M/M0 = {}",
            p.dens[centre] / m0
        );
        let (xc, yc) = (p.x[centre], p.y[centre]);
        let [sum, gx, gy] = pairs.sum_of(centre, |pair, o| {
            let vol = p.mass[o] / p.dens[o];
            let df = f(p.x[o], p.y[o]) - f(xc, yc);
            [
                vol * f(p.x[o], p.y[o]) * pair.w,
                vol * df * pair.gradient_at(centre)[0],
                vol * df * pair.gradient_at(centre)[1],
            ]
        });
        let interp =
            p.mass[centre] / p.dens[centre] * f(xc, yc) * k.self_value(p.sml[centre]) + sum;
        let exact = f(p.x[centre], p.y[centre]);
        assert!(
            (interp / (exact * kept) - 1.0).abs() < tol,
            "{name}: <f> = {interp}, f = {exact}"
        );
        // m_j/M_j already carries 1/kept; the gradient sum keeps grad_kept of the moment.
        let g_ratio = grad_kept / kept;
        assert!(
            (gx / (2e-3 * g_ratio) - 1.0).abs() < tol,
            "{name}: ∂f/∂x = {gx}"
        );
        assert!(
            (gy / (-5e-4 * g_ratio) - 1.0).abs() < tol,
            "{name}: ∂f/∂y = {gy}"
        );
    }
}

/// Projection onto a grid (eq. 2, 15) of a uniform lattice with uniform velocity: at interior
/// nodes (≥ 4 smoothing lengths from the edge) the mass per area, concentration, thickness and
/// velocity come back to 5e-3 (the lattice-sum bar above) — thickness and velocity exactly up to
/// round-off, being Shepard-normalised; outside the ice they are undefined.
#[test]
fn projection_onto_a_grid_reproduces_a_uniform_field() {
    use ice_component::sph::interpolate::{Grid2, project};
    use ice_component::sph::kernel::Gaussian;
    let k = Gaussian::new(3.0);
    let spacing = 1000.0;
    let mut p = Particles::seed_lattice(0.0, 0.0, 40, 40, spacing, 1.0, 917.0, &|_, _| {
        Some((0.4, 0.8))
    });
    let pairs = PairList::build(&p.x, &p.y, &p.sml, &k);
    mass_density(&mut p, &pairs, &k);
    for i in 0..p.len() {
        p.u[i] = 0.25;
        p.v[i] = -0.1;
    }
    let grid = Grid2 {
        x0: -10_000.0,
        y0: -10_000.0,
        dx: 1700.0,
        dy: 1700.0,
        nx: 35,
        ny: 35,
    };
    let g = project(&p, &k, grid, 0.05, 1.0);
    let mut interior = 0;
    for j in 0..grid.ny {
        for i in 0..grid.nx {
            let (x, y) = grid.node(i, j);
            let q = j * grid.nx + i;
            let inside = (4000.0..=35_000.0).contains(&x) && (4000.0..=35_000.0).contains(&y);
            if inside {
                interior += 1;
                assert!((g.mass[q] / (917.0 * 0.8 * 0.4) - 1.0).abs() < 5e-3);
                assert!((g.conc[q] / 0.8 - 1.0).abs() < 5e-3);
                assert!((g.thickness[q].unwrap() - 0.4).abs() < 1e-12);
                assert!((g.u[q].unwrap() - 0.25).abs() < 1e-12);
                assert!((g.v[q].unwrap() + 0.1).abs() < 1e-12);
            }
            if x < -4000.0 || y < -4000.0 {
                assert_eq!(g.thickness[q], None);
                assert_eq!(g.mass[q], 0.0);
            }
        }
    }
    assert!(interior > 200);
}
