//! The hourly column CSV: time, thickness, surface and layer temperatures (K), every flux term
//! (W/m², averaged over the preceding interval, positive into the ice unless named `_up`),
//! growth and melt (m over the interval), and the largest energy residual of the interval.
//! The first row is the initial state; its interval cells are empty.

use std::io::Write;

use crate::driver::column::Record;
use crate::scene::time::format_utc;
use crate::thermo::radiation::KELVIN;

/// Header of the column CSV for `layers` layers.
pub fn header(layers: usize) -> String {
    let mut h = vec![
        "time_utc".to_owned(),
        "hours".into(),
        "thickness_m".into(),
        "t_surface_k".into(),
    ];
    h.extend((1..=layers).map(|k| format!("t_layer_{k:02}_k")));
    h.extend(
        [
            "sw_down_w_m2",
            "sw_absorbed_surface_w_m2",
            "sw_absorbed_internal_w_m2",
            "sw_transmitted_w_m2",
            "albedo",
            "lw_down_w_m2",
            "lw_up_w_m2",
            "sensible_w_m2",
            "latent_w_m2",
            "net_surface_w_m2",
            "conductive_top_w_m2",
            "conductive_base_w_m2",
            "ocean_w_m2",
            "dh_top_m",
            "dh_bottom_m",
            "energy_residual_w_m2",
        ]
        .map(String::from),
    );
    h.join(",")
}

/// Writes the records (the first one's time is hour 0).
pub fn write_column_csv(
    w: &mut dyn Write,
    records: &[Record],
    layers: usize,
) -> std::io::Result<()> {
    writeln!(w, "{}", header(layers))?;
    let t0 = records.first().map_or(0.0, |r| r.time_s);
    for (i, r) in records.iter().enumerate() {
        let f = &r.fluxes;
        let mut row = vec![
            format_utc(r.time_s),
            format!("{:.4}", (r.time_s - t0) / 3600.0),
            format!("{:.6}", r.h),
            format!("{:.4}", r.t_surface_c + KELVIN),
        ];
        for k in 0..layers {
            row.push(
                r.t_layers_c
                    .get(k)
                    .map_or(String::new(), |t| format!("{:.4}", t + KELVIN)),
            );
        }
        for v in [
            f.sw_down,
            f.sw_absorbed_surface,
            f.sw_absorbed_internal,
            f.sw_transmitted,
            f.albedo,
            f.lw_down,
            f.lw_up,
            f.sensible,
            f.latent,
            f.net_surface,
            f.cond_top,
            f.cond_base,
            f.ocean,
        ] {
            row.push(format!("{v:.4}"));
        }
        row.push(format!("{:.6e}", r.dh_top));
        row.push(format!("{:.6e}", r.dh_bottom));
        row.push(format!("{:.3e}", r.max_residual));
        if i == 0 {
            // The initial state has no preceding interval: its interval quantities are empty.
            let state = 4 + layers;
            for cell in &mut row[state..] {
                cell.clear();
            }
        }
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}
