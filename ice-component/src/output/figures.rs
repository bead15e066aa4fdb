//! PNG figures of a column run, like the paper's Fig. 3 (heat fluxes over 48 h), Fig. 4 (net
//! surface flux and thickness) and Fig. 5 (layer temperatures). Text is drawn with the bundled
//! DejaVu Sans (`assets/`, its licence beside it), so no system fonts are needed.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;

use crate::driver::column::Record;

/// A figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot draw the figure: {message}")]
pub struct FigureError {
    /// File.
    pub path: PathBuf,
    /// Cause.
    pub message: String,
}

static FONT: Once = Once::new();

pub(crate) fn register_font() {
    FONT.call_once(|| {
        // The bundled file is a valid TrueType font; a failure would only lose the labels.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../../assets/DejaVuSans.ttf"),
        );
    });
}

/// The series colours of every figure (matplotlib's tab10).
pub(crate) const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

type Series = (String, Vec<(f64, f64)>);

/// A plotting range from the smallest and largest value of the data: finite and not empty (the
/// plotting library loops forever over an infinite, NaN or, relative to its magnitude,
/// vanishing range). A degenerate range [x, x] is widened to x ± max(1e-3 |x|, 0.5).
pub(crate) fn plot_range(lo: f64, hi: f64) -> Result<(f64, f64), String> {
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return Err(format!("cannot plot the range [{lo}, {hi}]"));
    }
    let magnitude = lo.abs().max(hi.abs());
    let (lo, hi) = if hi - lo < 1e-6 * magnitude.max(1.0) {
        let mid = 0.5 * (lo + hi);
        let half = (1e-3 * magnitude).max(0.5);
        (mid - half, mid + half)
    } else {
        (lo, hi)
    };
    if (hi - lo).is_finite() {
        Ok((lo, hi))
    } else {
        Err(format!("the range [{lo}, {hi}] is too wide to plot"))
    }
}

/// The finite points of a series (a non-finite value is left out of the plot, not drawn).
fn finite(pts: &[(f64, f64)]) -> impl Iterator<Item = (f64, f64)> + '_ {
    pts.iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
}

/// x and y ranges of a panel.
type Ranges = ((f64, f64), (f64, f64));

/// Axis ranges of the finite points, the y range padded by 8 %; `None` if there are none.
fn bounds(series: &[Series]) -> Option<Result<Ranges, String>> {
    let mut pts = series.iter().flat_map(|(_, pts)| finite(pts)).peekable();
    pts.peek()?;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    Some((|| {
        let x = plot_range(x0, x1)?;
        let (y0, y1) = plot_range(y0, y1)?;
        let pad = 0.08 * (y1 - y0);
        Ok((x, plot_range(y0 - pad, y1 + pad)?))
    })())
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    (title, y_label, series, empty): &Panel,
    x_label: &str,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let Some(ranges) = bounds(series) else {
        // Nothing to plot: say so in the figure instead of drawing axes over no data.
        let (w, h) = area.dim_in_pixel();
        area.draw(&Text::new(
            title.to_string(),
            (20, 14),
            ("sans-serif", 22).into_font(),
        ))
        .map_err(|e| e.to_string())?;
        area.draw(&Text::new(
            empty.to_string(),
            (w as i32 / 10, h as i32 / 2),
            ("sans-serif", 20).into_font(),
        ))
        .map_err(|e| e.to_string())?;
        return Ok(());
    };
    let ((x0, x1), (y0, y1)) = ranges?;
    let mut chart = ChartBuilder::on(area)
        .caption(*title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(*y_label)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| e.to_string())?;
    for (k, (name, pts)) in series.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        chart
            .draw_series(LineSeries::new(finite(pts), color.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// One panel: title, y label, series, and what to say if there is nothing to plot.
type Panel<'a> = (&'a str, &'a str, Vec<Series>, &'a str);

fn draw(path: &Path, panels: &[Panel], x_label: &str) -> Result<(), FigureError> {
    register_font();
    let fail = |message: String| FigureError {
        path: path.to_path_buf(),
        message,
    };
    let root = BitMapBackend::new(path, (1000, 420 * panels.len() as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, p) in areas.iter().zip(panels) {
        panel(area, p, x_label).map_err(fail)?;
    }
    root.present().map_err(|e| fail(e.to_string()))?;
    Ok(())
}

/// Writes `fig3_heat_fluxes.png`, `fig4_net_flux_thickness.png`, `fig5_layer_temperatures.png`
/// into `dir` (`emissivity` turns downward longwave into absorbed); returns their paths. All
/// three are always written: a panel with nothing to plot (no layers in a zero-layer run or
/// after melt-out, no finite value) says so in place of its axes; non-finite values are left
/// out of the lines; a range too wide to plot is an error.
pub fn write_column_figures(
    dir: &Path,
    records: &[Record],
    emissivity: f64,
) -> Result<Vec<PathBuf>, FigureError> {
    let t0 = records.first().map_or(0.0, |r| r.time_s);
    let hours = |r: &Record| (r.time_s - t0) / 3600.0;
    let x_label = format!(
        "hours since {} (UTC)",
        crate::scene::time::format_utc(t0)
            .replace('T', " ")
            .trim_end_matches('Z')
    );
    let interval = &records[1.min(records.len())..];
    let s = |name: &str, f: &dyn Fn(&Record) -> f64| -> Series {
        (
            name.to_owned(),
            interval.iter().map(|r| (hours(r), f(r))).collect(),
        )
    };
    let fluxes = vec![
        s("absorbed shortwave", &|r| {
            r.fluxes.sw_absorbed_surface + r.fluxes.sw_absorbed_internal
        }),
        s("net longwave", &|r| {
            r.fluxes.lw_down * emissivity - r.fluxes.lw_up
        }),
        s("sensible heat", &|r| r.fluxes.sensible),
        s("latent heat", &|r| r.fluxes.latent),
        s("conduction at the base", &|r| r.fluxes.cond_base),
    ];
    let net = vec![s("net surface heat flux", &|r| r.fluxes.net_surface)];
    let thick = vec![(
        "ice thickness".to_owned(),
        records.iter().map(|r| (hours(r), r.h * 100.0)).collect(),
    )];
    let n = records
        .iter()
        .map(|r| r.t_layers_c.len())
        .max()
        .unwrap_or(0);
    let layers: Vec<Series> = (0..n)
        .map(|k| {
            (
                format!("layer {}", k + 1),
                records
                    .iter()
                    .filter_map(|r| r.t_layers_c.get(k).map(|t| (hours(r), *t)))
                    .collect(),
            )
        })
        .collect();
    const NO_DATA: &str = "no finite values to plot";
    let out = [
        (
            dir.join("fig3_heat_fluxes.png"),
            vec![(
                "Heat fluxes at the ice surface (cf. paper Fig. 3)",
                "W/m²",
                fluxes,
                NO_DATA,
            )],
        ),
        (
            dir.join("fig4_net_flux_thickness.png"),
            vec![
                (
                    "Net surface heat flux (cf. paper Fig. 4)",
                    "W/m²",
                    net,
                    NO_DATA,
                ),
                ("Ice thickness", "cm", thick, NO_DATA),
            ],
        ),
        (
            dir.join("fig5_layer_temperatures.png"),
            vec![(
                "Ice temperature by layer, 1 = top (cf. paper Fig. 5)",
                "°C",
                layers,
                "no layers: the zero-layer model (or open water) has no layer temperatures",
            )],
        ),
    ];
    let mut paths = Vec::new();
    for (path, panels) in out {
        draw(&path, &panels, &x_label)?;
        paths.push(path);
    }
    Ok(paths)
}
