//! The MPI evaluator backend (feature `mpi`): the search runs on rank 0, every other rank
//! evaluates.
//!
//! ```text
//! rank 0: Run (ask, tell, checkpoint)        ranks 1..N: worker loop
//!   MpiEvaluator::evaluate(jobs) ──WORK──▶   evaluate the batch on a rayon pool
//!                               ◀─RESULT──   outcomes of the batch (and a request for more)
//! ```
//!
//! * **Start:** rank 0 broadcasts the resolved configuration as TOML, so every worker builds
//!   the same [`Problem`]; only rank 0 reads the run directory, so `--resume` works from
//!   there alone. Each worker then asks for work.
//! * **Dynamic hand-out:** a worker holds one batch at a time and gets the next one only
//!   when it returns a result, so a slow episode never idles the other ranks. A batch is as
//!   many jobs as the worker has threads (or `--mpi-batch`), evaluated with rayon.
//! * **Same results:** every [`Job`] carries its seed and travels bit-exact (little-endian
//!   bytes, [`encode_jobs`]); outcomes are put back by job index. A run therefore gives the
//!   same checkpoint, bit for bit, as with the local backend, whatever the rank count.
//! * **Faults:** a worker that sends nothing within the timeout of its batch is taken as
//!   lost (dead or hung). [`MpiEvaluator::evaluate`] then fails and
//!   [`MpiEvaluator::fault_exit_code`] says [`EXIT_WORKER_LOST`]; the checkpoint of the
//!   previous generation is on disk, and the caller ends the job with
//!   [`MpiEvaluator::abort`] (`MPI_Abort`), since MPI cannot cancel a hung rank.
//!
//! Rank 0 and the workers wait by polling (`MPI_Iprobe`, `MPI_Test`) with short sleeps, not
//! in MPI's own blocking calls, which busy-spin a core: on a node shared with its workers,
//! rank 0 would otherwise take a core from them. No wait is unbounded on rank 0.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::fmt;
use std::time::{Duration, Instant};

use mpi::Threading;
use mpi::environment::Universe;
use mpi::point_to_point::MatchedReceiveVec;
use mpi::traits::{Communicator, Destination, Root, Source};

use crate::config::{Config, ConfigError};
use crate::evaluator::{LocalEvaluator, Problem};
use crate::job::{EvalError, Evaluator, Job, Outcome};

/// Exit code of a run stopped because a worker rank died or hung (resumable).
pub const EXIT_WORKER_LOST: i32 = 4;

/// Bytes of one [`Job`] with `genes` genes on the wire: the gene count (u16), the genes
/// (f32), seed (u64), episode length (f64), a flag byte (bit 0 noise-free, bit 1 falls
/// only; other bits are refused). 2 + 34·4 + 17 = 155 bytes for an open-loop genome,
/// 475 for a closed-loop one.
pub const fn job_bytes(genes: usize) -> usize {
    2 + genes * 4 + 8 + 8 + 1
}
/// Bytes of one [`Outcome`] on the wire: five f64 and a flag byte (bit 0 fell; other
/// bits are refused).
pub const OUTCOME_BYTES: usize = 5 * 8 + 1;
/// Bytes of the header of a result message: the worker's thread count (u32).
const RESULT_HEADER_BYTES: usize = 4;

/// Rank 0 → worker: a batch of jobs.
const TAG_WORK: mpi::Tag = 1;
/// Rank 0 → worker: no more work, leave.
const TAG_STOP: mpi::Tag = 2;
/// Worker → rank 0: thread count and the outcomes of the last batch (none at first).
const TAG_RESULT: mpi::Tag = 3;
/// Worker → rank 0: the worker cannot evaluate (a message in UTF-8).
const TAG_ERROR: mpi::Tag = 4;

/// The longest sleep between two polls. Adds at most this to a round trip that follows a
/// long wait; 0.25 ms is nothing against an episode and costs no measurable CPU.
const MAX_POLL_SLEEP: Duration = Duration::from_micros(250);

pub use crate::mpi_error::{MpiError, WireError};

/// Bit 0 of a job's flag byte: [`Job::quiet`].
pub const FLAG_QUIET: u8 = 0x01;
/// Bit 1 of a job's flag byte: [`Job::falls_only`].
pub const FLAG_FALLS_ONLY: u8 = 0x02;
/// Bit 0 of an outcome's flag byte: [`Outcome::fell`].
pub const FLAG_FELL: u8 = 0x01;

/// The jobs as bytes: per job the gene count, the genes, the seed and the episode
/// length, little-endian, bit-exact (NaN payloads and −0 included), then a flag byte
/// ([`FLAG_QUIET`], [`FLAG_FALLS_ONLY`]). A job has at most `u16::MAX` genes (a
/// configuration has 34 or 114).
pub fn encode_jobs(jobs: &[Job]) -> Vec<u8> {
    let mut out = Vec::with_capacity(jobs.iter().map(|j| job_bytes(j.genes.len())).sum());
    for j in jobs {
        let n = u16::try_from(j.genes.len()).unwrap_or(u16::MAX);
        out.extend_from_slice(&n.to_le_bytes());
        for g in j.genes.iter().take(usize::from(n)) {
            out.extend_from_slice(&g.to_bits().to_le_bytes());
        }
        out.extend_from_slice(&j.seed.to_le_bytes());
        out.extend_from_slice(&j.episode_s.to_bits().to_le_bytes());
        out.push(
            if j.quiet { FLAG_QUIET } else { 0 } | if j.falls_only { FLAG_FALLS_ONLY } else { 0 },
        );
    }
    out
}

