//! The forcing roles of a coupled scene: `seaice ocean --scene SCENE` and
//! `seaice atmosphere --scene SCENE`. Each reads its table of the scene (`[ocean]`,
//! `[atmosphere]`; forcing-mock validates it), publishes on its own lon/lat grid covering the
//! scene's box, consumes the ice's feedback and reports its budget at the end.

use std::path::Path;

use anyhow::{Context, Result};
use forcing_mock::atmosphere::{Atmosphere, AtmosphereConfig};
use forcing_mock::driver::{ForcingPlan, ForcingSummary, run_forcing_process};
use forcing_mock::ocean::{Ocean, OceanConfig};
use interfaces::Grid;

use super::coupled::BusChoice;
use super::coupled_run::load;
use crate::coupling::peers::Role;
use crate::scene::SceneError;
use crate::scene::coupled::CoupledScene;

/// A forcing-mock config error as a scene error naming the scene file.
fn scene_error(scene: &CoupledScene, e: forcing_mock::config::ConfigError) -> SceneError {
    use forcing_mock::config::ConfigError as C;
    let path = scene.path.clone();
    match e {
        C::Field {
            field,
            value,
            allowed,
        } => SceneError::Field {
            path,
            field,
            value,
            allowed,
        },
        C::Csv {
            path,
            line,
            message,
        } => SceneError::Csv {
            path,
            line,
            message,
        },
        other => SceneError::Field {
            path,
            field: "atmosphere".into(),
            value: String::new(),
            allowed: other.to_string(),
        },
    }
}

fn table<T: serde::de::DeserializeOwned>(
    scene: &CoupledScene,
    name: &str,
    t: Option<&toml::Table>,
) -> Result<T, SceneError> {
    let value = toml::Value::Table(t.cloned().unwrap_or_default());
    value
        .try_into()
        .map_err(|e: toml::de::Error| SceneError::Toml {
            path: scene.path.clone(),
            message: format!("[{name}]: {e}"),
        })
}

/// The scene's atmosphere, validated.
pub fn atmosphere_of(scene: &CoupledScene) -> Result<Atmosphere, SceneError> {
    let cfg: AtmosphereConfig = table(scene, "atmosphere", scene.atmosphere.as_ref())?;
    let base = scene.path.parent().unwrap_or(Path::new("."));
    cfg.validate(base).map_err(|e| scene_error(scene, e))
}

/// The scene's ocean, validated (an absent `[ocean]` table takes every default).
pub fn ocean_of(scene: &CoupledScene) -> Result<Ocean, SceneError> {
    let cfg: OceanConfig = table(scene, "ocean", scene.ocean.as_ref())?;
    cfg.validate().map_err(|e| scene_error(scene, e))
}

/// The grid a role publishes on for the scene's box.
pub fn grid_of(scene: &CoupledScene, role: Role) -> Result<Grid> {
    let [w, e, s, n] = scene.bounds_deg;
    Ok(match role {
        Role::Atmosphere => atmosphere_of(scene)?.grid_for(w, e, s, n)?,
        Role::Ocean => ocean_of(scene)?.grid_for(w, e, s, n)?,
    })
}

/// Checks the tables of the roles the scene needs.
pub fn validate_peers(scene: &CoupledScene) -> Result<()> {
    for need in crate::coupling::peers::needs(&scene.settings) {
        grid_of(scene, need.role)?;
    }
    if let Some((t0, t1)) = atmosphere_of(scene)?.time_span() {
        let (s, e) = (scene.start_s, scene.start_s + scene.duration_s);
        if t0 > s || t1 < e {
            return Err(SceneError::Field {
                path: scene.path.clone(),
                field: "atmosphere.file".into(),
                value: format!(
                    "{} to {}",
                    crate::scene::time::format_utc(t0),
                    crate::scene::time::format_utc(t1)
                ),
                allowed: format!(
                    "the series must cover the run, {} to {}",
                    crate::scene::time::format_utc(s),
                    crate::scene::time::format_utc(e)
                ),
            }
            .into());
        }
    }
    Ok(())
}

/// Runs one forcing role of the scene at `path` from `first_step` (0, or the step a restarted
/// ice continues from) until the end (or the first `steps` steps).
pub fn run_role(
    role: Role,
    path: &Path,
    bus: &BusChoice,
    steps: Option<u64>,
    first_step: u64,
) -> Result<()> {
    let scene = load(path, steps)?;
    if first_step >= scene.steps() {
        anyhow::bail!(
            "--start-step {first_step}: the scene {} runs {} coupling steps (0 to {})",
            path.display(),
            scene.steps(),
            scene.steps().saturating_sub(1)
        );
    }
    validate_peers(&scene)?;
    let grid = grid_of(&scene, role)?;
    let plan = ForcingPlan {
        provides: role.provides(),
        feedback: role.feedback(),
        grid: grid.clone(),
        start_time_s: scene.start_s,
        interval_s: scene.coupling_interval_s,
        steps: scene.steps(),
        first_step,
        timeout: bus.timeout,
        recorded: bus.recorded,
    };
    let mut t = bus.open(role.component())?;
    let summary: ForcingSummary = match role {
        Role::Atmosphere => {
            let atm = atmosphere_of(&scene)?;
            run_forcing_process(t.as_mut(), &plan, &atm.provides(), None, &mut |t_s, _| {
                atm.fields(&grid, t_s)
            })
        }
        Role::Ocean => {
            let ocean = ocean_of(&scene)?;
            let land: Vec<bool> = forcing_mock::grids::node_lon_lat(&grid)
                .into_iter()
                .map(|(lon, lat)| scene.is_land(lon, lat))
                .collect();
            run_forcing_process(
                t.as_mut(),
                &plan,
                &ocean.provides(),
                Some(&land),
                &mut |t_s, _| ocean.fields(&grid, &land, t_s),
            )
        }
    }
    .with_context(|| format!("the {}", role.subcommand()))?;
    let mut lines = Vec::new();
    for f in &summary.budget.fields {
        match (f.integral, f.integral_unit) {
            (Some(v), Some(u)) => lines.push(format!("{} ∫ {v:.4e} {u}", f.name)),
            _ => lines.push(format!(
                "{} mean {:.4e} {}",
                f.name,
                f.mean_sum / summary.budget.steps.max(1) as f64,
                f.unit
            )),
        }
    }
    println!(
        "{}: {} steps, feedback fingerprint {:.6e}; budget of the ice's feedback over {:.4e} m² of {}: {}",
        role.subcommand(),
        summary.steps,
        summary.feedback_fingerprint,
        summary.budget.sea_area_m2,
        if role == Role::Ocean { "sea" } else { "grid" },
        lines.join("; ")
    );
    Ok(())
}
