//! The particle set, one array per quantity (structure of arrays, as salva does).
//!
//! Positions are in metres on a local plane (see [`crate::dynamics::geo`]: x east, y north);
//! velocities m/s; mass kg; thickness m (mean thickness of the ice-covered part, eq. 17);
//! concentration 0-1 (eq. 16); smoothing length m; ice mass per unit area kg/m² (eq. 15);
//! stresses Pa (per unit ice thickness; the vertically integrated stress is N h σ, N/m).

/// All particles of a run.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Particles {
    /// Position east, m.
    pub x: Vec<f64>,
    /// Position north, m.
    pub y: Vec<f64>,
    /// Velocity east, m/s.
    pub u: Vec<f64>,
    /// Velocity north, m/s.
    pub v: Vec<f64>,
    /// Mass, kg (constant in dynamics).
    pub mass: Vec<f64>,
    /// Ice thickness, m.
    pub thickness: Vec<f64>,
    /// Concentration, 0-1.
    pub conc: Vec<f64>,
    /// Smoothing length, m.
    pub sml: Vec<f64>,
    /// Initial smoothing length h0 of eq. 7, m.
    pub sml0: Vec<f64>,
    /// Shape S of the kernel, [s_xx, s_xy, s_yy] (determinant 1; [1, 0, 1] round): the
    /// smoothing tensor is `sml` · S ([`crate::sph::shape`]).
    pub shape: Vec<[f64; 3]>,
    /// Ice mass per unit area M (eq. 15), kg/m².
    pub dens: Vec<f64>,
    /// M0 of eq. 7 (the mass density when the particle was seeded), kg/m².
    pub dens0: Vec<f64>,
    /// Elastic (memory) stress σ_xx, σ_yy, σ_xy, Pa.
    pub elastic: Vec<[f64; 3]>,
    /// Total stress of the last update (elastic + viscous, after the yield return), Pa.
    pub stress: Vec<[f64; 3]>,
    /// Identity of each particle: unique within the set, ascending in index order (new
    /// particles are appended with the next identity; removals keep the order), so data held
    /// beside the set (e.g. each particle's column) can follow removals.
    pub id: Vec<u64>,
    /// The identity the next particle gets.
    pub next_id: u64,
}

/// Gridded initial ice: thickness (m) and concentration at a point, `None` where there is none.
pub type InitialIce<'a> = &'a dyn Fn(f64, f64) -> Option<(f64, f64)>;

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Adds one particle at rest with no stress; `dens0` is set when the density is first
    /// computed ([`crate::sph::density::initialise`]).
    #[allow(clippy::too_many_arguments)] // one value per array
    pub fn push(&mut self, x: f64, y: f64, mass: f64, thickness: f64, conc: f64, sml: f64) {
        self.x.push(x);
        self.y.push(y);
        self.u.push(0.0);
        self.v.push(0.0);
        self.mass.push(mass);
        self.thickness.push(thickness);
        self.conc.push(conc);
        self.sml.push(sml);
        self.sml0.push(sml);
        self.shape.push(super::shape::ROUND);
        self.dens.push(0.0);
        self.dens0.push(0.0);
        self.elastic.push([0.0; 3]);
        self.stress.push([0.0; 3]);
        self.id.push(self.next_id);
        self.next_id += 1;
    }

    /// Seeds particles on a square lattice of `spacing` metres, nodes (x0 + i·spacing,
    /// y0 + j·spacing) for i < nx, j < ny, wherever `ice` gives thickness and concentration.
    /// Each particle carries the mass of its lattice cell, ρ_i N h spacing², and smoothing length
    /// `sml_factor` · spacing.
    #[allow(clippy::too_many_arguments)] // the lattice, the ice and two constants
    pub fn seed_lattice(
        x0: f64,
        y0: f64,
        nx: usize,
        ny: usize,
        spacing: f64,
        sml_factor: f64,
        rho_ice: f64,
        ice: InitialIce<'_>,
    ) -> Particles {
        let mut p = Particles::default();
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = (x0 + i as f64 * spacing, y0 + j as f64 * spacing);
                if let Some((h, n)) = ice(x, y)
                    && h > 0.0
                    && n > 0.0
                {
                    p.push(
                        x,
                        y,
                        rho_ice * n * h * spacing * spacing,
                        h,
                        n,
                        sml_factor * spacing,
                    );
                }
            }
        }
        p
    }

    /// Keeps the particles for which `keep(k)` is true, in their order; returns how many left.
    pub fn retain(&mut self, keep: &[bool]) -> usize {
        fn squeeze<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut w = 0;
            for r in 0..v.len() {
                if keep[r] {
                    v[w] = v[r];
                    w += 1;
                }
            }
            v.truncate(w);
        }
        let before = self.len();
        squeeze(&mut self.x, keep);
        squeeze(&mut self.y, keep);
        squeeze(&mut self.u, keep);
        squeeze(&mut self.v, keep);
        squeeze(&mut self.mass, keep);
        squeeze(&mut self.thickness, keep);
        squeeze(&mut self.conc, keep);
        squeeze(&mut self.sml, keep);
        squeeze(&mut self.sml0, keep);
        squeeze(&mut self.shape, keep);
        squeeze(&mut self.dens, keep);
        squeeze(&mut self.dens0, keep);
        squeeze(&mut self.elastic, keep);
        squeeze(&mut self.stress, keep);
        squeeze(&mut self.id, keep);
        before - self.len()
    }

    /// Ice area of particle `k`, m²: m/(ρ_i h), 0 for a particle without thickness.
    pub fn ice_area(&self, k: usize, rho_ice: f64) -> f64 {
        if self.thickness[k] > 0.0 {
            self.mass[k] / (rho_ice * self.thickness[k])
        } else {
            0.0
        }
    }

    /// Total mass, kg (summed in particle order).
    pub fn total_mass(&self) -> f64 {
        self.mass.iter().sum()
    }
}
