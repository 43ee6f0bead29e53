#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod cmaes;
pub mod config;
pub mod evaluator;
pub mod ga;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod plot;
pub mod run;
pub mod search;
pub mod select;
pub mod validate;
pub mod walk;

pub use config::{Config, ConfigError};
pub use evaluator::{EvalError, Evaluator, Job, LocalEvaluator, Outcome, Problem, derive_seed};
pub use run::{Checkpoint, GenStats, Run, RunError};
pub use search::Search;
