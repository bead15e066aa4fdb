//! A publisher that leaves the value scan to the receiver (`TransportConfig::send_values =
//! LeftToReceiver`, one scan per leg) still gets a bad value refused with its reason: the
//! receiver's decoder names the field, the index and the range. The structure is still checked
//! before sending.
//!
//! And the view path over each backend: a message received as a borrowed view
//! (`Subscriber::receive_view`) holds the bits sent, a view forwarded (`publish_view`) arrives
//! as the owned message would, a publisher checking while it copies refuses a bad value in a
//! later chunk by name and sends nothing, and a bad value left to the receiver is refused by
//! the view decoder by name.

use std::time::Duration;

use interfaces::codec::Values;
use interfaces::transport::{self, TransportConfig, ZenohConfig};
use interfaces::{
    Backend, Body, ComponentName, DecodeError, RunId, Stream, Topic, TransportError,
    ValidationError, codec,
};
use seaice_tests::bus::unique_run;
use seaice_tests::testkit;

const T: Duration = Duration::from_secs(10);

fn check(backend: Backend) {
    let run: RunId = unique_run("values");
    let topic = Topic::new(&run, &ComponentName::ocean(), Stream::ToIce);
    let endpoint = format!("tcp/127.0.0.1:{}", seaice_tests::bus::free_port());
    let mut ice_cfg = TransportConfig::new(backend, run.clone(), ComponentName::ice());
    ice_cfg.zenoh = ZenohConfig::hub(&endpoint);
    let mut ice = transport::open(&ice_cfg).unwrap();
    let mut cfg = TransportConfig::new(backend, run.clone(), ComponentName::ocean());
    cfg.zenoh = ZenohConfig::spoke(&endpoint);
    cfg.send_values = Values::LeftToReceiver;
    let mut ocean = transport::open(&cfg).unwrap();
    let mut sub = ice.subscriber(&topic).unwrap();
    let mut p = ocean.publisher(&topic).unwrap();
    p.wait_for_subscribers(1, T).unwrap();
    let good = testkit::ocean_message(&run, &testkit::cartesian_grid(6, 4), 2, 0, 1);
    let mut bad = good.clone();
    if let Body::OceanToIce(set) = &mut bad.body {
        set.fields[1].data[7] = f64::NAN;
    }
    // The structure is still checked at the sender: a message of another run is refused.
    let mut other = good.clone();
    other.header.run = unique_run("other");
    assert!(matches!(
        p.publish(&other),
        Err(TransportError::WrongTopic(_))
    ));
    // The NaN leaves, and the receiver refuses it naming the field and the index.
    p.publish(&bad).unwrap();
    match sub.receive(T) {
        Err(TransportError::Decode {
            source: DecodeError::Invalid(ValidationError::FieldValue { name, index, .. }),
            ..
        }) => {
            assert_eq!(index, 7);
            assert_eq!(
                name,
                match &bad.body {
                    Body::OceanToIce(set) => set.fields[1].name.clone(),
                    _ => unreachable!(),
                }
            );
        }
        other => panic!("{backend:?}: {other:?}"),
    }
    // The subscriber stays usable: the next good message arrives.
    p.publish(&good).unwrap();
    assert_eq!(sub.receive(T).unwrap(), good);
}

#[test]
fn inproc_values_left_to_the_receiver_are_refused_there_by_name() {
    check(Backend::InProcess);
}

#[test]
fn iceoryx2_values_left_to_the_receiver_are_refused_there_by_name() {
    check(Backend::Iceoryx2);
}

#[test]
fn zenoh_values_left_to_the_receiver_are_refused_there_by_name() {
    check(Backend::Zenoh);
}

