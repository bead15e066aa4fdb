//! Smoothed particle hydrodynamics of the ice cover (eq. 1-7, 15-17; PHYSICS.md §1): particle
//! sets, kernels, neighbour search, ice mass density, concentration and thickness, variable
//! smoothing length and SPH interpolation onto grids. No I/O.
//!
//! - [`particles`]: the particle set (structure of arrays) and lattice seeding;
//! - [`kernel`]: the kernel trait, the paper's Gaussian and the compact Wendland C2;
//! - [`neighbours`]: cell lists and the deterministic once-per-pair neighbour list;
//! - [`sweep`]: deterministic parallel sweeps computing each pair interaction once;
//! - [`density`]: eq. 15-17 and eq. 7;
//! - [`interpolate`]: particle fields projected onto a regular grid (eq. 2, 15);
//! - [`shape`]: anisotropic (ellipsoidal) kernels that follow the deformation (ASPH).

pub mod density;
pub mod interpolate;
pub mod kernel;
pub mod neighbours;
pub mod particles;
pub mod shape;
pub mod sweep;

pub use kernel::{Kernel, KernelChoice};
pub use neighbours::PairList;
pub use particles::Particles;
