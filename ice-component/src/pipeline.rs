//! One readable step of the dynamics, its stages in order (salva/rapier style):
//!
//! 1. neighbours — the pair list with kernel values once per pair, rebuilt from a cell list
//!    when its skin is used up ([`crate::sph::neighbours`]);
//! 2. coast — the land under each particle's kernel, the mirror the coast's wall terms use
//!    ([`crate::dynamics::wall`]); then density — M (eq. 15, with the land's share), N and h
//!    (eq. 16-17), smoothing length (eq. 7) ([`crate::sph::density`]);
//! 3. time-step control — elastic, viscous and advective limits; sub-cycling
//!    ([`crate::dynamics::timestep`]);
//! 4. velocity gradient ([`crate::dynamics::momentum`], with the coast's mirrored velocity),
//!    and, with ellipsoidal kernels, each kernel's shape following it ([`crate::sph::shape`]);
//!    in the same sweep
//! 5. stress — VEP update with yield ([`crate::dynamics::rheology`]);
//! 6. force — internal stress divergence ([`crate::dynamics::momentum`], with the stress the
//!    coast holds);
//! 7. integrate — wind, implicit water drag and Coriolis, tilt; with `coast_viscosity`, the
//!    coast's implicit damping of an approach ([`crate::dynamics::wall::viscosity_step`]);
//!    positions; coasts and open boundaries ([`crate::dynamics::drag`],
//!    [`crate::dynamics::boundary`]).
//!
//! Stages 2, 4-5 and 6 are sweeps over the pairs ([`crate::sph::sweep`]): each pair's
//! interaction is computed once for both particles, in an order that does not depend on the
//! number of threads.
//!
//! NaN and infinities are caught after each sub-step and reported with the particle and the
//! quantity (a chokepoint, as in salva); nothing here prints, reads files or stops the program.

use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::dynamics::boundary::Domain;
use crate::dynamics::drag::{driving_stress, implicit_velocity};
use crate::dynamics::forcing::{DynForcing, Sample};
use crate::dynamics::momentum::{
    Kinematics, internal_acceleration, stress_over_m2, velocity_gradient_sweep,
};
use crate::dynamics::params::{DynParamError, DynParams};
use crate::dynamics::rheology;
use crate::dynamics::timestep::{Limits, limits};
use crate::dynamics::wall::{self, CoastWall};
use crate::sph::density::{self, DensityParams, DensityScratch};
use crate::sph::interpolate::{Grid2, Gridded, project_with_coast};
use crate::sph::kernel::{Gaussian, WendlandC2};
use crate::sph::neighbours::{Drift, PairState};
use crate::sph::shape;
use crate::sph::{Kernel, KernelChoice, PairList, Particles, sweep};

/// Why a dynamics step failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DynError {
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] DynParamError),
    /// The step exceeds a stability limit and sub-cycling is off.
    #[error(
        "time step {dt} s exceeds the {limit} stability limit: the largest stable step is {max_dt:.3} s (turn sub-cycling on or use a shorter step)"
    )]
    TimeStep {
        /// The binding limit.
        limit: &'static str,
        /// Requested step, s.
        dt: f64,
        /// Largest stable step, s.
        max_dt: f64,
    },
    /// Sub-cycling would need more sub-steps than allowed.
    #[error(
        "time step {dt} s needs {needed:.0} sub-steps, more than the cap of {max_substeps} (the {limit} limit is {max_dt:.3e} s; raise max_substeps or shorten the step)"
    )]
    TooManySubsteps {
        /// Requested step, s.
        dt: f64,
        /// Sub-steps the step needs at the limit found (those already run included).
        needed: f64,
        /// The cap.
        max_substeps: usize,
        /// Binding limit.
        limit: &'static str,
        /// Its value, s.
        max_dt: f64,
    },
    /// The step was not a finite positive number.
    #[error("time step must be finite and > 0 s, got {0}")]
    BadStep(f64),
    /// No forcing at a particle's position.
    #[error("no valid forcing at particle {particle} (x = {x:.1} m, y = {y:.1} m)")]
    NoForcing {
        /// Particle index.
        particle: usize,
        /// Position, m.
        x: f64,
        /// Position, m.
        y: f64,
    },
    /// The forcing at a particle is NaN or infinite.
    #[error("forcing at particle {particle}: {field} is {value}")]
    BadForcing {
        /// Particle index.
        particle: usize,
        /// Which field.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A particle quantity became NaN or infinite.
    #[error("particle {particle}: {quantity} became {value} (sub-step {substep})")]
    NonFinite {
        /// Particle index.
        particle: usize,
        /// Which quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
        /// Sub-step of this step.
        substep: usize,
    },
}

