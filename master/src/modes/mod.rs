//! How a run is carried out: `run` (the main job, on the cluster or in process),
//! `cluster` (the servers and the cluster's job runner), `seeds` (one configuration for
//! many seeds, in process) and `stop` (a requested stop).

pub mod cluster;
pub mod run;
pub mod seeds;
pub mod stop;