/// `bytes` as whole records of `record` bytes; refused if a part of one is left over.
fn records(bytes: &[u8], record: usize) -> Result<std::slice::ChunksExact<'_, u8>, WireError> {
    let chunks = bytes.chunks_exact(record);
    if !chunks.remainder().is_empty() {
        return Err(WireError::Length {
            len: bytes.len(),
            record,
        });
    }
    Ok(chunks)
}

/// The jobs [`encode_jobs`] wrote; refused if the message ends inside a record or a flag
/// byte has unknown bits.
pub fn decode_jobs(bytes: &[u8]) -> Result<Vec<Job>, WireError> {
    let mut jobs = Vec::new();
    let mut rest = bytes;
    while !rest.is_empty() {
        let i = jobs.len();
        let n = match rest {
            [a, b, ..] => usize::from(u16::from_le_bytes([*a, *b])),
            _ => 0,
        };
        let need = job_bytes(n);
        if rest.len() < need {
            return Err(WireError::Truncated {
                job: i,
                need,
                left: rest.len(),
            });
        }
        let (c, next) = rest.split_at(need);
        rest = next;
        let genes = c[2..2 + 4 * n]
            .chunks_exact(4)
            .map(|b| f32::from_bits(u32::from_le_bytes([b[0], b[1], b[2], b[3]])))
            .collect();
        let tail = &c[2 + 4 * n..];
        let flags = tail[16];
        if flags & !(FLAG_QUIET | FLAG_FALLS_ONLY) != 0 {
            return Err(WireError::Flag {
                job: i,
                value: flags,
            });
        }
        jobs.push(Job {
            genes,
            seed: u64_le(&tail[..8]),
            episode_s: f64::from_bits(u64_le(&tail[8..16])),
            quiet: flags & FLAG_QUIET != 0,
            falls_only: flags & FLAG_FALLS_ONLY != 0,
        });
    }
    Ok(jobs)
}

/// The outcomes as bytes: fitness, distance, speed, survived time, heading, f64
/// little-endian, then a flag byte ([`FLAG_FELL`]).
pub fn encode_outcomes(outcomes: &[Outcome]) -> Vec<u8> {
    let mut out = Vec::with_capacity(outcomes.len() * OUTCOME_BYTES);
    for o in outcomes {
        for v in [
            o.fitness,
            o.distance_m,
            o.speed_mps,
            o.survived_s,
            o.heading_rad,
        ] {
            out.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        out.push(if o.fell { FLAG_FELL } else { 0 });
    }
    out
}

/// The outcomes [`encode_outcomes`] wrote; refused if the length is not a multiple of
/// [`OUTCOME_BYTES`] or a flag byte has unknown bits.
pub fn decode_outcomes(bytes: &[u8]) -> Result<Vec<Outcome>, WireError> {
    records(bytes, OUTCOME_BYTES)?
        .enumerate()
        .map(|(i, c)| {
            let f = |k: usize| f64::from_bits(u64_le(&c[k * 8..k * 8 + 8]));
            let flags = c[5 * 8];
            if flags & !FLAG_FELL != 0 {
                return Err(WireError::OutcomeFlag {
                    outcome: i,
                    value: flags,
                });
            }
            Ok(Outcome {
                fitness: f(0),
                distance_m: f(1),
                speed_mps: f(2),
                survived_s: f(3),
                heading_rad: f(4),
                fell: flags & FLAG_FELL != 0,
            })
        })
        .collect()
}

/// `b` must be 8 bytes long (all callers slice exactly 8).
fn u64_le(b: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(b);
    u64::from_le_bytes(a)
}

/// Options of the MPI backend.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MpiOptions {
    /// A worker that returns nothing for this long after it was given a batch is lost.
    /// `None`: [`default_timeout`] of the batch.
    pub timeout: Option<Duration>,
    /// Jobs per batch. `None`: as many as the worker has threads.
    pub batch: Option<usize>,
}

/// The default timeout of a batch of `jobs` episodes of `episode_s` simulated seconds on a
/// worker with `threads` threads: 120 s, plus 30 × the simulated time each thread has to
/// run. The simulation runs much faster than real time, so this is generous even on a
/// slow, oversubscribed node, yet a dead rank is found within minutes.
pub fn default_timeout(episode_s: f64, jobs: usize, threads: usize) -> Duration {
    let per_thread = jobs.div_ceil(threads.max(1)) as f64;
    let s = 120.0 + 30.0 * episode_s.max(0.0) * per_thread;
    Duration::from_secs_f64(s.min(1e9))
}

/// Sleeps a little longer each time nothing came, up to [`MAX_POLL_SLEEP`].
struct Backoff(Duration);

