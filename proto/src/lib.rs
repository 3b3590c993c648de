//! Generated types of the `eant.v1` protocol (see `eant.proto`), and their checked
//! conversions to and from the engine's types.

pub mod auth;
pub mod convert;
pub mod tls;

/// `eant.proto`'s encoded file descriptor set, for server reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/eant_descriptor.bin"));

/// The protocol version a worker must announce to register.
pub const PROTOCOL_VERSION: u32 = 1;

#[allow(clippy::all, missing_docs)]
pub mod v1 {
    tonic::include_proto!("eant.v1");
}
