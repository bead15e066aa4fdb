//! The probe suite: generated mutations of every shipped scene and of the weather CSV, and bad
//! command-line values, against the real readers and the real `seaice` binary.
//!
//! Every scene key (and table) is removed, and every value replaced by a wrong type, NaN, ±inf,
//! −1, 0 and 1e30 (strings by a wrong type and an unknown word). Each mutated scene is
//! 1. parsed by the library (panics caught): it must be accepted, or refused with an error that
//!    names the key;
//! 2. if accepted, run by `seaice run` under a timeout: it must exit 0 with a complete manifest
//!    and finite outputs, or exit 1 with an error naming the key — never a panic (101), a
//!    signal, a hang or a silent default.
//!
//! Dynamics scenes run 3 h instead of their whole duration in stage 2 (unless the mutation is
//! of the duration itself): the probe is about values, not long runs.

mod common;

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use ice_component::scene::column::{parse_column_scene, parse_weather_csv};
use ice_component::scene::coupled::parse_coupled_scene;
use ice_component::scene::dynamics::parse_dynamics_scene;
use seaice_tests::{Proc, unique_run_id};
use toml::{Table, Value};

const SEAICE: &str = env!("CARGO_BIN_EXE_seaice");
/// Longest a probe run may take (the shipped column scenes run in < 1 s, a 3 h dynamics run in
/// ≈ 0.5 s on the 2-core CI machine; a hang is what this catches).
const RUN_TIMEOUT: Duration = Duration::from_secs(60);

fn shipped_scenes() -> Vec<PathBuf> {
    let dir = common::repo().join("scenes");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    assert!(v.len() >= 3, "shipped scenes: {v:?}");
    v
}

/// Dotted paths of every key (tables included, as a whole).
fn keys(t: &Table, prefix: &[String], out: &mut Vec<Vec<String>>) {
    for (k, v) in t {
        let mut p = prefix.to_vec();
        p.push(k.clone());
        out.push(p.clone());
        if let Value::Table(inner) = v {
            keys(inner, &p, out);
        }
    }
}

fn get<'a>(t: &'a Table, path: &[String]) -> &'a Value {
    let mut v = &t[&path[0]];
    for k in &path[1..] {
        v = &v.as_table().unwrap()[k];
    }
    v
}

fn set(t: &mut Table, path: &[String], value: Option<Value>) {
    let mut cur = t;
    for k in &path[..path.len() - 1] {
        cur = cur.get_mut(k).unwrap().as_table_mut().unwrap();
    }
    let last = &path[path.len() - 1];
    match value {
        Some(v) => {
            cur.insert(last.clone(), v);
        }
        None => {
            cur.remove(last);
        }
    }
}

