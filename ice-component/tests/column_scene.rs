//! The column scene end to end: `seaice run scenes/jz20-2-column.toml --out DIR` writes the
//! hourly CSV; bad scenes and forcing files give errors that name the problem.

use std::path::{Path, PathBuf};
use std::time::Duration;

use ice_component::scene::SceneError;
use ice_component::scene::column::{parse_column_scene, parse_weather_csv};
use seaice_tests::unique_run_id;

mod common;
use common::{repo, run_scene_to};

/// Runs `seaice run scenes/<scene> --out <tmp>` and returns the output folder and the CSV rows
/// (header first).
fn run_scene(scene: &str) -> (PathBuf, Vec<Vec<String>>) {
    let out = std::env::temp_dir().join(unique_run_id(scene.trim_end_matches(".toml")));
    run_scene_to(
        &repo().join("scenes").join(scene),
        &out,
        Duration::from_secs(120),
    );
    let csv = std::fs::read_to_string(out.join("column.csv")).unwrap();
    let rows = csv
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (out, rows)
}

#[test]
fn jz20_2_column_scene_runs_and_writes_the_hourly_csv() {
    let (out, rows) = run_scene("jz20-2-column.toml");
    let header = &rows[0];
    // 48 hourly records plus the initial state.
    assert_eq!(rows.len(), 1 + 49);
    for needed in [
        "time_utc",
        "thickness_m",
        "t_surface_k",
        "t_layer_01_k",
        "t_layer_10_k",
        "sw_absorbed_surface_w_m2",
        "lw_down_w_m2",
        "lw_up_w_m2",
        "sensible_w_m2",
        "latent_w_m2",
        "conductive_top_w_m2",
        "conductive_base_w_m2",
        "ocean_w_m2",
        "net_surface_w_m2",
        "dh_top_m",
        "dh_bottom_m",
        "energy_residual_w_m2",
    ] {
        assert!(
            header.iter().any(|h| h == needed),
            "missing column {needed}"
        );
    }
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(rows[1][col("time_utc")], "2000-01-24T00:40:00Z");
    assert_eq!(rows[49][col("time_utc")], "2000-01-26T00:40:00Z");
    let num = |r: &Vec<String>, name: &str| r[col(name)].parse::<f64>().unwrap();
    for r in &rows[2..] {
        assert!(num(r, "energy_residual_w_m2").abs() <= 1e-3);
        assert!(num(r, "thickness_m") > 0.0);
    }
    // The net surface flux follows the sun: positive around Beijing noon (04:00 UTC), negative
    // at night (16:00 UTC).
    let at = |hhmm: &str| {
        rows.iter()
            .find(|r| {
                r[col("time_utc")].ends_with(&format!("{hhmm}:00Z"))
                    && r[col("time_utc")].starts_with("2000-01-24")
            })
            .unwrap()
    };
    assert!(num(at("04:40"), "net_surface_w_m2") > 50.0);
    assert!(num(at("16:40"), "net_surface_w_m2") < -50.0);
    // Basal growth follows the day with the lag of conduction through the ice (h²/κ ≈ 6 h for
    // 0.15 m): strongly modulated (fastest ≥ 3 × slowest), fastest in the night and morning of
    // Beijing time (18:00-10:00, i.e. 10:00-02:00 UTC), and always growth in this cold case.
    let growth: Vec<(String, f64)> = rows[2..]
        .iter()
        .map(|r| (r[col("time_utc")].clone(), num(r, "dh_bottom_m")))
        .collect();
    let (t_max, g_max) =
        growth.iter().cloned().fold(
            (String::new(), f64::MIN),
            |a, b| if b.1 > a.1 { b } else { a },
        );
    let g_min = growth.iter().map(|g| g.1).fold(f64::MAX, f64::min);
    assert!(g_min > 0.0 && g_max > 3.0 * g_min, "{g_max} {g_min}");
    let utc_hour: u32 = t_max[11..13].parse().unwrap();
    assert!(!(2..10).contains(&utc_hour), "fastest growth at {t_max}");
    // The NetCDF file holds the same series with CF metadata.
    let mut reader = netcdf3::FileReader::open(out.join("column.nc")).unwrap();
    let ds = reader.data_set();
    assert_eq!(ds.get_dim("time").unwrap().size(), 49);
    assert_eq!(ds.get_dim("layer").unwrap().size(), 10);
    assert_eq!(
        ds.get_global_attr_as_string("Conventions").unwrap(),
        "CF-1.8"
    );
    assert_eq!(
        ds.get_var_attr_as_string("ice_temperature", "units")
            .unwrap(),
        "K"
    );
    assert_eq!(
        ds.get_var_attr_as_string("sea_ice_thickness", "standard_name")
            .unwrap(),
        "sea_ice_thickness"
    );
    let h = reader.read_var_f64("sea_ice_thickness").unwrap();
    for (k, r) in rows[1..].iter().enumerate() {
        assert!((h[k] - num(r, "thickness_m")).abs() < 1e-6);
    }
    let tl = reader.read_var_f64("ice_temperature").unwrap();
    assert!((tl[10 * 48 + 9] - num(&rows[49], "t_layer_10_k")).abs() < 1e-4);
    // The three figures are PNG files of the expected size.
    for (name, height) in [
        ("fig3_heat_fluxes.png", 420u32),
        ("fig4_net_flux_thickness.png", 840),
        ("fig5_layer_temperatures.png", 420),
    ] {
        let png = std::fs::read(out.join(name)).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}");
        let (w, h) = (
            u32::from_be_bytes(png[16..20].try_into().unwrap()),
            u32::from_be_bytes(png[20..24].try_into().unwrap()),
        );
        assert_eq!((w, h), (1000, height), "{name}");
        assert!(png.len() > 20_000, "{name} looks empty");
    }
    let _ = std::fs::remove_dir_all(&out);
}

