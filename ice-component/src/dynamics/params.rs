//! Parameters of the SPH dynamics: every constant of eq. 14 and of the VEP rheology
//! (PHYSICS.md §2) with its unit and default, plus the numerical choices. Defaults are the
//! paper's Table 1 where it gives them; the rheology coefficients are starting values marked
//! \[unsure\] in PHYSICS.md (Ji, Yue & Yao 2002; Ji et al. 2005 were not available to confirm them).

use crate::sph::KernelChoice;

/// How the wind stress is formed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WindStress {
    /// τ_a = N ρ_a c_a |V_a| V_a (the paper's approximation).
    Absolute,
    /// τ_a = N ρ_a c_a |V_a − V| (V_a − V).
    Relative,
}

/// Parameters of the ice dynamics. SI units.
#[derive(Clone, Debug, PartialEq)]
pub struct DynParams {
    /// Ice density ρ_i, kg/m³ (Table 1: 917).
    pub rho_ice: f64,
    /// Air density ρ_a, kg/m³ (Table 1: 1.29).
    pub rho_air: f64,
    /// Air-ice drag coefficient c_a (Table 1: 0.0015).
    pub c_air: f64,
    /// Water density ρ_w, kg/m³ (Table 1: 1006).
    pub rho_water: f64,
    /// Water-ice drag coefficient c_w (Table 1: 0.0025).
    pub c_water: f64,
    /// Coriolis parameter f = 2Ω sin(lat), 1/s (default at 40.5°N: 9.47e-5).
    pub coriolis: f64,
    /// Gravity g, m/s².
    pub gravity: f64,
    /// Wind-stress form.
    pub wind_stress: WindStress,
    /// Maximum concentration N_max (eq. 17).
    pub n_max: f64,
    /// Strength constant P*, N/m² (CICE: 2.75e4): P = P* h exp(−C (1 − N)), N/m.
    pub p_star: f64,
    /// Strength concentration constant C (CICE: 20).
    pub c_strength: f64,
    /// Internal friction angle φ of the Mohr-Coulomb yield, degrees (30-46; default 30).
    pub friction_angle_deg: f64,
    /// Elastic shear modulus G, Pa (an effective value; default 1e6 Pa). The moduli set how
    /// much ice at yield is compressed elastically, σ/(K_b + G): with 1e5 Pa a confined pack at
    /// its strength (≈ 48 kPa per metre of ice at N = 1) was ~24 % compressed and a pile-up's
    /// pack 15-30 % too short (issue 13); with 1e6 Pa, 2.4 %. Stiffer ice needs shorter
    /// sub-steps: the elastic limit is cfl · h_min/√((K_b + G)/ρ_i), 10.7 s at h = 1 km.
    pub shear_modulus: f64,
    /// Elastic bulk modulus K_b, Pa.
    pub bulk_modulus: f64,
    /// Shear viscosity η, Pa s.
    pub shear_viscosity: f64,
    /// Bulk viscosity ζ, Pa s.
    pub bulk_viscosity: f64,
    /// Kernel (default Gaussian cut at 3h).
    pub kernel: KernelChoice,
    /// Largest ratio between a particle's smoothing length and its initial one (eq. 7 bound).
    pub sml_ratio_max: f64,
    /// Largest ratio of the axes of a particle's kernel (default 1: round kernels). Above 1
    /// each kernel is an ellipse that follows the deformation of its neighbourhood, its area
    /// still set by eq. 7 ([`crate::sph::shape`]). At 3 a pack pushed onto a coast keeps its
    /// rows coupled and the ice against the coast within 10 % of the balance in 8 of 10 cases,
    /// but the first ice to arrive outruns the free drift by up to 22 % (≤ 0.5 % with
    /// [`DynParams::coast_viscosity`] = 1, which moves other figures), and a step costs about
    /// 2.5 times as much: an option (`docs/dynamics.md`).
    pub sml_aspect_max: f64,
    /// Relaxation θ of the smoothing-length update toward eq. 7 per sub-step (1: eq. 7
    /// literally, which is unstable at ice edges; default 0.25, see
    /// [`crate::sph::density::update`]).
    pub sml_relaxation: f64,
    /// Skin of the neighbour list in units of the smallest smoothing length: pairs up to
    /// support·h + skin are kept, and the list is rebuilt only when particles have moved
    /// enough to need it (0: rebuilt every sub-step; default 0.15).
    pub neighbour_skin: f64,
    /// Safety factor on every time-step limit (the step is at most this fraction of a limit).
    pub cfl: f64,
    /// Sub-cycle automatically when the step exceeds a limit; otherwise stop with an error.
    pub subcycle: bool,
    /// With `subcycle` off: refuse a step beyond the computed limits (default). `false` runs
    /// the step as given whatever the limits say: for stability experiments only
    /// (`seaice study stability` finds where the scheme really fails, against the limits), a
    /// step that is unstable then stops the run at the first non-finite particle value.
    pub enforce_limits: bool,
    /// Most sub-steps allowed in one step before the step fails.
    pub max_substeps: usize,
    /// Tangential velocity kept by a particle stopped at a coast (1: free slip, 0: no slip).
    pub coast_slip: f64,
    /// The coast as a wall (default on): the land under each kernel counts in the density and
    /// holds the ice's normal stress ([`crate::dynamics::wall`]). Off: the coast is only
    /// kinematic (a particle's move into land is stopped), the model before issue 13.
    pub coast_wall: bool,
    /// Monaghan's artificial viscosity α (0: none): a pressure α c h̄ |V_ij·r_ij|/((r² +
    /// 0.01h̄²) M̄) between approaching particles, c = √((K_b + G)/ρ_i) the elastic wave speed
    /// ([`crate::dynamics::momentum`]). It damps particle-scale noise and leaves uniform motion
    /// (free drift) untouched.
    pub artificial_viscosity: f64,
    /// The coast's share of the artificial viscosity (default 0: none), a multiplier of α:
    /// the mirror across the coast, which moves with the particle's normal velocity reversed,
    /// damps the particle's approach to land the forcing drives it onto, at the rate of
    /// Monaghan's viscous pressure α_w α c h D_w/M with D_w the mirror's part of ∇·V, integrated
    /// implicitly ([`crate::dynamics::wall::viscosity_step`]). At 1, with ellipsoidal kernels,
    /// the first ice to reach a coast no longer outruns the free drift (≤ 1.005 × in the pile-up
    /// matrix, against 1.22 × without); it is an option (`docs/dynamics.md`).
    pub coast_viscosity: f64,
}

