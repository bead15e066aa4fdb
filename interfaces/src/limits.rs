//! The bounds of the wire format, at the bottom of the contract: every other module takes its
//! limits from here (names, grids, the bounded decoders of [`crate::wire`], the codec).

/// Largest encoded message accepted, bytes (1 GiB).
pub const MAX_MESSAGE_BYTES: usize = 1 << 30;
/// Most fields in one set, or field specs in one handshake list.
pub const MAX_FIELDS: usize = 64;
/// Longest name (field, unit, run id, component), bytes.
pub const MAX_NAME_LEN: usize = 64;
/// Longest abort reason, bytes.
pub const MAX_REASON_LEN: usize = 4096;
/// Bytes of the fixed start every message has (magic + schema version).
pub const PREAMBLE_LEN: usize = 8;
/// Most points of a grid (`nx · ny`).
pub const MAX_GRID_POINTS: u64 = 1 << 25;

/// FNV-1a 64-bit hash (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
