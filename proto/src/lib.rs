//! Generated types of the `eant.v1` protocol (see `eant.proto`), and their checked
//! conversions to and from the engine's types.

#![warn(missing_docs)]

pub mod auth;
pub mod convert;
pub mod tls;

/// `eant.proto`'s encoded file descriptor set, for server reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/eant_descriptor.bin"));

/// The protocol version a worker must announce to register. 2: `CmaesSettings` gained
/// `child_sigma0` and `fevals_per_weight`, and `Job` its `parent_id`, which a version-1
/// worker would ignore and so silently optimise with other settings. 4: fitness maths
/// from `detmath` everywhere (a version-3 worker computes tanh, sin and cos with libm,
/// whose last bits differ). 5: `ExploitSettings.trace` and `RunResult.trace`, which a
/// version-4 worker would ignore, so that a traced run's curve would be lost. 6: DPNV's
/// success test moved from every iteration to the generation (`TaskSpec.test_each_iteration`
/// keeps the old way as a variant): a version-5 worker would still test and stop its runs
/// early. `RunResult` gained where its best was found (`best_iteration`, `best_index`).
/// 7: a task travels as its registered name with versioned settings (`TaskSpec`), a
/// worker says which tasks it has, and a failed job says so (`CompleteRequest.failure`).
/// 8: a child can start from its parent's search distribution (`CmaesSettings.
/// inherit_search`, `Job.start`, `RunResult.search`).
pub const PROTOCOL_VERSION: u32 = 8;

/// The largest message either side accepts (docs/protocol.md, section 6): the master's
/// server and every worker's client are built with it, so the limit is one number.
pub const MAX_MESSAGE_BYTES: usize = 16 << 20;

#[allow(clippy::all, missing_docs)]
pub mod v1 {
    tonic::include_proto!("eant.v1");
}
