//! The decoder never panics, never allocates more than the input warrants, and names what is
//! wrong: arbitrary bytes, mutated valid messages, truncations at every length, and each contract
//! violation. Every case runs through both decoders, the owned one ([`codec::decode`]) and the
//! borrowed view ([`view::decode_view`]), which must accept and refuse the same bytes with the
//! same error; and through both encoders, bincode's ([`codec::encode_to_vec`]) and the
//! check-while-copying writer the transports use ([`codec::encode_any_to_vec`]), which must
//! write the same bytes and refuse the same messages.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use interfaces::codec::Values;
use interfaces::{
    Body, ComponentName, Control, DecodeError, Direction, EncodeError, Message, RunId,
    ValidationError, codec, view,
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

/// Decodes with both decoders, which must agree (same message or same error).
fn decode(bytes: &[u8]) -> Result<Message, DecodeError> {
    let owned = codec::decode(bytes);
    let viewed = view::decode_view(bytes).map(|v| v.to_message());
    // Compared as printed: an error naming a NaN value is not == to itself.
    assert_eq!(
        format!("{owned:?}"),
        format!("{viewed:?}"),
        "the owned and the view decoder disagree"
    );
    if let Ok(v) = view::decode_view(bytes) {
        // A view re-encodes to the bytes it was read from, through the transports' writer.
        assert_eq!(
            codec::encode_any_to_vec(&v, Values::Checked).unwrap(),
            bytes
        );
    }
    owned
}

/// Encodes with both encoders, which must agree (same bytes or same error).
fn encode(msg: &Message) -> Result<Vec<u8>, EncodeError> {
    let bincode = codec::encode_to_vec(msg);
    let writer = codec::encode_any_to_vec(msg, Values::Checked);
    assert_eq!(
        format!("{bincode:?}"),
        format!("{writer:?}"),
        "bincode and the checking writer disagree"
    );
    bincode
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
        let bytes = encode(&msg).unwrap();
        assert_eq!(decode(&bytes).unwrap(), msg);
        for n in 0..bytes.len() {
            let r = decode(&bytes[..n]);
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
            decode(&longer),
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
    let bytes = encode(msg).unwrap();
    // Offsets of length prefixes in this message: run (8), producer, field count, name, data.
    let run_len = 8;
    let producer_len = 8 + 8 + 6; // after "robust"
    for (offset, what) in [(run_len, "run"), (producer_len, "producer")] {
        for claim in [u64::MAX, 1 << 40, 1 << 30, 100_000] {
            let mut b = bytes.clone();
            patch_u64(&mut b, offset, claim);
            let (r, largest) = largest_allocation(|| decode(&b));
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
        let (r, largest) = largest_allocation(|| decode(&b));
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
    let (r, largest) = largest_allocation(|| decode(&b));
    assert!(matches!(r, Err(DecodeError::Malformed(_))), "{r:?}");
    assert!(largest < 4096, "field count: allocated {largest}");
}

#[test]
fn preamble_errors_are_named() {
    let bytes = encode(&valid_messages()[0]).unwrap();
    assert!(matches!(
        decode(&bytes[..5]),
        Err(DecodeError::TooShort { len: 5, .. })
    ));
    let mut b = bytes.clone();
    b[0] = b'X';
    assert!(matches!(decode(&b), Err(DecodeError::Magic { .. })));
    let mut b = bytes.clone();
    b[4] = 2;
    assert_eq!(
        decode(&b),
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
    // Each case through both decoders and both encoders (which must refuse it alike).
    let check = |m: &Message| {
        assert!(encode(m).is_err());
        match decode(&encode_unchecked(m)) {
            Err(DecodeError::Invalid(v)) => v,
            other => panic!("expected a validation error, got {other:?}"),
        }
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

    // Two faults, a value in field 0 and a unit in field 1: every path names the unit (the
    // structure of all fields is checked before any value).
    let mut m = base.clone();
    ocean_set(&mut m).fields[0].data[3] = f64::NAN;
    ocean_set(&mut m).fields[1].unit = "cm s-1".into();
    assert!(matches!(check(&m), ValidationError::WrongUnit { .. }));
    assert!(matches!(
        codec::encode_any_to_vec(&m, Values::LeftToReceiver),
        Err(EncodeError::Invalid(ValidationError::WrongUnit { .. }))
    ));

    // Encoding refuses the same message.
    let mut m = base.clone();
    ocean_set(&mut m).fields[0].data[0] = f64::INFINITY;
    assert!(encode(&m).is_err());
}

#[test]
fn the_checking_writer_names_the_first_bad_value_in_any_chunk() {
    // 100 × 90 = 9000 values: the writer copies and checks 4096 at a time, so indices 0,
    // 4095, 4096, 8191, 8192 and 8999 sit at the ends of its three chunks.
    let (nx, n) = (100usize, 9000usize);
    let g = testkit::cartesian_grid(nx as u32, (n / nx) as u32);
    let base = testkit::ocean_message(&run(), &g, 3, 1, 7);
    for index in [0usize, 1, 4095, 4096, 4097, 8191, 8192, 8999] {
        for bad in [f64::NAN, f64::INFINITY, -1.0e30] {
            let mut m = base.clone();
            ocean_set(&mut m).fields[1].data[index] = bad;
            // A second bad value later must not be the one named.
            ocean_set(&mut m).fields[1].data[(n - 1).min(index + 700)] = f64::NAN;
            ocean_set(&mut m).fields[2].data[0] = f64::NAN;
            let err = encode(&m).unwrap_err();
            match err {
                EncodeError::Invalid(ValidationError::FieldValue {
                    name,
                    index: at,
                    i,
                    j,
                    ..
                }) => assert_eq!(
                    (name.as_str(), at, i, j),
                    (base_field_name(&base, 1), index, index % nx, index / nx)
                ),
                e => panic!("{e:?}"),
            }
            // The receiver of such bytes names the same value, through both decoders.
            match decode(&encode_unchecked(&m)) {
                Err(DecodeError::Invalid(ValidationError::FieldValue { index: at, .. })) => {
                    assert_eq!(at, index)
                }
                other => panic!("{other:?}"),
            }
        }
    }
    // Values left to the receiver: the writer copies them unchecked (the structure still is
    // checked), and the receiver refuses them.
    let mut m = base.clone();
    ocean_set(&mut m).fields[0].data[700] = f64::NAN;
    let sent = codec::encode_any_to_vec(&m, Values::LeftToReceiver).unwrap();
    assert_eq!(sent, encode_unchecked(&m));
    assert!(matches!(
        decode(&sent),
        Err(DecodeError::Invalid(ValidationError::FieldValue {
            index: 700,
            ..
        }))
    ));
    ocean_set(&mut m).fields[0].unit = "cm s-1".into();
    assert!(matches!(
        codec::encode_any_to_vec(&m, Values::LeftToReceiver),
        Err(EncodeError::Invalid(ValidationError::WrongUnit { .. }))
    ));
}

fn base_field_name(m: &Message, k: usize) -> &'static str {
    let name = m.body.field_set().unwrap().1.fields[k].name.clone();
    Box::leak(name.into_boxed_str())
}

#[test]
fn a_view_reads_the_values_where_they_lie() {
    let g = testkit::cartesian_grid(33, 17);
    let m = testkit::ocean_message(&run(), &g, 4, 9, 11);
    let bytes = encode(&m).unwrap();
    let v = view::decode_view(&bytes).unwrap();
    let (_, set) = v.body.field_set().unwrap();
    let (_, owned) = m.body.field_set().unwrap();
    let start = bytes.as_ptr() as usize..bytes.as_ptr() as usize + bytes.len();
    for (fv, f) in set.fields.iter().zip(&owned.fields) {
        // Borrowed from the message's bytes, not copied.
        assert!(start.contains(&(fv.data.as_le_bytes().as_ptr() as usize)));
        assert_eq!(fv.data.len(), f.data.len());
        assert_eq!(fv.data.to_vec(), f.data);
        assert!(
            fv.data
                .iter()
                .zip(&f.data)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        assert_eq!(fv.data.get(fv.data.len() - 1), *f.data.last().unwrap());
        let mut out = vec![0.0; f.data.len()];
        fv.data.copy_to(&mut out);
        assert_eq!(out, f.data);
    }
    assert_eq!(set.get("ssh").unwrap().name, "ssh");
    assert!(set.get("u_wind").is_none());
    // Forwarded under another producer: the same bytes as the owned message so changed.
    let mut fwd = v.clone();
    fwd.header.producer = ComponentName::new("echo").unwrap();
    let mut owned_fwd = m.clone();
    owned_fwd.header.producer = ComponentName::new("echo").unwrap();
    assert_eq!(
        codec::encode_any_to_vec(&fwd, Values::Checked).unwrap(),
        encode(&owned_fwd).unwrap()
    );
}

#[test]
fn bad_names_and_enum_tags_are_malformed() {
    let bytes = encode(&valid_messages()[0]).unwrap();
    // Run id "robust" → "rob/st": not a valid run id.
    let mut b = bytes.clone();
    b[16 + 3] = b'/';
    assert!(matches!(decode(&b), Err(DecodeError::Malformed(_))));
    // Invalid UTF-8 in the producer.
    let mut b = bytes.clone();
    b[16 + 6 + 8] = 0xff;
    assert!(matches!(decode(&b), Err(DecodeError::Malformed(_))));
    // Body kind 9.
    let body_at = 16 + 6 + 8 + 5 + 8 + 8 + 8;
    let mut b = bytes.clone();
    b[body_at] = 9;
    assert!(matches!(decode(&b), Err(DecodeError::Malformed(_))));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Arbitrary bytes: an error, never a panic, never a large allocation.
    #[test]
    fn arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let (r, largest) = largest_allocation(|| decode(&bytes));
        prop_assert!(r.is_err() || encode(r.as_ref().unwrap()).unwrap() == bytes);
        prop_assert!(largest < 64 * 1024);
    }

    /// Arbitrary bytes behind a valid preamble (reaches the bincode layer).
    #[test]
    fn arbitrary_after_preamble(tail in proptest::collection::vec(any::<u8>(), 0..512)) {
        let mut bytes = b"SICE\x01\x00\x00\x00".to_vec();
        bytes.extend(tail);
        let (r, largest) = largest_allocation(|| decode(&bytes));
        prop_assert!(r.is_err() || encode(r.as_ref().unwrap()).unwrap() == bytes);
        prop_assert!(largest < 64 * 1024);
    }

    /// Valid messages with bytes flipped, inserted or removed: an error or a message that
    /// re-encodes to the same bytes (a mutation that kept it valid); never a panic.
    #[test]
    fn mutated_messages(which in 0usize..3, edits in proptest::collection::vec((any::<usize>(), any::<u8>(), 0u8..3), 1..8)) {
        let mut bytes = encode(&valid_messages()[which]).unwrap();
        for (pos, val, kind) in edits {
            if bytes.is_empty() { break; }
            let p = pos % bytes.len();
            match kind {
                0 => bytes[p] = val,
                1 => bytes.insert(p, val),
                _ => { bytes.remove(p); }
            }
        }
        let (r, largest) = largest_allocation(|| decode(&bytes));
        if let Ok(m) = &r {
            prop_assert_eq!(encode(m).unwrap(), bytes.clone());
        }
        prop_assert!(largest < 2 * bytes.len() + 64 * 1024);
    }

    /// Valid messages of any shape round-trip bit for bit.
    #[test]
    fn round_trip(nx in 1u32..40, ny in 1u32..40, nfields in 1usize..7, step in any::<u64>(), seed in any::<u64>()) {
        let m = testkit::ocean_message(&run(), &testkit::cartesian_grid(nx, ny), nfields, step % 1_000_000, seed);
        let b = encode(&m).unwrap();
        prop_assert_eq!(b.len(), codec::encoded_len(&m).unwrap());
        prop_assert_eq!(decode(&b).unwrap(), m);
    }

    /// Every body kind and direction: the checking writer writes bincode's bytes, and the view
    /// reads them back (both inside `encode` and `decode`); up to 13 860 values per field, so
    /// fields of one to four of the writer's 4096-value chunks.
    #[test]
    fn every_direction_round_trips(dir in 0usize..4, nx in 1u32..140, ny in 1u32..100, nfields in 1usize..5, seed in any::<u64>()) {
        let dir = [Direction::OceanToIce, Direction::AtmosphereToIce, Direction::IceToOcean, Direction::IceToAtmosphere][dir];
        let g = testkit::cartesian_grid(nx, ny);
        let m = Message::new(&run(), &ComponentName::ice(), 3, 1.0e9, Body::fields(dir, testkit::field_set(dir, &g, nfields, seed)));
        let b = encode(&m).unwrap();
        prop_assert_eq!(decode(&b).unwrap(), m);
    }
}
