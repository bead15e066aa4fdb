//! A publisher that leaves the value scan to the receiver (`TransportConfig::send_values =
//! LeftToReceiver`, one scan per leg) still gets a bad value refused with its reason: the
//! receiver's decoder names the field, the index and the range. The structure is still checked
//! before sending.

use std::time::Duration;

use interfaces::codec::Values;
use interfaces::transport::{self, TransportConfig, ZenohConfig};
use interfaces::{
    Backend, Body, ComponentName, DecodeError, RunId, Stream, Topic, TransportError,
    ValidationError,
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
