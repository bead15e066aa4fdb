//! Drivers: time loops that run the physics for a scene and collect what the outputs need.
//! No I/O here either; the binary writes the results.

pub mod column;
pub mod dynamics;
