//! What the search hands a backend and gets back: evaluation sits behind a trait
//! ([`Evaluator`]), so a cluster backend can be added without touching the search: the
//! search hands out [`Job`]s (one episode each) and gets [`Outcome`]s back in the same
//! order.
//!
//! Every job carries its own seed, derived from (run seed, generation, genome index,
//! episode index) by [`derive_seed`], so a result never depends on which thread, process
//! or node ran it, nor in which order.

use controller::{BIOLOID_19, Entrainment, Feedback, GENOME_LEN, Genome, Steering};
use serde::{Deserialize, Serialize};

use crate::mpi_error::MpiError;

/// One episode to run.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// The genes of the genome: the 34 open-loop genes, then, for a closed-loop search
    /// (`search.feedback`), the 80 sensor-coupling weights ([`genome_of`]).
    pub genes: Vec<f32>,
    /// The episode's noise seed.
    pub seed: u64,
    /// Simulated seconds.
    pub episode_s: f64,
    /// Run the episode without noise, whatever the problem's noise level (the noise-free
    /// first generations, `fitness.quiet_generations`).
    pub quiet: bool,
    /// The episode ends at a fall only, not where the robot leaves the path (the final
    /// choice's episodes, `select.falls_only`).
    pub falls_only: bool,
}

/// What one episode gave.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// The fitness (larger is better): for walking, min(Δy right foot, Δy left foot), m.
    pub fitness: f64,
    /// Distance walked, m.
    pub distance_m: f64,
    /// Mean speed, m/s.
    pub speed_mps: f64,
    /// Simulated seconds before the episode ended.
    pub survived_s: f64,
    /// Torso heading at the end against the walking direction, rad (0 for test functions).
    #[serde(default)]
    pub heading_rad: f64,
    /// The episode ended in a fall (torso too low or tilted), or in a simulation gone
    /// numerically unstable, which counts as one: not at the end of its time, nor at the
    /// path's edge (false for test functions).
    #[serde(default)]
    pub fell: bool,
}

/// Why an evaluation failed as a whole (a bad genome is not an error: it scores badly).
#[derive(Debug, Clone, PartialEq)]
pub enum EvalError {
    /// The simulator refused a job's episode: its configuration is out of range.
    Sim(sim_harness::SimError),
    /// The local backend could not start its worker threads; rayon's reason (its error
    /// type is opaque, so only its text is kept).
    Threads(String),
    /// A backend returned a different number of outcomes than it was given jobs.
    Count {
        /// Jobs given.
        jobs: usize,
        /// Outcomes returned.
        outcomes: usize,
    },
    /// The MPI backend failed: a worker lost, a protocol error, a bad batch, or a worker's
    /// own report (which crosses the wire as text, [`MpiError::Worker`]).
    Mpi(MpiError),
}

impl std::fmt::Display for EvalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EvalError::Sim(e) => write!(f, "evaluation failed: {e}"),
            EvalError::Threads(m) => {
                write!(f, "evaluation failed: cannot start worker threads: {m}")
            }
            EvalError::Count { jobs, outcomes } => write!(
                f,
                "evaluation failed: the backend returned {outcomes} outcomes for {jobs} jobs"
            ),
            EvalError::Mpi(e) => write!(f, "evaluation failed: {e}"),
        }
    }
}

impl std::error::Error for EvalError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            EvalError::Sim(e) => Some(e),
            _ => None,
        }
    }
}

/// An evaluator backend.
pub trait Evaluator {
    /// Runs every job and returns their outcomes in the same order.
    fn evaluate(&self, jobs: &[Job]) -> Result<Vec<Outcome>, EvalError>;
}

/// Genes of a closed-loop search: the 34 open-loop genes, then the 80 sensor-coupling
/// weights neuron by neuron ([`Feedback::flat`]).
pub const CLOSED_LOOP_LEN: usize = GENOME_LEN + Feedback::LEN;

/// Genes of a search with entrainment (`search.entrainment`): the closed-loop genes, then
/// the 10 weights from the sensors into the oscillator ([`Entrainment::flat`]).
pub const ENTRAINED_LEN: usize = CLOSED_LOOP_LEN + Entrainment::LEN;

/// Genes of a search with steering gates (`search.steering`) but no entrainment: the
/// closed-loop genes, then the 20 gates ([`Steering::flat`]).
pub const STEERED_LEN: usize = CLOSED_LOOP_LEN + Steering::LEN;

/// Genes of a search with entrainment and steering gates: the entrained genes, then the
/// 20 gates.
pub const ENTRAINED_STEERED_LEN: usize = ENTRAINED_LEN + Steering::LEN;

/// Which blocks of weights a search vector of some length holds, after the 34 genes, in
/// this order: coupling, entrainment, steering gates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GeneBlocks {
    /// The 80 coupling weights.
    pub feedback: bool,
    /// The 10 entrainment weights.
    pub entrainment: bool,
    /// The 20 steering gates.
    pub steering: bool,
}

