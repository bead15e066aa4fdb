//! The local plane particles live on: an equirectangular projection about a reference point,
//! x = R cos(φ0) (λ − λ0), y = R (φ − φ0) with λ, φ in radians and R = 6 371 000 m (x east,
//! y north). A regular longitude/latitude grid maps onto a regular x/y grid; over Liaodong Bay
//! (±1.5° of latitude) distances east are off by at most 2 % at the box edges, which the
//! scene accepts (documented in the dynamics scene docs).

/// Mean Earth radius, m.
pub const EARTH_RADIUS: f64 = 6_371_000.0;

/// The projection about (lon0, lat0), degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalProjection {
    /// Reference longitude, degrees east.
    pub lon0: f64,
    /// Reference latitude, degrees north.
    pub lat0: f64,
}

impl LocalProjection {
    /// Metres east per degree of longitude.
    pub fn m_per_deg_lon(&self) -> f64 {
        EARTH_RADIUS * self.lat0.to_radians().cos() * std::f64::consts::PI / 180.0
    }

    /// Metres north per degree of latitude.
    pub fn m_per_deg_lat(&self) -> f64 {
        EARTH_RADIUS * std::f64::consts::PI / 180.0
    }

    /// (lon, lat) in degrees to (x, y) in metres.
    pub fn forward(&self, lon: f64, lat: f64) -> (f64, f64) {
        (
            (lon - self.lon0) * self.m_per_deg_lon(),
            (lat - self.lat0) * self.m_per_deg_lat(),
        )
    }

    /// (x, y) in metres to (lon, lat) in degrees.
    pub fn inverse(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.lon0 + x / self.m_per_deg_lon(),
            self.lat0 + y / self.m_per_deg_lat(),
        )
    }
}
