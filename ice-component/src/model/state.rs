//! The model's state as data, for checkpoints: everything a later step reads that the scene
//! does not give (the particles, their columns and interval sums, the frazil pools, the budget
//! and the dynamics' neighbour-list state). [`IceModel::state`] takes it, [`IceModel::restore`]
//! puts it back into a model built from the same scene, after checking it fits. Writing and
//! reading files is the app's job (`app::checkpoint`).

use serde::{Deserialize, Serialize};

use super::{Departed, IceModel, MassBudget, ParticleDiag};
use crate::pipeline::DynamicsState;
use crate::sph::Particles;
use crate::thermo::{Column, StepReport};

/// A model's state ([`IceModel::state`]).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelState {
    /// The particles (with their identities and the next identity).
    pub particles: Particles,
    /// One column per particle.
    pub columns: Vec<Column>,
    /// Each column's last step.
    pub last: Vec<StepReport>,
    /// Sums over the last interval, per particle.
    pub diag: Vec<ParticleDiag>,
    /// Particles that left in the last interval.
    pub departed: Vec<Departed>,
    /// Frazil waiting at each open-water node, m³.
    pub pool: Vec<f64>,
    /// The mass budget so far.
    pub budget: MassBudget,
    /// The dynamics' neighbour-list state.
    pub dynamics: DynamicsState,
}

/// Why a state does not fit a model (what differs, in words).
#[derive(Debug, thiserror::Error)]
#[error("the saved model state does not fit this model: {0}")]
pub struct StateMismatch(pub String);

impl IceModel {
    /// The state a later step depends on (a copy).
    pub fn state(&self) -> ModelState {
        ModelState {
            particles: self.particles.clone(),
            columns: self.columns.clone(),
            last: self.last.clone(),
            diag: self.diag.clone(),
            departed: self.departed.clone(),
            pool: self.nodes.pool.clone(),
            budget: self.budget,
            dynamics: self.dynamics.state(),
        }
    }

    /// Puts `s` back: afterwards the model steps exactly as the one `s` was taken from. Checks
    /// that every per-particle array has one entry per particle, that the pools match the
    /// open-water nodes, that the columns have this model's layers, that the identities are
    /// below the next one, and that the pair list is one a build could have made; on a mismatch
    /// the model is left as it was.
    pub fn restore(&mut self, s: ModelState) -> Result<(), StateMismatch> {
        let n = s.particles.len();
        let check = |what: &str, found: usize, expected: usize| {
            if found == expected {
                Ok(())
            } else {
                Err(StateMismatch(format!(
                    "{what} is {found}, expected {expected}"
                )))
            }
        };
        let p = &s.particles;
        for (what, len) in [
            ("particles.y", p.y.len()),
            ("particles.u", p.u.len()),
            ("particles.v", p.v.len()),
            ("particles.mass", p.mass.len()),
            ("particles.thickness", p.thickness.len()),
            ("particles.conc", p.conc.len()),
            ("particles.sml", p.sml.len()),
            ("particles.sml0", p.sml0.len()),
            ("particles.shape", p.shape.len()),
            ("particles.dens", p.dens.len()),
            ("particles.dens0", p.dens0.len()),
            ("particles.elastic", p.elastic.len()),
            ("particles.stress", p.stress.len()),
            ("particles.id", p.id.len()),
            ("columns", s.columns.len()),
            ("last", s.last.len()),
            ("diag", s.diag.len()),
        ] {
            check(what, len, n)?;
        }
        check("pool", s.pool.len(), self.nodes.pool.len())?;
        for c in &s.columns {
            if !c.t.is_empty() {
                check("layers of a column", c.t.len(), self.thermo.layers)?;
            }
        }
        // Room for new identities: a crafted next_id at the top would overflow at the first
        // new particle.
        let next = s.particles.next_id;
        if next > u64::MAX / 2 || s.particles.id.iter().any(|&id| id >= next) {
            return Err(StateMismatch(format!(
                "the particle identities are not all below the next one ({next})"
            )));
        }
        // A kernel's shape must be an ellipse of determinant 1 ([`crate::sph::shape`]): a
        // corrupted one would make every kernel sum it enters infinite or NaN.
        if let Some(k) = s.particles.shape.iter().position(|&[a, b, c]| {
            !(a.is_finite() && b.is_finite() && c.is_finite() && a > 0.0)
                || ((a * c - b * b) - 1.0).abs() > 1e-9
        }) {
            return Err(StateMismatch(format!(
                "particle {k}'s kernel shape {:?} is not a symmetric tensor of determinant 1",
                s.particles.shape[k]
            )));
        }
        // The last check: `Dynamics::restore` changes nothing when it refuses.
        self.dynamics
            .restore(s.dynamics, n)
            .map_err(|e| StateMismatch(format!("the neighbour list: {e}")))?;
        self.particles = s.particles;
        self.columns = s.columns;
        self.last = s.last;
        self.diag = s.diag;
        self.departed = s.departed;
        self.nodes.pool = s.pool;
        self.budget = s.budget;
        Ok(())
    }
}
