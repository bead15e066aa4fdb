//! What the study measures of one run, read from the files the run wrote (`ice.nc`, the
//! station CSV, `budget.json`), and its errors against the reference run.
//!
//! Every error is taken at the last output time, on the output grid (the same 0.02° grid in
//! every run of the matrix), over the sea nodes:
//! - **N h** (ice volume per unit area, m: `sea_ice_amount` / ρ_i): L2 (root mean square over
//!   the sea nodes) and max of the difference;
//! - **ice area** (Σ concentration × node area): relative difference;
//! - **ice edge**: per longitude, the southernmost sea node with concentration ≥ 0.15; the mean
//!   |Δ latitude| over the longitudes where both runs have one, km;
//! - **the station** (JZ20-2): thickness (m) and surface temperature (K) of its column.

use std::path::Path;

use crate::constants::RHO_ICE;
use crate::dynamics::geo::EARTH_RADIUS;

/// Concentration that defines the ice edge.
pub const EDGE_CONCENTRATION: f64 = 0.15;

/// The gridded fields of a run at its last output time.
#[derive(Clone, Debug, PartialEq)]
pub struct Fields {
    /// Longitudes of the nodes, degrees east.
    pub lon: Vec<f64>,
    /// Latitudes, degrees north.
    pub lat: Vec<f64>,
    /// Sea (not land) at each node, lat-major.
    pub sea: Vec<bool>,
    /// Ice volume per unit area N h, m.
    pub nh: Vec<f64>,
    /// Concentration, 1.
    pub conc: Vec<f64>,
    /// The time of these fields, s since 1970.
    pub time_s: f64,
}

/// What one run gave.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The fields at the last output time.
    pub fields: Fields,
    /// Station thickness at the end, m (`None` without a station).
    pub station_h: Option<f64>,
    /// Station surface temperature at the end, K.
    pub station_ts: Option<f64>,
    /// The mass budget's residual, relative.
    pub mass_residual: f64,
    /// The largest column energy residual of any step, W m⁻².
    pub energy_residual: f64,
    /// SPH sub-steps taken.
    pub substeps: u64,
    /// Particles at the end.
    pub particles: u64,
}

/// A run's errors against the reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Errors {
    /// L2 of N h, m.
    pub nh_l2: f64,
    /// Max |Δ N h|, m.
    pub nh_max: f64,
    /// Ice area, relative (run − ref)/ref.
    pub area_rel: f64,
    /// Ice edge, mean |Δ| km.
    pub edge_km: f64,
    /// Station thickness, run − ref, m.
    pub station_h: f64,
    /// Station surface temperature, run − ref, K.
    pub station_ts: f64,
}

/// Reads the last time of `ice.nc`.
pub fn read_fields(path: &Path) -> Result<Fields, String> {
    let mut r = netcdf3::FileReader::open(path)
        .map_err(|e| format!("cannot read {}: {e:?}", path.display()))?;
    let mut read = |name: &str| {
        r.read_var_f64(name)
            .map_err(|e| format!("{}: variable {name:?}: {e:?}", path.display()))
    };
    let (lon, lat, time) = (read("lon")?, read("lat")?, read("time")?);
    let land = read("land")?;
    let (amount, conc) = (read("sea_ice_amount")?, read("sea_ice_area_fraction")?);
    let plane = lon.len() * lat.len();
    let nt = time.len();
    if plane == 0 || nt == 0 || land.len() != plane || amount.len() != nt * plane {
        return Err(format!(
            "{}: expected (time, lat, lon) = ({nt}, {}, {}) fields and a (lat, lon) land mask",
            path.display(),
            lat.len(),
            lon.len()
        ));
    }
    let last = (nt - 1) * plane;
    let fields = Fields {
        sea: land.iter().map(|&l| l < 0.5).collect(),
        nh: amount[last..].iter().map(|m| m / RHO_ICE).collect(),
        conc: conc[last..last + plane].to_vec(),
        time_s: time[nt - 1],
        lon,
        lat,
    };
    if let Some(k) = (0..plane).find(|&k| !(fields.nh[k].is_finite() && fields.conc[k].is_finite()))
    {
        return Err(format!(
            "{}: a non-finite ice field at lon {}, lat {}",
            path.display(),
            fields.lon[k % fields.lon.len()],
            fields.lat[k / fields.lon.len()]
        ));
    }
    Ok(fields)
}

