//! The errors of the MPI backend (`crate::mpi`, feature `mpi`). They live outside the
//! feature so that [`crate::job::EvalError::Mpi`] can carry them in every build.

use std::fmt;
use std::time::Duration;

use crate::config::ConfigError;

/// Why the MPI backend cannot go on.
#[derive(Debug, Clone, PartialEq)]
pub enum MpiError {
    /// MPI could not be initialised (or was already).
    Init,
    /// The world has one rank although Slurm started several tasks: `srun` without a
    /// working PMI/PMIx plugin started every task as a singleton.
    Singletons {
        /// Tasks Slurm started.
        tasks: u64,
    },
    /// A worker sent nothing within the timeout: it died or hangs.
    WorkerLost {
        /// Its rank.
        rank: i32,
        /// How long rank 0 waited.
        waited: Duration,
    },
    /// A worker could not evaluate (its message).
    Worker {
        /// Its rank.
        rank: i32,
        /// What it said.
        message: String,
    },
    /// A message that does not follow the protocol.
    Protocol {
        /// The rank that sent it.
        rank: i32,
        /// What is wrong.
        message: String,
    },
    /// The broadcast configuration is unusable (on a worker).
    Config(ConfigError),
    /// The evaluator already failed; the run must stop.
    Failed,
    /// A batch of jobs that does not decode (on a worker).
    Batch(WireError),
}

impl fmt::Display for MpiError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MpiError::Init => write!(f, "MPI: cannot initialise MPI"),
            MpiError::Singletons { tasks } => write!(
                f,
                "MPI: this process is alone in its MPI world, but Slurm started {tasks} tasks: \
                 srun started them as singletons (no PMI/PMIx). Use `srun --mpi=pmix` \
                 (see `srun --mpi=list`) or mpirun inside the allocation"
            ),
            MpiError::WorkerLost { rank, waited } => write!(
                f,
                "MPI: worker rank {rank} sent nothing for {:.1} s (--mpi-timeout): it died or hangs",
                waited.as_secs_f64()
            ),
            MpiError::Worker { rank, message } => write!(f, "MPI: worker rank {rank}: {message}"),
            MpiError::Protocol { rank, message } => {
                write!(f, "MPI: bad message from rank {rank}: {message}")
            }
            MpiError::Config(e) => write!(f, "MPI: broadcast configuration: {e}"),
            MpiError::Failed => write!(f, "MPI: the evaluator failed earlier"),
            MpiError::Batch(e) => write!(f, "MPI: bad batch: {e}"),
        }
    }
}

impl std::error::Error for MpiError {}

/// A wire message that is not what `mpi::encode_jobs` or `mpi::encode_outcomes` write
/// (feature `mpi`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireError {
    /// The message is not a whole number of records.
    Length {
        /// Its length, bytes.
        len: usize,
        /// The size of one record, bytes.
        record: usize,
    },
    /// A job's record is cut short: the message ends inside it.
    Truncated {
        /// The job's index in the message.
        job: usize,
        /// Bytes its record needs (by its gene count).
        need: usize,
        /// Bytes left in the message.
        left: usize,
    },
    /// A job's flag byte has bits other than `mpi::FLAG_QUIET` and `mpi::FLAG_FALLS_ONLY`.
    Flag {
        /// The job's index in the message.
        job: usize,
        /// The byte found.
        value: u8,
    },
    /// An outcome's flag byte has bits other than `mpi::FLAG_FELL`.
    OutcomeFlag {
        /// The outcome's index in the message.
        outcome: usize,
        /// The byte found.
        value: u8,
    },
}

impl fmt::Display for WireError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WireError::Length { len, record } => {
                write!(
                    f,
                    "{len} bytes is not a whole number of {record}-byte records"
                )
            }
            WireError::Truncated { job, need, left } => {
                write!(
                    f,
                    "job {job}: the message ends {left} bytes into its {need}-byte record"
                )
            }
            WireError::Flag { job, value } => {
                write!(
                    f,
                    "job {job}: flag byte {value:#04x} has unknown bits (known: 0x01 \
                     noise-free, 0x02 falls only)"
                )
            }
            WireError::OutcomeFlag { outcome, value } => {
                write!(
                    f,
                    "outcome {outcome}: flag byte {value:#04x} has unknown bits (known: 0x01 \
                     fell)"
                )
            }
        }
    }
}

impl std::error::Error for WireError {}