fn views(backend: Backend) {
    let run: RunId = unique_run("views");
    let topic = Topic::new(&run, &ComponentName::ocean(), Stream::ToIce);
    let back = Topic::new(&run, &ComponentName::ice(), Stream::ToIce);
    let endpoint = format!("tcp/127.0.0.1:{}", seaice_tests::bus::free_port());
    let mut ice_cfg = TransportConfig::new(backend, run.clone(), ComponentName::ice());
    ice_cfg.zenoh = ZenohConfig::hub(&endpoint);
    let mut ice = transport::open(&ice_cfg).unwrap();
    let mut cfg = TransportConfig::new(backend, run.clone(), ComponentName::ocean());
    cfg.zenoh = ZenohConfig::spoke(&endpoint);
    let mut ocean = transport::open(&cfg).unwrap();
    let mut sub = ice.subscriber(&topic).unwrap();
    let mut forward = ice.publisher(&back).unwrap();
    let mut returned = ocean.subscriber(&back).unwrap();
    let mut p = ocean.publisher(&topic).unwrap();
    p.wait_for_subscribers(1, T).unwrap();
    forward.wait_for_subscribers(1, T).unwrap();
    // 100 × 90 = 9000 values per field: three chunks of the writer's 4096.
    let good = testkit::ocean_message(&run, &testkit::cartesian_grid(100, 90), 3, 0, 5);
    fn ssh(m: &mut interfaces::Message) -> Option<(String, &mut Vec<f64>)> {
        match &mut m.body {
            Body::OceanToIce(set) => set
                .fields
                .iter_mut()
                .find(|f| f.name == "ssh")
                .map(|f| (f.name.clone(), &mut f.data)),
            _ => None,
        }
    }

    // Checked while copied: a NaN in the third chunk is refused by name, nothing is sent.
    let mut bad = good.clone();
    let (name, data) = ssh(&mut bad).expect("the test message has ssh");
    data[8500] = f64::NAN;
    match p.publish(&bad) {
        Err(TransportError::Encode(interfaces::EncodeError::Invalid(
            ValidationError::FieldValue { name: n, index, .. },
        ))) => assert_eq!((n, index), (name.clone(), 8500)),
        other => panic!("{backend:?}: {other:?}"),
    }

    // A good message read as a view holds the bits sent; forwarded from the view, it arrives
    // as the owned message under the forwarder's name.
    p.publish(&good).unwrap();
    let mut seen = None;
    sub.receive_view(T, &mut |v| {
        seen = Some(v.to_message());
        let mut fwd = v.clone();
        fwd.header.producer = ComponentName::ice();
        forward.publish_view(&fwd).unwrap();
    })
    .unwrap();
    let seen = seen.expect("the closure ran");
    assert_eq!(
        codec::encode_to_vec(&seen).unwrap(),
        codec::encode_to_vec(&good).unwrap()
    );
    let mut expected = good.clone();
    expected.header.producer = ComponentName::ice();
    let got = returned.receive(T).unwrap();
    assert_eq!(
        codec::encode_to_vec(&got).unwrap(),
        codec::encode_to_vec(&expected).unwrap()
    );

    // Left to the receiver, the NaN leaves and the view decoder names it.
    drop(p);
    let mut cfg = TransportConfig::new(backend, run.clone(), ComponentName::ocean());
    cfg.zenoh = ZenohConfig::spoke(&endpoint);
    cfg.send_values = Values::LeftToReceiver;
    drop(returned);
    drop(ocean);
    let mut ocean = transport::open(&cfg).unwrap();
    let mut p = ocean.publisher(&topic).unwrap();
    p.wait_for_subscribers(1, T).unwrap();
    p.publish(&bad).unwrap();
    let mut called = false;
    match sub.receive_view(T, &mut |_| called = true) {
        Err(TransportError::Decode {
            source: DecodeError::Invalid(ValidationError::FieldValue { name: n, index, .. }),
            ..
        }) => assert_eq!((n, index), (name, 8500)),
        other => panic!("{backend:?}: {other:?}"),
    }
    assert!(!called, "a refused message must not reach the closure");
}

#[test]
fn inproc_views_hold_the_bits_and_bad_values_are_named() {
    views(Backend::InProcess);
}

#[test]
fn iceoryx2_views_hold_the_bits_and_bad_values_are_named() {
    views(Backend::Iceoryx2);
}

#[test]
fn zenoh_views_hold_the_bits_and_bad_values_are_named() {
    views(Backend::Zenoh);
}
