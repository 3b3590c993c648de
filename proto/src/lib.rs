//! Generated types of the `eant.v1` protocol (see `eant.proto`).

#![allow(clippy::all, missing_docs)]

/// The protocol version a worker must announce to register.
pub const PROTOCOL_VERSION: u32 = 1;

pub mod v1 {
    tonic::include_proto!("eant.v1");
}
