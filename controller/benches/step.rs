//! One controller step on the host: 2 oscillator tanh + 20 output tanh + 19 clamps.

use std::hint::black_box;

use controller::{BIOLOID_19, BioloidController, Genome};
use criterion::{Criterion, criterion_group, criterion_main};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

fn step(c: &mut Criterion) {
    let g = Genome::paper_initial(&mut ChaCha8Rng::seed_from_u64(1));
    let mut ctl = BioloidController::new(&g, &BIOLOID_19).unwrap();
    c.bench_function("controller_step_bioloid19", |b| {
        b.iter(|| black_box(ctl.step()[12]))
    });
}

criterion_group!(benches, step);
criterion_main!(benches);