impl Default for DynParams {
    fn default() -> Self {
        DynParams {
            rho_ice: crate::constants::RHO_ICE,
            rho_air: crate::constants::RHO_AIR,
            c_air: 0.0015,
            rho_water: 1006.0,
            c_water: 0.0025,
            coriolis: coriolis_at(40.5),
            gravity: 9.81,
            wind_stress: WindStress::Absolute,
            n_max: 1.0,
            p_star: 2.75e4,
            c_strength: 20.0,
            friction_angle_deg: 30.0,
            shear_modulus: 1.0e6,
            bulk_modulus: 1.0e6,
            shear_viscosity: 2.5e5,
            bulk_viscosity: 2.5e5,
            kernel: KernelChoice::default(),
            sml_ratio_max: 2.0,
            sml_aspect_max: 1.0,
            sml_relaxation: 0.25,
            neighbour_skin: 0.15,
            cfl: 0.5,
            subcycle: true,
            enforce_limits: true,
            max_substeps: 1000,
            coast_slip: 0.5,
            coast_wall: true,
            artificial_viscosity: 1.0,
            coast_viscosity: 0.0,
        }
    }
}

/// Earth's rotation rate, rad/s.
pub const OMEGA: f64 = 7.292_115e-5;

/// f = 2Ω sin(lat).
pub fn coriolis_at(lat_deg: f64) -> f64 {
    2.0 * OMEGA * lat_deg.to_radians().sin()
}

/// A parameter out of its range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("dynamics parameter {name} = {value}: {allowed}")]
pub struct DynParamError {
    /// Parameter.
    pub name: &'static str,
    /// Value.
    pub value: f64,
    /// Allowed range.
    pub allowed: &'static str,
}

