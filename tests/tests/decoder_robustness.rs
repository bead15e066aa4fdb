//! The decoder never panics, never allocates more than the input warrants, and names what is
//! wrong: arbitrary bytes, mutated valid messages, truncations at every length, and each contract
//! violation.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use interfaces::{
    Body, ComponentName, Control, DecodeError, Direction, Message, RunId, ValidationError, codec,
};
use proptest::prelude::*;
use seaice_tests::testkit;

/// Records the largest single allocation made by a thread while its tracking is on.
struct Tracking;

thread_local! {
    static TRACK: Cell<bool> = const { Cell::new(false) };
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if TRACK.with(Cell::get) {
            LARGEST.with(|l| l.set(l.get().max(layout.size())));
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Tracking = Tracking;

/// Largest single allocation made by `f` on this thread.
fn largest_allocation<R>(f: impl FnOnce() -> R) -> (R, usize) {
    LARGEST.with(|l| l.set(0));
    TRACK.with(|t| t.set(true));
    let r = f();
    TRACK.with(|t| t.set(false));
    (r, LARGEST.with(Cell::get))
}

fn run() -> RunId {
    RunId::new("robust").unwrap()
}

fn valid_messages() -> Vec<Message> {
    let g = testkit::cartesian_grid(7, 5);
    vec![
        testkit::ocean_message(&run(), &g, 6, 1, 2),
        Message::new(
            &run(),
            &ComponentName::ice(),
            4,
            1.0e9,
            Body::Control(Control::Abort {
                reason: "because".into(),
            }),
        ),
        Message::new(
            &run(),
            &ComponentName::ice(),
            4,
            1.0e9,
            Body::fields(
                Direction::IceToAtmosphere,
                testkit::field_set(Direction::IceToAtmosphere, &g, 6, 3),
            ),
        ),
    ]
}

#[test]
fn every_truncation_is_an_error() {
    for msg in valid_messages() {
        let bytes = codec::encode_to_vec(&msg).unwrap();
        assert_eq!(codec::decode(&bytes).unwrap(), msg);
        for n in 0..bytes.len() {
            let r = codec::decode(&bytes[..n]);
            // Past the 8-byte preamble a cut is named as such, with the bytes it lacks: at
            // least one, at most what was cut off (a length prefix read whole says exactly
            // how much its item needs, which can be less than the rest of the message).
            match r {
                Err(DecodeError::TooShort { len, .. }) if n < 8 => assert_eq!(len, n),
                Err(DecodeError::Truncated { len, missing }) if n >= 8 => {
                    assert_eq!(len, n);
                    assert!(
                        (1..=bytes.len() - n).contains(&missing),
                        "cut to {n} of {}: missing {missing}",
                        bytes.len()
                    );
                }
                other => panic!("truncation to {n} of {} bytes: {other:?}", bytes.len()),
            }
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(
            codec::decode(&longer),
            Err(DecodeError::TrailingBytes { extra: 1 })
        );
    }
}

/// Overwrites the u64 at `offset` (a length prefix) with `value`.
fn patch_u64(bytes: &mut [u8], offset: usize, value: u64) {
    bytes[offset..offset + 8].copy_from_slice(&value.to_le_bytes());
}

#[test]
fn huge_length_claims_do_not_allocate() {
    let msg = &valid_messages()[0];
    let bytes = codec::encode_to_vec(msg).unwrap();
    // Offsets of length prefixes in this message: run (8), producer, field count, name, data.
    let run_len = 8;
    let producer_len = 8 + 8 + 6; // after "robust"
    for (offset, what) in [(run_len, "run"), (producer_len, "producer")] {
        for claim in [u64::MAX, 1 << 40, 1 << 30, 100_000] {
            let mut b = bytes.clone();
            patch_u64(&mut b, offset, claim);
            let (r, largest) = largest_allocation(|| codec::decode(&b));
            assert!(r.is_err(), "{what} length {claim} accepted");
            assert!(
                largest < 4096,
                "{what} length {claim}: allocation of {largest} bytes"
            );
        }
    }
    // The data length of the first field: find it by its known value (8 * 35 = 280).
    let pos = bytes
        .windows(8)
        .position(|w| w == 280u64.to_le_bytes())
        .unwrap();
    for claim in [u64::MAX - 7, 1 << 40, 8 * (1 << 26)] {
        let mut b = bytes.clone();
        patch_u64(&mut b, pos, claim);
        let (r, largest) = largest_allocation(|| codec::decode(&b));
        assert!(r.is_err());
        assert!(
            largest < 2 * bytes.len(),
            "data length {claim}: allocated {largest}"
        );
    }
    // The field count.
    let fields_at = bytes
        .windows(8)
        .position(|w| w == 6u64.to_le_bytes())
        .unwrap();
    let mut b = bytes.clone();
    patch_u64(&mut b, fields_at, u64::MAX);
    let (r, largest) = largest_allocation(|| codec::decode(&b));
    assert!(matches!(r, Err(DecodeError::Malformed(_))), "{r:?}");
    assert!(largest < 4096, "field count: allocated {largest}");
}

#[test]
fn preamble_errors_are_named() {
    let bytes = codec::encode_to_vec(&valid_messages()[0]).unwrap();
    assert!(matches!(
        codec::decode(&bytes[..5]),
        Err(DecodeError::TooShort { len: 5, .. })
    ));
    let mut b = bytes.clone();
    b[0] = b'X';
    assert!(matches!(codec::decode(&b), Err(DecodeError::Magic { .. })));
    let mut b = bytes.clone();
    b[4] = 2;
    assert_eq!(
        codec::decode(&b),
        Err(DecodeError::Version {
            found: 2,
            supported: 1
        })
    );
}

fn encode_unchecked(msg: &Message) -> Vec<u8> {
    // Bypass validation on the encoding side to build invalid messages.
    bincode::serde::encode_to_vec(msg, codec::config()).unwrap()
}

fn ocean_set(msg: &mut Message) -> &mut interfaces::FieldSet {
    match &mut msg.body {
        Body::OceanToIce(s) => s,
        _ => unreachable!(),
    }
}

#[test]
fn contract_violations_are_named() {
    let base = valid_messages()[0].clone();
    let check = |m: &Message| match codec::decode(&encode_unchecked(m)) {
        Err(DecodeError::Invalid(v)) => v,
        other => panic!("expected a validation error, got {other:?}"),
    };

    let mut m = base.clone();
    ocean_set(&mut m).fields[2].data[13] = f64::NAN;
    match check(&m) {
        ValidationError::FieldValue {
            name, index, i, j, ..
        } => {
            assert_eq!((name.as_str(), index, i, j), ("ssh", 13, 6, 1));
        }
        v => panic!("{v:?}"),
    }

    let mut m = base.clone();
    // t_freeze sent in °C instead of K.
    ocean_set(&mut m).fields[5].data[0] = -1.8;
    assert!(matches!(
        check(&m),
        ValidationError::FieldValue { min: 250.0, .. }
    ));

    let mut m = base.clone();
    ocean_set(&mut m).fields[0].unit = "cm s-1".into();
    assert!(matches!(
        check(&m),
        ValidationError::WrongUnit {
            expected: "m s-1",
            ..
        }
    ));

    let mut m = base.clone();
    ocean_set(&mut m).fields[0].name = "u_wind".into();
    assert!(matches!(check(&m), ValidationError::UnknownField { .. }));

    let mut m = base.clone();
    let f = ocean_set(&mut m).fields[1].clone();
    ocean_set(&mut m).fields[0] = f;
    assert!(matches!(check(&m), ValidationError::DuplicateField { .. }));

    let mut m = base.clone();
    ocean_set(&mut m).fields[3].data.pop();
    assert!(matches!(
        check(&m),
        ValidationError::FieldLength {
            len: 34,
            expected: 35,
            ..
        }
    ));

    let mut m = base.clone();
    m.header.grid_id ^= 1;
    assert!(matches!(check(&m), ValidationError::GridId { .. }));

    let mut m = base.clone();
    m.header.model_time_s = f64::INFINITY;
    assert!(matches!(
        check(&m),
        ValidationError::Number {
            name: "model_time_s",
            ..
        }
    ));

    // Encoding refuses the same message.
    let mut m = base.clone();
    ocean_set(&mut m).fields[0].data[0] = f64::INFINITY;
    assert!(codec::encode_to_vec(&m).is_err());
}

#[test]
fn bad_names_and_enum_tags_are_malformed() {
    let bytes = codec::encode_to_vec(&valid_messages()[0]).unwrap();
    // Run id "robust" → "rob/st": not a valid run id.
    let mut b = bytes.clone();
    b[16 + 3] = b'/';
    assert!(matches!(codec::decode(&b), Err(DecodeError::Malformed(_))));
    // Invalid UTF-8 in the producer.
    let mut b = bytes.clone();
    b[16 + 6 + 8] = 0xff;
    assert!(matches!(codec::decode(&b), Err(DecodeError::Malformed(_))));
    // Body kind 9.
    let body_at = 16 + 6 + 8 + 5 + 8 + 8 + 8;
    let mut b = bytes.clone();
    b[body_at] = 9;
    assert!(matches!(codec::decode(&b), Err(DecodeError::Malformed(_))));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Arbitrary bytes: an error, never a panic, never a large allocation.
    #[test]
    fn arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let (r, largest) = largest_allocation(|| codec::decode(&bytes));
        prop_assert!(r.is_err() || codec::encode_to_vec(r.as_ref().unwrap()).unwrap() == bytes);
        prop_assert!(largest < 64 * 1024);
    }

    /// Arbitrary bytes behind a valid preamble (reaches the bincode layer).
    #[test]
    fn arbitrary_after_preamble(tail in proptest::collection::vec(any::<u8>(), 0..512)) {
        let mut bytes = b"SICE\x01\x00\x00\x00".to_vec();
        bytes.extend(tail);
        let (r, largest) = largest_allocation(|| codec::decode(&bytes));
        prop_assert!(r.is_err() || codec::encode_to_vec(r.as_ref().unwrap()).unwrap() == bytes);
        prop_assert!(largest < 64 * 1024);
    }

    /// Valid messages with bytes flipped, inserted or removed: an error or a message that
    /// re-encodes to the same bytes (a mutation that kept it valid); never a panic.
    #[test]
    fn mutated_messages(which in 0usize..3, edits in proptest::collection::vec((any::<usize>(), any::<u8>(), 0u8..3), 1..8)) {
        let mut bytes = codec::encode_to_vec(&valid_messages()[which]).unwrap();
        for (pos, val, kind) in edits {
            if bytes.is_empty() { break; }
            let p = pos % bytes.len();
            match kind {
                0 => bytes[p] = val,
                1 => bytes.insert(p, val),
                _ => { bytes.remove(p); }
            }
        }
        let (r, largest) = largest_allocation(|| codec::decode(&bytes));
        if let Ok(m) = &r {
            prop_assert_eq!(codec::encode_to_vec(m).unwrap(), bytes.clone());
        }
        prop_assert!(largest < 2 * bytes.len() + 64 * 1024);
    }

    /// Valid messages of any shape round-trip bit for bit.
    #[test]
    fn round_trip(nx in 1u32..40, ny in 1u32..40, nfields in 1usize..7, step in any::<u64>(), seed in any::<u64>()) {
        let m = testkit::ocean_message(&run(), &testkit::cartesian_grid(nx, ny), nfields, step % 1_000_000, seed);
        let b = codec::encode_to_vec(&m).unwrap();
        prop_assert_eq!(b.len(), codec::encoded_len(&m).unwrap());
        prop_assert_eq!(codec::decode(&b).unwrap(), m);
    }
}
