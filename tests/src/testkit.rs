//! Synthetic, deterministic coupling messages for tests, benchmarks and the demo exchange.
//!
//! The values are smooth fields plus hash-based noise that stay inside the catalogue's ranges;
//! the same arguments always give the same bits, so two processes can build the same message
//! independently and compare.

use interfaces::catalogue;
use interfaces::grid::Grid;
use interfaces::message::{Body, Direction, Field, FieldSet, Message};
use interfaces::names::{ComponentName, RunId};

/// The 1/120° Bohai grid of `data/bohai` (600 × 480 cell centres, rows south→north).
pub fn bohai_grid() -> Grid {
    Grid::LonLat {
        lon0_deg: 117.504_166_666_666_7,
        lat0_deg: 37.004_166_666_666_7,
        dlon_deg: 1.0 / 120.0,
        dlat_deg: 1.0 / 120.0,
        nx: 600,
        ny: 480,
    }
}

/// A Cartesian grid of `nx × ny` points at 1 km spacing centred on Liaodong Bay.
pub fn cartesian_grid(nx: u32, ny: u32) -> Grid {
    Grid::Cartesian {
        origin_lon_deg: 121.35,
        origin_lat_deg: 40.5,
        x0_m: 0.0,
        y0_m: 0.0,
        dx_m: 1000.0,
        dy_m: 1000.0,
        nx,
        ny,
    }
}

/// SplitMix64: a small, well-mixed, reproducible hash.
fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// Field values for field number `k` of a set: inside `[min, max]` of the catalogue entry, with
/// a smooth part and full-mantissa noise (so bit-level corruption would be seen).
pub fn field_values(grid: &Grid, k: usize, seed: u64, min: f64, max: f64) -> Vec<f64> {
    let (nx, _) = grid.shape();
    let nx = nx as usize;
    let mid = 0.5 * (min + max);
    let amp = 0.25 * (max - min);
    (0..grid.len())
        .map(|n| {
            let (i, j) = ((n % nx) as f64, (n / nx) as f64);
            let smooth = (0.013 * i + 0.7 * k as f64).sin() * (0.021 * j).cos();
            let h = splitmix(seed ^ ((k as u64) << 40) ^ n as u64);
            let noise = (h >> 11) as f64 / (1u64 << 53) as f64 - 0.5; // [-0.5, 0.5)
            mid + amp * (0.8 * smooth + 0.4 * noise)
        })
        .collect()
}

/// A field set of `direction` with its first `nfields` catalogue fields (cycled through the
/// catalogue's fields of that direction; at most as many as it has).
pub fn field_set(direction: Direction, grid: &Grid, nfields: usize, seed: u64) -> FieldSet {
    let fields = catalogue::fields_of(direction)
        .take(nfields)
        .enumerate()
        .map(|(k, q)| Field {
            name: q.name.to_owned(),
            unit: q.unit.to_owned(),
            data: field_values(grid, k, seed, q.min, q.max),
        })
        .collect();
    FieldSet {
        grid: grid.clone(),
        fields,
    }
}

/// An ocean→ice message of `nfields` fields on `grid` for `step` (hourly model time from
/// 2000-01-24T00:40:00Z, the JZ20-2 case start).
pub fn ocean_message(run: &RunId, grid: &Grid, nfields: usize, step: u64, seed: u64) -> Message {
    Message::new(
        run,
        &ComponentName::ocean(),
        step,
        CASE_START_S + 3600.0 * step as f64,
        Body::fields(
            Direction::OceanToIce,
            field_set(Direction::OceanToIce, grid, nfields, seed ^ step),
        ),
    )
}

/// 2000-01-24T00:40:00Z (08:40 Beijing time), seconds since 1970-01-01 UTC.
pub const CASE_START_S: f64 = 948_674_400.0;

/// FNV-1a 64 of the bits of a field's values (for comparing payloads across processes).
pub fn data_hash(data: &[f64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in data {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_messages_are_valid_and_reproducible() {
        let run = RunId::new("t").unwrap();
        let a = ocean_message(&run, &cartesian_grid(30, 20), 6, 3, 9);
        let b = ocean_message(&run, &cartesian_grid(30, 20), 6, 3, 9);
        assert_eq!(a, b);
        interfaces::codec::validate(&a).unwrap();
        let c = ocean_message(&run, &cartesian_grid(30, 20), 6, 4, 9);
        assert_ne!(a, c);
    }
}