impl DynParams {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), DynParamError> {
        let check = |name, value: f64, ok: bool, allowed| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(DynParamError {
                    name,
                    value,
                    allowed,
                })
            }
        };
        let positive = "must be finite and > 0";
        let non_negative = "must be finite and ≥ 0";
        check("rho_ice", self.rho_ice, self.rho_ice > 0.0, positive)?;
        check("rho_air", self.rho_air, self.rho_air > 0.0, positive)?;
        check("c_air", self.c_air, self.c_air >= 0.0, non_negative)?;
        check("rho_water", self.rho_water, self.rho_water > 0.0, positive)?;
        check("c_water", self.c_water, self.c_water >= 0.0, non_negative)?;
        check(
            "coriolis",
            self.coriolis,
            self.coriolis.abs() <= 2.0 * OMEGA,
            "|f| must be ≤ 2Ω = 1.46e-4 1/s",
        )?;
        check("gravity", self.gravity, self.gravity >= 0.0, non_negative)?;
        check(
            "n_max",
            self.n_max,
            self.n_max > 0.0 && self.n_max <= 1.0,
            "must lie in (0, 1]",
        )?;
        check("p_star", self.p_star, self.p_star > 0.0, positive)?;
        check(
            "c_strength",
            self.c_strength,
            self.c_strength >= 0.0,
            non_negative,
        )?;
        check(
            "friction_angle_deg",
            self.friction_angle_deg,
            self.friction_angle_deg > 0.0 && self.friction_angle_deg < 90.0,
            "must lie in (0, 90) degrees",
        )?;
        check(
            "shear_modulus",
            self.shear_modulus,
            self.shear_modulus >= 0.0,
            non_negative,
        )?;
        check(
            "bulk_modulus",
            self.bulk_modulus,
            self.bulk_modulus >= 0.0,
            non_negative,
        )?;
        check(
            "shear_viscosity",
            self.shear_viscosity,
            self.shear_viscosity >= 0.0,
            non_negative,
        )?;
        check(
            "bulk_viscosity",
            self.bulk_viscosity,
            self.bulk_viscosity >= 0.0,
            non_negative,
        )?;
        if let KernelChoice::Gaussian { cutoff } = self.kernel {
            check(
                "kernel.cutoff",
                cutoff,
                (1.0..=6.0).contains(&cutoff),
                "must lie in [1, 6] smoothing lengths",
            )?;
        }
        check(
            "sml_ratio_max",
            self.sml_ratio_max,
            self.sml_ratio_max >= 1.0,
            "must be ≥ 1",
        )?;
        check(
            "sml_aspect_max",
            self.sml_aspect_max,
            (1.0..=16.0).contains(&self.sml_aspect_max),
            "must lie in [1, 16]",
        )?;
        check(
            "sml_relaxation",
            self.sml_relaxation,
            self.sml_relaxation > 0.0 && self.sml_relaxation <= 1.0,
            "must lie in (0, 1]",
        )?;
        check(
            "neighbour_skin",
            self.neighbour_skin,
            (0.0..=3.0).contains(&self.neighbour_skin),
            "must lie in [0, 3] smoothing lengths",
        )?;
        check(
            "cfl",
            self.cfl,
            self.cfl > 0.0 && self.cfl <= 1.0,
            "must lie in (0, 1]",
        )?;
        check(
            "max_substeps",
            self.max_substeps as f64,
            self.max_substeps >= 1,
            "must be ≥ 1",
        )?;
        check(
            "coast_slip",
            self.coast_slip,
            (0.0..=1.0).contains(&self.coast_slip),
            "must lie in [0, 1]",
        )?;
        check(
            "artificial_viscosity",
            self.artificial_viscosity,
            self.artificial_viscosity >= 0.0,
            non_negative,
        )?;
        check(
            "coast_viscosity",
            self.coast_viscosity,
            self.coast_viscosity >= 0.0,
            non_negative,
        )?;
        Ok(())
    }

    /// Compressive strength per unit thickness P/h = P* exp(−C (1 − N)), Pa.
    pub fn strength_pa(&self, conc: f64) -> f64 {
        self.p_star * (-self.c_strength * (1.0 - conc)).exp()
    }
}
