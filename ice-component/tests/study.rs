//! `seaice study speed-accuracy --quick` and `seaice study stability --quick`, started as a user
//! starts them. Speed/accuracy: every run of the reduced matrix finishes, the table, the CSV
//! and the plot are written, the runs over another transport give the same bits, the error
//! falls as the lattice is refined, and the budgets of every run close. Stability: the step
//! the model computes as its limit is stable, and every extreme ends finite with closed
//! budgets.

mod common;

use std::path::Path;
use std::time::Duration;

use ice_component::app::study::metrics::read_fields;
use ice_component::app::study::report::CSV_COLUMNS;

/// The quick matrix takes about a minute on the 2-core VM; this is its limit.
const STUDY_TIMEOUT: Duration = Duration::from_secs(900);

/// Runs `seaice ARGS` to its end (within the timeout): whether it succeeded, and what it said.
fn seaice(args: &[&str]) -> (bool, String) {
    let mut p = seaice_tests::Proc::spawn(env!("CARGO_BIN_EXE_seaice"), args).unwrap();
    let (status, lines) = p.wait_exit(STUDY_TIMEOUT);
    (status.success(), lines.join("\n"))
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// The CSV as (header, rows of cells).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = split_quoted(lines.next().unwrap());
    (header, lines.map(split_quoted).collect())
}

