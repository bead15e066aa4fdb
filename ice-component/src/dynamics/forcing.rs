//! Forcing of the dynamics at particle positions: wind (10 m, m/s), surface current (m/s) and
//! the sea-surface slope ∇ξ (dimensionless), from constants, an analytic tide, or regular grids
//! interpolated bilinearly and land-aware.

use crate::sph::interpolate::Grid2;

/// Forcing at one point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Wind (east, north), m/s.
    pub wind: [f64; 2],
    /// Surface current (east, north), m/s.
    pub current: [f64; 2],
    /// Sea-surface slope (∂ξ/∂x, ∂ξ/∂y).
    pub slope: [f64; 2],
}

/// Forcing the dynamics can sample anywhere at any time (s since the run's epoch).
pub trait DynForcing: Sync {
    /// Forcing at (x, y) m and time `t` s; `None` where no valid forcing can be had (the step
    /// then fails naming the particle).
    fn sample(&self, x: f64, y: f64, t: f64) -> Option<Sample>;
}

/// The same forcing everywhere, always.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Uniform(pub Sample);

impl DynForcing for Uniform {
    fn sample(&self, _: f64, _: f64, _: f64) -> Option<Sample> {
        Some(self.0)
    }
}

/// Constant wind, a spatially uniform rectilinear tidal current U cos θ along a direction, and a
/// constant sea-surface slope. θ = ω (t − t_ref) − φ with ω = 2π/T is the phase of
/// [`forcing_mock::tides::phase`], the ocean mock's convention (this current is its standing
/// wave at one point of the bay); t is absolute model time, s since 1970-01-01 UTC.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tidal {
    /// Wind (east, north), m/s.
    pub wind: [f64; 2],
    /// Current amplitude, m/s.
    pub amplitude: f64,
    /// Direction the flood current flows toward, degrees clockwise from north.
    pub direction_deg: f64,
    /// Period, s (M2: 44 714 s).
    pub period_s: f64,
    /// Phase φ, radians.
    pub phase: f64,
    /// Reference time t_ref, s since 1970-01-01 UTC (a zero-phase flood is largest then).
    pub reference_s: f64,
    /// Constant sea-surface slope.
    pub slope: [f64; 2],
}

impl DynForcing for Tidal {
    fn sample(&self, _: f64, _: f64, t: f64) -> Option<Sample> {
        let omega = forcing_mock::tides::angular_speed(self.period_s);
        let s = self.amplitude
            * forcing_mock::tides::phase(omega, t, self.reference_s, self.phase).cos();
        let d = self.direction_deg.to_radians();
        Some(Sample {
            wind: self.wind,
            current: [s * d.sin(), s * d.cos()],
            slope: self.slope,
        })
    }
}

/// A scalar on the nodes of a regular grid with a validity mask (false: land or missing).
#[derive(Clone, Debug, PartialEq)]
pub struct GridField {
    /// Node positions.
    pub grid: Grid2,
    /// Values, row-major from the south.
    pub values: Vec<f64>,
    /// Valid nodes.
    pub valid: Vec<bool>,
}

/// The bilinear stencil of a point on a grid: the valid nodes among the four around it with
/// their weights and the weights' derivatives (shared by every field on the same grid with the
/// same valid nodes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stencil {
    nodes: [usize; 4],
    w: [f64; 4],
    dwx: [f64; 4],
    dwy: [f64; 4],
    n: usize,
    wsum: f64,
    gw: [f64; 2],
}

