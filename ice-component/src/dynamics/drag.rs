//! External forces and the implicit update of velocity (eq. 14; PHYSICS.md §2):
//! wind drag τ_a, water drag τ_w, Coriolis −f k×V and sea-surface tilt −g∇ξ.
//!
//! Per unit mass, with M = ρ_i N h: τ/M = ρ c |ΔV| ΔV/(ρ_i h). Water drag (linearised with
//! |V_w − V| from the start of the step, as CICE does) and Coriolis are implicit — a 2×2 solve
//! per particle — so neither limits the time step:
//! [1 + dt c, −dt f; dt f, 1 + dt c] V' = V + dt (c V_w + a), c = ρ_w c_w |V_w − V|/(ρ_i h),
//! where a is the wind, tilt and internal-stress acceleration.

use super::forcing::Sample;
use super::params::{DynParams, WindStress};

/// The force per unit area the forcing puts on ice at rest, N/m²: the wind's stress
/// ρ_a c_a |U_a| U_a, the current's ρ_w c_w |U_w| U_w and the tilt's −ρ_i h g ∇ξ (Coriolis
/// and the water's drag of the ice's own motion act only on moving ice). Its direction is
/// where the forcing drives the ice, which the coast's viscosity asks for
/// ([`super::wall::viscosity_step`]).
#[inline]
pub fn driving_stress(p: &DynParams, thickness: f64, forcing: &Sample) -> [f64; 2] {
    let [wx, wy] = forcing.wind;
    let [cx, cy] = forcing.current;
    let ka = p.rho_air * p.c_air * (wx * wx + wy * wy).sqrt();
    let kw = p.rho_water * p.c_water * (cx * cx + cy * cy).sqrt();
    let tilt = p.rho_ice * thickness * p.gravity;
    [
        ka * wx + kw * cx - tilt * forcing.slope[0],
        ka * wy + kw * cy - tilt * forcing.slope[1],
    ]
}

/// New velocity of one particle after `dt` s.
#[inline]
pub fn implicit_velocity(
    p: &DynParams,
    vel: [f64; 2],
    thickness: f64,
    forcing: &Sample,
    internal: [f64; 2],
    dt: f64,
) -> [f64; 2] {
    let inv_mass = 1.0 / (p.rho_ice * thickness);
    let wind_rel = match p.wind_stress {
        WindStress::Absolute => forcing.wind,
        WindStress::Relative => [forcing.wind[0] - vel[0], forcing.wind[1] - vel[1]],
    };
    let wind_speed = (wind_rel[0] * wind_rel[0] + wind_rel[1] * wind_rel[1]).sqrt();
    let ka = p.rho_air * p.c_air * wind_speed * inv_mass;
    let ax = ka * wind_rel[0] - p.gravity * forcing.slope[0] + internal[0];
    let ay = ka * wind_rel[1] - p.gravity * forcing.slope[1] + internal[1];
    let dw = [forcing.current[0] - vel[0], forcing.current[1] - vel[1]];
    let c = p.rho_water * p.c_water * (dw[0] * dw[0] + dw[1] * dw[1]).sqrt() * inv_mass;
    let r1 = vel[0] + dt * (c * forcing.current[0] + ax);
    let r2 = vel[1] + dt * (c * forcing.current[1] + ay);
    let d = 1.0 + dt * c;
    let fdt = dt * p.coriolis;
    let det = d * d + fdt * fdt;
    [(d * r1 + fdt * r2) / det, (d * r2 - fdt * r1) / det]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The driving stress of each forcing alone, against its formula written out: the wind's
    /// ρ_a c_a |U_a| U_a (a 3-4-5 wind), the current's ρ_w c_w |U_w| U_w, and the tilt's
    /// −ρ_i h g ∇ξ (downhill); together their sum. The wind's share is the same whether the
    /// model's wind stress is absolute or relative: it is the stress on ice at rest.
    #[test]
    fn the_driving_stress_is_the_forcing_on_ice_at_rest() {
        let p = DynParams::default();
        let h = 0.3;
        let wind = Sample {
            wind: [3.0, -4.0],
            ..Sample::default()
        };
        let t = driving_stress(&p, h, &wind);
        let ka = p.rho_air * p.c_air * 5.0;
        assert!((t[0] - 3.0 * ka).abs() <= 1e-15 && (t[1] + 4.0 * ka).abs() <= 1e-15);
        let current = Sample {
            current: [0.0, -0.2],
            ..Sample::default()
        };
        let t = driving_stress(&p, h, &current);
        let kw = p.rho_water * p.c_water * 0.2;
        assert_eq!(t[0], 0.0);
        assert!((t[1] + 0.2 * kw).abs() <= 1e-15 && t[1] < 0.0);
        let tilt = Sample {
            slope: [1e-6, 0.0],
            ..Sample::default()
        };
        let t = driving_stress(&p, h, &tilt);
        let want = -p.rho_ice * h * p.gravity * 1e-6;
        assert!((t[0] - want).abs() <= 1e-17 && t[0] < 0.0 && t[1] == 0.0);
        let all = Sample {
            wind: wind.wind,
            current: current.current,
            slope: tilt.slope,
        };
        let t = driving_stress(&p, h, &all);
        assert!((t[0] - (3.0 * ka + want)).abs() <= 1e-15);
        assert!((t[1] - (-4.0 * ka - 0.2 * kw)).abs() <= 1e-15);
        let relative = DynParams {
            wind_stress: WindStress::Relative,
            ..DynParams::default()
        };
        assert_eq!(driving_stress(&relative, h, &all), t);
    }
}
