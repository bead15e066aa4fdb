//! The coupling layer: the only code of the ice component that touches `interfaces`.

pub mod ice_loop;