impl GridField {
    /// The stencil of (x, y): `None` when none of the four surrounding nodes is valid or the
    /// point is outside the grid.
    pub fn stencil(&self, x: f64, y: f64) -> Option<Stencil> {
        let g = &self.grid;
        let fx = (x - g.x0) / g.dx;
        let fy = (y - g.y0) / g.dy;
        if !(fx >= 0.0 && fy >= 0.0 && fx <= (g.nx - 1) as f64 && fy <= (g.ny - 1) as f64) {
            return None;
        }
        let i = (fx.floor() as usize).min(g.nx.saturating_sub(2));
        let j = (fy.floor() as usize).min(g.ny.saturating_sub(2));
        let (a, b) = (fx - i as f64, fy - j as f64);
        let mut s = Stencil::default();
        for (di, dj) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let (ii, jj) = ((i + di).min(g.nx - 1), (j + dj).min(g.ny - 1));
            let k = jj * g.nx + ii;
            if !self.valid[k] {
                continue;
            }
            let wx = if di == 0 { 1.0 - a } else { a };
            let wy = if dj == 0 { 1.0 - b } else { b };
            let dwx = if di == 0 { -1.0 } else { 1.0 } / g.dx * wy;
            let dwy = if dj == 0 { -1.0 } else { 1.0 } / g.dy * wx;
            s.nodes[s.n] = k;
            s.w[s.n] = wx * wy;
            s.dwx[s.n] = dwx;
            s.dwy[s.n] = dwy;
            s.wsum += wx * wy;
            s.gw[0] += dwx;
            s.gw[1] += dwy;
            s.n += 1;
        }
        (s.wsum > 1e-12).then_some(s)
    }

    /// The interpolant and its gradient (per metre) with a stencil of this field's grid.
    #[inline]
    pub fn apply(&self, s: &Stencil) -> (f64, [f64; 2]) {
        let (mut sum, mut gx, mut gy) = (0.0, 0.0, 0.0);
        for q in 0..s.n {
            let v = self.values[s.nodes[q]];
            sum += s.w[q] * v;
            gx += s.dwx[q] * v;
            gy += s.dwy[q] * v;
        }
        let f = sum / s.wsum;
        // Gradient of sum/wsum.
        (
            f,
            [(gx - f * s.gw[0]) / s.wsum, (gy - f * s.gw[1]) / s.wsum],
        )
    }

    /// Bilinear interpolation using only valid nodes (their weights renormalised); `None` when
    /// none of the four surrounding nodes is valid or the point is outside the grid. Also
    /// returns the gradient of the interpolant (per metre).
    pub fn bilinear(&self, x: f64, y: f64) -> Option<(f64, [f64; 2])> {
        self.stencil(x, y).map(|s| self.apply(&s))
    }

    /// True if `other` has the same grid and valid nodes (so one stencil serves both).
    pub fn same_support(&self, other: &GridField) -> bool {
        self.grid == other.grid && self.valid == other.valid
    }
}

/// Forcing on regular grids (held fixed over a coupling interval).
#[derive(Clone, Debug, PartialEq)]
pub struct Gridded {
    /// Wind east, m/s.
    pub wind_u: GridField,
    /// Wind north, m/s.
    pub wind_v: GridField,
    /// Current east, m/s.
    pub current_u: GridField,
    /// Current north, m/s.
    pub current_v: GridField,
    /// Sea-surface elevation ξ, m (its bilinear gradient is the slope).
    pub elevation: Option<GridField>,
}

impl DynForcing for Gridded {
    fn sample(&self, x: f64, y: f64, _: f64) -> Option<Sample> {
        let slope = match &self.elevation {
            Some(e) => e.bilinear(x, y)?.1,
            None => [0.0, 0.0],
        };
        Some(Sample {
            wind: [self.wind_u.bilinear(x, y)?.0, self.wind_v.bilinear(x, y)?.0],
            current: [
                self.current_u.bilinear(x, y)?.0,
                self.current_v.bilinear(x, y)?.0,
            ],
            slope,
        })
    }
}

/// Initial ice for [`crate::sph::Particles::seed_lattice`] from gridded thickness (m) and
/// concentration fields: both interpolated bilinearly (land-aware); no ice where either is
/// undefined or not positive.
pub fn initial_ice_from_grids<'a>(
    thickness: &'a GridField,
    concentration: &'a GridField,
) -> impl Fn(f64, f64) -> Option<(f64, f64)> + 'a {
    move |x, y| {
        let h = thickness.bilinear(x, y)?.0;
        let n = concentration.bilinear(x, y)?.0;
        (h > 0.0 && n > 0.0).then_some((h, n.min(1.0)))
    }
}
