//! PNG of a dynamics run: ice thickness (colour) with velocity vectors and the coastline, at the
//! first and last snapshot side by side. Axes in km on the scene's local plane.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::figures::{FigureError, plot_range, register_font};
use crate::driver::dynamics::{DynRun, Snapshot};
use crate::dynamics::boundary::Domain;
use crate::scene::dynamics::DynScene;

/// Colour of a thickness (m) on a white-to-blue-to-purple ramp, saturating at `h_max`.
fn colour(h: f64, h_max: f64) -> RGBColor {
    let t = (h / h_max).clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64, s: f64| (a + (b - a) * s) as u8;
    if t < 0.5 {
        let s = t / 0.5;
        RGBColor(
            lerp(235.0, 70.0, s),
            lerp(245.0, 140.0, s),
            lerp(255.0, 220.0, s),
        )
    } else {
        let s = (t - 0.5) / 0.5;
        RGBColor(
            lerp(70.0, 90.0, s),
            lerp(140.0, 20.0, s),
            lerp(220.0, 130.0, s),
        )
    }
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    (domain, coastline): (&Domain, &[Vec<(f64, f64)>]),
    snap: &Snapshot,
    h_max: f64,
    v_scale: f64,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let d = domain;
    let km = |m: f64| m / 1000.0;
    let (x0, x1) = plot_range(km(d.x_min), km(d.x_max))?;
    let (y0, y1) = plot_range(km(d.y_min), km(d.y_max))?;
    let title = format!(
        "{}  ({} particles)",
        crate::scene::time::format_utc(snap.time_s),
        snap.particles
    );
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (km east)")
        .y_desc("y (km north)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| e.to_string())?;
    let g = &snap.gridded.grid;
    let (hx, hy) = (0.5 * g.dx, 0.5 * g.dy);
    let cells = (0..g.ny).flat_map(|j| (0..g.nx).map(move |i| (i, j)));
    chart
        .draw_series(cells.filter_map(|(i, j)| {
            let k = j * g.nx + i;
            let h = snap.gridded.thickness[k].filter(|h| h.is_finite())?;
            let (x, y) = g.node(i, j);
            Some(Rectangle::new(
                [(km(x - hx), km(y - hy)), (km(x + hx), km(y + hy))],
                colour(h, h_max).filled(),
            ))
        }))
        .map_err(|e| e.to_string())?;
    // Land cells of the mask, grey.
    if let Some(m) = &d.mask {
        let land = (0..m.ny).flat_map(|j| (0..m.nx).map(move |i| (i, j)));
        chart
            .draw_series(land.filter(|&(i, j)| m.land[j * m.nx + i]).map(|(i, j)| {
                let x0 = m.x_west + i as f64 * m.dx;
                let y0 = m.y_south + j as f64 * m.dy;
                Rectangle::new(
                    [(km(x0), km(y0)), (km(x0 + m.dx), km(y0 + m.dy))],
                    RGBColor(215, 205, 185).filled(),
                )
            }))
            .map_err(|e| e.to_string())?;
    }
    for seg in coastline {
        chart
            .draw_series(LineSeries::new(
                seg.iter().map(|&(x, y)| (km(x), km(y))),
                BLACK.stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
    }
    // Velocity vectors on every other node: length v_scale km per m/s.
    for (x, y, u, v) in arrows(snap) {
        let (x0, y0) = (km(x), km(y));
        let (x1, y1) = (x0 + v_scale * u, y0 + v_scale * v);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x0, y0), (x1, y1)],
                BLACK.stroke_width(1),
            )))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(std::iter::once(Circle::new((x1, y1), 1, BLACK.filled())))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Writes `dynamics.png` into `dir` (first and last snapshot side by side); returns its path.
pub fn write_dynamics_figure(
    dir: &Path,
    scene: &DynScene,
    run: &DynRun,
) -> Result<PathBuf, FigureError> {
    let path = dir.join("dynamics.png");
    let frames: Vec<&Snapshot> = match (run.snapshots.first(), run.snapshots.last()) {
        (Some(a), Some(b)) => vec![a, b],
        _ => Vec::new(),
    };
    write_map_panels(
        &path,
        &scene.name,
        &scene.domain,
        &scene.coastline,
        scene.grid.dx,
        &frames,
    )
}

/// Nodes between arrows, in both directions.
const ARROW_STRIDE: usize = 2;

/// The arrows a panel draws: (x, y, u, v) in m and m/s at every [`ARROW_STRIDE`]-th node of
/// the output grid where the gridded velocity is finite.
fn arrows(snap: &Snapshot) -> impl Iterator<Item = (f64, f64, f64, f64)> + '_ {
    let g = &snap.gridded.grid;
    (0..g.ny).step_by(ARROW_STRIDE).flat_map(move |j| {
        (0..g.nx).step_by(ARROW_STRIDE).filter_map(move |i| {
            let k = j * g.nx + i;
            let (u, v) = (snap.gridded.u[k]?, snap.gridded.v[k]?);
            let (x, y) = g.node(i, j);
            (u.is_finite() && v.is_finite()).then_some((x, y, u, v))
        })
    })
}

