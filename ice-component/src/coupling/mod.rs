//! The coupling layer: the only code of the ice component that touches `interfaces`.
//!
//! - [`peers`]: which peers a scene needs and the fields it asks of each;
//! - [`regrid`]: the peers' grids ↔ the SPH plane (bilinear in, conservative deposit out);
//! - [`coupled_loop`]: the ice's lagged coupling loop with those peers.

pub mod coupled_loop;
pub mod peers;
pub mod regrid;
