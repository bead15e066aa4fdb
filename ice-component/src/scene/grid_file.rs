//! Readers of the project's gridded text files (`data/README.md`): a header of `# key: value`
//! lines giving nx, ny, lon0, lat0, dlon, dlat (lon0/lat0 the centre of the south-west cell),
//! then ny rows from south to north of nx values from west to east; and of shoreline files,
//! segments of `lon lat` lines separated by `>` headers. Every error names the file and line.

use std::path::Path;

use super::SceneError;

/// A lon/lat grid of values, cell-centred.
#[derive(Clone, Debug, PartialEq)]
pub struct LonLatGrid {
    /// Cells east.
    pub nx: usize,
    /// Cells north.
    pub ny: usize,
    /// Longitude of the centre of the south-west cell, degrees east.
    pub lon0: f64,
    /// Latitude of the centre of the south-west cell, degrees north.
    pub lat0: f64,
    /// Cell width, degrees.
    pub dlon: f64,
    /// Cell height, degrees.
    pub dlat: f64,
    /// Values, row-major from the south.
    pub values: Vec<f64>,
    /// 1-based line of the file holding each row (south first), for errors about a cell.
    pub row_lines: Vec<usize>,
}

fn csv_err(path: &Path, line: usize, message: String) -> SceneError {
    SceneError::Csv {
        path: path.to_path_buf(),
        line,
        message,
    }
}

/// Reads a grid file.
pub fn read_grid(path: &Path) -> Result<LonLatGrid, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_grid(&text, path)
}

/// Parses grid text; `path` names it in errors.
pub fn parse_grid(text: &str, path: &Path) -> Result<LonLatGrid, SceneError> {
    let mut header = std::collections::HashMap::new();
    let mut values = Vec::new();
    let mut rows = 0usize;
    let mut row_lines = Vec::new();
    let mut nx = None;
    for (i, line) in text.lines().enumerate() {
        let ln = i + 1;
        if let Some(h) = line.strip_prefix('#') {
            if let Some((k, v)) = h.split_once(':') {
                let k = k.trim();
                if ["nx", "ny", "lon0", "lat0", "dlon", "dlat"].contains(&k) {
                    let v: f64 = v.trim().parse().map_err(|_| {
                        csv_err(
                            path,
                            ln,
                            format!("header {k}: {:?} is not a number", v.trim()),
                        )
                    })?;
                    if let Some(&before) = header.get(k)
                        && before != v
                    {
                        return Err(csv_err(
                            path,
                            ln,
                            format!("header {k} = {v}: given before as {before}"),
                        ));
                    }
                    header.insert(k.to_owned(), v);
                }
            }
            continue;
        }
        if line.trim().is_empty() {
            continue;
        }
        let n_expected = match nx {
            Some(n) => n,
            None => {
                let n = header.get("nx").copied().ok_or_else(|| {
                    csv_err(path, ln, "data before the header gave nx".to_owned())
                })?;
                if !(n >= 1.0 && n.fract() == 0.0) {
                    return Err(csv_err(
                        path,
                        ln,
                        format!("header nx = {n}: must be a whole number ≥ 1"),
                    ));
                }
                nx = Some(n as usize);
                n as usize
            }
        };
        let before = values.len();
        for (c, tok) in line.split_whitespace().enumerate() {
            let v: f64 = tok.parse().map_err(|_| {
                csv_err(
                    path,
                    ln,
                    format!("column {}: {tok:?} is not a number", c + 1),
                )
            })?;
            if !v.is_finite() {
                return Err(csv_err(
                    path,
                    ln,
                    format!("column {}: {v} is not finite", c + 1),
                ));
            }
            values.push(v);
        }
        if values.len() - before != n_expected {
            return Err(csv_err(
                path,
                ln,
                format!(
                    "{} values, the header says nx = {n_expected}",
                    values.len() - before
                ),
            ));
        }
        rows += 1;
        row_lines.push(ln);
    }
    let get = |k: &str| {
        header
            .get(k)
            .copied()
            .ok_or_else(|| csv_err(path, 1, format!("the header has no `# {k}:` line")))
    };
    let (nxf, nyf) = (get("nx")?, get("ny")?);
    let (lon0, lat0, dlon, dlat) = (get("lon0")?, get("lat0")?, get("dlon")?, get("dlat")?);
    if !(nyf >= 1.0 && nyf.fract() == 0.0) {
        return Err(csv_err(
            path,
            1,
            format!("header ny = {nyf}: must be a whole number ≥ 1"),
        ));
    }
    if !(dlon > 0.0 && dlat > 0.0 && dlon <= 10.0 && dlat <= 10.0) {
        return Err(csv_err(
            path,
            1,
            format!("header dlon = {dlon}, dlat = {dlat}: must lie in (0, 10] degrees"),
        ));
    }
    if !((-360.0..=360.0).contains(&lon0) && (-90.0..=90.0).contains(&lat0)) {
        return Err(csv_err(
            path,
            1,
            format!(
                "header lon0 = {lon0}, lat0 = {lat0}: must lie in [-360, 360] and [-90, 90] degrees"
            ),
        ));
    }
    if rows != nyf as usize {
        return Err(csv_err(
            path,
            text.lines().count(),
            format!("{rows} data rows, the header says ny = {nyf}"),
        ));
    }
    Ok(LonLatGrid {
        nx: nxf as usize,
        ny: rows,
        lon0,
        lat0,
        dlon,
        dlat,
        values,
        row_lines,
    })
}

