//! The wire format page, the Python reference decoder and the Rust codec agree.
//!
//! - The worked hex example in `docs/wire-format.md` (written by the Python encoder from the
//!   documented layout) is exactly what the Rust encoder writes for the same message.
//! - The Python decoder reads Rust-encoded messages of every body kind; Rust decodes
//!   Python-encoded bytes.

use std::path::{Path, PathBuf};
use std::process::Command;

use interfaces::{
    Body, ComponentName, Control, Direction, FieldSpec, Grid, Handshake, Message, RunId, codec,
};
use seaice_tests::testkit;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn python(args: &[&str]) -> String {
    let script = repo().join("interfaces/python/seaice_wire.py");
    let out = Command::new("python3")
        .arg(&script)
        .args(args)
        .output()
        .expect("python3 must be installed to check the reference decoder");
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The message of the worked example, built with the Rust types.
fn example() -> Message {
    let grid = Grid::Cartesian {
        origin_lon_deg: 121.35,
        origin_lat_deg: 40.5,
        x0_m: 0.0,
        y0_m: 0.0,
        dx_m: 1000.0,
        dy_m: 1000.0,
        nx: 2,
        ny: 1,
    };
    let set = interfaces::FieldSet {
        grid,
        fields: vec![interfaces::Field {
            name: "ssh".into(),
            unit: "m".into(),
            data: vec![0.25, -1.5],
        }],
    };
    Message::new(
        &RunId::new("r1").unwrap(),
        &ComponentName::ocean(),
        3,
        948_685_200.0,
        Body::OceanToIce(set),
    )
}

fn doc_example_bytes() -> Vec<u8> {
    let doc = std::fs::read_to_string(repo().join("docs/wire-format.md")).unwrap();
    let start = doc
        .find("<!-- wire-example-begin -->")
        .expect("begin marker");
    let end = doc.find("<!-- wire-example-end -->").expect("end marker");
    let mut hex = String::new();
    for line in doc[start..end].lines() {
        let mut it = line.split_whitespace();
        let (Some(off), Some(h)) = (it.next(), it.next()) else {
            continue;
        };
        if off.len() == 4 && off.chars().all(|c| c.is_ascii_hexdigit()) {
            hex.push_str(h);
        }
    }
    (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn documented_example_is_what_the_encoder_writes() {
    let doc = doc_example_bytes();
    assert_eq!(doc.len(), 171);
    let rust = codec::encode_to_vec(&example()).unwrap();
    assert_eq!(
        rust, doc,
        "docs/wire-format.md example differs from the encoder"
    );
    assert_eq!(codec::decode(&doc).unwrap(), example());
    // The Python encoder (independent of Rust) also writes the documented bytes.
    let py = python(&["example"]);
    assert_eq!(
        py.trim(),
        rust.iter().map(|b| format!("{b:02x}")).collect::<String>()
    );
}

#[test]
fn python_encoded_example_decodes_in_rust() {
    let dir = std::env::temp_dir().join(format!("seaice-wire-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("example.bin");
    python(&["encode-example", path.to_str().unwrap()]);
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(codec::decode(&bytes).unwrap(), example());
    let _ = std::fs::remove_dir_all(&dir);
}

fn decode_in_python(msg: &Message) -> serde_json::Value {
    let dir = std::env::temp_dir().join(format!("seaice-wire-py-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("m{}.bin", msg.header.step));
    std::fs::write(&path, codec::encode_to_vec(msg).unwrap()).unwrap();
    let out = python(&["decode", path.to_str().unwrap()]);
    serde_json::from_str(&out).unwrap()
}

#[test]
fn python_decodes_every_body_kind() {
    let run = RunId::new("py").unwrap();
    let grid = testkit::bohai_grid();
    let small = Grid::LonLat {
        lon0_deg: 120.0,
        lat0_deg: 39.0,
        dlon_deg: 0.1,
        dlat_deg: 0.05,
        nx: 5,
        ny: 3,
    };
    let handshake = Message::new(
        &run,
        &ComponentName::atmosphere(),
        0,
        testkit::CASE_START_S,
        Body::Handshake(Handshake {
            provides: vec![FieldSpec {
                direction: Direction::AtmosphereToIce,
                name: "t_air".into(),
                unit: "K".into(),
            }],
            needs: vec![FieldSpec {
                direction: Direction::IceToAtmosphere,
                name: "albedo".into(),
                unit: "1".into(),
            }],
            grid: Some(grid.clone()),
            coupling_interval_s: 600.0,
            start_time_s: testkit::CASE_START_S,
            end_time_s: testkit::CASE_START_S + 172_800.0,
        }),
    );
    let v = decode_in_python(&handshake);
    assert_eq!(v["kind"].as_str().unwrap(), "Handshake");
    assert_eq!(v["header"]["producer"].as_str().unwrap(), "atmosphere");
    assert_eq!(
        v["header"]["grid_id"].as_u64().unwrap(),
        codec::grid_id(&grid)
    );
    assert_eq!(v["body"]["grid"]["nx"].as_f64().unwrap(), 600.0);
    assert_eq!(v["body"]["needs"][0]["name"].as_str().unwrap(), "albedo");
    assert_eq!(v["body"]["coupling_interval_s"].as_f64().unwrap(), 600.0);

    let abort = Message::new(
        &run,
        &ComponentName::ice(),
        7,
        testkit::CASE_START_S,
        Body::Control(Control::Abort {
            reason: "t_air out of range".into(),
        }),
    );
    let v = decode_in_python(&abort);
    assert_eq!(v["body"]["control"].as_str().unwrap(), "Abort");
    assert_eq!(v["body"]["reason"].as_str().unwrap(), "t_air out of range");
    assert_eq!(v["header"]["step"].as_f64().unwrap(), 7.0);

    let set = testkit::field_set(Direction::AtmosphereToIce, &small, 5, 11);
    let first = set.fields[4].data[..3].to_vec();
    let mut atm = Message::new(
        &run,
        &ComponentName::atmosphere(),
        2,
        testkit::CASE_START_S + 1200.0,
        Body::AtmosphereToIce(set),
    );
    atm.header.step = 2;
    let v = decode_in_python(&atm);
    assert_eq!(v["kind"].as_str().unwrap(), "AtmosphereToIce");
    let f = &v["body"]["fields"][4];
    assert_eq!(f["name"].as_str().unwrap(), "cloud");
    assert_eq!(f["data"]["len"].as_f64().unwrap(), 15.0);
    for (k, x) in first.iter().enumerate() {
        // JSON carries Python's repr of the double: shortest round-trip text, so exact.
        assert_eq!(f["data"]["first"][k].as_f64().unwrap(), *x);
    }
}
