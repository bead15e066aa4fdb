//! Station weather series: the CSV format of `scenes/jz20-2-weather.csv`, its value checks and
//! the linear-in-time interpolation. One implementation shared by the ice component's column
//! scenes and the atmosphere process's station mode, so a coupled column run reproduces a
//! standalone one to round-off.
//!
//! Format: `#` comment lines and blank lines anywhere; the first other line is a header naming
//! the columns ([`CSV_COLUMNS`]: the first five required, the rest optional, any order, each at
//! most once); then one row per time, times in UTC ISO 8601 (`2000-01-24T00:40:00Z`) strictly
//! increasing, at least two rows. An empty cell of an optional column means "not given".
//! Values are checked against [`crate::ranges`].

use crate::ranges as r;
use crate::time::parse_utc;

/// 0 °C in kelvin (the CSV carries K, [`Weather`] °C for the column physics).
const KELVIN: f64 = 273.15;

/// Weather at one time (SI, air temperature °C for the physics).
#[derive(Clone, Debug, PartialEq)]
pub struct Weather {
    /// 10 m wind speed, m/s.
    pub wind: f64,
    /// Air temperature, °C.
    pub t_air_c: f64,
    /// Specific humidity, kg/kg.
    pub q_air: f64,
    /// Cloud fraction.
    pub cloud: f64,
    /// Downward shortwave, W/m², if given.
    pub sw_down: Option<f64>,
    /// Downward longwave, W/m², if given.
    pub lw_down: Option<f64>,
    /// Ocean heat flux, W/m², if given.
    pub q_ocean: Option<f64>,
}

/// A weather series: (s since 1970-01-01 UTC, weather), strictly increasing in time.
pub type WeatherSeries = Vec<(f64, Weather)>;

/// Weather at time `t` from a series of at least two rows: linear interpolation between the
/// rows either side, held at the first/last row outside the series; optional fields
/// interpolate when both ends have them, else take the earlier value.
pub fn interpolate(series: &[(f64, Weather)], t: f64) -> Weather {
    let v = series;
    let k = v.partition_point(|(tk, _)| *tk <= t).clamp(1, v.len() - 1);
    let ((t0, a), (t1, b)) = (&v[k - 1], &v[k]);
    let f = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
    let lerp = |x: f64, y: f64| x + f * (y - x);
    let opt = |x: Option<f64>, y: Option<f64>| match (x, y) {
        (Some(x), Some(y)) => Some(lerp(x, y)),
        (x, _) => x,
    };
    Weather {
        wind: lerp(a.wind, b.wind),
        t_air_c: lerp(a.t_air_c, b.t_air_c),
        q_air: lerp(a.q_air, b.q_air),
        cloud: lerp(a.cloud, b.cloud),
        sw_down: opt(a.sw_down, b.sw_down),
        lw_down: opt(a.lw_down, b.lw_down),
        q_ocean: opt(a.q_ocean, b.q_ocean),
    }
}

/// A weather value outside its range: the key (CSV column name), the value, what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct BadWeather {
    /// Key / column name, e.g. `t_air_k`.
    pub name: &'static str,
    /// The value.
    pub value: f64,
    /// What is allowed, e.g. `must lie in [180, 330] K`.
    pub allowed: String,
}

impl std::fmt::Display for BadWeather {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {}: {}", self.name, self.value, self.allowed)
    }
}

impl std::error::Error for BadWeather {}

/// `v` if finite and in `[lo, hi]`, else a [`BadWeather`] naming it.
pub fn check_value(
    name: &'static str,
    v: f64,
    (lo, hi): (f64, f64),
    unit: &str,
) -> Result<f64, BadWeather> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(BadWeather {
            name,
            value: v,
            allowed: format!("must lie in [{lo}, {hi}] {unit}"),
        })
    }
}