/// What a step did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DynReport {
    /// Sub-steps taken.
    pub substeps: usize,
    /// The limit that set the sub-step (empty if none bound).
    pub governing_limit: &'static str,
    /// Its value, s.
    pub limit_s: f64,
    /// Shortest water-drag time scale seen, s (drag is implicit; for information).
    pub drag_time_scale_s: f64,
    /// Mass that left through open boundaries, kg.
    pub outflow_mass: f64,
    /// Particles removed at open boundaries.
    pub outflow_particles: usize,
    /// Identity and last position (x, y, smoothing length, m) of each particle that left.
    pub outflow: Vec<(u64, [f64; 3])>,
    /// Particle moves stopped or deflected at a coast.
    pub coast_contacts: usize,
    /// Particles on the yield surface after the last sub-step.
    pub yielding: usize,
    /// Unordered neighbour pairs summed over the sub-steps.
    pub pair_steps: usize,
}

/// The dynamics of one run: parameters, kernel, domain and reusable work arrays.
pub struct Dynamics {
    /// Parameters.
    pub params: DynParams,
    /// Kernel.
    pub kernel: Box<dyn Kernel>,
    /// Coasts and open boundaries.
    pub domain: Domain,
    /// Neighbour pairs of the current sub-step.
    pub pairs: PairList,
    /// The mask prepared for the coast's wall terms (None: no mask, or `coast_wall` off).
    wall: Option<CoastWall>,
    /// The ice's share of each particle's kernel this sub-step, 1 − min(Γ, `GAMMA_MAX`) with Γ
    /// the share on land ([`wall::ice_share`]; empty without a wall).
    land_share: Vec<f64>,
    /// Its gradient ∇Γ, 1/m.
    land_gradient: Vec<[f64; 2]>,
    /// The particles' mass densities were last summed with the land's share (the density
    /// stage ran after [`Dynamics::coast`]); false for freshly seeded particles, whose M is
    /// the bare sum, and in runs that never run the coast stage.
    land_in_density: bool,
    rebuilds: usize,
    /// Drift since the pair list was built, measured by the last integration.
    drift: Option<Drift>,
    /// The particle set changed outside the step (removals, additions): rebuild the pairs.
    rebuild: bool,
    vol: Vec<f64>,
    density: DensityScratch,
    s_over_m2: Vec<[f64; 3]>,
    samples: Vec<Sample>,
    /// Partial sums of the velocity-gradient sweep.
    grad_scratch: Vec<[f64; 4]>,
    acc: Vec<[f64; 2]>,
    /// Partial sums of the force sweep.
    acc_scratch: Vec<[f64; 2]>,
    /// Wall time of each stage of [`Dynamics::step`] ([`STAGE_NAMES`]), summed over every
    /// sub-step so far: what the driver reports, never an input to the numerics.
    pub stage_times: [Duration; STAGE_NAMES.len()],
}

/// The stages of [`Dynamics::step`] in the order it runs them, as [`Dynamics::stage_times`]
/// counts them.
pub const STAGE_NAMES: [&str; 7] = [
    "neighbours (refresh or rebuild)",
    "coast (land under each kernel)",
    "density",
    "limits",
    "velocity gradient + stress",
    "force",
    "integrate (forcing, drag, coasts)",
];