#[test]
fn the_quick_study_runs_whole_and_its_numbers_hold() {
    let dir = common::tmp("study-quick");
    let out = dir.join("study");
    let scene = common::repo().join("scenes/liaodong-bay.toml");
    let study = [
        "study",
        "speed-accuracy",
        s(&scene),
        "--quick",
        "--out",
        s(&out),
    ];
    let (ok, said) = seaice(&study);
    assert!(ok, "{said}");
    let (header, rows) = read_csv(&out.join("results.csv"));
    assert_eq!(header, CSV_COLUMNS);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let row = |name: &str| {
        rows.iter()
            .find(|r| r[0] == name)
            .unwrap_or_else(|| panic!("no row {name}"))
    };
    let val = |name: &str, c: &str| -> f64 { row(name)[col(c)].parse().unwrap() };
    let names = [
        "reference",
        "base",
        "preset-fast",
        "preset-balanced",
        "preset-accurate",
        "spacing-8000",
        "spacing-4000",
        "layers-0",
        "layers-2",
        "transport-iceoryx2",
    ];
    assert_eq!(rows.len(), names.len());
    for n in names {
        let r = row(n);
        assert_eq!(r[col("status")], "ok", "{n}: {r:?}");
        assert!(val(n, "wall_s") > 0.0 && val(n, "peak_rss_mb") > 1.0, "{n}");
        // The model's own bars: the mass budget to round-off, each column's energy to 1e-3 W/m².
        assert!(val(n, "mass_residual_rel").abs() < 1e-10, "{n}");
        assert!(val(n, "energy_residual_w_m2") < 1e-3, "{n}");
    }
    // The reference's errors are against itself.
    assert_eq!(val("reference", "nh_l2_m"), 0.0);
    // Over iceoryx2 (three processes) the run gives the in-process run's bits.
    let fields = |n: &str| read_fields(&out.join("runs").join(n).join("out/ice.nc")).unwrap();
    assert_eq!(fields("transport-iceoryx2"), fields("base"));
    for c in ["nh_l2_m", "nh_max_m", "station_h_m", "station_ts_k"] {
        assert_eq!(
            row("transport-iceoryx2")[col(c)],
            row("base")[col(c)],
            "{c}"
        );
    }
    // The lattice converges: the reference is the base's 2 km lattice with finer other choices,
    // so the error of N h grows as the spacing coarsens, 2 → 4 → 8 km. From 2 to 4 km it grows
    // as SPH with h ∝ spacing does, first or second order: 2-4× per doubling (measured 5.9×;
    // asserted 2×). At 8 km the kernel reaches 24 km, across most of the bay, and the error no
    // longer grows that way: 1.16× the 4 km error (measured with the gridded output counting the
    // land's share at coasts, session 16; before, the coarse runs' coastal deficit, which grows
    // with h, made it 1.9×). Asserted: no smaller than at 4 km.
    let (e2, e4, e8) = (
        val("base", "nh_l2_m"),
        val("spacing-4000", "nh_l2_m"),
        val("spacing-8000", "nh_l2_m"),
    );
    assert!(e2 > 0.0 && e4 > 2.0 * e2 && e8 > e4, "{e2} {e4} {e8}");
    // The plot is a PNG; the table names every run and the Pareto front.
    let png = std::fs::read(out.join("pareto.png")).unwrap();
    assert!(png.len() > 10_000 && png.starts_with(b"\x89PNG"));
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    for n in names {
        assert!(
            md.contains(&format!("| {n} |")),
            "{n} missing from results.md"
        );
    }
    assert!(md.contains("Pareto front"));
    // --resume takes every finished run as it is: nothing runs again, the table is the same.
    let before = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let (ok, said) = seaice(&[&study[..], &["--resume"]].concat());
    assert!(ok, "{said}");
    assert_eq!(
        said.matches("taken from the earlier run").count(),
        names.len()
    );
    assert_eq!(
        std::fs::read_to_string(out.join("results.csv")).unwrap(),
        before
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_study_refuses_a_used_folder_and_a_broken_scene() {
    let dir = common::tmp("study-refusals");
    let used = dir.join("used");
    std::fs::create_dir_all(&used).unwrap();
    std::fs::write(used.join("keep.txt"), "mine").unwrap();
    let scene = common::repo().join("scenes/liaodong-bay.toml");
    let (ok, e) = seaice(&[
        "study",
        "speed-accuracy",
        s(&scene),
        "--quick",
        "--out",
        s(&used),
    ]);
    assert!(!ok);
    assert!(e.contains("must be absent or empty"), "{e}");
    assert_eq!(
        std::fs::read_to_string(used.join("keep.txt")).unwrap(),
        "mine"
    );
    let bad = common::scene(
        &dir,
        "bad.toml",
        &[("preset = \"balanced\"", "preset = \"fastest\"")],
    );
    let fresh = dir.join("out");
    let (ok, e) = seaice(&[
        "study",
        "speed-accuracy",
        s(&bad),
        "--quick",
        "--out",
        s(&fresh),
    ]);
    assert!(!ok);
    assert!(e.contains("model.preset = \"fastest\""), "{e}");
    assert!(!fresh.exists(), "a refused study wrote nothing");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Splits one CSV line, honouring double quotes.
fn split_quoted(line: &str) -> Vec<String> {
    let (mut cells, mut cell, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cell.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => cells.push(std::mem::take(&mut cell)),
            _ => cell.push(c),
        }
    }
    cells.push(cell);
    cells
}

#[test]
fn the_quick_stability_study_ends_every_extreme_finite_with_closed_budgets() {
    use ice_component::app::study::stability::CSV_COLUMNS as COLUMNS;
    let dir = common::tmp("stability-quick");
    let out = dir.join("stability");
    let scene = common::repo().join("scenes/liaodong-bay.toml");
    let (ok, said) = seaice(&["study", "stability", s(&scene), "--quick", "--out", s(&out)]);
    assert!(ok, "{said}");
    assert!(!said.contains("panicked"), "{said}");
    let (header, rows) = read_csv(&out.join("stability.csv"));
    assert_eq!(header, COLUMNS);
    let col = |name: &str| COLUMNS.iter().position(|h| *h == name).unwrap();
    let row = |name: &str| {
        rows.iter()
            .find(|r| r[0] == name)
            .unwrap_or_else(|| panic!("no row {name}: {rows:?}"))
    };
    // The ladder's first step is the largest divisor of 600 s within the elastic limit the
    // model computes (cfl 0.5 included): it must be stable.
    let first = rows
        .iter()
        .find(|r| r[col("axis")] == "step ladder")
        .unwrap();
    assert_eq!(first[col("verdict")], "finite, budgets closed", "{first:?}");
    // Every scenario ends finite with closed budgets (the model's own bars, checked by the
    // study: mass to 1e-10, each column's energy to 1e-3 W/m²).
    for n in [
        "base",
        "storm",
        "cold-snap",
        "warm-spell",
        "tide-2ms",
        "coupling-6h",
    ] {
        assert_eq!(
            row(n)[col("verdict")],
            "finite, budgets closed",
            "{n}: {:?}",
            row(n)
        );
    }
    // Each did what it is for: the warm spell melts thin ice out (particles removed), the
    // cold snap freezes open water (particles formed from frazil).
    let n = |name: &str| -> usize { row(name)[col("particles")].parse().unwrap() };
    assert!(
        n("warm-spell") < n("base"),
        "{} {}",
        n("warm-spell"),
        n("base")
    );
    assert!(
        n("cold-snap") > n("base"),
        "{} {}",
        n("cold-snap"),
        n("base")
    );
    let md = std::fs::read_to_string(out.join("stability.md")).unwrap();
    assert!(md.contains("Largest stable step per resolution") && md.contains("| storm |"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_quick_scaling_study_measures_each_size_on_one_and_two_threads() {
    use ice_component::app::study::scaling;
    let dir = common::tmp("study-scaling");
    let out = dir.join("scaling");
    let scene = common::repo().join("scenes/liaodong-bay.toml");
    let (ok, said) = seaice(&["study", "scaling", s(&scene), "--quick", "--out", s(&out)]);
    assert!(ok, "{said}");
    let (header, rows) = read_csv(&out.join("scaling.csv"));
    assert_eq!(header, scaling::CSV_COLUMNS);
    assert_eq!(
        header.iter().filter(|h| h.starts_with("sph_")).count(),
        ice_component::pipeline::STAGE_NAMES.len()
    );
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let num = |r: &Vec<String>, name: &str| -> f64 {
        r[col(name)]
            .parse()
            .unwrap_or_else(|_| panic!("{name}: {:?}", r[col(name)]))
    };
    // Each quick spacing on each thread count, in that order.
    let mut expected = Vec::new();
    for sp in scaling::QUICK_SPACINGS {
        for t in scaling::THREADS {
            expected.push((sp, t as f64));
        }
    }
    let got: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (num(r, "spacing_m"), num(r, "threads")))
        .collect();
    assert_eq!(got, expected);
    for pair in rows.chunks(2) {
        // The thread count changes the time, never the numerics: the same particles, the
        // same sub-steps, the same fields bit for bit.
        for c in ["particles", "substeps"] {
            assert_eq!(num(&pair[0], c), num(&pair[1], c), "{c}");
        }
        let name = |r: &Vec<String>| format!("n-{}-t{}", r[col("spacing_m")], r[col("threads")]);
        let fields = |r: &Vec<String>| {
            read_fields(&out.join("runs").join(name(r)).join("out/ice.nc")).unwrap()
        };
        let (a, b) = (fields(&pair[0]), fields(&pair[1]));
        assert!(
            a.nh == b.nh && a.conc == b.conc,
            "{} vs {}",
            name(&pair[0]),
            name(&pair[1])
        );
    }
    for r in &rows {
        // One model hour at the scene's 40 s step: its limit at these spacings (≥ 60 s at
        // 4 km, ∝ spacing) does not bind, so 90 sub-steps exactly.
        assert_eq!(num(r, "model_s"), 3600.0);
        assert_eq!(num(r, "substeps"), 90.0);
        // The SPH's stages make up the dynamics (printed to 0.1 ms each; at least 90 %, the
        // rest being the columns' bookkeeping after each step), and the list was built.
        let dynamics = num(r, "dynamics_s");
        let sph: f64 = header
            .iter()
            .filter(|h| h.starts_with("sph_"))
            .map(|c| num(r, c))
            .sum();
        assert!(
            dynamics > 0.0 && sph <= dynamics + 8.0 * 5e-5 && sph >= 0.9 * dynamics,
            "SPH stages {sph} s against the dynamics' {dynamics} s"
        );
        assert!(num(r, "rebuilds") >= 1.0);
        // Stepping per model hour is the stages over the hour run.
        // The stage columns: from the dynamics to the snapshots.
        let stages: f64 = header[col("dynamics_s")..=col("output_s")]
            .iter()
            .map(|c| num(r, c))
            .sum();
        let per_hour = num(r, "stepping_per_model_hour_s");
        assert!((per_hour - stages).abs() <= 1e-3, "{per_hour} vs {stages}");
    }
    // The lattice covers a fixed sea area: halving the spacing gives four times the particles
    // (the coast's cut of the lattice changes that by a share ∝ perimeter × spacing / area,
    // ≈ 5 % at 10 km).
    let ratio = num(&rows[2], "particles") / num(&rows[0], "particles");
    assert!(
        (ratio - 4.0).abs() <= 0.2,
        "particles ×{ratio} for half the spacing"
    );
    let md = std::fs::read_to_string(out.join("scaling.md")).unwrap();
    assert!(
        md.contains("Local exponents") && md.contains("| 5 km | 2 |"),
        "{md}"
    );
    let png = std::fs::read(out.join("scaling.png")).unwrap();
    assert!(png.len() > 10_000 && png.starts_with(b"\x89PNG"));
}