/// Checks one weather record (the air temperature in K, as in the CSV) and converts it.
#[allow(clippy::too_many_arguments)] // one argument per weather variable
pub fn weather_checked(
    wind: f64,
    t_air_k: f64,
    q: f64,
    cloud: f64,
    sw: Option<f64>,
    lw: Option<f64>,
    qo: Option<f64>,
) -> Result<Weather, BadWeather> {
    Ok(Weather {
        wind: check_value("wind_m_s", wind, r::WIND_M_S, "m/s")?,
        t_air_c: check_value("t_air_k", t_air_k, r::T_AIR_K, "K")? - KELVIN,
        q_air: check_value("q_air_kg_kg", q, r::Q_AIR_KG_KG, "kg/kg")?,
        cloud: check_value("cloud_fraction", cloud, r::CLOUD, "")?,
        sw_down: sw
            .map(|v| check_value("sw_down_w_m2", v, r::SW_DOWN_W_M2, "W/m²"))
            .transpose()?,
        lw_down: lw
            .map(|v| check_value("lw_down_w_m2", v, r::LW_DOWN_W_M2, "W/m²"))
            .transpose()?,
        q_ocean: qo
            .map(|v| check_value("q_ocean_w_m2", v, r::OCEAN_HEAT_FLUX_W_M2, "W/m²"))
            .transpose()?,
    })
}

/// A CSV file that does not parse or whose values are out of range; the caller adds the path.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct CsvError {
    /// 1-based line of the file.
    pub line: usize,
    /// What is wrong (column, value, allowed range).
    pub message: String,
}

/// Columns of a weather CSV file; the first non-comment line is the header.
pub const CSV_COLUMNS: [&str; 8] = [
    "time",
    "wind_m_s",
    "t_air_k",
    "q_air_kg_kg",
    "cloud_fraction",
    "sw_down_w_m2",
    "lw_down_w_m2",
    "q_ocean_w_m2",
];

/// Parses a weather series (format in the module doc).
pub fn parse_weather_csv(text: &str) -> Result<WeatherSeries, CsvError> {
    parse_weather_csv_lines(text).map(|(series, _)| series)
}

