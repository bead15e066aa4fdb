//! The commands of the `seaice` binary as library functions, so that `main.rs` only parses:
//! the scene runs and checks ([`scene_run`]), the output folder with its manifest
//! ([`outdir`]), the supervisor of the coupled run ([`supervise`]) and the coupled run itself
//! ([`coupled`]) with its checkpoints ([`checkpoint`]), its recorder ([`record`]) and the replay
//! of a recording ([`replay`]).

pub mod checkpoint;
pub mod coupled;
pub mod coupled_run;
pub mod forcing_roles;
pub mod inspect;
pub mod outdir;
pub mod record;
pub mod replay;
pub mod scene_run;
pub mod study;
pub mod supervise;