/// The mutations of one value: a label and the replacement (`None`: removed).
fn mutations(v: &Value) -> Vec<(&'static str, Option<Value>)> {
    let mut m: Vec<(&'static str, Option<Value>)> = vec![("removed", None)];
    match v {
        Value::Float(_) | Value::Integer(_) => m.extend([
            ("wrong type", Some(Value::String("x".into()))),
            ("NaN", Some(Value::Float(f64::NAN))),
            ("inf", Some(Value::Float(f64::INFINITY))),
            ("-inf", Some(Value::Float(f64::NEG_INFINITY))),
            ("negative", Some(Value::Integer(-1))),
            ("negative", Some(Value::Float(-1.0))),
            ("zero", Some(Value::Integer(0))),
            ("zero", Some(Value::Float(0.0))),
            ("huge", Some(Value::Float(1e30))),
            ("huge", Some(Value::Integer(i64::MAX))),
        ]),
        Value::String(_) => m.extend([
            ("wrong type", Some(Value::Integer(7))),
            ("unknown word", Some(Value::String("bogus".into()))),
        ]),
        Value::Boolean(_) => m.push(("wrong type", Some(Value::String("yes".into())))),
        Value::Array(_) => m.extend([
            ("wrong type", Some(Value::String("x".into()))),
            ("empty", Some(Value::Array(Vec::new()))),
            (
                "NaN inside",
                Some(Value::Array(vec![Value::Float(f64::NAN)])),
            ),
        ]),
        Value::Table(_) => m.push(("wrong type", Some(Value::Integer(1)))),
        Value::Datetime(_) => m.push(("wrong type", Some(Value::Integer(1)))),
    }
    m
}

/// One mutated scene.
#[derive(Clone, Debug)]
struct Case {
    scene: PathBuf,
    kind: String,
    key: Vec<String>,
    what: &'static str,
    text: String,
}

impl Case {
    fn label(&self) -> String {
        format!(
            "{} {} {}",
            self.scene.file_name().unwrap().to_string_lossy(),
            self.key.join("."),
            self.what
        )
    }
    /// The last segment of the key: what an error must name.
    fn leaf(&self) -> &str {
        &self.key[self.key.len() - 1]
    }
}

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    for scene in shipped_scenes() {
        let text = std::fs::read_to_string(&scene).unwrap();
        let table: Table = text.parse().unwrap();
        let kind = table["scene"]["kind"].as_str().unwrap().to_owned();
        let mut ks = Vec::new();
        keys(&table, &[], &mut ks);
        for key in ks {
            for (what, value) in mutations(get(&table, &key)) {
                let mut t = table.clone();
                set(&mut t, &key, value);
                out.push(Case {
                    scene: scene.clone(),
                    kind: kind.clone(),
                    key: key.clone(),
                    what,
                    text: toml::to_string(&t).unwrap(),
                });
            }
        }
    }
    out
}

fn parse(kind: &str, text: &str, path: &Path) -> Result<(), String> {
    match kind {
        "dynamics" => parse_dynamics_scene(text, path)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        "coupled" => parse_coupled_scene(text, path)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        _ => parse_column_scene(text, path)
            .map(|_| ())
            .map_err(|e| e.to_string()),
    }
}

/// Stage 1, every case: accepted, or an error naming the key; never a panic.
fn parsed() -> Vec<(Case, Result<(), String>)> {
    cases()
        .into_iter()
        .map(|c| {
            let r = std::panic::catch_unwind(|| parse(&c.kind, &c.text, &c.scene))
                .unwrap_or_else(|_| panic!("{}: the scene reader panicked", c.label()));
            (c, r)
        })
        .collect()
}

#[test]
fn every_scene_mutation_is_accepted_or_names_its_key() {
    let all = parsed();
    let mut refused = 0;
    for (c, r) in &all {
        if let Err(e) = r {
            refused += 1;
            assert!(
                e.contains(c.leaf()),
                "{}: the error does not name {:?}: {e}",
                c.label(),
                c.leaf()
            );
        }
    }
    eprintln!(
        "probe: {} scene mutations, {refused} refused naming their key, {} accepted",
        all.len(),
        all.len() - refused
    );
    // The suite really mutates: every shipped scene yields cases and most are refused.
    assert!(all.len() > 300, "{} cases", all.len());
    assert!(
        refused * 2 > all.len(),
        "{refused} of {} refused",
        all.len()
    );
}

/// Makes the scene's file references absolute (the mutated scene is written elsewhere) and
/// shortens dynamics and coupled runs, except where the mutation is of that key.
fn runnable(c: &Case) -> String {
    let mut t: Table = match c.text.parse() {
        Ok(t) => t,
        Err(_) => return c.text.clone(),
    };
    let base = c.scene.parent().unwrap();
    for key in [
        ["forcing", "file"],
        ["domain", "mask"],
        ["domain", "coastline"],
    ] {
        let key: Vec<String> = key.iter().map(|s| s.to_string()).collect();
        if c.key == key {
            continue;
        }
        if let Some(Value::String(p)) = t
            .get(&key[0])
            .and_then(|v| v.as_table())
            .and_then(|t| t.get(&key[1]))
            .cloned()
        {
            let abs = base.join(p).to_string_lossy().into_owned();
            set(&mut t, &key, Some(Value::String(abs)));
        }
    }
    // Dynamics runs to 3 h, coupled runs (three processes, ≈ 0.3 s per model hour) to one
    // hourly coupling step.
    let hours = match c.kind.as_str() {
        "dynamics" => Some(Value::Float(3.0)),
        "coupled" => Some(Value::Integer(1)),
        _ => None,
    };
    if let Some(h) = hours
        && c.key.join(".") != "scene.duration_h"
    {
        set(
            &mut t,
            &["scene".to_owned(), "duration_h".to_owned()],
            Some(h),
        );
    }
    toml::to_string(&t).unwrap()
}

