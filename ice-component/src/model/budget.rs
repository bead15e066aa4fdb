//! The mass budget of the ice (kg): every change of the particles' mass is booked under its
//! cause, and the sum must match the particles (plus the frazil waiting at open-water nodes)
//! to round-off:
//!
//!   mass + frazil pool + outflow + surface melt + sublimation − basal − new ice = initial.

/// Mass booked by cause, kg (signed as named: `basal` is growth minus melt at the base,
/// `sublimation` is sublimation minus deposition).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MassBudget {
    /// Ice mass at the start.
    pub initial: f64,
    /// Net basal growth (growth − melt), including the column's regime changes.
    pub basal: f64,
    /// Surface melt.
    pub surface_melt: f64,
    /// Net sublimation (sublimation − deposition).
    pub sublimation: f64,
    /// New ice formed in open water (frazil).
    pub new_ice: f64,
    /// Mass that left through open boundaries.
    pub outflow: f64,
}

impl MassBudget {
    /// Relative residual given the particles' mass and the frazil pool, kg.
    pub fn residual(&self, mass: f64, pool: f64) -> f64 {
        let lhs = mass + pool + self.outflow + self.surface_melt + self.sublimation;
        let rhs = self.initial + self.basal + self.new_ice;
        let scale = [
            self.initial,
            mass,
            pool,
            self.outflow,
            self.surface_melt.abs(),
            self.sublimation.abs(),
            self.basal.abs(),
            self.new_ice,
        ]
        .into_iter()
        .fold(f64::MIN_POSITIVE, f64::max);
        (lhs - rhs) / scale
    }
}
