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

/// Why a state does not fit a model.
#[derive(Debug, thiserror::Error)]
#[error("the saved model state does not fit this model: {what} is {found}, expected {expected}")]
pub struct StateMismatch {
    /// What differs.
    pub what: &'static str,
    /// In the state.
    pub found: usize,
    /// In the model.
    pub expected: usize,
}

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
    /// open-water nodes, that the columns have this model's layers and that the pairs point at
    /// particles; on a mismatch the model is left as it was.
    pub fn restore(&mut self, s: ModelState) -> Result<(), StateMismatch> {
        let n = s.particles.len();
        let check = |what, found: usize, expected: usize| {
            if found == expected {
                Ok(())
            } else {
                Err(StateMismatch {
                    what,
                    found,
                    expected,
                })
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
        let pairs = &s.dynamics.pairs;
        check("pairs.j", pairs.j.len(), pairs.i.len())?;
        if let Some(&k) = pairs.i.iter().chain(&pairs.j).find(|&&k| k as usize >= n) {
            return Err(StateMismatch {
                what: "a pair's particle index",
                found: k as usize,
                expected: n,
            });
        }
        self.particles = s.particles;
        self.columns = s.columns;
        self.last = s.last;
        self.diag = s.diag;
        self.departed = s.departed;
        self.nodes.pool = s.pool;
        self.budget = s.budget;
        self.dynamics.restore(s.dynamics);
        Ok(())
    }
}
