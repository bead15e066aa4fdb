//! Implicit heat conduction through the layered column (eq. 13) with brine heat capacity and
//! conductivity, penetrating shortwave as a source, the surface temperature as an extra unknown
//! (linearised surface balance, capped at the melting point) and the base held at the freezing
//! point. Picard iteration on the temperature-dependent coefficients; the heat capacity is the
//! enthalpy difference quotient, so at convergence the scheme conserves energy exactly
//! (Bitz & Lipscomb 1999, as in Icepack).
//!
//! Geometry: z downward from the surface, N equal layers of thickness Δz = h/N, temperatures at
//! layer centres; the surface and base sit Δz/2 from the outer centres.

use super::enthalpy::{conductivity, enthalpy, heat_capacity, warmest};
use super::params::ThermoParams;

/// The upper boundary.
#[derive(Clone, Copy)]
pub enum Top<'a> {
    /// Surface temperature solved from the energy balance: `flux(T)` returns the net flux into
    /// the surface from the atmosphere (W/m², positive down) and its derivative; T is capped at
    /// `t_melt`.
    Free {
        /// Net atmospheric flux and derivative at surface temperature T.
        flux: &'a dyn Fn(f64) -> (f64, f64),
        /// Melting temperature of the surface, °C.
        t_melt: f64,
    },
    /// Prescribed surface temperature, °C.
    Fixed(f64),
}

impl std::fmt::Debug for Top<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Top::Free { t_melt, .. } => write!(f, "Top::Free {{ t_melt: {t_melt} }}"),
            Top::Fixed(t) => write!(f, "Top::Fixed({t})"),
        }
    }
}

/// What the solve produced (fluxes W/m², positive in the direction named).
#[derive(Clone, Debug, PartialEq)]
pub struct Conduction {
    /// Surface temperature, °C.
    pub t_surface: f64,
    /// True if the surface reached its melting point.
    pub capped: bool,
    /// Atmospheric flux left over for surface melt (≥ 0).
    pub surface_melt_flux: f64,
    /// Energy of layers pushed above their melting point, moved to melting, W/m².
    pub internal_melt_flux: f64,
    /// Conductive flux from the surface into the ice (downward).
    pub cond_top_down: f64,
    /// Conductive flux from the base into the ice (upward).
    pub cond_base_up: f64,
    /// Picard iterations used.
    pub iterations: usize,
}

/// The conduction solve did not converge.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "column conduction did not converge in {iterations} iterations (last change {change:e} °C)"
)]
pub struct NoConvergence {
    /// Iterations.
    pub iterations: usize,
    /// Last temperature change.
    pub change: f64,
}

thread_local! {
    /// Work arrays of [`conduct`], reused across calls on a thread.
    static SCRATCH: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Solves a tridiagonal system in place (Thomas algorithm); `x` receives the solution.
fn thomas(lower: &[f64], diag: &mut [f64], upper: &[f64], rhs: &mut [f64], x: &mut [f64]) {
    let n = diag.len();
    for i in 1..n {
        let w = lower[i] / diag[i - 1];
        diag[i] -= w * upper[i - 1];
        rhs[i] -= w * rhs[i - 1];
    }
    x[n - 1] = rhs[n - 1] / diag[n - 1];
    for i in (0..n - 1).rev() {
        x[i] = (rhs[i] - upper[i] * x[i + 1]) / diag[i];
    }
}

/// Advances the layer temperatures `t` (°C, top to bottom) by `dt` seconds.
#[allow(clippy::too_many_arguments)] // the column's state and forcing, each a distinct quantity
pub fn conduct(
    p: &ThermoParams,
    h: f64,
    t: &mut [f64],
    s: &[f64],
    t_base: f64,
    source: &[f64],
    top: Top<'_>,
    dt: f64,
) -> Result<Conduction, NoConvergence> {
    let n = t.len();
    let m = n + 1;
    // All work arrays live in one scratch slice kept per thread (this is the innermost loop of
    // every column; allocating or zeroing the arrays each step cost a fifth of the step).
    SCRATCH.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => {
            if buf.len() < 7 * n + 5 * m {
                buf.resize(7 * n + 5 * m, 0.0);
            }
            conduct_in(p, h, t, s, t_base, source, top, dt, &mut buf)
        }
        // Only if a flux callback itself ran a conduction on this thread.
        Err(_) => conduct_in(
            p,
            h,
            t,
            s,
            t_base,
            source,
            top,
            dt,
            &mut vec![0.0; 7 * n + 5 * m],
        ),
    })
}

