//! ISO 8601 UTC timestamps (`YYYY-MM-DDTHH:MM:SSZ`) to seconds since 1970-01-01: the one parser
//! of the station CSV, the forcing configs and (re-exported) the ice component's scenes.

/// Days from 1970-01-01 to a civil date (Howard Hinnant's algorithm).
fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400);
    let mp = (i64::from(m) + 9) % 12;
    let doy = (153 * mp + 2) / 5 + i64::from(d) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Days in month `m` (1-12) of year `y` (proleptic Gregorian calendar).
fn days_in_month(y: i64, m: u32) -> u32 {
    match m {
        4 | 6 | 9 | 11 => 30,
        2 if (y % 4 == 0 && y % 100 != 0) || y % 400 == 0 => 29,
        2 => 28,
        _ => 31,
    }
}

/// Parses `YYYY-MM-DDTHH:MM:SSZ` (or `+00:00`); returns seconds since 1970-01-01 UTC.
pub fn parse_utc(s: &str) -> Result<f64, String> {
    let bad = || format!("{s:?} is not a UTC time like 2000-01-24T00:40:00Z");
    let s2 = s.trim();
    let body = s2
        .strip_suffix('Z')
        .or_else(|| s2.strip_suffix("+00:00"))
        .ok_or_else(bad)?;
    let (date, time) = body.split_once('T').ok_or_else(bad)?;
    let d: Vec<&str> = date.split('-').collect();
    let t: Vec<&str> = time.split(':').collect();
    if d.len() != 3 || t.len() != 3 {
        return Err(bad());
    }
    let y: i64 = d[0].parse().map_err(|_| bad())?;
    if !(1..=9999).contains(&y) {
        return Err(format!("{s:?}: the year must lie in 1 to 9999"));
    }
    let mo: u32 = d[1].parse().map_err(|_| bad())?;
    let da: u32 = d[2].parse().map_err(|_| bad())?;
    let h: u32 = t[0].parse().map_err(|_| bad())?;
    let mi: u32 = t[1].parse().map_err(|_| bad())?;
    let se: f64 = t[2].parse().map_err(|_| bad())?;
    if (1..=12).contains(&mo) && !(1..=days_in_month(y, mo)).contains(&da) {
        return Err(format!(
            "{s:?}: {y:04}-{mo:02} has days 1 to {}, not {da}",
            days_in_month(y, mo)
        ));
    }
    if !(1..=12).contains(&mo) || h > 23 || mi > 59 || !(0.0..60.0).contains(&se) {
        return Err(bad());
    }
    Ok(days_from_civil(y, mo, da) as f64 * 86_400.0
        + f64::from(h) * 3600.0
        + f64::from(mi) * 60.0
        + se)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn case_start_and_bad_dates() {
        assert_eq!(parse_utc("2000-01-24T00:40:00Z").unwrap(), 948_674_400.0);
        assert_eq!(parse_utc("1970-01-01T00:00:00+00:00").unwrap(), 0.0);
        assert!(parse_utc("2000-02-31T00:00:00Z").is_err());
        assert!(parse_utc("2000-01-24 00:40").is_err());
    }
}
