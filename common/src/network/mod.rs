//! Evaluating a genome: the reference interpreter (a right-to-left stack machine over the
//! genes, exactly as docs/genome.md, section 3 states it) and the compiled form used in the hot loop
//! (neurons in evaluation order, flat connection arrays, batched across many input vectors).
//! The two are independent implementations of one semantics and are tested against each other.

mod compiled;
mod interpreter;

pub use compiled::{CompiledNetwork, LANES, LaneWorkspace, Lanes, Workspace};
pub use interpreter::Interpreter;

/// A mismatch between a network and the buffers it is given.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum NetworkError {
    #[error("the network has {expected} inputs, got an input vector of length {found}")]
    InputLength { expected: usize, found: usize },
    #[error("a batch of {lanes} lanes for {inputs} inputs needs {expected} values, got {found}")]
    BatchShape {
        inputs: usize,
        lanes: usize,
        expected: usize,
        found: usize,
    },
    #[error("the network has {expected} parameters, got {found}")]
    ParameterCount { expected: usize, found: usize },
    #[error("the workspace has no weights yet: prepare it first")]
    NotPrepared,
    #[error(
        "the workspace was made for {ws_neurons} neurons × {ws_lanes} lanes, not {neurons} × {lanes}"
    )]
    WorkspaceShape {
        ws_neurons: usize,
        ws_lanes: usize,
        neurons: usize,
        lanes: usize,
    },
}