#[allow(clippy::too_many_arguments)] // as `conduct`, plus the scratch space
fn conduct_in(
    p: &ThermoParams,
    h: f64,
    t: &mut [f64],
    s: &[f64],
    t_base: f64,
    source: &[f64],
    top: Top<'_>,
    dt: f64,
    scratch: &mut [f64],
) -> Result<Conduction, NoConvergence> {
    let n = t.len();
    let m = n + 1;
    let (t_old, rest) = scratch[..7 * n + 5 * m].split_at_mut(n);
    let (warm, rest) = rest.split_at_mut(n);
    let (t_prev, rest) = rest.split_at_mut(n);
    let (iter_t, rest) = rest.split_at_mut(n);
    let (k_int, rest) = rest.split_at_mut(n);
    let (cap, rest) = rest.split_at_mut(n);
    let (e_prev, rest) = rest.split_at_mut(n);
    let (lower, rest) = rest.split_at_mut(m);
    let (diag, rest) = rest.split_at_mut(m);
    let (upper, rest) = rest.split_at_mut(m);
    let (rhs, x) = rest.split_at_mut(m);
    let dz = h / n as f64;
    t_old.copy_from_slice(t);
    // Warmest admissible temperature of each layer and the old temperatures held below it.
    for k in 0..n {
        warm[k] = warmest(p, s[k]);
        t_prev[k] = t_old[k].min(warm[k]);
        e_prev[k] = enthalpy(p, t_prev[k], s[k]);
    }
    let dz_dt = dz / dt;
    let (mut ts, mut fixed_top) = match top {
        Top::Fixed(v) => (v, true),
        Top::Free { t_melt, .. } => (t_old[0].min(t_melt), false),
    };
    let mut capped = false;
    // The surface was held at its melting point once and released because it then lost heat;
    // from there on it is capped only at convergence (so it cannot flip-flop).
    let mut released = false;
    iter_t.copy_from_slice(t_old);
    let mut change = f64::INFINITY;
    // Iterations in all, and since the surface condition last changed (each such phase gets
    // the full budget and its own relaxation schedule; there are at most three phases).
    let mut iterations = 0;
    let mut sweep = 0;
    let mut converged = false;
    while sweep < p.max_iterations {
        iterations += 1;
        sweep += 1;
        for k in 0..n {
            let tk = iter_t[k].min(warm[k]);
            k_int[k] = conductivity(p, tk, s[k]);
            cap[k] = heat_capacity(p, t_prev[k], tk, s[k]) * dz / dt;
        }
        let g_top = 2.0 * k_int[0] / dz;
        let g_bot = 2.0 * k_int[n - 1] / dz;
        let g = |k: usize| 2.0 * k_int[k] * k_int[k + 1] / (dz * (k_int[k] + k_int[k + 1]));
        // Unknown 0 is T_s (a trivial row when the top is fixed), 1..=n the layers.
        if fixed_top {
            lower[0] = 0.0;
            diag[0] = 1.0;
            upper[0] = 0.0;
            rhs[0] = ts;
        } else if let Top::Free { flux, .. } = top {
            let (f, df) = flux(ts);
            lower[0] = 0.0;
            diag[0] = df - g_top;
            upper[0] = g_top;
            rhs[0] = df * ts - f;
        }
        for k in 0..n {
            let r = k + 1;
            let g_up = if k == 0 { g_top } else { g(k - 1) };
            let g_dn = if k == n - 1 { g_bot } else { g(k) };
            lower[r] = -g_up;
            diag[r] = cap[k] + g_up + g_dn;
            upper[r] = if k == n - 1 { 0.0 } else { -g_dn };
            rhs[r] = cap[k] * t_prev[k] + source[k];
            if k == n - 1 {
                rhs[r] += g_bot * t_base;
            }
        }
        if fixed_top {
            // Move the known T_s to the right-hand side of the first layer row.
            rhs[1] += g_top * ts;
            lower[1] = 0.0;
        }
        thomas(lower, diag, upper, rhs, x);
        // Near the melting point the brine capacity changes by orders of magnitude between
        // iterates; if plain Picard has not settled, under-relax it.
        if sweep > 10 {
            let w = if sweep > 40 { 0.25 } else { 0.5 };
            if !fixed_top {
                x[0] = ts + w * (x[0] - ts);
            }
            for k in 0..n {
                x[k + 1] = iter_t[k] + w * (x[k + 1] - iter_t[k]);
            }
        }
        change = (0..n)
            .map(|k| (x[k + 1] - iter_t[k]).abs())
            .fold(if fixed_top { 0.0 } else { (x[0] - ts).abs() }, f64::max);
        if !fixed_top {
            ts = x[0];
        }
        // An iterate with the surface above its melting point: hold the surface there for the
        // rest of the solve and let the surplus melt it (Icepack's melting-surface branch).
        // Iterating the free surface instead lets T_s run tens of degrees above melting while
        // the top layer jumps across its melting point between iterates (where its capacity
        // and conductivity change by orders of magnitude): a two-cycle that under-relaxation
        // damps too slowly for air of 35-55 °C over thin ice.
        if let Top::Free { t_melt, .. } = top
            && !fixed_top
            && !released
            && ts > t_melt
        {
            ts = t_melt;
            fixed_top = true;
            capped = true;
            iter_t.copy_from_slice(&x[1..]);
            change = f64::INFINITY;
            sweep = 0;
            continue;
        }
        // Energy the coefficients of this iteration miss (the capacity at the previous iterate
        // against the enthalpy change to the new one, and the linearised surface balance);
        // evaluated only when the change is already small.
        let mismatch = || -> f64 {
            (0..n)
                .map(|k| {
                    let t1 = x[k + 1].min(warm[k]);
                    (cap[k] * (t1 - t_prev[k]) - (enthalpy(p, t1, s[k]) - e_prev[k]) * dz_dt).abs()
                })
                .sum::<f64>()
                + match top {
                    Top::Free { flux, .. } if !fixed_top => {
                        (flux(x[0]).0 + g_top * (x[1] - x[0])).abs()
                    }
                    _ => 0.0,
                }
        };
        // Without under-relaxation x solves the linear system exactly, so the fluxes and layer
        // energies agree and only the coefficient mismatch matters; relaxed iterates must also
        // have stopped moving.
        let relaxed = sweep > 10;
        converged = change < 1e-9
            || ((if relaxed {
                change < 1e-7
            } else {
                change < 1e-3
            }) && mismatch() < 0.01 * p.flux_tolerance);
        iter_t.copy_from_slice(&x[1..]);
        if converged {
            if let Top::Free { flux, t_melt } = top {
                if capped && !released {
                    // Held at the melting point since an early iterate: if the converged
                    // surface loses heat to the ice faster than the atmosphere supplies it,
                    // that iterate overshot; release the surface and solve it free.
                    if flux(ts).0 - g_top * (ts - iter_t[0]) < 0.0 {
                        fixed_top = false;
                        capped = false;
                        released = true;
                        change = f64::INFINITY;
                        converged = false;
                        sweep = 0;
                        continue;
                    }
                } else if !fixed_top && ts > t_melt {
                    // Released, then converged above the melting point: hold it there and
                    // solve again; the balance is monotonic in T_s, so the surplus at the
                    // melting point is then positive and goes to surface melt.
                    ts = t_melt;
                    fixed_top = true;
                    capped = true;
                    change = f64::INFINITY;
                    converged = false;
                    sweep = 0;
                    continue;
                }
            }
            break;
        }
    }
    if !converged {
        return Err(NoConvergence { iterations, change });
    }
    // Energy the linear system delivered to each layer; layers pushed past their melting point
    // are held there and the excess goes to melting.
    let mut internal = 0.0;
    for k in 0..n {
        let w = warm[k];
        let delivered = cap[k] * (iter_t[k] - t_prev[k]) / dz_dt; // J/m³
        if iter_t[k] > w {
            let e_target = e_prev[k] + delivered;
            internal += (e_target - enthalpy(p, w, s[k])).max(0.0) * dz / dt;
            iter_t[k] = w;
        }
    }
    t.copy_from_slice(iter_t);
    let g_top = 2.0 * k_int[0] / dz;
    let g_bot = 2.0 * k_int[n - 1] / dz;
    let cond_top_down = g_top * (ts - t[0]);
    let surface_melt_flux = match top {
        Top::Free { flux, .. } if capped => (flux(ts).0 - cond_top_down).max(0.0),
        _ => 0.0,
    };
    Ok(Conduction {
        t_surface: ts,
        capped,
        surface_melt_flux,
        internal_melt_flux: internal,
        cond_top_down,
        cond_base_up: g_bot * (t_base - t[n - 1]),
        iterations,
    })
}