impl Backoff {
    fn new() -> Backoff {
        Backoff(Duration::ZERO)
    }
    fn reset(&mut self) {
        self.0 = Duration::ZERO;
    }
    fn wait(&mut self) {
        if self.0.is_zero() {
            std::thread::yield_now();
            self.0 = Duration::from_micros(2);
        } else {
            std::thread::sleep(self.0);
            self.0 = (self.0 * 2).min(MAX_POLL_SLEEP);
        }
    }
}

/// MPI, initialised; the first step of every rank.
///
/// On rank 0, turn it into an [`MpiEvaluator`] with [`Mpi::evaluator`]; if rank 0 cannot
/// start its run, dropping the `Mpi` tells the workers so, and they leave. On the other
/// ranks, call [`Mpi::serve`].
pub struct Mpi {
    /// Taken by [`Mpi::evaluator`]; MPI is finalised when it is dropped.
    universe: Option<Universe>,
}

impl Mpi {
    /// Initialises MPI (threads funneled: rayon threads never call MPI).
    ///
    /// Refuses a world of one rank when Slurm says it started several tasks
    /// ([`MpiError::Singletons`]): every process would run the whole search into the same
    /// run directory.
    pub fn init() -> Result<Mpi, MpiError> {
        let (universe, _) =
            mpi::initialize_with_threading(Threading::Funneled).ok_or(MpiError::Init)?;
        let size = universe.world().size();
        let tasks = std::env::var("SLURM_STEP_NUM_TASKS")
            .ok()
            .and_then(|v| v.trim().parse::<u64>().ok());
        if let (1, Some(tasks)) = (size, tasks)
            && tasks > 1
        {
            return Err(MpiError::Singletons { tasks });
        }
        Ok(Mpi {
            universe: Some(universe),
        })
    }

    fn world(&self) -> mpi::topology::SimpleCommunicator {
        mpi::topology::SimpleCommunicator::world()
    }

    /// This process's rank.
    pub fn rank(&self) -> i32 {
        self.world().rank()
    }

    /// Ranks in the world.
    pub fn size(&self) -> i32 {
        self.world().size()
    }

    /// Whether this is rank 0, which runs the search.
    pub fn is_root(&self) -> bool {
        self.rank() == 0
    }

    /// On rank 0: broadcasts `config` to the workers and waits (bounded) until each has
    /// built its problem and asked for work. With a world of one rank, the evaluator runs
    /// the jobs here, on `threads` threads (0 = one per core), like the local backend.
    pub fn evaluator(
        mut self,
        config: &Config,
        options: MpiOptions,
        threads: usize,
    ) -> Result<MpiEvaluator, MpiError> {
        let universe = self.universe.take().ok_or(MpiError::Failed)?;
        let world = universe.world();
        let text = config.to_toml();
        // The workers get the TOML text: it must give back exactly this configuration.
        if Config::from_toml(&text).as_ref() != Ok(config) {
            broadcast_config(&world, b"");
            return Err(MpiError::Config(ConfigError::Parse(
                "the configuration does not survive TOML".into(),
            )));
        }
        broadcast_config(&world, text.as_bytes());
        let size = world.size();
        let mut ev = MpiEvaluator {
            universe,
            options,
            state: RefCell::new(State {
                workers: vec![Worker::default(); size.max(1) as usize],
                idle: VecDeque::new(),
            }),
            fallback: None,
            fault: RefCell::new(None),
        };
        if size == 1 {
            let local =
                LocalEvaluator::new(Problem::from_config(config), threads).map_err(|e| {
                    MpiError::Worker {
                        rank: 0,
                        message: e.to_string(),
                    }
                })?;
            ev.fallback = Some(local);
            return Ok(ev);
        }
        // The first message of every worker: its thread count, or why it cannot work.
        let timeout = ev.options.timeout.unwrap_or(Duration::from_secs(120));
        let since = Instant::now();
        let mut backoff = Backoff::new();
        let st = ev.state.get_mut();
        while st.idle.len() + 1 < size as usize {
            match poll(&world)? {
                Some((rank, TAG_RESULT, bytes)) if !st.workers[rank as usize].hello => {
                    let (threads, outcomes) = parse_result(rank, &bytes)?;
                    if !outcomes.is_empty() {
                        return Err(protocol(rank, "outcomes before any work"));
                    }
                    st.workers[rank as usize].hello = true;
                    st.workers[rank as usize].threads = threads;
                    st.idle.push_back(rank);
                    backoff.reset();
                }
                Some((rank, TAG_ERROR, bytes)) => {
                    return Err(MpiError::Worker {
                        rank,
                        message: String::from_utf8_lossy(&bytes).into_owned(),
                    });
                }
                Some((rank, tag, _)) => {
                    return Err(protocol(rank, &format!("unexpected tag {tag} at start")));
                }
                None => {
                    if since.elapsed() > timeout {
                        let rank = (1..size)
                            .find(|r| !st.workers[*r as usize].hello)
                            .unwrap_or(1);
                        return Err(MpiError::WorkerLost {
                            rank,
                            waited: since.elapsed(),
                        });
                    }
                    backoff.wait();
                }
            }
        }
        Ok(ev)
    }

