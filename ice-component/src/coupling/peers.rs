//! Which peers a scene needs and which fields it asks of each: exactly what its physics uses.
//!
//! | physics | atmosphere | ocean |
//! |---|---|---|
//! | thermodynamics | `u_wind`, `v_wind`, `t_air`, `q_air`, `cloud` (+ `sw_down`, `lw_down` used when provided) | `q_ocean`, unless the scene gives the ocean heat flux (+ `sst`, `t_freeze` used when provided: new ice only where the water is at its freezing point) |
//! | dynamics | `u_wind`, `v_wind` | `u_ocean`, `v_ocean`, `ssh` |
//!
//! A peer asked for nothing is not needed and not started.

use interfaces::{ComponentName, Direction};

use crate::model::ModelSettings;

/// A forcing role the ice couples with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Role {
    /// The ocean.
    Ocean,
    /// The atmosphere.
    Atmosphere,
}

impl Role {
    /// Every role, in the order the ice reads them each step.
    pub const ALL: [Role; 2] = [Role::Ocean, Role::Atmosphere];

    /// The component name on the bus.
    pub fn component(self) -> ComponentName {
        match self {
            Role::Ocean => ComponentName::ocean(),
            Role::Atmosphere => ComponentName::atmosphere(),
        }
    }

    /// The direction of the fields it provides.
    pub fn provides(self) -> Direction {
        match self {
            Role::Ocean => Direction::OceanToIce,
            Role::Atmosphere => Direction::AtmosphereToIce,
        }
    }

    /// The direction of the ice's feedback to it.
    pub fn feedback(self) -> Direction {
        match self {
            Role::Ocean => Direction::IceToOcean,
            Role::Atmosphere => Direction::IceToAtmosphere,
        }
    }

    /// The `seaice` subcommand that starts the mock of this role.
    pub fn subcommand(self) -> &'static str {
        match self {
            Role::Ocean => "ocean",
            Role::Atmosphere => "atmosphere",
        }
    }

    /// Fields it may provide that the ice uses when present without requiring them.
    pub fn optional(self) -> &'static [&'static str] {
        match self {
            Role::Ocean => &["sst", "t_freeze"],
            Role::Atmosphere => &["sw_down", "lw_down"],
        }
    }
}

/// A peer the scene needs and the fields it requires of it.
#[derive(Clone, Debug, PartialEq)]
pub struct PeerNeed {
    /// The role.
    pub role: Role,
    /// Required fields, wire names.
    pub fields: Vec<&'static str>,
}

/// The peers the settings need, in [`Role::ALL`] order; roles asked for nothing are left out.
pub fn needs(s: &ModelSettings) -> Vec<PeerNeed> {
    let mut atmosphere = Vec::new();
    let mut ocean = Vec::new();
    if s.thermodynamics {
        atmosphere.extend(["u_wind", "v_wind", "t_air", "q_air", "cloud"]);
        if s.ocean_heat_flux.is_none() {
            ocean.push("q_ocean");
        }
    }
    if s.dynamics {
        for f in ["u_wind", "v_wind"] {
            if !atmosphere.contains(&f) {
                atmosphere.push(f);
            }
        }
        ocean.extend(["u_ocean", "v_ocean", "ssh"]);
    }

    [(Role::Ocean, ocean), (Role::Atmosphere, atmosphere)]
        .into_iter()
        .filter(|(_, f)| !f.is_empty())
        .map(|(role, fields)| PeerNeed { role, fields })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::NewIceParams;

    fn settings(dynamics: bool, thermodynamics: bool, q: Option<f64>) -> ModelSettings {
        ModelSettings {
            dynamics,
            thermodynamics,
            dt_s: 40.0,
            thermo_dt_s: 600.0,
            ocean_heat_flux: q,
            new_ice: NewIceParams::default(),
            spacing_m: 2000.0,
            sml_factor: 1.0,
        }
    }

    #[test]
    fn each_physics_asks_only_for_its_fields() {
        let t = needs(&settings(false, true, Some(2.0)));
        assert_eq!(t.len(), 1, "{t:?}");
        assert_eq!(t[0].role, Role::Atmosphere);
        assert!(!t[0].fields.contains(&"u_ocean"));
        let t = needs(&settings(false, true, None));
        assert_eq!(t[0].fields, vec!["q_ocean"]);
        let d = needs(&settings(true, false, None));
        assert_eq!(d[0].fields, vec!["u_ocean", "v_ocean", "ssh"]);
        assert_eq!(d[1].fields, vec!["u_wind", "v_wind"]);
        let both = needs(&settings(true, true, None));
        assert_eq!(both[0].fields, vec!["q_ocean", "u_ocean", "v_ocean", "ssh"]);
        assert_eq!(both[1].fields.len(), 5);
    }
}