/// The dynamics' part of a model state ([`Dynamics::state`]).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct DynamicsState {
    /// The neighbour pairs.
    pub pairs: PairState,
    /// Rebuilds so far.
    pub rebuilds: usize,
    /// Drift since the pairs were built.
    pub drift: Option<Drift>,
    /// A rebuild is due.
    pub rebuild: bool,
    /// Particle volumes m/M, m².
    pub vol: Vec<f64>,
    /// The particles' M carries the land's share ([`Dynamics::project`] reads it).
    pub land_in_density: bool,
}

impl std::fmt::Debug for Dynamics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dynamics")
            .field("params", &self.params)
            .field("domain", &self.domain)
            .field("pairs", &self.pairs.len())
            .finish_non_exhaustive()
    }
}

impl Dynamics {
    /// Validates the parameters and builds the kernel.
    pub fn new(params: DynParams, domain: Domain) -> Result<Dynamics, DynError> {
        params.validate()?;
        let wall = match (&domain.mask, params.coast_wall) {
            (Some(m), true) => Some(CoastWall::new(m)),
            _ => None,
        };
        Ok(Dynamics {
            kernel: params.kernel.build(),
            wall,
            land_share: Vec::new(),
            land_gradient: Vec::new(),
            land_in_density: false,
            params,
            domain,
            pairs: PairList::default(),
            rebuilds: 0,
            drift: None,
            rebuild: false,
            vol: Vec::new(),
            density: DensityScratch::default(),
            s_over_m2: Vec::new(),
            samples: Vec::new(),
            grad_scratch: Vec::new(),
            acc: Vec::new(),
            acc_scratch: Vec::new(),
            stage_times: [Duration::ZERO; STAGE_NAMES.len()],
        })
    }

