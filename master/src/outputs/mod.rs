//! A run's files: what the reporter writes (`reporter`), the checkpoint a resumed run
//! continues from (`checkpoint`), the open generation's finished jobs (`journal`), and a
//! run directory as the tools read it (`rundir`); and the progress of a generation as it
//! runs (`progress`).

pub mod checkpoint;
pub mod journal;
pub mod progress;
pub mod reporter;
pub mod rundir;
