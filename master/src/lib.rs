//! The EANT master as a library: the gRPC coordinator (`coordinator`, its shared state
//! `hub`, `scheduler`), checkpoints (`checkpoint`), a run on the cluster (`cluster`) or
//! in process (`run`), its output files (`reporter`), and the command-line tools. The
//! `eant-master` binary is a thin front; benchmarks and embedders use these directly.

pub mod checkpoint;
pub mod cli;
pub mod cluster;
pub mod coordinator;
pub mod hub;
pub mod plot;
pub mod reporter;
pub mod run;
pub mod rundir;
pub mod scheduler;
pub mod seeds;
pub mod status;
pub mod table;
pub mod tools;
