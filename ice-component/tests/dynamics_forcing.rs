//! Forcing on grids: land-aware bilinear interpolation (values and the slope from an elevation
//! field), seeding particles from gridded thickness and concentration.

use ice_component::dynamics::forcing::{DynForcing, GridField, Gridded, initial_ice_from_grids};
use ice_component::sph::Particles;
use ice_component::sph::interpolate::Grid2;

fn grid() -> Grid2 {
    Grid2 {
        x0: 0.0,
        y0: 0.0,
        dx: 1000.0,
        dy: 2000.0,
        nx: 5,
        ny: 4,
    }
}

fn field(f: impl Fn(f64, f64) -> f64, land: impl Fn(usize, usize) -> bool) -> GridField {
    let g = grid();
    let mut values = Vec::new();
    let mut valid = Vec::new();
    for j in 0..g.ny {
        for i in 0..g.nx {
            let (x, y) = g.node(i, j);
            values.push(if land(i, j) { 1e9 } else { f(x, y) });
            valid.push(!land(i, j));
        }
    }
    GridField {
        grid: g,
        values,
        valid,
    }
}

/// Bilinear interpolation reproduces a bilinear field exactly (to round-off) and its gradient;
/// outside the grid there is no value.
#[test]
fn bilinear_is_exact_for_a_bilinear_field() {
    let f = |x: f64, y: f64| 2.0 + 3e-4 * x - 1e-4 * y + 1e-8 * x * y;
    let g = field(f, |_, _| false);
    for (x, y) in [
        (0.0, 0.0),
        (1234.5, 3210.0),
        (3999.0, 5999.0),
        (2500.0, 1000.0),
    ] {
        let (v, grad) = g.bilinear(x, y).unwrap();
        assert!(
            (v - f(x, y)).abs() < 1e-12,
            "({x}, {y}): {v} vs {}",
            f(x, y)
        );
        assert!((grad[0] - (3e-4 + 1e-8 * y)).abs() < 1e-15);
        assert!((grad[1] - (-1e-4 + 1e-8 * x)).abs() < 1e-15);
    }
    assert!(g.bilinear(-1.0, 10.0).is_none());
    assert!(g.bilinear(10.0, 6000.5).is_none());
}

/// Land nodes (holding an absurd 1e9) never leak into the interpolation: with one corner of
/// a cell on land, the value is the renormalised average of the three sea corners; with all four
/// on land there is no value.
#[test]
fn land_nodes_are_left_out() {
    let g = field(|_, _| 5.0, |i, j| (i == 1 && j == 1) || (i >= 3 && j >= 2));
    let (v, grad) = g.bilinear(1500.0, 3000.0).unwrap(); // cell (1..2, 1..2), corner (1,1) land
    assert!((v - 5.0).abs() < 1e-12, "{v}");
    assert!(grad[0].abs() < 1e-15 && grad[1].abs() < 1e-15);
    // Cell (3..4, 2..3): all four nodes land.
    assert!(g.bilinear(3500.0, 5000.0).is_none());
    // A sloping field with one land corner: the three sea corners' weights renormalised.
    let h = field(|x, _| x * 1e-3, |i, j| i == 2 && j == 0);
    let (v, _) = h.bilinear(1500.0, 0.0).unwrap(); // on the edge between (1,0) sea and (2,0) land
    assert!((v - 1.0).abs() < 1e-12, "{v}");
}

/// The gridded forcing gives wind, current and the slope of the elevation; a point where a
/// field has no sea node gives `None` (the step then names the particle).
#[test]
fn gridded_forcing_samples_every_field() {
    let sea = |_: usize, _: usize| false;
    let forcing = Gridded {
        wind_u: field(|_, _| 7.0, sea),
        wind_v: field(|_, _| -2.0, sea),
        current_u: field(|x, _| 1e-4 * x, sea),
        current_v: field(|_, _| 0.1, sea),
        elevation: Some(field(|x, y| 0.5 + 2e-6 * x - 1e-6 * y, sea)),
    };
    let s = forcing.sample(2000.0, 3000.0, 0.0).unwrap();
    assert_eq!(s.wind, [7.0, -2.0]);
    assert!((s.current[0] - 0.2).abs() < 1e-12 && (s.current[1] - 0.1).abs() < 1e-12);
    assert!((s.slope[0] - 2e-6).abs() < 1e-15 && (s.slope[1] + 1e-6).abs() < 1e-15);
    assert!(forcing.sample(-10.0, 0.0, 0.0).is_none());
}

/// Seeding from gridded thickness and concentration: lattice nodes get the interpolated values,
/// none where the concentration is zero, mass = ρ_i N h Δ².
#[test]
fn particles_seed_from_gridded_fields() {
    let h = field(|x, _| 0.1 + 1e-4 * x, |_, _| false);
    let n = field(|_, y| if y < 2500.0 { 0.0 } else { 0.8 }, |_, _| false);
    let ice = initial_ice_from_grids(&h, &n);
    let p = Particles::seed_lattice(0.0, 0.0, 5, 7, 1000.0, 1.0, 917.0, &ice);
    assert!(!p.is_empty());
    for k in 0..p.len() {
        assert!(p.y[k] >= 2000.0, "ice where the concentration is 0");
        let expect_h = 0.1 + 1e-4 * p.x[k];
        assert!((p.thickness[k] - expect_h).abs() < 1e-12);
        let expect_m = 917.0 * p.conc[k] * p.thickness[k] * 1e6;
        assert!((p.mass[k] / expect_m - 1.0).abs() < 1e-12);
    }
}
