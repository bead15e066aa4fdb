//! Analytic ocean: an M2 tide (period 12.42 h) plus a steady drift, on any grid.

use interfaces::{Direction, Field, FieldSet, Grid, catalogue};

/// M2 tidal period, s.
pub const M2_PERIOD_S: f64 = 44_712.0;

/// Parameters of the analytic ocean. Units SI.
#[derive(Clone, Debug, PartialEq)]
pub struct OceanParams {
    /// Amplitude of the tidal current, m/s (Liaodong Bay: ~0.5 m/s).
    pub tide_amplitude_m_s: f64,
    /// Direction the flood current flows towards, degrees clockwise from north.
    pub tide_heading_deg: f64,
    /// Steady drift, east and north, m/s.
    pub drift_m_s: (f64, f64),
    /// Amplitude of the tidal elevation, m.
    pub elevation_amplitude_m: f64,
    /// Ocean heat flux into the ice base Q_w, W/m² (the paper's Table 1: 2.0).
    pub heat_flux_w_m2: f64,
    /// Freezing point of the surface water, K (the paper: -1.73 °C).
    pub freezing_point_k: f64,
    /// Model time at which the tide is at flood maximum, s since 1970-01-01 UTC.
    pub tide_phase_time_s: f64,
}

impl Default for OceanParams {
    fn default() -> Self {
        Self {
            tide_amplitude_m_s: 0.5,
            tide_heading_deg: 30.0,
            drift_m_s: (0.0, -0.02),
            elevation_amplitude_m: 1.0,
            heat_flux_w_m2: 2.0,
            freezing_point_k: 273.15 - 1.73,
            tide_phase_time_s: 0.0,
        }
    }
}

/// The ocean's fields on `grid` at model time `t_s` (uniform in space: a tide in a basin much
/// shorter than its wavelength).
pub fn ocean_fields(p: &OceanParams, grid: &Grid, t_s: f64) -> FieldSet {
    let phase = 2.0 * std::f64::consts::PI * (t_s - p.tide_phase_time_s) / M2_PERIOD_S;
    let heading = p.tide_heading_deg.to_radians();
    let speed = p.tide_amplitude_m_s * phase.cos();
    let u = p.drift_m_s.0 + speed * heading.sin();
    let v = p.drift_m_s.1 + speed * heading.cos();
    // Standing-wave elevation leads the current by a quarter period.
    let ssh = p.elevation_amplitude_m * phase.sin();
    let n = grid.len();
    let value = |name: &str| match name {
        "u_ocean" => u,
        "v_ocean" => v,
        "ssh" => ssh,
        "q_ocean" => p.heat_flux_w_m2,
        "sst" => p.freezing_point_k,
        _ => p.freezing_point_k,
    };
    let fields = catalogue::fields_of(Direction::OceanToIce)
        .map(|q| Field {
            name: q.name.to_owned(),
            unit: q.unit.to_owned(),
            data: vec![value(q.name); n],
        })
        .collect();
    FieldSet {
        grid: grid.clone(),
        fields,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use interfaces::testkit;

    #[test]
    fn tide_reverses_after_half_a_period_and_fields_are_valid() {
        let p = OceanParams {
            drift_m_s: (0.0, 0.0),
            ..OceanParams::default()
        };
        let g = testkit::cartesian_grid(3, 2);
        let a = ocean_fields(&p, &g, 0.0);
        let b = ocean_fields(&p, &g, M2_PERIOD_S / 2.0);
        let ua = a.get("u_ocean").unwrap().data[0];
        let ub = b.get("u_ocean").unwrap().data[0];
        assert!((ua + ub).abs() < 1e-12, "{ua} {ub}");
        // Speed at flood maximum equals the amplitude.
        let va = a.get("v_ocean").unwrap().data[0];
        assert!((ua.hypot(va) - 0.5).abs() < 1e-12);
        assert_eq!(a.fields.len(), 6);
        assert_eq!(a.get("q_ocean").unwrap().data, vec![2.0; 6]);
        let msg = interfaces::Message::new(
            &interfaces::RunId::new("t").unwrap(),
            &interfaces::ComponentName::ocean(),
            0,
            0.0,
            interfaces::Body::OceanToIce(a),
        );
        interfaces::codec::validate(&msg).unwrap();
    }
}
