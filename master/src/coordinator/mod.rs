//! What the workers talk to: the gRPC service (`service`), the state it shares with the
//! generation loop (`hub`: workers, jobs, verification) and the job queue with its
//! leases (`scheduler`).

pub mod hub;
pub mod scheduler;
pub mod service;

pub use service::CoordinatorService;
