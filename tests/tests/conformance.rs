//! The transport conformance suite (`seaice_tests::conformance`) instantiated for every backend
//! of `interfaces`.

use interfaces::Backend;
use seaice_tests::bus::Harness;

fn harness(backend: Backend) -> Harness {
    Harness::new(backend, env!("CARGO_BIN_EXE_bus-peer"))
}

seaice_tests::conformance_suite!(inproc, harness(Backend::InProcess));
seaice_tests::conformance_suite!(iceoryx2, harness(Backend::Iceoryx2));
seaice_tests::conformance_suite!(zenoh, harness(Backend::Zenoh));