const GOOD: &str = r#"
[scene]
name = "t"
kind = "column"
start = "2000-01-24T00:40:00Z"
duration_h = 1.0
dt_s = 600.0
[location]
lon_deg = 121.35
lat_deg = 40.5
[initial]
thickness_m = 0.2
surface_temperature_k = 265.0
[forcing]
kind = "constant"
wind_m_s = 5.0
t_air_k = 263.15
q_air_kg_kg = 0.001
cloud_fraction = 0.3
"#;

fn field_error(text: &str) -> (String, String) {
    match parse_column_scene(text, Path::new("scene.toml")) {
        Err(SceneError::Field { field, value, .. }) => (field, value),
        other => panic!("expected a field error, got {other:?}"),
    }
}

#[test]
fn scene_errors_name_field_value_and_range() {
    parse_column_scene(GOOD, Path::new("scene.toml")).unwrap();
    let (f, v) = field_error(&GOOD.replace("lat_deg = 40.5", "lat_deg = 140.5"));
    assert_eq!((f.as_str(), v.as_str()), ("location.lat_deg", "140.5"));
    // Celsius where kelvin is required is caught by the range.
    let (f, v) = field_error(&GOOD.replace("t_air_k = 263.15", "t_air_k = -10.0"));
    assert_eq!((f.as_str(), v.as_str()), ("forcing.t_air_k", "-10"));
    let (f, _) =
        field_error(&GOOD.replace("dt_s = 600.0", "dt_s = 600.0\noutput_interval_s = 700.0"));
    assert_eq!(f, "scene.output_interval_s");
    let (f, _) =
        field_error(&GOOD.replace("[forcing]", "[physics]\nemissivity_ice = 1.5\n[forcing]"));
    assert_eq!(f, "physics.emissivity_ice");
    let (f, _) = field_error(&GOOD.replace(
        "[forcing]",
        "[physics]\nsalinity = { kind = \"per-layer\", values = [1.0, 2.0] }\n[forcing]",
    ));
    assert_eq!(f, "physics.salinity.values");
    // Unknown keys and bad types are TOML errors with the position.
    match parse_column_scene(
        &GOOD.replace("thickness_m", "thicknes_m"),
        Path::new("scene.toml"),
    ) {
        Err(SceneError::Toml { message, .. }) => {
            assert!(message.contains("thicknes_m"), "{message}")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn weather_csv_errors_name_line_and_column() {
    let p = Path::new("w.csv");
    let head = "time,wind_m_s,t_air_k,q_air_kg_kg,cloud_fraction\n";
    let ok = format!(
        "{head}2000-01-24T00:00:00Z,5,263,0.001,0.3\n2000-01-24T01:00:00Z,5,263,0.001,0.3\n"
    );
    assert_eq!(parse_weather_csv(&ok, p).unwrap().len(), 2);
    let cases = [
        (
            format!(
                "{head}2000-01-24T00:00:00Z,5,263,0.001,0.3\n2000-01-24T01:00:00Z,5,NaN,0.001,0.3\n"
            ),
            3,
            "t_air_k",
        ),
        (
            format!("{head}2000-01-24T00:00:00Z,5,263,0.001\n"),
            2,
            "4 values",
        ),
        (
            format!(
                "{head}2000-01-24T01:00:00Z,5,263,0.001,0.3\n2000-01-24T00:00:00Z,5,263,0.001,0.3\n"
            ),
            3,
            "not after",
        ),
        (
            "time,wind_m_s,t_air_c\n".to_owned(),
            1,
            "unknown column \"t_air_c\"",
        ),
        (format!("{head}yesterday,5,263,0.001,0.3\n"), 2, "time"),
    ];
    for (text, line, needle) in cases {
        match parse_weather_csv(&text, p) {
            Err(SceneError::Csv {
                line: l, message, ..
            }) => {
                assert_eq!(l, line, "{message}");
                assert!(message.contains(needle), "{message}");
            }
            other => panic!("expected a CSV error, got {other:?}"),
        }
    }
}

/// The paper's account of JZ20-2 (§4.3): "the ice grows at night and thins by day". With the
/// paper's literal forms — eq. 8-9 as printed, without albedo, so the ice absorbs all of Q_se,
/// and ρL in eq. 18-19 — the surface reaches its melting point around Beijing noon and the
/// thickness falls through the early afternoon, then grows through the night; with the
/// corrected defaults (albedo 0.57 for thick ice) daytime growth only slows (test above). So
/// the paper's daytime thinning follows from its omitted albedo under this weather.
#[test]
fn paper_literal_forms_grow_at_night_and_thin_by_day() {
    let (out, rows) = run_scene("jz20-2-column-paper.toml");
    let col = |name: &str| rows[0].iter().position(|h| h == name).unwrap();
    let h_at = |stamp: &str| -> f64 {
        rows.iter()
            .find(|r| r[col("time_utc")] == stamp)
            .unwrap_or_else(|| panic!("{stamp}"))[col("thickness_m")]
        .parse()
        .unwrap()
    };
    for day in ["24", "25"] {
        let noon = h_at(&format!("2000-01-{day}T04:40:00Z")); // 12:40 Beijing time
        let afternoon = h_at(&format!("2000-01-{day}T07:40:00Z")); // 15:40
        let next = if day == "24" { "25" } else { "26" };
        let morning = h_at(&format!("2000-01-{next}T00:40:00Z")); // 08:40 next day
        assert!(
            afternoon < noon,
            "day {day}: no daytime thinning ({noon} → {afternoon})"
        );
        assert!(
            morning > afternoon + 0.003,
            "day {day}: no night growth ({afternoon} → {morning})"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
