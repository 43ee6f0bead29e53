//! The transfer matrix and the domain randomisation: deterministic, independent of the
//! thread count, reproducible from the seed. Short episodes (2 s) keep it fast.

use sim_harness::transfer::{Condition, nominal_config, run_matrix};
use sim_harness::{AbortThresholds, Randomization, gaits, run_episode};

fn rows() -> Vec<Condition> {
    let mut b2 = Condition::named("backlash 2 deg");
    b2.backlash_deg = Some(2.0);
    let mut half = Condition::named("half physics step");
    half.dt_scale = Some(0.5);
    let mut heavy = Condition::named("torso mass +15 %");
    heavy.torso_mass_scale = Some(1.15);
    heavy.supply_v = Some(10.5);
    vec![Condition::named("nominal"), b2, half, heavy]
}

fn matrix(threads: usize) -> sim_harness::TransferMatrix {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let g = gaits::marching();
    pool.install(|| {
        run_matrix(
            &g,
            &nominal_config(2.0),
            &rows(),
            &[3, 4, 5],
            &AbortThresholds::default(),
            || (),
        )
    })
    .unwrap()
}

#[test]
fn the_matrix_is_deterministic_and_independent_of_the_thread_count() {
    let one = matrix(1);
    let two = matrix(2);
    let again = matrix(2);
    assert_eq!(one.deterministic_bits(), two.deterministic_bits());
    assert_eq!(two.deterministic_bits(), again.deterministic_bits());
    assert_eq!(one.rows.len(), 4);
    for r in &one.rows {
        assert_eq!(r.seeds, 3);
        let seeds: Vec<u64> = r.episodes.iter().map(|e| e.seed).collect();
        assert_eq!(seeds, [3, 4, 5]);
    }
    // The rows really are different robots: each differs from the nominal in its metrics.
    let bits = |r: &sim_harness::transfer::TransferRow| -> Vec<u64> {
        r.episodes
            .iter()
            .flat_map(|e| e.metrics.deterministic_bits())
            .collect()
    };
    for r in &one.rows[1..] {
        assert_ne!(bits(r), bits(&one.rows[0]), "{}", r.condition.name);
    }
    // The half step ran twice the steps.
    let steps = |k: usize| one.rows[k].episodes[0].metrics.sim_steps;
    assert_eq!(steps(2), 2 * steps(0));
    // The nominal row retains all of its own speed (when it moves at all).
    let r0 = &one.rows[0];
    if r0.mean_speed_mps > 0.0 {
        assert_eq!(r0.speed_retained, 1.0);
    }
    let md = one.markdown();
    assert_eq!(md.lines().count(), 2 + 4, "{md}");
    assert!(md.contains("| backlash 2 deg |"), "{md}");
}

#[test]
fn a_randomised_episode_is_reproduced_from_its_seed() {
    let r = Randomization::wide();
    let g = gaits::marching();
    let nominal = nominal_config(2.0);
    let run = |seed| {
        run_episode(&g, &r.apply(&nominal, seed), seed)
            .unwrap()
            .deterministic_bits()
    };
    assert_eq!(run(21), run(21));
    assert_ne!(run(21), run(22));
}
