#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

// The module graph has no cycle. From the leaves up, each module uses only modules above
// it:
//   job, history, cmaes          leaves: the evaluation trait and its types; what a run
//                                records; the CMA-ES maths
//   config -> cmaes              the configuration (and the robot it describes)
//   ga -> config
//   walk -> config, job          the walking problem (one sim-harness episode)
//   evaluator -> config, job, walk
//   search -> cmaes, config, ga, job
//   validate -> config, job, walk
//   select -> config, history, job, walk
//   plot -> history
//   run -> config, history, job, plot, search, select, walk
//   mpi -> config, evaluator, job
pub mod cmaes;
pub mod config;
pub mod evaluator;
pub mod ga;
pub mod history;
pub mod job;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod mpi_error;
pub mod plot;
pub mod run;
pub mod search;
pub mod select;
pub mod validate;
pub mod walk;

pub use config::{Config, ConfigError};
pub use evaluator::{LocalEvaluator, Problem};
pub use history::{Best, GenStats};
pub use job::{EvalError, Evaluator, Job, Outcome, derive_seed};
pub use run::{Checkpoint, Run, RunError};
pub use search::Search;