/// What a block of search genes is, for its initial spread ([`GeneBlocks::kind`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GeneKind {
    /// One of the 4 oscillator weights.
    Oscillator,
    /// A neuron gene (w_j1, w_j2, θ_j).
    Neuron,
    /// A sensor-coupling weight.
    Feedback,
    /// An entrainment weight.
    Entrainment,
    /// A steering gate.
    Steering,
}

impl GeneBlocks {
    /// The blocks of a vector of `len` genes: 34, [`CLOSED_LOOP_LEN`], [`ENTRAINED_LEN`],
    /// [`STEERED_LEN`] or [`ENTRAINED_STEERED_LEN`]; `None` for another length.
    pub fn of_len(len: usize) -> Option<GeneBlocks> {
        let b = |feedback, entrainment, steering| GeneBlocks {
            feedback,
            entrainment,
            steering,
        };
        match len {
            GENOME_LEN => Some(b(false, false, false)),
            CLOSED_LOOP_LEN => Some(b(true, false, false)),
            ENTRAINED_LEN => Some(b(true, true, false)),
            STEERED_LEN => Some(b(true, false, true)),
            ENTRAINED_STEERED_LEN => Some(b(true, true, true)),
            _ => None,
        }
    }

    /// The number of genes these blocks make.
    pub fn gene_count(&self) -> usize {
        GENOME_LEN
            + usize::from(self.feedback) * Feedback::LEN
            + usize::from(self.entrainment) * Entrainment::LEN
            + usize::from(self.steering) * Steering::LEN
    }

    /// What gene `k` of such a vector is (`None` past the end).
    pub fn kind(&self, k: usize) -> Option<GeneKind> {
        if k < 4 {
            return Some(GeneKind::Oscillator);
        }
        if k < GENOME_LEN {
            return Some(GeneKind::Neuron);
        }
        let mut at = GENOME_LEN;
        for (on, len, kind) in [
            (self.feedback, Feedback::LEN, GeneKind::Feedback),
            (self.entrainment, Entrainment::LEN, GeneKind::Entrainment),
            (self.steering, Steering::LEN, GeneKind::Steering),
        ] {
            if on {
                if k < at + len {
                    return Some(kind);
                }
                at += len;
            }
        }
        None
    }
}

/// The genes as a Bioloid genome (native backend, 10 Hz): 34 genes make an open-loop
/// genome, longer vectors add the blocks [`GeneBlocks::of_len`] names. `None` for another
/// count or invalid genes.
pub fn genome_of(genes: &[f32]) -> Option<Genome> {
    let blocks = GeneBlocks::of_len(genes.len())?;
    let open: [f32; GENOME_LEN] = genes.get(..GENOME_LEN)?.try_into().ok()?;
    let mut genome = Genome::for_layout(open, &BIOLOID_19).ok()?;
    let mut at = GENOME_LEN;
    if blocks.feedback {
        let flat: &[f32; Feedback::LEN] = genes.get(at..at + Feedback::LEN)?.try_into().ok()?;
        genome = genome.with_feedback(Feedback::from_flat(flat)).ok()?;
        at += Feedback::LEN;
    }
    if blocks.entrainment {
        let flat: &[f32; Entrainment::LEN] =
            genes.get(at..at + Entrainment::LEN)?.try_into().ok()?;
        genome = genome.with_entrainment(Entrainment::from_flat(flat)).ok()?;
        at += Entrainment::LEN;
    }
    if blocks.steering {
        let flat: &[f32; Steering::LEN] = genes.get(at..at + Steering::LEN)?.try_into().ok()?;
        genome = genome.with_steering(Steering::from_flat(flat)).ok()?;
    }
    Some(genome)
}

/// The search genes of a genome for a vector of `count` genes
/// ([`crate::config::SearchConfig::genes`]): its 34 genes, then the blocks of
/// [`GeneBlocks::of_len`] (zeros where the genome has none: the open loop). A count of
/// no known layout gives the 34 genes, its coupling, entrainment and steering weights, cut
/// to `count`.
pub fn genes_of(genome: &Genome, count: usize) -> Vec<f32> {
    let blocks = GeneBlocks::of_len(count).unwrap_or(GeneBlocks {
        feedback: true,
        entrainment: true,
        steering: true,
    });
    let mut genes = genome.genes().to_vec();
    if blocks.feedback {
        genes.extend_from_slice(&genome.feedback().flat());
    }
    if blocks.entrainment {
        genes.extend_from_slice(&genome.entrainment().flat());
    }
    if blocks.steering {
        genes.extend_from_slice(&genome.steering().flat());
    }
    genes.truncate(count);
    genes
}

