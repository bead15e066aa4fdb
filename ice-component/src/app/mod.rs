//! The commands of the `seaice` binary as library functions, so that `main.rs` only parses:
//! the scene runs and checks ([`scene_run`]), the output folder with its manifest
//! ([`outdir`]), the supervisor of the coupled run ([`supervise`]) and the coupled run itself
//! ([`coupled`]).

pub mod coupled;
pub mod coupled_run;
pub mod forcing_roles;
pub mod outdir;
pub mod scene_run;
pub mod supervise;