/// [`parse_weather_csv`], also giving the 1-based file line of each row.
pub fn parse_weather_csv_lines(text: &str) -> Result<(WeatherSeries, Vec<usize>), CsvError> {
    let err = |line: usize, message: String| CsvError { line, message };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (hline, header) = lines
        .next()
        .ok_or_else(|| err(1, "no header line".into()))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    for name in &cols {
        if !CSV_COLUMNS.contains(name) {
            return Err(err(
                hline + 1,
                format!(
                    "unknown column {name:?}; known columns: {}",
                    CSV_COLUMNS.join(", ")
                ),
            ));
        }
    }
    for (k, name) in cols.iter().enumerate() {
        if cols[..k].contains(name) {
            return Err(err(
                hline + 1,
                format!(
                    "column {name:?} appears twice (columns {} and {})",
                    cols[..k].iter().position(|c| c == name).unwrap_or(0) + 1,
                    k + 1
                ),
            ));
        }
    }
    let idx = |name: &str| cols.iter().position(|c| *c == name);
    let mut req = [0usize; 5];
    for (k, name) in CSV_COLUMNS[..5].iter().enumerate() {
        req[k] =
            idx(name).ok_or_else(|| err(hline + 1, format!("missing required column {name:?}")))?;
    }
    let opt: Vec<Option<usize>> = CSV_COLUMNS[5..].iter().map(|n| idx(n)).collect();
    let mut out: WeatherSeries = Vec::new();
    let mut row_lines = Vec::new();
    for (ln, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != cols.len() {
            return Err(err(
                ln + 1,
                format!("{} values, the header has {}", cells.len(), cols.len()),
            ));
        }
        let t =
            parse_utc(cells[req[0]]).map_err(|e| err(ln + 1, format!("column \"time\": {e}")))?;
        let num = |k: usize| -> Result<f64, CsvError> {
            cells[k].parse::<f64>().map_err(|_| {
                err(
                    ln + 1,
                    format!("column {:?}: {:?} is not a number", cols[k], cells[k]),
                )
            })
        };
        let optv = |o: Option<usize>| -> Result<Option<f64>, CsvError> {
            match o {
                Some(k) if !cells[k].is_empty() => num(k).map(Some),
                _ => Ok(None),
            }
        };
        let w = weather_checked(
            num(req[1])?,
            num(req[2])?,
            num(req[3])?,
            num(req[4])?,
            optv(opt[0])?,
            optv(opt[1])?,
            optv(opt[2])?,
        )
        .map_err(|e| err(ln + 1, format!("column {e}")))?;
        if let Some((prev, _)) = out.last()
            && t <= *prev
        {
            return Err(err(
                ln + 1,
                format!("time {} is not after the previous row", cells[req[0]]),
            ));
        }
        out.push((t, w));
        row_lines.push(ln + 1);
    }
    if out.len() < 2 {
        return Err(err(hline + 1, "a series needs at least two rows".into()));
    }
    Ok((out, row_lines))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = include_str!("../../scenes/jz20-2-weather.csv");

    /// The interpolation as `ColumnForcingSeries::at` of the ice component wrote it before it
    /// moved here (kept verbatim as the reference).
    fn old_at(v: &[(f64, Weather)], t: f64) -> Weather {
        let k = v.partition_point(|(tk, _)| *tk <= t).clamp(1, v.len() - 1);
        let ((t0, a), (t1, b)) = (&v[k - 1], &v[k]);
        let f = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let lerp = |x: f64, y: f64| x + f * (y - x);
        let opt = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(x), Some(y)) => Some(lerp(x, y)),
            (x, _) => x,
        };
        Weather {
            wind: lerp(a.wind, b.wind),
            t_air_c: lerp(a.t_air_c, b.t_air_c),
            q_air: lerp(a.q_air, b.q_air),
            cloud: lerp(a.cloud, b.cloud),
            sw_down: opt(a.sw_down, b.sw_down),
            lw_down: opt(a.lw_down, b.lw_down),
            q_ocean: opt(a.q_ocean, b.q_ocean),
        }
    }

    #[test]
    fn interpolation_equals_the_old_column_series_on_the_shipped_csv() {
        let s = parse_weather_csv(SHIPPED).unwrap();
        assert!(s.len() > 40);
        let (t0, t1) = (s[0].0, s[s.len() - 1].0);
        // Before, on and between rows, and after the series.
        let mut t = t0 - 1800.0;
        while t <= t1 + 1800.0 {
            assert_eq!(interpolate(&s, t), old_at(&s, t), "t = {t}");
            t += 617.0;
        }
        for &(tk, ref w) in &s {
            assert_eq!(&interpolate(&s, tk), w);
        }
        // Half-way between the first two rows is their mean.
        let mid = interpolate(&s, 0.5 * (s[0].0 + s[1].0));
        assert!((mid.wind - 0.5 * (s[0].1.wind + s[1].1.wind)).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_line_and_the_value() {
        let head = "# c\ntime,wind_m_s,t_air_k,q_air_kg_kg,cloud_fraction\n";
        let ok = "2000-01-24T00:00:00Z,5,263,0.001,0.3\n";
        let e = parse_weather_csv(&format!("{head}{ok}2000-01-24T01:00:00Z,5,400,0.001,0.3\n"))
            .unwrap_err();
        assert_eq!(e.line, 4);
        assert_eq!(e.message, "column t_air_k = 400: must lie in [180, 330] K");
        let e = parse_weather_csv(&format!("{head}{ok}{ok}")).unwrap_err();
        assert_eq!(e.line, 4);
        assert!(e.message.contains("not after the previous row"), "{e}");
        let e = parse_weather_csv("time,wind\n").unwrap_err();
        assert_eq!(e.line, 1);
        assert!(e.message.starts_with("unknown column \"wind\""), "{e}");
        let e = parse_weather_csv(&format!("{head}{ok}")).unwrap_err();
        assert_eq!(
            (e.line, e.message.as_str()),
            (2, "a series needs at least two rows")
        );
    }
}