/// The longest arrow the panels of `frames` draw, m/s (0 when none is drawn): the figure's
/// arrow scale and the speed its legend names.
pub fn longest_arrow(frames: &[&Snapshot]) -> f64 {
    frames
        .iter()
        .flat_map(|s| arrows(s))
        .map(|(_, _, u, v)| u.hypot(v))
        .fold(0.0, f64::max)
}

/// Writes map panels (thickness colour, velocity vectors, land and coast) of `frames` into
/// `path`, two per row; `cell_m` is the output grid spacing (the longest arrow spans two
/// cells).
pub fn write_map_panels(
    path: &Path,
    name: &str,
    domain: &Domain,
    coastline: &[Vec<(f64, f64)>],
    cell_m: f64,
    frames: &[&Snapshot],
) -> Result<PathBuf, FigureError> {
    register_font();
    let path = path.to_path_buf();
    let fail = |message: String| FigureError {
        path: path.clone(),
        message,
    };
    if frames.is_empty() {
        return Err(fail("the run has no snapshots".into()));
    }
    // Colour and arrow scales from the finite values only.
    let finite_max = |v: &mut dyn Iterator<Item = f64>| {
        v.filter(|x| x.is_finite()).fold(0.0, f64::max).max(1e-3)
    };
    let h_max = finite_max(&mut frames.iter().map(|s| s.max_thickness));
    // The arrows drawn (gridded velocities of these frames), not the fastest particle of the
    // run: the legend names the arrow the reader sees.
    let v_max = longest_arrow(frames).max(1e-3);
    let v_scale = 2.0 * cell_m / 1000.0 / v_max;
    let d = domain;
    let (x0, x1) = plot_range(d.x_min, d.x_max).map_err(&fail)?;
    let (y0, y1) = plot_range(d.y_min, d.y_max).map_err(&fail)?;
    if !v_scale.is_finite() {
        return Err(fail(format!("output grid spacing {cell_m} m")));
    }
    // Panel height from the domain's aspect, clamped to 1:5-8:1.
    let aspect = ((y1 - y0) / (x1 - x0)).clamp(0.2, 8.0);
    let cols = frames.len().min(2) as u32;
    let rows = frames.len().div_ceil(2) as u32;
    let w = 750 * cols;
    let ph = (750.0 * aspect + 60.0) as u32;
    let h = ph * rows + 40;
    {
        let root = BitMapBackend::new(&path, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        let (top, bottom) = root.split_vertically(h - 40);
        let cells = top.split_evenly((rows as usize, cols as usize));
        for (area, snap) in cells.iter().zip(frames) {
            panel(area, (domain, coastline), snap, h_max, v_scale).map_err(fail)?;
        }
        let legend = format!(
            "{name}: ice thickness, colour white 0 m → blue {:.2} m → purple {:.2} m; arrows: velocity, the longest {:.2} m/s; grey: land (GSHHG)",
            h_max / 2.0,
            h_max,
            v_max
        );
        bottom
            .draw(&Text::new(legend, (20, 10), ("sans-serif", 16)))
            .map_err(|e| fail(e.to_string()))?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::interpolate::{Grid2, Gridded};

    fn snapshot(u: Vec<Option<f64>>, v: Vec<Option<f64>>, max_speed: f64) -> Snapshot {
        let n = u.len();
        Snapshot {
            time_s: 0.0,
            gridded: Gridded {
                grid: Grid2 {
                    x0: 0.0,
                    y0: 0.0,
                    dx: 1000.0,
                    dy: 1000.0,
                    nx: 3,
                    ny: 3,
                },
                mass: vec![0.0; n],
                conc: vec![0.0; n],
                thickness: vec![Some(0.2); n],
                u,
                v,
            },
            particles: 1,
            mass: 1.0,
            outflow: 0.0,
            max_speed,
            max_thickness: 0.2,
            yielding: 0,
            substeps: 0,
        }
    }

    /// The legend's "longest arrow" is the longest drawn: the nodes of every other row and
    /// column of the frames shown, not the fastest particle of the run or a node between
    /// arrows.
    #[test]
    fn the_longest_arrow_is_one_that_is_drawn() {
        // 3 × 3 grid: arrows at (0,0), (2,0), (0,2), (2,2) = indices 0, 2, 6, 8.
        let mut u = vec![Some(0.0); 9];
        let mut v = vec![Some(0.0); 9];
        u[4] = Some(5.0); // the centre node: not drawn
        u[2] = Some(0.3);
        v[2] = Some(0.4); // drawn, 0.5 m/s
        u[8] = Some(f64::NAN); // not finite: not drawn
        v[6] = None; // no ice: not drawn
        u[6] = Some(9.0);
        let a = snapshot(u, v, 7.0);
        let b = snapshot(vec![Some(0.1); 9], vec![Some(0.0); 9], 30.0);
        assert_eq!(longest_arrow(&[&a]), 0.5);
        assert_eq!(longest_arrow(&[&a, &b]), 0.5);
        assert_eq!(longest_arrow(&[&b]), 0.1);
        assert_eq!(longest_arrow(&[]), 0.0);
    }
}