    /// On a worker rank: receives the configuration, then evaluates batches until rank 0
    /// says stop. `threads` overrides the configuration's `run.threads` (0 = one per
    /// core). Returns `Ok(false)` if rank 0 had no run to start (it reports why).
    pub fn serve(self, threads: Option<usize>) -> Result<bool, MpiError> {
        self.serve_with(threads, None)
    }

    /// [`Mpi::serve`], with `fault` injected on its rank (test feature `mpi-test-faults`).
    #[cfg(feature = "mpi-test-faults")]
    pub fn serve_with_fault(
        self,
        threads: Option<usize>,
        fault: Option<InjectedFault>,
    ) -> Result<bool, MpiError> {
        self.serve_with(threads, fault)
    }

    fn serve_with(
        self,
        threads: Option<usize>,
        fault: Option<InjectedFault>,
    ) -> Result<bool, MpiError> {
        let world = self.world();
        let root = world.process_at_rank(0);
        let mut len = 0u64;
        root.broadcast_into(&mut len);
        if len == 0 {
            return Ok(false);
        }
        let mut text = vec![0u8; usize::try_from(len).map_err(|_| protocol(0, "huge config"))?];
        root.broadcast_into(&mut text[..]);
        let fail = |message: String| {
            root.send_with_tag(message.as_bytes(), TAG_ERROR);
        };
        let evaluator = match String::from_utf8(text)
            .map_err(|e| ConfigError::Parse(e.to_string()))
            .and_then(|t| Config::from_toml(&t))
        {
            Ok(config) => {
                let t = threads.unwrap_or(config.run.threads);
                match LocalEvaluator::new(Problem::from_config(&config), t) {
                    Ok(ev) => Some(ev),
                    Err(e) => {
                        fail(e.to_string());
                        None
                    }
                }
            }
            Err(e) => {
                fail(format!("broadcast configuration: {e}"));
                None
            }
        };
        if let Some(ev) = &evaluator {
            let mut hello = Vec::with_capacity(RESULT_HEADER_BYTES);
            hello.extend_from_slice(&thread_count(ev).to_le_bytes());
            root.send_with_tag(&hello[..], TAG_RESULT);
        }
        let mut batches = 0u64;
        let mut backoff = Backoff::new();
        loop {
            let Some(msg) = root.immediate_matched_probe() else {
                backoff.wait();
                continue;
            };
            backoff.reset();
            let tag = msg.1.tag();
            let (bytes, _) = msg.matched_receive_vec::<u8>();
            match tag {
                TAG_STOP => return Ok(true),
                TAG_WORK => {
                    batches += 1;
                    if let Some(f) = &fault {
                        f.strike(world.rank(), batches);
                    }
                    let Some(ev) = &evaluator else {
                        fail("no evaluator".into());
                        continue;
                    };
                    let result = decode_jobs(&bytes)
                        .map_err(|e| EvalError::Mpi(MpiError::Batch(e)))
                        .and_then(|jobs| ev.evaluate(&jobs));
                    match result {
                        Ok(outcomes) => {
                            let mut out = Vec::with_capacity(
                                RESULT_HEADER_BYTES + outcomes.len() * OUTCOME_BYTES,
                            );
                            out.extend_from_slice(&thread_count(ev).to_le_bytes());
                            out.extend_from_slice(&encode_outcomes(&outcomes));
                            root.send_with_tag(&out[..], TAG_RESULT);
                        }
                        Err(e) => fail(e.to_string()),
                    }
                }
                other => fail(format!("unexpected tag {other}")),
            }
        }
    }
}

impl Drop for Mpi {
    fn drop(&mut self) {
        // Rank 0 dropped before starting a run: release the workers from the broadcast.
        if self.universe.is_some() && self.is_root() {
            broadcast_config(&self.world(), b"");
        }
    }
}

fn thread_count(ev: &LocalEvaluator) -> u32 {
    u32::try_from(ev.threads()).unwrap_or(u32::MAX)
}

fn broadcast_config(world: &mpi::topology::SimpleCommunicator, text: &[u8]) {
    let root = world.process_at_rank(0);
    let mut len = text.len() as u64;
    root.broadcast_into(&mut len);
    if len > 0 {
        let mut buf = text.to_vec();
        root.broadcast_into(&mut buf[..]);
    }
}

fn protocol(rank: i32, message: &str) -> MpiError {
    MpiError::Protocol {
        rank,
        message: message.to_owned(),
    }
}

/// A result message: the worker's thread count and its outcomes.
fn parse_result(rank: i32, bytes: &[u8]) -> Result<(usize, Vec<Outcome>), MpiError> {
    if bytes.len() < RESULT_HEADER_BYTES {
        return Err(protocol(rank, "result shorter than its header"));
    }
    let (head, body) = bytes.split_at(RESULT_HEADER_BYTES);
    let threads = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as usize;
    let outcomes = decode_outcomes(body).map_err(|e| protocol(rank, &e.to_string()))?;
    Ok((threads.max(1), outcomes))
}