/// Reads a shoreline file: one polyline of (lon, lat) per segment.
pub fn read_coastline(path: &Path) -> Result<Vec<Vec<(f64, f64)>>, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut segs: Vec<Vec<(f64, f64)>> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        if line.starts_with('>') {
            segs.push(Vec::new());
            continue;
        }
        let mut it = line.split_whitespace().map(str::parse::<f64>);
        let (Some(Ok(lon)), Some(Ok(lat)), None) = (it.next(), it.next(), it.next()) else {
            return Err(csv_err(
                path,
                i + 1,
                format!("expected `lon lat`, got {line:?}"),
            ));
        };
        match segs.last_mut() {
            Some(s) => s.push((lon, lat)),
            None => {
                return Err(csv_err(
                    path,
                    i + 1,
                    "a point before the first `>` header".to_owned(),
                ));
            }
        }
    }
    Ok(segs)
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str =
        "# nx: 3\n# ny: 2\n# lon0: 1.5\n# lat0: 10.5\n# dlon: 1\n# dlat: 1\n1 0 1\n0 0 2\n";

    #[test]
    fn parses_and_names_errors() {
        let p = Path::new("m.txt");
        let g = parse_grid(OK, p).unwrap();
        assert_eq!((g.nx, g.ny), (3, 2));
        assert_eq!(g.values, vec![1.0, 0.0, 1.0, 0.0, 0.0, 2.0]);
        let short = OK.replace("0 0 2", "0 0");
        let e = parse_grid(&short, p).unwrap_err().to_string();
        assert!(
            e.contains("m.txt:8") && e.contains("2 values") && e.contains("nx = 3"),
            "{e}"
        );
        let bad = OK.replace("0 0 2", "0 x 2");
        let e = parse_grid(&bad, p).unwrap_err().to_string();
        assert!(
            e.contains("m.txt:8") && e.contains("column 2") && e.contains("\"x\""),
            "{e}"
        );
        let missing_row = OK.replace("0 0 2\n", "");
        let e = parse_grid(&missing_row, p).unwrap_err().to_string();
        assert!(e.contains("1 data rows") && e.contains("ny = 2"), "{e}");
        let no_dlat = OK.replace("# dlat: 1\n", "");
        let e = parse_grid(&no_dlat, p).unwrap_err().to_string();
        assert!(e.contains("# dlat:"), "{e}");
    }
}
