//! Why the exploration could not take a step.

use crate::config::ConfigError;
use crate::genome::{GenomeError, MutationError};
use crate::task::TaskError;

/// Why the exploration could not take a step.
#[derive(Debug, thiserror::Error)]
pub enum ExploreError {
    /// The run's configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A generation's jobs are still open, so no new jobs or snapshot can be made.
    #[error("generation {generation} is still open: finish it before asking for more jobs")]
    GenerationOpen {
        /// The open generation.
        generation: u32,
    },
    /// Results, a failure or a finish arrived while no generation's jobs were open.
    #[error("no generation is open")]
    NoGenerationOpen,
    /// The run has met a stopping rule, so it hands out no more jobs.
    #[error("the run has finished")]
    Finished,
    /// Results or a failure for an individual that has no job in the open generation.
    #[error("generation {generation} has no job for individual {individual}")]
    UnknownJob {
        /// The open generation.
        generation: u32,
        /// The individual named.
        individual: u64,
    },
    /// The job already has its results (or was given up).
    #[error("individual {individual} already has its results")]
    DuplicateResults {
        /// The job's individual.
        individual: u64,
    },
    /// A job's results are not what its runs could return (wrong runs, weights or error).
    #[error("individual {individual}: {reason}")]
    BadResult {
        /// The job's individual.
        individual: u64,
        /// What is wrong with the results.
        reason: String,
    },
    /// The generation was finished before every job had its results.
    #[error("generation {generation}: {missing} of its jobs have no results yet")]
    Incomplete {
        /// The open generation.
        generation: u32,
        /// How many of its jobs have no results.
        missing: usize,
    },
    /// Selection kept no individual, because every job of the generation failed.
    #[error("generation {generation} ended with no individual: every job failed")]
    NoSurvivors {
        /// The generation that ended empty.
        generation: u32,
    },
    /// Mutating an individual into a child failed.
    #[error("making a child of individual {parent}: {source}")]
    Mutation {
        /// The individual being mutated.
        parent: u64,
        /// The mutation's error.
        #[source]
        source: MutationError,
    },
    /// A result's weights could not be put into its job's structure.
    #[error("individual {individual}: {source}")]
    Genome {
        /// The job's individual.
        individual: u64,
        /// The genome's error.
        #[source]
        source: GenomeError,
    },
    /// The snapshot is not one this configuration and initial structure could produce;
    /// the message says why.
    #[error("the saved state cannot be resumed: {0}")]
    BadSnapshot(String),
    /// The success test of the generation's best failed to run.
    #[error("generation {generation}: the success test of its best: {source}")]
    Test {
        /// The generation being finished.
        generation: u32,
        /// The task's error.
        #[source]
        source: TaskError,
    },
    /// A success test was asked for, but the task has none.
    #[error("generation {generation}: the task has no success test to end it with")]
    NoSuccessTest {
        /// The generation being finished.
        generation: u32,
    },
}