/// A fault a worker injects into itself, for the tests of the fault paths
/// (`tests/mpi.rs`): worker `rank`, on receiving its `batch`-th batch (from 1), exits
/// without finalising MPI (`hang = false`) or stops answering for good (`hang = true`).
/// Only in builds with the test feature `mpi-test-faults`; the binary takes it as the
/// hidden option `--mpi-test-fault RANK:BATCH:exit|hang`.
#[cfg(feature = "mpi-test-faults")]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InjectedFault {
    /// The worker rank that fails.
    pub rank: i32,
    /// The batch it fails on, from 1.
    pub batch: u64,
    /// Hang instead of exiting.
    pub hang: bool,
}

/// An [`InjectedFault`] spec that is not `RANK:BATCH:exit` or `RANK:BATCH:hang`.
#[cfg(feature = "mpi-test-faults")]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BadFaultSpec;

#[cfg(feature = "mpi-test-faults")]
impl fmt::Display for BadFaultSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("expected RANK:BATCH:exit or RANK:BATCH:hang")
    }
}

#[cfg(feature = "mpi-test-faults")]
impl std::error::Error for BadFaultSpec {}

#[cfg(feature = "mpi-test-faults")]
impl std::str::FromStr for InjectedFault {
    type Err = BadFaultSpec;

    fn from_str(spec: &str) -> Result<InjectedFault, BadFaultSpec> {
        let mut it = spec.split(':');
        let (Some(r), Some(b), Some(kind), None) = (it.next(), it.next(), it.next(), it.next())
        else {
            return Err(BadFaultSpec);
        };
        let hang = match kind {
            "exit" => false,
            "hang" => true,
            _ => return Err(BadFaultSpec),
        };
        Ok(InjectedFault {
            rank: r.parse().map_err(|_| BadFaultSpec)?,
            batch: b.parse().map_err(|_| BadFaultSpec)?,
            hang,
        })
    }
}

/// Without the test feature no fault can be injected: the worker loop's fault is an
/// `Option` of an empty type, always `None`.
#[cfg(not(feature = "mpi-test-faults"))]
type InjectedFault = std::convert::Infallible;

/// What a worker does with its injected fault on each batch.
trait Strike {
    /// Fails here if this is the fault's rank and batch.
    fn strike(&self, rank: i32, batch: u64);
}

#[cfg(feature = "mpi-test-faults")]
impl Strike for InjectedFault {
    fn strike(&self, rank: i32, batch: u64) {
        if rank != self.rank || batch != self.batch {
            return;
        }
        if !self.hang {
            std::process::exit(9);
        }
        loop {
            std::thread::sleep(Duration::from_secs(3600));
        }
    }
}

#[cfg(not(feature = "mpi-test-faults"))]
impl Strike for InjectedFault {
    fn strike(&self, _: i32, _: u64) {
        match *self {}
    }
}

/// What rank 0 knows of a worker.
#[derive(Clone, Debug, Default)]
struct Worker {
    /// It has asked for work once.
    hello: bool,
    /// Its threads.
    threads: usize,
    /// The batch it holds: first job index, job count, when it was sent, its timeout.
    batch: Option<(usize, usize, Instant, Duration)>,
}

/// The MPI evaluator, on rank 0. Dropping it tells the workers to leave; MPI is then
/// finalised.
pub struct MpiEvaluator {
    universe: Universe,
    options: MpiOptions,
    /// [`Evaluator::evaluate`] takes `&self`; the hand-out state lives across calls, and
    /// only this thread touches it.
    state: RefCell<State>,
    /// With one rank: the jobs run here.
    fallback: Option<LocalEvaluator>,
    /// The error that stopped the evaluator.
    fault: RefCell<Option<MpiError>>,
}

/// Rank 0's view of the workers.
struct State {
    /// Indexed by rank; entry 0 (rank 0 itself) is unused.
    workers: Vec<Worker>,
    /// Workers waiting for a batch, in the order they asked.
    idle: VecDeque<i32>,
}

/// The next message from any worker, if one is there.
fn poll(
    world: &mpi::topology::SimpleCommunicator,
) -> Result<Option<(i32, mpi::Tag, Vec<u8>)>, MpiError> {
    let Some(msg) = world.any_process().immediate_matched_probe() else {
        return Ok(None);
    };
    let (rank, tag) = (msg.1.source_rank(), msg.1.tag());
    let (bytes, _) = msg.matched_receive_vec::<u8>();
    if rank <= 0 || rank >= world.size() {
        return Err(protocol(rank, "not a worker rank"));
    }
    Ok(Some((rank, tag, bytes)))
}

impl MpiEvaluator {
    /// Worker ranks (0 with a world of one rank: the jobs then run on rank 0).
    pub fn workers(&self) -> usize {
        self.state.borrow().workers.len().saturating_sub(1)
    }

    /// Threads of all workers together (of rank 0 with a world of one rank).
    pub fn threads(&self) -> usize {
        match &self.fallback {
            Some(l) => l.threads(),
            None => self.state.borrow().workers.iter().map(|w| w.threads).sum(),
        }
    }