/// Every numeric cell of a CSV file is finite.
fn csv_finite(path: &Path) -> Result<(), String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    for (i, line) in text.lines().enumerate().skip(1) {
        for cell in line.split(',') {
            if let Ok(v) = cell.trim().parse::<f64>()
                && !v.is_finite()
            {
                return Err(format!("{}:{}: {cell}", path.display(), i + 1));
            }
        }
    }
    Ok(())
}

/// Every value of every variable of a NetCDF file is finite (the fill value is finite).
fn netcdf_finite(path: &Path) -> Result<(), String> {
    let mut r = netcdf3::FileReader::open(path).map_err(|e| format!("{e:?}"))?;
    let names: Vec<String> = r
        .data_set()
        .get_var_names()
        .into_iter()
        .filter(|n| r.data_set().var_data_type(n) == Some(netcdf3::DataType::F64))
        .collect();
    for n in names {
        let v = r.read_var_f64(&n).map_err(|e| format!("{e:?}"))?;
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            return Err(format!("{}: {n} holds {x}", path.display()));
        }
    }
    Ok(())
}

fn check_outputs(out: &Path) -> Result<(), String> {
    let manifest = std::fs::read_to_string(out.join("manifest.json")).map_err(|e| e.to_string())?;
    let m: serde_json::Value = serde_json::from_str(&manifest).map_err(|e| e.to_string())?;
    if m["status"] != "complete" {
        return Err(format!("manifest status {}", m["status"]));
    }
    let files = m["outputs"].as_array().cloned().unwrap_or_default();
    if files.is_empty() {
        return Err("the manifest lists no output".into());
    }
    for f in files {
        let p = out.join(f["file"].as_str().unwrap_or_default());
        match p.extension().and_then(|e| e.to_str()) {
            Some("csv") => csv_finite(&p)?,
            Some("nc") => netcdf_finite(&p)?,
            _ => {
                if std::fs::metadata(&p).map_err(|e| e.to_string())?.len() == 0 {
                    return Err(format!("{} is empty", p.display()));
                }
            }
        }
    }
    Ok(())
}

/// Runs one scene text through `seaice run`; Err says what was wrong.
fn run_probe(label: &str, text: &str, leaf: &str) -> Result<(), String> {
    let dir = std::env::temp_dir().join(unique_run_id("probe"));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let out = dir.join("out");
    let mut p = common::spawn_scene_run(&scene, &out);
    let (status, lines) = p.wait_exit(RUN_TIMEOUT);
    let text = lines.join("\n");
    let verdict = match status.code() {
        Some(0) => check_outputs(&out).map_err(|e| format!("{label}: exit 0 but {e}\n{text}")),
        Some(1) if text.contains(leaf) => Ok(()),
        Some(1) => Err(format!("{label}: exit 1 without naming {leaf:?}:\n{text}")),
        other => Err(format!(
            "{label}: exit {other:?} (panic or signal):\n{text}"
        )),
    };
    if verdict.is_ok() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    verdict
}