/// The seed of episode `k` of genome `index` in `generation`: SplitMix64 over the four
/// numbers, so neighbouring indices give unrelated seeds.
pub fn derive_seed(run_seed: u64, generation: u64, index: u64, k: u64) -> u64 {
    let mut h = splitmix64(run_seed);
    for x in [generation, index, k] {
        h = finalise(h ^ x.wrapping_add(GOLDEN));
    }
    h
}

/// SplitMix64's increment, the golden ratio.
const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

/// SplitMix64's finaliser.
fn finalise(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// One SplitMix64 step from state `z`: the increment, then the finaliser.
pub(crate) fn splitmix64(z: u64) -> u64 {
    finalise(z.wrapping_add(GOLDEN))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn genes_make_open_and_closed_loop_genomes() {
        let walker = Genome::from_json(include_str!("../examples/walker-paper.json")).unwrap();
        let open = genes_of(&walker, GENOME_LEN);
        assert_eq!(genome_of(&open), Some(walker));
        let mut closed = genes_of(&walker, CLOSED_LOOP_LEN);
        assert_eq!(closed.len(), CLOSED_LOOP_LEN);
        // Zero coupling is the open-loop genome itself.
        assert_eq!(genome_of(&closed), Some(walker));
        closed[GENOME_LEN + 8 * 3 + 5] = 0.25;
        let g = genome_of(&closed).unwrap();
        assert!(g.is_closed_loop());
        assert_eq!(g.feedback().weights[3][5], 0.25);
        assert_eq!(genes_of(&g, CLOSED_LOOP_LEN), closed);
        let mut entrained = genes_of(&g, ENTRAINED_LEN);
        assert_eq!(entrained.len(), ENTRAINED_LEN);
        assert_eq!(
            genome_of(&entrained),
            Some(g),
            "zero entrainment: the closed loop"
        );
        entrained[CLOSED_LOOP_LEN + 7] = -0.5;
        let e = genome_of(&entrained).unwrap();
        assert!(e.is_entrained());
        assert_eq!(e.entrainment().weights[1][2], -0.5);
        assert_eq!(e.feedback(), g.feedback());
        assert_eq!(genes_of(&e, ENTRAINED_LEN), entrained);
        assert_eq!(genome_of(&closed[..40]), None);
        closed[GENOME_LEN] = f32::NAN;
        assert_eq!(genome_of(&closed), None);
    }

    #[test]
    fn steering_gates_come_after_the_coupling_or_the_entrainment() {
        let walker = Genome::from_json(include_str!("../examples/walker-feedback.json")).unwrap();
        for len in [STEERED_LEN, ENTRAINED_STEERED_LEN] {
            let blocks = GeneBlocks::of_len(len).unwrap();
            assert_eq!(blocks.gene_count(), len);
            let mut genes = genes_of(&walker, len);
            assert_eq!(genes.len(), len);
            assert_eq!(
                genome_of(&genes),
                Some(walker),
                "zero gates: the genome itself"
            );
            // The last gene is neuron 9's gate on a2, whatever blocks come before.
            assert_eq!(blocks.kind(len - 1), Some(GeneKind::Steering));
            assert_eq!(
                blocks.kind(len - Steering::LEN - 1),
                Some(if len == STEERED_LEN {
                    GeneKind::Feedback
                } else {
                    GeneKind::Entrainment
                })
            );
            assert_eq!(blocks.kind(len), None);
            // Neuron 3's gate on a2, whatever blocks come before.
            genes[len - Steering::LEN + 7] = 0.05;
            let g = genome_of(&genes).unwrap();
            assert!(g.is_steered());
            assert_eq!(g.steering().gates[3], [walker.steering().gates[3][0], 0.05]);
            assert_eq!(g.feedback(), walker.feedback());
            assert_eq!(genes_of(&g, len), genes);
        }
        let b = GeneBlocks::of_len(CLOSED_LOOP_LEN).unwrap();
        assert_eq!(
            [0, 4, GENOME_LEN].map(|k| b.kind(k)),
            [
                Some(GeneKind::Oscillator),
                Some(GeneKind::Neuron),
                Some(GeneKind::Feedback)
            ]
        );
        assert_eq!(GeneBlocks::of_len(GENOME_LEN + 1), None);
    }

    #[test]
    fn seeds_differ_in_every_coordinate_and_are_stable() {
        let s = derive_seed(1, 2, 3, 4);
        assert_eq!(s, derive_seed(1, 2, 3, 4));
        for other in [
            derive_seed(2, 2, 3, 4),
            derive_seed(1, 3, 3, 4),
            derive_seed(1, 2, 4, 4),
            derive_seed(1, 2, 3, 5),
            derive_seed(1, 3, 2, 4),
        ] {
            assert_ne!(s, other);
        }
    }
}