    /// Advances the particles by `dt` s from time `t` s, sub-cycling as the limits require.
    pub fn step(
        &mut self,
        p: &mut Particles,
        forcing: &dyn DynForcing,
        t: f64,
        dt: f64,
    ) -> Result<DynReport, DynError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DynError::BadStep(dt));
        }
        let mut rep = DynReport {
            drag_time_scale_s: f64::INFINITY,
            ..DynReport::default()
        };
        let mut done = 0.0;
        let mut clock = Instant::now();
        // Adds the time since the last lap to stage `k`.
        let mut lap = |times: &mut [Duration; STAGE_NAMES.len()], k: usize| {
            let now = Instant::now();
            times[k] += now - clock;
            clock = now;
        };
        while done < dt {
            let remaining = dt - done;
            self.neighbours(p); // 1
            lap(&mut self.stage_times, 0);
            self.coast(p); // 2
            lap(&mut self.stage_times, 1);
            self.density(p); // 2
            lap(&mut self.stage_times, 2);
            let lim = self.limits(p); // 3
            lap(&mut self.stage_times, 3);
            let (name, max_dt) = lim.governing();
            let sub = if max_dt < remaining && !self.params.enforce_limits {
                // A stability experiment: the step as given, whatever the limits say.
                remaining
            } else if max_dt < remaining {
                if !self.params.subcycle {
                    return Err(DynError::TimeStep {
                        limit: name,
                        dt,
                        max_dt,
                    });
                }
                // Equal sub-steps over what is left.
                remaining / (remaining / max_dt).ceil()
            } else {
                remaining
            };
            // What the rest of the step needs at the present limit, checked before any of it
            // runs (a cap is not a budget to spend before saying it is too small).
            let needed = if max_dt < remaining && self.params.enforce_limits {
                (remaining / max_dt).ceil()
            } else {
                1.0
            };
            if rep.substeps as f64 + needed > self.params.max_substeps as f64 {
                return Err(DynError::TooManySubsteps {
                    dt,
                    needed: rep.substeps as f64 + needed,
                    max_substeps: self.params.max_substeps,
                    limit: name,
                    max_dt,
                });
            }
            if max_dt < remaining {
                rep.governing_limit = name;
                rep.limit_s = max_dt;
            }
            rep.pair_steps += self.pairs.inside();
            rep.yielding = self.velocity_gradient_and_stress(p, sub); // 4-5
            lap(&mut self.stage_times, 4);
            self.force(p); // 6
            lap(&mut self.stage_times, 5);
            rep.substeps += 1;
            self.integrate(p, forcing, t + done, sub, &mut rep)?; // 7
            lap(&mut self.stage_times, 6);
            done = if sub == remaining { dt } else { done + sub };
        }
        Ok(rep)
    }

    /// Stage 1: neighbour pairs with their kernel values — the list rebuilt when particles
    /// have moved more than its skin allows, otherwise re-evaluated in place.
    pub fn neighbours(&mut self, p: &Particles) {
        // The last integration measured the drift on its way (when no particle left since).
        let forced = std::mem::take(&mut self.rebuild);
        let stale = forced
            || match self.drift.take() {
                Some(d) if self.pairs.built_for() == p.len() => {
                    self.pairs.is_stale_after(&d, self.kernel.support())
                }
                _ => {
                    // The list records each kernel's reach length (h for a round one).
                    let reach: Vec<f64> = (0..p.len())
                        .map(|k| shape::reach_length(p.sml[k], p.shape[k]))
                        .collect();
                    self.pairs
                        .is_stale(&p.x, &p.y, &reach, self.kernel.support())
                }
            };
        // The concrete kernel, so its evaluation inlines into the pair loops.
        fn update<K: Kernel>(d: &mut Dynamics, p: &Particles, k: &K, stale: bool) {
            let shaped = d.shaped();
            if stale {
                let h_min = (0..p.len())
                    .map(|k| p.sml[k] * shape::axes(p.shape[k]).0)
                    .fold(f64::INFINITY, f64::min);
                let skin = d.params.neighbour_skin * if h_min.is_finite() { h_min } else { 0.0 };
                d.pairs = if shaped {
                    PairList::build_shaped(&p.x, &p.y, &p.sml, &p.shape, k, skin)
                } else {
                    PairList::build_with_skin(&p.x, &p.y, &p.sml, k, skin)
                };
                d.rebuilds += 1;
            } else if shaped {
                d.pairs.refresh_shaped(&p.x, &p.y, &p.sml, &p.shape, k);
            } else {
                d.pairs.refresh(&p.x, &p.y, &p.sml, k);
            }
        }
        match self.params.kernel {
            KernelChoice::Gaussian { cutoff } => update(self, p, &Gaussian::new(cutoff), stale),
            KernelChoice::WendlandC2 => update(self, p, &WendlandC2, stale),
        }
    }

    /// True when kernels are ellipses ([`DynParams::sml_aspect_max`] > 1).
    fn shaped(&self) -> bool {
        self.params.sml_aspect_max > 1.0
    }

    /// Tells the dynamics the particle set changed outside its step (particles removed or
    /// added, indices shifted): the next neighbour stage rebuilds the pair list. Without this a
    /// removal and an addition in one step would leave the count equal and the stored pairs
    /// pointing at other particles.
    pub fn particles_changed(&mut self) {
        self.rebuild = true;
        self.drift = None;
    }

    /// Times the neighbour list was rebuilt (rather than re-evaluated).
    pub fn rebuilds(&self) -> usize {
        self.rebuilds
    }

    /// What the next steps depend on besides the particles (for a checkpoint): the pair list
    /// as it stands (its pairs, order and skin decide the sums' bits), the drift the last
    /// integration measured, a pending rebuild, and the particle volumes of the last density
    /// stage. The other arrays are work space, written before they are read.
    pub fn state(&self) -> DynamicsState {
        DynamicsState {
            pairs: self.pairs.to_state(),
            rebuilds: self.rebuilds,
            drift: self.drift,
            rebuild: self.rebuild,
            vol: self.vol.clone(),
            land_in_density: self.land_in_density,
        }
    }

    /// Takes up a state from [`Dynamics::state`] for `n` particles; refuses (saying why) a
    /// pair list no build could have made, leaving the dynamics as they were (every check comes
    /// before the first change).
    pub fn restore(&mut self, s: DynamicsState, n: usize) -> Result<(), String> {
        if !(s.vol.is_empty() || s.vol.len() == n) {
            return Err(format!(
                "{} particle volumes for {n} particles",
                s.vol.len()
            ));
        }
        self.pairs = PairList::from_state(s.pairs, n)?;
        self.rebuilds = s.rebuilds;
        self.drift = s.drift;
        self.rebuild = s.rebuild;
        self.vol = s.vol;
        self.land_in_density = s.land_in_density;
        Ok(())
    }

    /// Stage 2a: the land under each particle's kernel (none without a coast wall).
    pub fn coast(&mut self, p: &Particles) {
        let (Some(w), Some(mask)) = (&self.wall, self.domain.mask.as_ref()) else {
            self.land_share.clear();
            self.land_gradient.clear();
            return;
        };
        fn fill<K: Kernel>(
            w: &CoastWall,
            mask: &crate::dynamics::boundary::LandMask,
            k: &K,
            p: &Particles,
            share: &mut Vec<f64>,
            gradient: &mut Vec<[f64; 2]>,
        ) {
            (0..p.len())
                .into_par_iter()
                .with_min_len(256)
                .map(|i| {
                    let hm = shape::tensor(p.sml[i], p.shape[i]);
                    let l = w.land_under_tensor(mask, k, p.x[i], p.y[i], hm);
                    (wall::ice_share(l.fraction), l.gradient)
                })
                .unzip_into_vecs(share, gradient);
        }
        let (f, g) = (&mut self.land_share, &mut self.land_gradient);
        match self.params.kernel {
            KernelChoice::Gaussian { cutoff } => fill(w, mask, &Gaussian::new(cutoff), p, f, g),
            KernelChoice::WendlandC2 => fill(w, mask, &WendlandC2, p, f, g),
        }
    }

    /// The ice's share of a kernel of smoothing tensor `hm` ([h_xx, h_xy, h_yy], m; h I for a
    /// round kernel of smoothing length h) centred on (x, y), for the gridded
    /// output: 1 − min(Γ, [`wall::GAMMA_MAX`]) at a sea point whose kernel reaches land, with
    /// the coast as a wall; 1 without the wall (the model's own density is then truncated too)
    /// and on land (a land node is left as summed).
    pub fn ice_share_at(&self, x: f64, y: f64, hm: [f64; 3]) -> f64 {
        match (&self.wall, self.domain.mask.as_ref()) {
            (Some(w), Some(mask)) if !self.domain.is_land(x, y) => wall::ice_share(
                w.land_under_tensor(mask, self.kernel.as_ref(), x, y, hm)
                    .fraction,
            ),
            _ => 1.0,
        }
    }

    /// Projects `p` onto `grid` for output ([`project_with_coast`]): with the coast as a wall,
    /// M and N at a sea node near a coast count the land under its kernel as the model's density
    /// does, so a uniform cover reads uniform up to the coast (within the land fraction's cap).
    /// N is divided only when the particles' M carries the land's share: with bare sums (freshly
    /// seeded particles) each coastal particle's weight m/M is already too large by its own
    /// 1/(1 − Γ), which stands in for the node's.
    pub fn project(&self, p: &Particles, grid: Grid2, min_cover: f64) -> Gridded {
        project_with_coast(
            p,
            self.kernel.as_ref(),
            grid,
            min_cover,
            self.params.n_max,
            &|x, y, hm| self.ice_share_at(x, y, hm),
            self.land_in_density,
        )
    }

    /// Stage 2b: mass density, concentration and thickness, smoothing length, particle volumes.
    pub fn density(&mut self, p: &mut Particles) {
        match self.params.kernel {
            KernelChoice::Gaussian { cutoff } => self.density_with(p, &Gaussian::new(cutoff)),
            KernelChoice::WendlandC2 => self.density_with(p, &WendlandC2),
        }
    }

    /// [`Dynamics::density`] with the concrete kernel (so it inlines into the pair sums).
    fn density_with<K: Kernel>(&mut self, p: &mut Particles, kernel: &K) {
        let q = &self.params;
        let c = DensityParams {
            rho_ice: q.rho_ice,
            n_max: q.n_max,
            sml_ratio_max: q.sml_ratio_max,
            sml_relaxation: q.sml_relaxation,
            bulk_modulus: q.bulk_modulus,
        };
        density::update(
            p,
            &self.pairs,
            kernel,
            &c,
            &self.land_share,
            &mut self.vol,
            &mut self.density,
        );
        self.land_in_density = !self.land_share.is_empty();
    }

    /// Stage 3: the time-step limits.
    pub fn limits(&self, p: &Particles) -> Limits {
        limits(&self.params, p, self.domain.mask.as_ref().map(|m| m.cell()))
    }

    /// Stages 4-5 in one sweep: each particle's velocity gradient, then, as soon as it is
    /// complete, its VEP stress update (which needs only the particle's own gradient).
    /// Returns the number of yielding particles.
    pub fn velocity_gradient_and_stress(&mut self, p: &mut Particles, dt: f64) -> usize {
        let n = p.len();
        self.s_over_m2.resize(n, [0.0; 3]);
        self.grad_scratch.resize(n, [0.0; 4]);
        let ranges = sweep::ranges(n);
        let pieces: Vec<_> = ranges
            .iter()
            .cloned()
            .zip(sweep::split(&mut p.elastic, &ranges))
            .zip(sweep::split(&mut p.stress, &ranges))
            .zip(sweep::split(&mut self.s_over_m2, &ranges))
            .zip(sweep::split(&mut self.grad_scratch, &ranges))
            .zip(sweep::split(&mut p.shape, &ranges))
            .collect();
        let vep = rheology::Vep::new(&self.params);
        let aspect = self.params.sml_aspect_max;
        let (pairs, vol, land) = (&self.pairs, &self.vol, &self.land_gradient);
        let (conc, thickness, dens) = (&p.conc, &p.thickness, &p.dens);
        let moving = Kinematics { u: &p.u, v: &p.v };
        sweep::sum_pieces(pieces, |(((((r, elastic), stress), sm), acc), shapes)| {
            let mut yielding = 0;
            velocity_gradient_sweep(moving, pairs, vol, r, acc, |o, k, mut grad| {
                if let Some(&l) = land.get(k) {
                    let g = wall::velocity_gradient_term([moving.u[k], moving.v[k]], l);
                    for (a, b) in grad.iter_mut().zip(g) {
                        *a += b;
                    }
                }
                // The kernel follows the deformation, the coast's compression included (without
                // it the profile at the coast is worse: 15.8 % against 8.9 % at 20 m/s ramped).
                if aspect > 1.0 {
                    shapes[o] = shape::evolve(shapes[o], grad, dt, aspect);
                }
                let u = vep.update(elastic[o], grad, conc[k], dt);
                elastic[o] = u.elastic;
                stress[o] = u.total;
                sm[o] = stress_over_m2(conc[k], thickness[k], dens[k], u.total);
                yielding += usize::from(u.yielded);
            });
            yielding
        })
    }

    /// Stage 6: internal stress divergence.
    pub fn force(&mut self, p: &Particles) {
        let q = &self.params;
        let av = artificial_sound_speed(q);
        internal_acceleration(
            p,
            &self.pairs,
            &self.s_over_m2,
            av,
            &mut self.acc,
            &mut self.acc_scratch,
        );
        if !self.land_gradient.is_empty() {
            let (share, gradient) = (&self.land_share, &self.land_gradient);
            let (sm, dens) = (&self.s_over_m2, &p.dens);
            self.acc
                .par_iter_mut()
                .with_min_len(1024)
                .enumerate()
                .for_each(|(k, a)| {
                    *a = wall::with_land(*a, dens[k], sm[k], share[k], gradient[k]);
                });
        }
    }

    /// The internal accelerations (m/s²) the last [`Dynamics::force`] left, one per particle.
    pub fn internal_accelerations(&self) -> &[[f64; 2]] {
        &self.acc
    }

    /// Stage 7: velocities (external forces, implicit drag and Coriolis), positions, coasts and
    /// open boundaries. The forcing is sampled and checked for every particle before anything
    /// moves; the state is checked for NaN before particles are counted as outflow.
    pub fn integrate(
        &mut self,
        p: &mut Particles,
        forcing: &dyn DynForcing,
        t: f64,
        dt: f64,
        rep: &mut DynReport,
    ) -> Result<(), DynError> {
        // Sample and check the forcing of every particle in one pass, before anything moves.
        let n = p.len();
        self.samples.resize(n, Sample::default());
        let ranges = sweep::ranges(n);
        let pieces: Vec<_> = ranges
            .iter()
            .cloned()
            .zip(sweep::split(&mut self.samples, &ranges))
            .collect();
        let (px, py) = (&p.x, &p.y);
        let ok = sweep::reduce_pieces(
            pieces,
            || true,
            |(r, samples)| {
                let mut ok = true;
                for (s, k) in samples.iter_mut().zip(r) {
                    match forcing.sample(px[k], py[k], t) {
                        Some(f) if finite_sample(&f) => *s = f,
                        _ => ok = false,
                    }
                }
                ok
            },
            |a, b| a && b,
        );
        if !ok {
            return Err(forcing_error(p, forcing, t));
        }
        let samples = &self.samples;
        let params = &self.params;
        let domain = &self.domain;
        let acc = &self.acc;
        // The coast's artificial viscosity, implicit after the other forces
        // ([`wall::viscosity_step`]); none without the wall or with coast_viscosity = 0.
        let av_w = if self.land_gradient.is_empty() {
            0.0
        } else {
            params.coast_viscosity * artificial_sound_speed(params)
        };
        let (land_share, land_gradient) = (&self.land_share, &self.land_gradient);
        let pairs = &self.pairs;
        let (thickness, conc, dens, stress, sml, shapes) =
            (&p.thickness, &p.conc, &p.dens, &p.stress, &p.sml, &p.shape);
        let pieces: Vec<_> = ranges
            .iter()
            .cloned()
            .zip(sweep::split(&mut p.x, &ranges))
            .zip(sweep::split(&mut p.y, &ranges))
            .zip(sweep::split(&mut p.u, &ranges))
            .zip(sweep::split(&mut p.v, &ranges))
            .collect();
        // (coast contacts, shortest drag time scale, any particle outside, every state value
        // finite, drift of the pair list) in one reduction; counts, minima, maxima and flags do
        // not depend on the reduction order.
        type Summary = (usize, f64, bool, bool, Drift);
        let combine = |a: Summary, b: Summary| -> Summary {
            (
                a.0 + b.0,
                a.1.min(b.1),
                a.2 || b.2,
                a.3 && b.3,
                Drift::merge(a.4, b.4),
            )
        };
        let none = || (0, f64::INFINITY, false, true, Drift::NONE);
        let (contacts, tau_min, outside, finite, drift) = sweep::reduce_pieces(
            pieces,
            none,
            |((((r, xs), ys), us), vs)| {
                let mut sum = none();
                for (o, k) in r.enumerate() {
                    let (x, y, u, v) = (&mut xs[o], &mut ys[o], &mut us[o], &mut vs[o]);
                    let f = samples[k];
                    let mut vel = implicit_velocity(params, [*u, *v], thickness[k], &f, acc[k], dt);
                    // Nothing to damp where no land is under the kernel (most particles):
                    // the driving stress is formed only where ∇Γ ≠ 0.
                    if av_w > 0.0 && land_gradient[k] != [0.0, 0.0] {
                        vel = wall::viscosity_step(
                            vel,
                            land_gradient[k],
                            land_share[k],
                            sml[k],
                            av_w,
                            driving_stress(params, thickness[k], &f),
                            dt,
                        );
                    }
                    let (ex, ey) = (f.current[0] - vel[0], f.current[1] - vel[1]);
                    let dw = (ex * ex + ey * ey).sqrt();
                    let tau =
                        params.rho_ice * thickness[k] / (params.rho_water * params.c_water * dw);
                    let mut pos = [*x, *y];
                    let contact = domain.advance(&mut pos, &mut vel, dt, params.coast_slip);
                    (*x, *y, *u, *v) = (pos[0], pos[1], vel[0], vel[1]);
                    let finite = pos
                        .iter()
                        .chain(&vel)
                        .chain(&stress[k])
                        .all(|c| c.is_finite())
                        && thickness[k].is_finite()
                        && conc[k].is_finite()
                        && dens[k].is_finite();
                    sum = combine(
                        sum,
                        (
                            usize::from(contact),
                            tau,
                            !domain.contains(pos[0], pos[1]),
                            finite,
                            pairs.drift_of(
                                k,
                                pos[0],
                                pos[1],
                                shape::reach_length(sml[k], shapes[k]),
                            ),
                        ),
                    );
                }
                sum
            },
            combine,
        );
        if !finite {
            check_finite(p, rep.substeps)?;
        }
        self.drift = (!outside).then_some(drift);
        rep.coast_contacts += contacts;
        rep.drag_time_scale_s = rep.drag_time_scale_s.min(tau_min);
        if outside {
            let n = p.len();
            let keep: Vec<bool> = (0..n).map(|k| domain.contains(p.x[k], p.y[k])).collect();
            rep.outflow_mass += (0..n).filter(|&k| !keep[k]).map(|k| p.mass[k]).sum::<f64>();
            rep.outflow.extend(
                (0..n)
                    .filter(|&k| !keep[k])
                    .map(|k| (p.id[k], [p.x[k], p.y[k], p.sml[k]])),
            );
            rep.outflow_particles += p.retain(&keep);
        }
        Ok(())
    }
}