    /// The error that stopped the evaluator, if any.
    pub fn fault(&self) -> Option<MpiError> {
        self.fault.borrow().clone()
    }

    /// The exit code the run should end with after the evaluator failed:
    /// [`EXIT_WORKER_LOST`] if a worker died or hangs, else 1; `None` if it did not fail.
    pub fn fault_exit_code(&self) -> Option<i32> {
        self.fault.borrow().as_ref().map(|e| match e {
            MpiError::WorkerLost { .. } => EXIT_WORKER_LOST,
            _ => 1,
        })
    }

    /// Ends the whole MPI job now (`MPI_Abort`) with `code`: the way out when a worker is
    /// lost, since MPI cannot finalise while a rank hangs. Files already written stay.
    pub fn abort(&self, code: i32) -> ! {
        self.universe.world().abort(code)
    }

    /// Sends `bytes` to `rank` without ever blocking for good: a worker that does not take
    /// the message by `deadline` is lost, and then the job is aborted here, because MPI
    /// cannot withdraw a message under way (its buffer must outlive the request).
    fn send_bounded(&self, rank: i32, bytes: &[u8], tag: mpi::Tag, deadline: Instant) {
        let world = self.universe.world();
        let dest = world.process_at_rank(rank);
        let since = Instant::now();
        mpi::request::scope(|scope| {
            let mut req = dest.immediate_send_with_tag(scope, bytes, tag);
            let mut backoff = Backoff::new();
            loop {
                match req.test() {
                    Ok(_) => return,
                    Err(r) => req = r,
                }
                if Instant::now() > deadline {
                    eprintln!(
                        "evolve: {}; ending the MPI job (the last checkpoint is intact)",
                        MpiError::WorkerLost {
                            rank,
                            waited: since.elapsed()
                        }
                    );
                    world.abort(EXIT_WORKER_LOST);
                }
                backoff.wait();
            }
        });
    }

    fn run_jobs(&self, st: &mut State, jobs: &[Job]) -> Result<Vec<Outcome>, MpiError> {
        let world = self.universe.world();
        let n = jobs.len();
        let mut out: Vec<Option<Outcome>> = vec![None; n];
        let (mut next, mut done) = (0usize, 0usize);
        let mut backoff = Backoff::new();
        while done < n {
            while next < n
                && let Some(rank) = st.idle.pop_front()
            {
                let w = &st.workers[rank as usize];
                let len = self.options.batch.unwrap_or(w.threads).max(1).min(n - next);
                let batch = &jobs[next..next + len];
                let longest = batch.iter().map(|j| j.episode_s).fold(0.0, f64::max);
                let timeout = self
                    .options
                    .timeout
                    .unwrap_or_else(|| default_timeout(longest, len, w.threads));
                let now = Instant::now();
                self.send_bounded(rank, &encode_jobs(batch), TAG_WORK, now + timeout);
                st.workers[rank as usize].batch = Some((next, len, now, timeout));
                next += len;
            }
            match poll(&world)? {
                Some((rank, TAG_RESULT, bytes)) => {
                    let (threads, outcomes) = parse_result(rank, &bytes)?;
                    let w = &mut st.workers[rank as usize];
                    let Some((start, len, _, _)) = w.batch.take() else {
                        return Err(protocol(rank, "a result without a batch"));
                    };
                    if outcomes.len() != len {
                        return Err(protocol(
                            rank,
                            &format!("{} outcomes for {len} jobs", outcomes.len()),
                        ));
                    }
                    w.threads = threads;
                    for (slot, o) in out[start..start + len].iter_mut().zip(outcomes) {
                        *slot = Some(o);
                    }
                    done += len;
                    st.idle.push_back(rank);
                    backoff.reset();
                }
                Some((rank, TAG_ERROR, bytes)) => {
                    return Err(MpiError::Worker {
                        rank,
                        message: String::from_utf8_lossy(&bytes).into_owned(),
                    });
                }
                Some((rank, tag, _)) => {
                    return Err(protocol(rank, &format!("unexpected tag {tag}")));
                }
                None => {
                    let now = Instant::now();
                    for (rank, w) in st.workers.iter().enumerate() {
                        if let Some((_, _, sent, timeout)) = w.batch
                            && now.duration_since(sent) > timeout
                        {
                            return Err(MpiError::WorkerLost {
                                rank: rank as i32,
                                waited: now.duration_since(sent),
                            });
                        }
                    }
                    backoff.wait();
                }
            }
        }
        out.into_iter()
            .enumerate()
            .map(|(i, o)| o.ok_or_else(|| protocol(0, &format!("job {i} has no outcome"))))
            .collect()
    }
}

impl Evaluator for MpiEvaluator {
    fn evaluate(&self, jobs: &[Job]) -> Result<Vec<Outcome>, EvalError> {
        if let Some(local) = &self.fallback {
            return local.evaluate(jobs);
        }
        if let Some(e) = self.fault() {
            return Err(EvalError::Mpi(e));
        }
        let mut st = self.state.borrow_mut();
        self.run_jobs(&mut st, jobs).map_err(|e| {
            *self.fault.borrow_mut() = Some(e.clone());
            EvalError::Mpi(e)
        })
    }
}

