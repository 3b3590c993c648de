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
    /// An input vector's length is not the network's number of inputs.
    #[error("the network has {expected} inputs, got an input vector of length {found}")]
    InputLength {
        /// Inputs the network has.
        expected: usize,
        /// Length of the input vector given.
        found: usize,
    },
    /// A batch's inputs are not the workspace's inputs × lanes values.
    #[error("a batch of {lanes} lanes for {inputs} inputs needs {expected} values, got {found}")]
    BatchShape {
        /// Inputs of the network.
        inputs: usize,
        /// Lanes of the workspace.
        lanes: usize,
        /// Values needed: inputs × lanes.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// A weight vector's length is not the network's number of parameters.
    #[error("the network has {expected} parameters, got {found}")]
    ParameterCount {
        /// Parameters the network takes.
        expected: usize,
        /// Length of the weight vector given.
        found: usize,
    },
    /// A workspace was stepped before `prepare` gave it this network's weights.
    #[error("the workspace has no weights yet: prepare it first")]
    NotPrepared,
    /// A workspace was made for another network or another number of lanes.
    #[error(
        "the workspace was made for {ws_neurons} neurons × {ws_lanes} lanes, not {neurons} × {lanes}"
    )]
    WorkspaceShape {
        /// Neurons the workspace was made for.
        ws_neurons: usize,
        /// Lanes the workspace has.
        ws_lanes: usize,
        /// Neurons of the network it was used with.
        neurons: usize,
        /// Lanes that network's call needs.
        lanes: usize,
    },
}
