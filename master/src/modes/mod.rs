//! How a run is carried out: `run` (the main job, on the cluster or in process),
//! `cluster` (the servers and the cluster's job runner), `seeds` (one configuration for
//! many seeds, in process), `serving` (what a run serves: the cluster and the dashboard)
//! and `stop` (a requested stop).

pub mod cluster;
pub mod run;
pub mod seeds;
mod serving;
pub mod stop;
