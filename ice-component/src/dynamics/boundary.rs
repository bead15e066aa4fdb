//! Boundaries: coasts from a land/sea mask and open boundaries at the domain edge.
//!
//! **Coasts** (method: reflection at the mask's cell faces with friction). The mask is a
//! regular grid of cells in local metres (a longitude/latitude mask projects onto one, see
//! [`super::geo`]). A particle whose move would end in a land cell is moved along each axis
//! separately: the component of its move and velocity that would cross into land is removed
//! (the coast is a cell face, so its normal is an axis), the tangential velocity is multiplied
//! by `coast_slip`; if both axes lead into land the particle stays put and stops. A particle that
//! starts at sea therefore never enters land, whatever its speed. The move per sub-step is kept
//! below one mask cell (time-step limit "advection"), so no particle jumps over a one-cell spit.
//!
//! **Open boundaries**: the edge of the domain rectangle. A particle that leaves it is removed
//! and its mass counted as outflow.

/// Land cells of a regular mask in local metres.
#[derive(Clone, Debug, PartialEq)]
pub struct LandMask {
    /// West edge of the mask, m.
    pub x_west: f64,
    /// South edge of the mask, m.
    pub y_south: f64,
    /// Cell width east, m.
    pub dx: f64,
    /// Cell height north, m.
    pub dy: f64,
    /// Cells east.
    pub nx: usize,
    /// Cells north.
    pub ny: usize,
    /// True for land, row-major from the south.
    pub land: Vec<bool>,
}

impl LandMask {
    /// True if (x, y) lies in a land cell (points outside the mask are not land).
    #[inline]
    pub fn is_land(&self, x: f64, y: f64) -> bool {
        let fi = (x - self.x_west) / self.dx;
        let fj = (y - self.y_south) / self.dy;
        if !(fi >= 0.0 && fj >= 0.0 && fi < self.nx as f64 && fj < self.ny as f64) {
            return false;
        }
        self.land[fj as usize * self.nx + fi as usize]
    }

    /// Smallest cell size, m.
    pub fn cell(&self) -> f64 {
        self.dx.min(self.dy)
    }
}

/// Where particles may be.
#[derive(Clone, Debug, PartialEq)]
pub struct Domain {
    /// West edge (open boundary), m.
    pub x_min: f64,
    /// East edge, m.
    pub x_max: f64,
    /// South edge, m.
    pub y_min: f64,
    /// North edge, m.
    pub y_max: f64,
    /// Coasts, if any.
    pub mask: Option<LandMask>,
}

impl Domain {
    /// A domain with no coast.
    pub fn open(x_min: f64, x_max: f64, y_min: f64, y_max: f64) -> Domain {
        Domain {
            x_min,
            x_max,
            y_min,
            y_max,
            mask: None,
        }
    }

    /// The domain of a mask: its rectangle, with its coasts.
    pub fn of_mask(mask: LandMask) -> Domain {
        Domain {
            x_min: mask.x_west,
            x_max: mask.x_west + mask.nx as f64 * mask.dx,
            y_min: mask.y_south,
            y_max: mask.y_south + mask.ny as f64 * mask.dy,
            mask: Some(mask),
        }
    }

    /// True inside the open boundary.
    #[inline]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x_min && x < self.x_max && y >= self.y_min && y < self.y_max
    }

    /// True if (x, y) is land.
    #[inline]
    pub fn is_land(&self, x: f64, y: f64) -> bool {
        self.mask.as_ref().is_some_and(|m| m.is_land(x, y))
    }

    /// Moves a particle from `pos` by `dt`·`vel` with the coast rule above; returns whether
    /// it touched the coast.
    #[inline]
    pub fn advance(&self, pos: &mut [f64; 2], vel: &mut [f64; 2], dt: f64, slip: f64) -> bool {
        let target = [pos[0] + dt * vel[0], pos[1] + dt * vel[1]];
        if !self.is_land(target[0], target[1]) {
            *pos = target;
            return false;
        }
        if !self.is_land(target[0], pos[1]) {
            // Moving north/south is what crosses the coast.
            pos[0] = target[0];
            vel[1] = 0.0;
            vel[0] *= slip;
        } else if !self.is_land(pos[0], target[1]) {
            pos[1] = target[1];
            vel[0] = 0.0;
            vel[1] *= slip;
        } else {
            *vel = [0.0, 0.0];
        }
        true
    }
}
