//! How a run is carried out: `run` (the main job, on the cluster or in process),
//! `cluster` (the servers and the cluster's job runner) and `seeds` (one configuration
//! for many seeds, in process).

pub mod cluster;
pub mod run;
pub mod seeds;