/// α c, the artificial viscosity's coefficient times the elastic wave speed
/// c = √((K_b + G)/ρ_i), m/s ([`crate::dynamics::momentum`]).
#[inline]
fn artificial_sound_speed(q: &DynParams) -> f64 {
    q.artificial_viscosity * ((q.bulk_modulus + q.shear_modulus) / q.rho_ice).sqrt()
}

/// True if every component of a forcing sample is finite.
#[inline]
fn finite_sample(f: &Sample) -> bool {
    f.wind
        .iter()
        .chain(&f.current)
        .chain(&f.slope)
        .all(|c| c.is_finite())
}

/// The error for the first particle whose forcing is missing or not finite.
fn forcing_error(p: &Particles, forcing: &dyn DynForcing, t: f64) -> DynError {
    for k in 0..p.len() {
        let Some(s) = forcing.sample(p.x[k], p.y[k], t) else {
            return DynError::NoForcing {
                particle: k,
                x: p.x[k],
                y: p.y[k],
            };
        };
        let fields = [
            ("wind", s.wind),
            ("current", s.current),
            ("sea-surface slope", s.slope),
        ];
        if let Some((field, v)) = fields.iter().find(|f| !f.1.iter().all(|c| c.is_finite())) {
            return DynError::BadForcing {
                particle: k,
                field,
                value: if v[0].is_finite() { v[1] } else { v[0] },
            };
        }
    }
    // Unreachable unless the forcing changes its answer between two calls.
    DynError::NoForcing {
        particle: 0,
        x: f64::NAN,
        y: f64::NAN,
    }
}

