//! Tidal constituents: the one home of the tidal periods used by the ocean mock and by the
//! dynamics scene reader of the ice component, and the one phase convention of a tide.
//!
//! Periods are those of the Darwin constituents, from their angular speeds (degrees per mean
//! solar hour) as tabulated by the NOAA CO-OPS harmonic constituent list and in Pugh & Woodworth
//! (2014), *Sea-Level Science*, Table 4.2: M2 = 28.984 1042 °/h → 12.420 601 h; K1 =
//! 15.041 0686 °/h → 23.934 470 h (one sidereal day).

/// M2 (principal lunar semidiurnal) period, s: 12.4206 h.
pub const M2_PERIOD_S: f64 = 44_714.16;

/// K1 (luni-solar diurnal) period, s: 23.9345 h (the sidereal day).
pub const K1_PERIOD_S: f64 = 86_164.09;

/// Angular speed ω = 2π/T of a constituent of period `period_s`, rad/s.
pub fn angular_speed(period_s: f64) -> f64 {
    2.0 * std::f64::consts::PI / period_s
}

/// Phase θ = ω (t − t_ref) − φ of a constituent of angular speed `omega` (rad/s) at model time
/// `t_s` (s since 1970-01-01 UTC): at t_ref + φ/ω a constituent's flood current is largest.
/// The one phase convention of the ocean mock's standing wave and of the dynamics scenes'
/// uniform tidal current (its value at one point of the bay).
pub fn phase(omega: f64, t_s: f64, reference_s: f64, phase_rad: f64) -> f64 {
    omega * (t_s - reference_s) - phase_rad
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periods_match_the_angular_speeds() {
        // 360° / speed (°/h) × 3600 s/h, to the 0.01 s the constants carry.
        assert!((360.0 / 28.984_104_2 * 3600.0 - M2_PERIOD_S).abs() < 0.01);
        assert!((360.0 / 15.041_068_6 * 3600.0 - K1_PERIOD_S).abs() < 0.01);
    }
}
