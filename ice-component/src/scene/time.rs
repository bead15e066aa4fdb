//! ISO 8601 UTC timestamps (`YYYY-MM-DDTHH:MM:SSZ`) to and from seconds since 1970-01-01.

/// Parses `YYYY-MM-DDTHH:MM:SSZ` (or `+00:00`); returns seconds since 1970-01-01 UTC (the one
/// parser, in `forcing_mock::time`, shared with the station CSV and the forcing configs).
pub use forcing_mock::time::parse_utc;

/// Formats seconds since 1970-01-01 UTC as `YYYY-MM-DDTHH:MM:SSZ` (whole seconds).
pub fn format_utc(t_s: f64) -> String {
    let (y, m, d, secs) = crate::thermo::radiation::civil_from_unix(t_s.round());
    let secs = secs.round() as u32;
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        secs / 3600,
        (secs / 60) % 60,
        secs % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn case_start() {
        assert_eq!(parse_utc("2000-01-24T00:40:00Z").unwrap(), 948_674_400.0);
        assert_eq!(parse_utc("1970-01-01T00:00:00+00:00").unwrap(), 0.0);
        assert_eq!(format_utc(948_674_400.0), "2000-01-24T00:40:00Z");
        assert!(parse_utc("2000-13-01T00:00:00Z").is_err());
        // Day numbers beyond the month are refused, not rolled into the next month.
        assert!(parse_utc("2000-02-31T00:00:00Z").is_err());
        assert!(parse_utc("2001-02-29T00:00:00Z").is_err());
        assert!(parse_utc("1900-02-29T00:00:00Z").is_err());
        assert!(parse_utc("2000-04-31T00:00:00Z").is_err());
        assert_eq!(
            parse_utc("2000-02-29T00:00:00Z").unwrap() + 86_400.0,
            parse_utc("2000-03-01T00:00:00Z").unwrap()
        );
        assert!(parse_utc("2000-12-31T23:59:59Z").is_ok());
        assert!(parse_utc("30000000000000000-01-01T00:00:00Z").is_err());
        assert!(parse_utc("2000-01-24 00:40").is_err());
    }
}