/// The chokepoint: every state quantity finite (the first offender by index is reported).
fn check_finite(p: &Particles, substep: usize) -> Result<(), DynError> {
    let fields: [(&'static str, &[f64]); 7] = [
        ("x", &p.x),
        ("y", &p.y),
        ("u", &p.u),
        ("v", &p.v),
        ("thickness", &p.thickness),
        ("concentration", &p.conc),
        ("mass density", &p.dens),
    ];
    // One parallel pass for the common case; the search for the culprit only on failure.
    let finite = |k: usize| {
        fields.iter().all(|f| f.1[k].is_finite()) && p.stress[k].iter().all(|c| c.is_finite())
    };
    if (0..p.len()).into_par_iter().with_min_len(4096).all(finite) {
        return Ok(());
    }
    for (quantity, values) in fields {
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(DynError::NonFinite {
                particle: k,
                quantity,
                value: values[k],
                substep,
            });
        }
    }
    let k = (0..p.len()).find(|&k| !finite(k)).unwrap_or(0);
    let value = p
        .stress
        .get(k)
        .and_then(|s| s.iter().copied().find(|c| !c.is_finite()));
    Err(DynError::NonFinite {
        particle: k,
        quantity: "stress",
        value: value.unwrap_or(f64::NAN),
        substep,
    })
}