/// The station's thickness (m) and surface temperature (K) at the last row of its CSV.
pub fn read_station(path: &Path) -> Result<(f64, f64), String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| format!("{}: no column {name:?}", path.display()))
    };
    let (ch, ct) = (col("thickness_m")?, col("t_surface_k")?);
    let last = lines
        .rfind(|l| !l.trim().is_empty())
        .ok_or_else(|| format!("{}: no rows", path.display()))?;
    let cells: Vec<&str> = last.split(',').collect();
    let num = |c: usize| {
        cells
            .get(c)
            .and_then(|v| v.trim().parse::<f64>().ok())
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{}: last row, column {c}: not a number", path.display()))
    };
    Ok((num(ch)?, num(ct)?))
}

/// Node areas, m² (lat-major), of the grid.
fn areas(f: &Fields) -> Vec<f64> {
    let d = |v: &[f64]| {
        if v.len() > 1 {
            (v[1] - v[0]).abs().to_radians()
        } else {
            0.0
        }
    };
    let (dlon, dlat) = (d(&f.lon), d(&f.lat));
    f.lat
        .iter()
        .flat_map(|lat| {
            let a = EARTH_RADIUS * EARTH_RADIUS * lat.to_radians().cos() * dlon * dlat;
            std::iter::repeat_n(a, f.lon.len())
        })
        .collect()
}

/// The ice area, m²: Σ concentration × node area over the sea nodes.
pub fn ice_area(f: &Fields) -> f64 {
    areas(f)
        .iter()
        .zip(&f.conc)
        .zip(&f.sea)
        .filter(|(_, sea)| **sea)
        .map(|((a, c), _)| a * c)
        .sum()
}

/// Per longitude, the latitude of the southernmost sea node at or above the edge
/// concentration (`None` where there is none).
pub fn edge_latitudes(f: &Fields) -> Vec<Option<f64>> {
    let nx = f.lon.len();
    (0..nx)
        .map(|i| {
            (0..f.lat.len())
                .filter(|&j| f.sea[j * nx + i] && f.conc[j * nx + i] >= EDGE_CONCENTRATION)
                .map(|j| f.lat[j])
                .reduce(f64::min)
        })
        .collect()
}