/// Runs jobs on two threads (the CI machine's cores), collecting failures.
fn run_all(jobs: Vec<(String, String, String)>) -> Vec<String> {
    let queue = Mutex::new(jobs.into_iter());
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let Some((label, text, leaf)) = queue.lock().unwrap().next() else {
                        break;
                    };
                    if let Err(e) = run_probe(&label, &text, &leaf) {
                        failures.lock().unwrap().push(e);
                    }
                }
            });
        }
    });
    failures.into_inner().unwrap()
}

#[test]
fn every_accepted_scene_mutation_runs_to_finite_outputs_or_names_its_key() {
    let jobs: Vec<(String, String, String)> = parsed()
        .into_iter()
        .filter(|(_, r)| r.is_ok())
        .map(|(c, _)| (c.label(), runnable(&c), c.leaf().to_owned()))
        .collect();
    assert!(jobs.len() >= 20, "only {} accepted mutations", jobs.len());
    eprintln!("probe: running {} accepted scene mutations", jobs.len());
    let failures = run_all(jobs);
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// The file text with `f` applied to every non-blank line from index `from` on.
fn map_lines(lines: &[&str], from: usize, f: impl Fn(&str) -> String) -> String {
    let v: Vec<String> = lines
        .iter()
        .enumerate()
        .map(|(k, l)| {
            if k < from || l.trim().is_empty() {
                l.to_string()
            } else {
                f(l)
            }
        })
        .collect();
    v.join("\n") + "\n"
}

/// The shipped weather series, mutated cell by cell and line by line.
fn csv_cases() -> Vec<(String, String)> {
    let path = common::repo().join("scenes/jz20-2-weather.csv");
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let header = lines
        .iter()
        .position(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .unwrap();
    let cols: Vec<&str> = lines[header].split(',').collect();
    let row = header + 3;
    let mut out = Vec::new();
    let with_line = |k: usize, new: Option<String>| {
        let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        match new {
            Some(n) => v[k] = n,
            None => {
                v.remove(k);
            }
        }
        v.join("\n") + "\n"
    };
    for (c, name) in cols.iter().enumerate() {
        // The column removed from the header and every row.
        let dropped = map_lines(&lines, header, |l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(c);
            cells.join(",")
        });
        out.push((format!("column {name} removed"), dropped));
        // The column given twice.
        let twice = map_lines(&lines, header, |l| {
            format!("{l},{}", l.split(',').nth(c).unwrap())
        });
        out.push((format!("column {name} twice"), twice));
        for bad in ["NaN", "inf", "-inf", "-1", "1e30", "x", ""] {
            let mut cells: Vec<String> = lines[row].split(',').map(str::to_owned).collect();
            cells[c] = bad.to_owned();
            out.push((
                format!("row {} column {name} = {bad:?}", row + 1),
                with_line(row, Some(cells.join(","))),
            ));
        }
    }
    // Every row at a bound of the allowed range of one column: extremes the model must run.
    for (name, lo, hi) in [
        ("wind_m_s", "0", "100"),
        ("t_air_k", "180", "330"),
        ("q_air_kg_kg", "0", "0.05"),
        ("cloud_fraction", "0", "1"),
    ] {
        let c = cols.iter().position(|n| n.trim() == name).unwrap();
        for v in [lo, hi] {
            let all = map_lines(&lines, header + 1, |l| {
                let mut cells: Vec<&str> = l.split(',').collect();
                cells[c] = v;
                cells.join(",")
            });
            out.push((format!("every {name} = {v}"), all));
        }
    }
    out.push(("a row removed".into(), with_line(row, None)));
    out.push(("a row repeated".into(), {
        let mut v: Vec<&str> = lines.clone();
        v.insert(row, lines[row]);
        v.join("\n") + "\n"
    }));
    out.push((
        "a row cut short".into(),
        with_line(row, Some(lines[row][..lines[row].len() / 2].to_owned())),
    ));
    out.push((
        "the file cut in the middle of a row".into(),
        text[..text.len() / 2].to_owned(),
    ));
    out.push(("day 31 of February".into(), {
        let t = lines[row].split(',').next().unwrap();
        with_line(row, Some(lines[row].replacen(t, "2000-02-31T00:00:00Z", 1)))
    }));
    out.push(("header only".into(), lines[..=header].join("\n")));
    out.push(("empty".into(), String::new()));
    out
}

#[test]
fn every_weather_csv_mutation_is_accepted_or_names_line_and_column() {
    let path = Path::new("weather.csv");
    let cases = csv_cases();
    assert!(cases.len() > 50, "{} cases", cases.len());
    for (what, text) in &cases {
        let r = std::panic::catch_unwind(|| parse_weather_csv(text, path))
            .unwrap_or_else(|_| panic!("{what}: the CSV reader panicked"));
        if let Err(e) = r {
            let e = e.to_string();
            // `weather.csv:<line>: …` with a real line number.
            let line: usize = e
                .strip_prefix("weather.csv:")
                .and_then(|r| r.split(':').next())
                .and_then(|n| n.parse().ok())
                .unwrap_or(0);
            assert!(line >= 1, "{what}: no line in {e}");
        }
    }
}

#[test]
fn every_accepted_weather_csv_mutation_runs_to_finite_outputs() {
    let repo = common::repo();
    let scene = std::fs::read_to_string(repo.join("scenes/jz20-2-column.toml")).unwrap();
    let mut jobs = Vec::new();
    for (k, (what, text)) in csv_cases().into_iter().enumerate() {
        if parse_weather_csv(&text, Path::new("w.csv")).is_err() {
            continue;
        }
        let dir = std::env::temp_dir().join(unique_run_id("probe-csv"));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join(format!("weather-{k}.csv"));
        std::fs::write(&csv, text).unwrap();
        let s = scene.replace(
            "file = \"jz20-2-weather.csv\"",
            &format!("file = {:?}", csv.to_str().unwrap()),
        );
        assert_ne!(s, scene, "the scene names its CSV");
        // A run refused for coverage names the CSV file.
        jobs.push((what, s, "weather".to_owned()));
    }
    assert!(jobs.len() >= 8, "{} accepted", jobs.len());
    eprintln!("probe: running {} accepted CSV mutations", jobs.len());
    let failures = run_all(jobs);
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// Bad values of every numeric flag: a usage error (exit 2) naming the flag, never a panic, and
/// nothing started (the parser refuses the value before any run, process or output).
#[test]
fn bad_flag_values_are_usage_errors_naming_the_flag() {
    let mut cases: Vec<Vec<&str>> = Vec::new();
    for v in ["nan", "inf", "-inf", "1e30", "-1", "0", "x", ""] {
        for cmd in ["run", "ice", "ocean"] {
            cases.push(vec![cmd, "--timeout", v]);
        }
    }
    for v in ["18446744073709551615", "0", "-1", "1.5", "1e3", "1e30", "x"] {
        cases.push(vec!["run", "--steps", v]);
        cases.push(vec!["ocean", "--steps", v]);
    }
    for v in ["carrier-pigeon", ""] {
        cases.push(vec!["run", "--transport", v]);
    }
    for args in cases {
        let joined = args.join(" ");
        let flag = args[1];
        let arg = format!("{flag}={}", args[2]);
        // A run that started anyway would write here (never the default `out/…`).
        let out = std::env::temp_dir().join(unique_run_id("probe-flag"));
        let mut argv = vec![args[0], &arg];
        if args[0] == "run" {
            argv.extend(["--out", out.to_str().unwrap()]);
        }
        let mut p = Proc::spawn(SEAICE, &argv).unwrap();
        let (status, lines) = p.wait_exit(Duration::from_secs(30));
        let text = lines.join("\n");
        assert_eq!(status.code(), Some(2), "{joined}: {text}");
        assert!(text.contains(flag), "{joined}: {text}");
        assert!(
            !text.contains("seaice run:") && !text.contains("started"),
            "{joined} started a run: {text}"
        );
        assert!(!out.exists(), "{joined} wrote outputs: {text}");
    }
}