impl Drop for MpiEvaluator {
    fn drop(&mut self) {
        // Workers wait for a batch or finish one; either way they read this next. A worker
        // still busy with a batch of a failed generation sends its result first, which
        // nobody reads: MPI_Finalize does not need it.
        if self.fault_exit_code() == Some(EXIT_WORKER_LOST) {
            // MPI_Finalize would wait for the lost rank for ever.
            self.abort(EXIT_WORKER_LOST);
        }
        let world = self.universe.world();
        for rank in 1..world.size() {
            world
                .process_at_rank(rank)
                .send_with_tag(&[0u8][..], TAG_STOP);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    use controller::GENOME_LEN;

    const JOB_BYTES: usize = job_bytes(GENOME_LEN);

    fn job(genes: &[f32], seed: u64, episode_s: f64) -> Job {
        Job {
            genes: genes.to_vec(),
            seed,
            episode_s,
            quiet: false,
            falls_only: false,
        }
    }

    #[test]
    fn job_layout_is_little_endian_count_genes_seed_length() {
        let mut genes = [0.0f32; GENOME_LEN];
        genes[0] = 1.0;
        genes[GENOME_LEN - 1] = -0.0;
        let bytes = encode_jobs(&[job(&genes, 0x0102_0304_0506_0708, 2.5)]);
        assert_eq!(bytes.len(), JOB_BYTES);
        assert_eq!(JOB_BYTES, 155);
        assert_eq!(&bytes[..2], &[34, 0]);
        assert_eq!(&bytes[2..6], &[0x00, 0x00, 0x80, 0x3f]); // 1.0f32
        let g_end = 2 + GENOME_LEN * 4;
        assert_eq!(&bytes[g_end - 4..g_end], &[0, 0, 0, 0x80]); // −0
        assert_eq!(&bytes[g_end..g_end + 8], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&bytes[JOB_BYTES - 9..JOB_BYTES - 1], &2.5f64.to_le_bytes());
        assert_eq!(bytes[JOB_BYTES - 1], 0);
        let quiet = Job {
            quiet: true,
            ..job(&genes, 1, 2.5)
        };
        assert_eq!(encode_jobs(std::slice::from_ref(&quiet))[JOB_BYTES - 1], 1);
        assert_eq!(
            decode_jobs(&encode_jobs(std::slice::from_ref(&quiet))).unwrap(),
            vec![quiet]
        );
        let falls_only = Job {
            falls_only: true,
            ..job(&genes, 1, 2.5)
        };
        assert_eq!(
            encode_jobs(std::slice::from_ref(&falls_only))[JOB_BYTES - 1],
            2
        );
        let both = Job {
            quiet: true,
            ..falls_only.clone()
        };
        assert_eq!(encode_jobs(std::slice::from_ref(&both))[JOB_BYTES - 1], 3);
        assert_eq!(
            decode_jobs(&encode_jobs(&[falls_only.clone(), both.clone()])).unwrap(),
            vec![falls_only, both]
        );
    }

    #[test]
    fn closed_loop_jobs_carry_their_114_genes() {
        let mut genes = vec![0.25f32; crate::job::CLOSED_LOOP_LEN];
        genes[113] = -3.5;
        let jobs = [job(&genes, 9, 1.0), job(&[0.5; GENOME_LEN], 10, 2.0)];
        let bytes = encode_jobs(&jobs);
        assert_eq!(bytes.len(), job_bytes(114) + JOB_BYTES);
        assert_eq!(job_bytes(114), 475);
        assert_eq!(&bytes[..2], &[114, 0]);
        assert_eq!(decode_jobs(&bytes).unwrap(), jobs.to_vec());
    }

    #[test]
    fn nan_payloads_and_signed_zeros_survive() {
        let mut genes = [f32::from_bits(0x7fc0_1234); GENOME_LEN];
        genes[1] = -0.0;
        let j = job(&genes, u64::MAX, f64::from_bits(0x7ff8_0000_0000_0042));
        let back = decode_jobs(&encode_jobs(std::slice::from_ref(&j))).unwrap();
        let bits = |g: &[f32]| g.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back[0].genes), bits(&j.genes));
        assert_eq!(back[0].episode_s.to_bits(), j.episode_s.to_bits());
        let o = Outcome {
            fitness: f64::NEG_INFINITY,
            distance_m: -0.0,
            speed_mps: f64::from_bits(0x7ff8_0000_0000_0001),
            survived_s: 1e-300,
            heading_rad: -0.0,
            fell: true,
        };
        let back = decode_outcomes(&encode_outcomes(&[o])).unwrap()[0];
        for (a, b) in [
            (back.fitness, o.fitness),
            (back.distance_m, o.distance_m),
            (back.speed_mps, o.speed_mps),
            (back.survived_s, o.survived_s),
            (back.heading_rad, o.heading_rad),
        ] {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert!(back.fell);
    }

    #[test]
    fn truncated_messages_are_refused_not_a_panic() {
        let bytes = encode_jobs(&[
            job(&[0.5; GENOME_LEN], 1, 1.0),
            job(&[0.5; GENOME_LEN], 1, 1.0),
        ]);
        assert_eq!(decode_jobs(&[]).unwrap(), vec![]);
        assert_eq!(
            decode_jobs(&bytes[..JOB_BYTES + 3]),
            Err(WireError::Truncated {
                job: 1,
                need: JOB_BYTES,
                left: 3
            })
        );
        // One byte: not even a gene count.
        assert!(decode_jobs(&[7]).is_err());
        // A gene count larger than the message.
        let e = decode_jobs(&[0xff, 0xff, 0, 0]).unwrap_err();
        assert!(e.to_string().contains("job 0"), "{e}");
        let mut bad = bytes.clone();
        bad[2 * JOB_BYTES - 1] = 4;
        assert_eq!(decode_jobs(&bad), Err(WireError::Flag { job: 1, value: 4 }));
        bad[2 * JOB_BYTES - 1] = 0x83;
        let e = decode_jobs(&bad).unwrap_err();
        assert_eq!(
            e,
            WireError::Flag {
                job: 1,
                value: 0x83
            }
        );
        assert!(e.to_string().contains("0x83"), "{e}");
        assert!(decode_outcomes(&[0u8; OUTCOME_BYTES - 1]).is_err());
        let mut outcomes = [0u8; 2 * OUTCOME_BYTES];
        outcomes[OUTCOME_BYTES - 1] = FLAG_FELL;
        let ok = decode_outcomes(&outcomes).unwrap();
        assert_eq!((ok[0].fell, ok[1].fell), (true, false));
        outcomes[2 * OUTCOME_BYTES - 1] = 0x02;
        let e = decode_outcomes(&outcomes).unwrap_err();
        assert_eq!(
            e,
            WireError::OutcomeFlag {
                outcome: 1,
                value: 0x02
            }
        );
        assert!(e.to_string().contains("outcome 1"), "{e}");
        assert!(parse_result(1, &[1, 0]).is_err());
        assert!(parse_result(1, &[2, 0, 0, 0, 9]).is_err());
        assert_eq!(parse_result(1, &[2, 0, 0, 0]), Ok((2, vec![])));
        // A worker that says 0 threads still gets one job per batch.
        assert_eq!(parse_result(1, &[0, 0, 0, 0]), Ok((1, vec![])));
    }

    #[test]
    fn default_timeout_grows_with_the_work_per_thread() {
        assert_eq!(default_timeout(0.0, 1, 1), Duration::from_secs(120));
        assert_eq!(default_timeout(20.0, 4, 4), Duration::from_secs(120 + 600));
        assert_eq!(default_timeout(20.0, 5, 4), Duration::from_secs(120 + 1200));
        assert_eq!(default_timeout(1.0, 3, 0), Duration::from_secs(120 + 90));
    }

    proptest! {
        #[test]
        fn jobs_round_trip_bit_exact(
            genes in proptest::array::uniform32(any::<u32>()),
            tail in proptest::array::uniform2(any::<u32>()),
            seed in any::<u64>(),
            len_bits in any::<u64>(),
            n in 0usize..5,
        ) {
            let mut g = [0.0f32; GENOME_LEN];
            for (i, v) in g.iter_mut().enumerate() {
                *v = f32::from_bits(if i < 32 { genes[i] } else { tail[i - 32] });
            }
            let jobs: Vec<Job> = (0..n as u64)
                .map(|k| Job {
                    quiet: k % 2 == 1,
                    falls_only: k % 4 >= 2,
                    ..job(&g, seed ^ k, f64::from_bits(len_bits))
                })
                .collect();
            let back = decode_jobs(&encode_jobs(&jobs)).unwrap();
            prop_assert_eq!(back.len(), n);
            for (a, b) in back.iter().zip(&jobs) {
                let bits = |g: &[f32]| g.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(bits(&a.genes), bits(&b.genes));
                prop_assert_eq!(a.seed, b.seed);
                prop_assert_eq!(a.episode_s.to_bits(), b.episode_s.to_bits());
                prop_assert_eq!(a.quiet, b.quiet);
                prop_assert_eq!(a.falls_only, b.falls_only);
            }
        }

        #[test]
        fn outcomes_round_trip_bit_exact(
            v in proptest::array::uniform5(any::<u64>()),
            fell in any::<bool>(),
        ) {
            let o = Outcome {
                fitness: f64::from_bits(v[0]),
                distance_m: f64::from_bits(v[1]),
                speed_mps: f64::from_bits(v[2]),
                survived_s: f64::from_bits(v[3]),
                heading_rad: f64::from_bits(v[4]),
                fell,
            };
            let b = decode_outcomes(&encode_outcomes(&[o, o])).unwrap();
            prop_assert_eq!(b.len(), 2);
            prop_assert_eq!(b[1].fell, fell);
            prop_assert_eq!(
                [
                    b[1].fitness,
                    b[1].distance_m,
                    b[1].speed_mps,
                    b[1].survived_s,
                    b[1].heading_rad,
                ]
                .map(f64::to_bits),
                v
            );
        }
    }
}