/// A run's errors against the reference; the grids must be the same.
pub fn compare(run: &Outcome, reference: &Outcome) -> Result<Errors, String> {
    let (a, r) = (&run.fields, &reference.fields);
    if a.lon != r.lon || a.lat != r.lat || a.sea != r.sea {
        return Err("the run's output grid differs from the reference's".into());
    }
    if a.time_s != r.time_s {
        return Err(format!(
            "the run's last output is at {} s, the reference's at {} s",
            a.time_s, r.time_s
        ));
    }
    let (mut sq, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
    for k in (0..a.nh.len()).filter(|&k| a.sea[k]) {
        let d = a.nh[k] - r.nh[k];
        sq += d * d;
        max = max.max(d.abs());
        n += 1;
    }
    let area_ref = ice_area(r);
    let (ea, er) = (edge_latitudes(a), edge_latitudes(r));
    let both: Vec<f64> = ea
        .iter()
        .zip(&er)
        .filter_map(|(x, y)| Some((x.as_ref()? - y.as_ref()?).abs()))
        .collect();
    let km_per_degree = EARTH_RADIUS * std::f64::consts::PI / 180.0 / 1000.0;
    let diff = |x: Option<f64>, y: Option<f64>| match (x, y) {
        (Some(x), Some(y)) => x - y,
        _ => f64::NAN,
    };
    Ok(Errors {
        nh_l2: if n > 0 {
            (sq / n as f64).sqrt()
        } else {
            f64::NAN
        },
        nh_max: max,
        area_rel: if area_ref > 0.0 {
            (ice_area(a) - area_ref) / area_ref
        } else {
            f64::NAN
        },
        edge_km: if both.is_empty() {
            f64::NAN
        } else {
            km_per_degree * both.iter().sum::<f64>() / both.len() as f64
        },
        station_h: diff(run.station_h, reference.station_h),
        station_ts: diff(run.station_ts, reference.station_ts),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 × 2 grid at the equator-ish with one land node.
    fn fields(nh: [f64; 6], conc: [f64; 6]) -> Fields {
        Fields {
            lon: vec![120.0, 120.5, 121.0],
            lat: vec![0.0, 0.5],
            sea: vec![true, true, true, true, true, false],
            nh: nh.to_vec(),
            conc: conc.to_vec(),
            time_s: 0.0,
        }
    }

    fn outcome(f: Fields, h: f64) -> Outcome {
        Outcome {
            fields: f,
            station_h: Some(h),
            station_ts: Some(260.0),
            mass_residual: 0.0,
            energy_residual: 0.0,
            substeps: 0,
            particles: 0,
        }
    }

    #[test]
    fn errors_against_hand_computed_values() {
        let r = outcome(
            fields(
                [0.1, 0.2, 0.3, 0.0, 0.1, 9.0],
                [0.2, 0.1, 1.0, 0.0, 0.5, 1.0],
            ),
            0.2,
        );
        // Differences on the five sea nodes: 0.1, 0, 0, 0.2, 0 (the land node's 5 m is not
        // counted): L2 = sqrt(0.05 / 5) = 0.1, max 0.2.
        let a = outcome(
            fields(
                [0.2, 0.2, 0.3, 0.2, 0.1, 4.0],
                [0.2, 0.1, 0.5, 0.0, 0.5, 0.0],
            ),
            0.25,
        );
        let e = compare(&a, &r).unwrap();
        assert!((e.nh_l2 - 0.1).abs() < 1e-15, "{}", e.nh_l2);
        assert!((e.nh_max - 0.2).abs() < 1e-15);
        assert!((e.station_h - 0.05).abs() < 1e-15);
        assert_eq!(e.station_ts, 0.0);
        // Areas: node area ∝ cos(lat); reference Σ c·a = (0.2+0.1+1.0)·a0 + (0.5)·a1, run
        // (0.2+0.1+0.5)·a0 + 0.5·a1 (land node left out).
        let (a0, a1) = (1.0, 0.5f64.to_radians().cos());
        let want = ((0.8 * a0 + 0.5 * a1) - (1.3 * a0 + 0.5 * a1)) / (1.3 * a0 + 0.5 * a1);
        assert!(
            (e.area_rel - want).abs() < 1e-12,
            "{} vs {want}",
            e.area_rel
        );
        // Edges: reference lon 0 → lat 0 (0.2 ≥ 0.15), lon 1 → lat 0.5 (0.1 < 0.15, 0.5), lon 2
        // → lat 0; run the same: 0 km.
        assert_eq!(e.edge_km, 0.0);
        let moved = outcome(
            fields(
                [0.1, 0.2, 0.3, 0.0, 0.1, 9.0],
                [0.1, 0.1, 1.0, 0.5, 0.5, 1.0],
            ),
            0.2,
        );
        // lon 0's edge moves 0.5° north; lon 1 and 2 stay: mean 0.5/3 degrees.
        let e = compare(&moved, &r).unwrap();
        let km = 0.5 / 3.0 * EARTH_RADIUS * std::f64::consts::PI / 180.0 / 1000.0;
        assert!((e.edge_km - km).abs() < 1e-9, "{} vs {km}", e.edge_km);
    }

    #[test]
    fn different_grids_or_times_are_refused() {
        let r = outcome(fields([0.0; 6], [0.0; 6]), 0.0);
        let mut a = r.clone();
        a.fields.time_s = 3600.0;
        assert!(compare(&a, &r).unwrap_err().contains("last output"));
        let mut a = r.clone();
        a.fields.lat[1] = 0.6;
        assert!(compare(&a, &r).unwrap_err().contains("grid"));
    }
}
