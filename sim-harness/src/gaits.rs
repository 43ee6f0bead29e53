//! Hand-made genomes for tests and benches. They are genomes like any other: the gait is
//! always the `controller` crate's oscillator.

use controller::{BIOLOID_19, GENOME_LEN, Genome};

/// Marching on the spot: the paper's initial oscillator (ω = 1.1, 0.7, −0.7, 1.1, about
/// 0.8 Hz, amplitude ≈ 0.83) drives hip pitch, knee and ankle pitch so that the foot stays
/// about parallel to the floor (ankle ≈ −(hip + knee)), the left leg half a period behind
/// the right, with a small hip and ankle roll sway. It bends the knees in turn without
/// walking anywhere; the convergence test and the bench use it as a fixed gait that loads
/// every leg servo.
pub fn marching() -> Genome {
    let mut g = [0.0f32; GENOME_LEN];
    g[..4].copy_from_slice(&controller::genome::PAPER_INITIAL_OMEGA);
    let mut set = |neuron: usize, w1: f32, w2: f32, theta: f32| {
        g[4 + 3 * neuron] = w1;
        g[4 + 3 * neuron + 1] = w2;
        g[4 + 3 * neuron + 2] = theta;
    };
    // Knee flexion tanh(0.2·a1 + 0.25) swings between about 0.08 and 0.39 rad; hip and
    // ankle pitch take half of it each, negated. Larger amplitudes fall over sideways
    // (nothing shifts the weight onto the stance leg): 0.15 and 0.3 fell within 2.5–7 s.
    set(4, 0.0, 0.08, 0.0); // hip roll sway
    set(5, -0.1, 0.0, -0.125); // hip pitch
    set(6, 0.2, 0.0, 0.25); // knee
    set(7, -0.1, 0.0, -0.125); // ankle pitch
    set(8, 0.0, -0.08, 0.0); // ankle roll against the hip roll
    match Genome::for_layout(g, &BIOLOID_19) {
        Ok(g) => g,
        // Every gene above is finite and within bounds.
        Err(_) => Genome::standing(),
    }
}
