//! Serde helpers that give the documented byte layout and keep decoding bounded.
//!
//! Decoding always goes through bincode's *borrowing* decoder, so strings and byte strings are
//! first borrowed from the input (bincode checks their length against the remaining bytes before
//! anything is allocated); these helpers then check the length against an upper bound and only
//! then copy. Sequences check their announced length against an upper bound before allocating.

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serializer};
use std::fmt;
use std::marker::PhantomData;

use crate::limits::{MAX_FIELDS, MAX_GRID_POINTS};

pub use crate::names::{de_name, de_reason};

struct BoundedVec<T>(PhantomData<T>);

impl<'de, T: Deserialize<'de>> Visitor<'de> for BoundedVec<T> {
    type Value = Vec<T>;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a sequence of at most {MAX_FIELDS} elements")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
        let n = seq.size_hint().unwrap_or(0);
        if n > MAX_FIELDS {
            return Err(de::Error::custom(format_args!(
                "sequence of {n} elements exceeds the limit of {MAX_FIELDS}"
            )));
        }
        let mut out = Vec::with_capacity(n);
        while let Some(x) = seq.next_element()? {
            if out.len() == MAX_FIELDS {
                return Err(de::Error::custom(format_args!(
                    "sequence exceeds the limit of {MAX_FIELDS} elements"
                )));
            }
            out.push(x);
        }
        Ok(out)
    }
}

/// Deserializes a sequence (fields of a set, field specs) of at most [`MAX_FIELDS`] elements.
pub fn de_bounded_vec<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Vec<T>, D::Error> {
    d.deserialize_seq(BoundedVec(PhantomData))
}

/// Field data as a byte string: `u64` byte length, then the values as IEEE-754 binary64
/// little-endian. numpy reads it with `np.frombuffer(b, "<f8")`.
pub mod f64_le {
    use super::*;

    /// Writes the values as one byte string.
    pub fn serialize<S: Serializer>(data: &[f64], s: S) -> Result<S::Ok, S::Error> {
        #[cfg(target_endian = "little")]
        {
            // SAFETY: f64 has no padding and no invalid bit patterns as bytes; the slice covers
            // exactly the vector's initialised elements; on a little-endian target the in-memory
            // bytes are the wire bytes.
            let bytes = unsafe {
                std::slice::from_raw_parts(data.as_ptr().cast::<u8>(), std::mem::size_of_val(data))
            };
            s.serialize_bytes(bytes)
        }
        #[cfg(not(target_endian = "little"))]
        {
            let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
            s.serialize_bytes(&bytes)
        }
    }

    struct V;
    impl<'de> Visitor<'de> for V {
        type Value = Vec<f64>;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a byte string of little-endian f64 values")
        }
        fn visit_bytes<E: de::Error>(self, b: &[u8]) -> Result<Vec<f64>, E> {
            if !b.len().is_multiple_of(8) {
                return Err(E::custom(format_args!(
                    "field data of {} bytes is not a whole number of f64 values",
                    b.len()
                )));
            }
            let n = b.len() / 8;
            if n as u64 > MAX_GRID_POINTS {
                return Err(E::custom(format_args!(
                    "field of {n} values exceeds the limit of {MAX_GRID_POINTS}"
                )));
            }
            Ok(bytes_to_f64(b))
        }
    }

    /// Reads the byte string (borrowed from the input) and copies it into a vector.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        d.deserialize_bytes(V)
    }
}

/// Converts little-endian bytes (length a multiple of 8) to values.
pub fn bytes_to_f64(b: &[u8]) -> Vec<f64> {
    let n = b.len() / 8;
    #[cfg(target_endian = "little")]
    {
        let mut out: Vec<f64> = Vec::with_capacity(n);
        // SAFETY: `out` has capacity for n f64 = 8n bytes; the source holds at least 8n bytes and
        // does not overlap the fresh allocation; every bit pattern is a valid f64; the byte copy
        // needs no alignment of the source.
        unsafe {
            std::ptr::copy_nonoverlapping(b.as_ptr(), out.as_mut_ptr().cast::<u8>(), n * 8);
            out.set_len(n);
        }
        out
    }
    #[cfg(not(target_endian = "little"))]
    {
        b.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("chunk of 8")))
            .collect()
    }
}
