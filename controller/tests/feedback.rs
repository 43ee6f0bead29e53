//! Closed loop: sensor inputs through the coupling weights. Open-loop genomes are
//! unchanged, bit for bit; the mirror-image robot gets the mirror-image gait.

use controller::{
    BIOLOID_19, BioloidController, Entrainment, Feedback, Genome, GenomeFile, GyroSum, MathBackend,
    OSCILLATOR_INPUTS, SENSOR_INPUTS, Sensors, Steering,
};

/// A controller computing with libm, the backend the committed genomes were evolved with,
/// also in a build whose native backend is micromath.
fn controller(g: &Genome) -> BioloidController {
    BioloidController::with_backend_override(g, &BIOLOID_19, MathBackend::Libm).unwrap()
}

fn committed(name: &str) -> Genome {
    let path = format!("{}/../evolve/examples/{name}", env!("CARGO_MANIFEST_DIR"));
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    Genome::from_file_bytes(&bytes).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A varied, deterministic stream of readings: every channel moves, with both signs.
fn readings(t: u32) -> Sensors {
    let w = |k: u32| ((t.wrapping_mul(2_654_435_761).wrapping_add(k * 40_503)) >> 16) as i16;
    Sensors {
        gyro_raw: [w(1) / 8, w(2) / 8, w(3) / 8],
        accel_raw: [w(4) / 16, w(5) / 16, 16384 + w(6) / 64],
        foot_load_raw: [(w(7) as u16) % 2048, (w(8) as u16) % 2048],
        heading_setpoint_cdeg: w(9) / 4,
        // Every third update without a sum, the others with 9–11 samples.
        gyro_sum: GyroSum {
            sum_raw: [i32::from(w(10)), i32::from(w(11)), i32::from(w(12))],
            samples: [0, 9, 11][(t % 3) as usize],
        },
    }
}

#[test]
fn version_1_genomes_load_and_give_the_same_targets_bit_for_bit_whatever_the_sensors() {
    for name in ["walker-paper.json", "fast-walker-5.json"] {
        let g = committed(name);
        assert!(!g.is_closed_loop(), "{name}");
        assert_eq!(GenomeFile::emit(&g).len(), GenomeFile::LEN, "{name}");
        assert!(!g.to_json().contains("feedback"));
        let mut open = controller(&g);
        let mut closed = controller(&g);
        closed.set_gyro_bias_raw([12, -7, 3]);
        for t in 0..300 {
            let a = *open.step();
            let b = *closed.step_with(&readings(t));
            assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "{name} step {t}");
        }
    }
}

fn closed_loop_genome() -> Genome {
    let base = committed("walker-paper.json");
    let mut f = Feedback::NONE;
    for (j, row) in f.weights.iter_mut().enumerate() {
        for (k, w) in row.iter_mut().enumerate() {
            *w = ((j * SENSOR_INPUTS + k) as f32 * 0.37).sin() * 0.8;
        }
    }
    base.with_feedback(f).unwrap()
}

#[test]
fn zero_coupling_weights_give_exactly_the_open_loop_targets() {
    let g = closed_loop_genome();
    let zero = g.with_feedback(Feedback::NONE).unwrap();
    let open = committed("walker-paper.json");
    let mut a = controller(&open);
    let mut b = controller(&zero);
    let mut c = controller(&g);
    let mut differs = 0;
    for t in 0..200 {
        let x = *a.step();
        let y = *b.step_with(&readings(t));
        let z = *c.step_with(&readings(t));
        assert_eq!(x.map(f32::to_bits), y.map(f32::to_bits), "step {t}");
        differs += usize::from(x != z);
    }
    // The same genome with its coupling on does feel the sensors.
    assert!(differs > 190, "{differs}");
}

/// The closed-loop genome with its oscillator weighing the sensors too (version 3).
fn entrained_genome() -> Genome {
    let mut e = Entrainment::NONE;
    for (i, row) in e.weights.iter_mut().enumerate() {
        for (k, w) in row.iter_mut().enumerate() {
            *w = ((i * OSCILLATOR_INPUTS + k) as f32 * 0.61 + 0.3).cos() * 0.2;
        }
    }
    closed_loop_genome().with_entrainment(e).unwrap()
}

#[test]
fn zero_entrainment_weights_step_the_oscillator_exactly_as_the_open_loop() {
    let g = entrained_genome();
    let plain = closed_loop_genome();
    assert_eq!(g.with_entrainment(Entrainment::NONE).unwrap(), plain);
    let mut a = controller(&plain);
    let mut b = controller(&g);
    let mut differs = 0;
    for t in 0..200 {
        a.step_with(&readings(t));
        b.step_with(&readings(t));
        differs += usize::from(a.activation() != b.activation());
    }
    // With its entrainment on, the oscillator feels the sensors.
    assert!(differs > 190, "{differs}");
    // Entrainment alone makes a closed-loop genome, which reads its sensors.
    let only = committed("walker-paper.json")
        .with_entrainment(*g.entrainment())
        .unwrap();
    assert!(only.is_closed_loop() && only.is_entrained());
    assert!(controller(&only).is_closed_loop());
    let mut open = controller(&committed("walker-paper.json"));
    let mut c = controller(&only);
    let mut moved = 0;
    for t in 0..50 {
        let x = *open.step();
        let y = *c.step_with(&readings(t));
        moved += usize::from(x != y);
    }
    assert!(moved > 40, "{moved}");
}

#[test]
fn mirrored_inputs_give_mirrored_outputs() {
    mirrored_inputs_give_mirrored_outputs_for(closed_loop_genome());
}

#[test]
fn with_entrainment_mirrored_inputs_still_give_mirrored_outputs() {
    // The oscillator weighs only the inputs that change sign in the mirror, so the
    // mirror robot's oscillator stays at −a, bit for bit.
    mirrored_inputs_give_mirrored_outputs_for(entrained_genome());
}

fn mirrored_inputs_give_mirrored_outputs_for(g: Genome) {
    let mut right = controller(&g);
    let mut mirror = controller(&g);
    // The mirror robot: the oscillator half a period on (−a) and mirrored readings.
    let a = right.activation();
    mirror.set_activation([-a[0], -a[1]]);
    for t in 0..200 {
        let s = readings(t);
        right.step_with(&s);
        mirror.step_with(&s.mirrored());
        assert_eq!(
            right.outputs().map(f32::to_bits),
            mirror.left_outputs().map(f32::to_bits),
            "step {t}: the right side of the robot is the left side of its mirror image"
        );
        assert_eq!(
            right.left_outputs().map(f32::to_bits),
            mirror.outputs().map(f32::to_bits),
            "step {t}"
        );
        let (a, m) = (right.activation(), mirror.activation());
        assert_eq!(
            [-a[0], -a[1]].map(f32::to_bits),
            m.map(f32::to_bits),
            "step {t}"
        );
    }
}

/// The entrained genome with steering gates on every neuron too (version 4).
fn steered_genome() -> Genome {
    let mut s = Steering::NONE;
    for (j, row) in s.gates.iter_mut().enumerate() {
        for (l, g) in row.iter_mut().enumerate() {
            *g = ((2 * j + l) as f32 * 0.83 + 0.1).sin() * 0.4;
        }
    }
    entrained_genome().with_steering(s).unwrap()
}

#[test]
fn with_steering_gates_mirrored_inputs_still_give_mirrored_outputs() {
    mirrored_inputs_give_mirrored_outputs_for(steered_genome());
}

#[test]
fn zero_steering_gates_change_nothing_and_a_gate_scales_the_swing_with_the_error() {
    let g = steered_genome();
    let plain = entrained_genome();
    assert_eq!(g.with_steering(Steering::NONE).unwrap(), plain);
    assert!(g.is_steered() && g.is_closed_loop() && !plain.is_steered());
    // Without gates: the targets of the entrained genome, bit for bit.
    let mut a = controller(&plain);
    let mut b = controller(&g.with_steering(Steering::NONE).unwrap());
    let mut c = controller(&g);
    let mut differs = 0;
    for t in 0..200 {
        let x = *a.step_with(&readings(t));
        let y = *b.step_with(&readings(t));
        let z = *c.step_with(&readings(t));
        assert_eq!(x.map(f32::to_bits), y.map(f32::to_bits), "step {t}");
        differs += usize::from(x != z);
    }
    assert!(differs > 190, "{differs}");
    // A gate alone, on an open-loop gait: with no heading error (setpoint 0, not
    // turning) the targets are the open loop's; with an error the gated neuron's sum
    // gains e·(g1·a1 + g2·a2) on both sides, so the right copy swings wider and the left
    // narrower (or the other way), which turns the walk.
    let open = committed("walker-paper.json");
    let mut gate = Steering::NONE;
    gate.gates[3] = [0.2, 0.0];
    let steered = open.with_steering(gate).unwrap();
    assert!(steered.is_closed_loop() && !steered.is_entrained());
    let mut o = controller(&open);
    let mut level = controller(&steered);
    let mut turn = controller(&steered);
    let left_turn = Sensors {
        heading_setpoint_cdeg: 4500,
        ..Sensors::LEVEL
    };
    let e = core::f32::consts::FRAC_PI_4;
    let [w1, w2, theta] = open.neuron(3).unwrap();
    for t in 0..100 {
        let x = *o.step();
        let y = *level.step_with(&Sensors::LEVEL);
        assert_eq!(x.map(f32::to_bits), y.map(f32::to_bits), "step {t}");
        turn.step_with(&left_turn);
        let [a1, a2] = turn.activation();
        assert_eq!(turn.inputs()[7], e);
        let added = e * (0.2 * a1 + 0.0 * a2);
        let right = libm::tanhf(w1 * a1 + w2 * a2 + theta + added);
        let left = libm::tanhf(-w1 * a1 - w2 * a2 + theta + added);
        assert_eq!(turn.outputs()[3].to_bits(), right.to_bits(), "step {t}");
        assert_eq!(turn.left_outputs()[3].to_bits(), left.to_bits(), "step {t}");
        // The other neurons do not feel it.
        assert_eq!(
            turn.outputs()[2].to_bits(),
            o.outputs()[2].to_bits(),
            "step {t}"
        );
    }
}

#[test]
fn steered_genomes_round_trip_as_version_4_and_name_their_gates() {
    let g = steered_genome();
    let bin = GenomeFile::emit(&g);
    assert_eq!(bin.len(), GenomeFile::LEN_V4);
    assert_eq!(u16::from_le_bytes([bin[4], bin[5]]), GenomeFile::VERSION_V4);
    assert_eq!(Genome::from_file_bytes(&bin).unwrap(), g);
    // Gates alone are still version 4, with the coupling and entrainment zeros.
    let only = committed("walker-paper.json")
        .with_steering(*g.steering())
        .unwrap();
    let only_bin = GenomeFile::emit(&only);
    assert_eq!(only_bin.len(), GenomeFile::LEN_V4);
    assert_eq!(GenomeFile::parse(&only_bin).unwrap(), only);
    let json = g.to_json();
    assert!(
        json.contains("\"version\": 4") && json.contains("\"steering\""),
        "{json}"
    );
    assert_eq!(Genome::from_json(&json).unwrap(), g);
    // The version and the keys must agree.
    let as_v3 = json.replace("\"version\": 4", "\"version\": 3");
    let err = Genome::from_json(&as_v3).unwrap_err().to_string();
    assert!(err.contains("steering"), "{err}");
    let v4_without = entrained_genome()
        .to_json()
        .replace("\"version\": 3", "\"version\": 4");
    let err = Genome::from_json(&v4_without).unwrap_err().to_string();
    assert!(err.contains("steering"), "{err}");
    // A flipped bit in the gates is caught by the CRC; a short file is truncated.
    let mut bad = bin;
    bad[GenomeFile::LEN_V4 - 10] ^= 0x40;
    assert!(matches!(
        GenomeFile::parse(&bad),
        Err(controller::GenomeFileError::BadCrc { .. })
    ));
    assert!(matches!(
        GenomeFile::parse(&bin[..GenomeFile::LEN_V4 - 1]),
        Err(controller::GenomeFileError::Truncated { .. })
    ));
    // A bad gate is named by its gene.
    let mut s = *g.steering();
    s.gates[3][0] = f32::INFINITY;
    let err = g.with_steering(s).unwrap_err().to_string();
    assert!(err.contains("gene 130 (s3_a1)"), "{err}");
}

#[test]
fn closed_loop_genomes_round_trip_through_both_file_forms() {
    let g = closed_loop_genome();
    let bin = GenomeFile::emit(&g);
    assert_eq!(bin.len(), GenomeFile::LEN_V2);
    assert_eq!(Genome::from_file_bytes(&bin).unwrap(), g);
    assert_eq!(Genome::from_json(&g.to_json()).unwrap(), g);
    let e = entrained_genome();
    let bin = GenomeFile::emit(&e);
    assert_eq!(bin.len(), GenomeFile::LEN_V3);
    assert_eq!(Genome::from_file_bytes(&bin).unwrap(), e);
    let json = e.to_json();
    assert!(
        json.contains("\"version\": 3") && json.contains("entrainment"),
        "{json}"
    );
    assert_eq!(Genome::from_json(&json).unwrap(), e);
    // A version 2 document cannot carry entrainment weights, nor a version 3 lack them.
    let as_v2 = json.replace("\"version\": 3", "\"version\": 2");
    let err = Genome::from_json(&as_v2).unwrap_err().to_string();
    assert!(err.contains("entrainment"), "{err}");
    let v3_without = g.to_json().replace("\"version\": 2", "\"version\": 3");
    let err = Genome::from_json(&v3_without).unwrap_err().to_string();
    assert!(err.contains("entrainment"), "{err}");
    // A bad weight is named by its gene.
    let mut bad = *e.entrainment();
    bad.weights[1][2] = f32::NAN;
    let err = e.with_entrainment(bad).unwrap_err().to_string();
    assert!(err.contains("gene 121 (e1_tilt_roll)"), "{err}");
}

#[test]
fn the_heading_is_integrated_from_the_yaw_rate() {
    let g = closed_loop_genome();
    let mut c = controller(&g);
    c.set_gyro_bias_raw([0, 0, 131]);
    // 131 LSB per °/s over the bias: 10 °/s for the 30 periods after the first update
    // (which starts the attitude) is 30°.
    let turning = Sensors {
        gyro_raw: [0, 0, 131 * 11],
        ..Sensors::LEVEL
    };
    for _ in 0..31 {
        c.step_with(&turning);
    }
    let deg = c.yaw_rad().to_degrees();
    assert!((deg - 30.0).abs() < 1e-3, "{deg}");
    // Heading error: the setpoint (0) less the yaw.
    assert!((c.inputs()[7].to_degrees() + 30.0).abs() < 1e-3);
    c.reset();
    assert_eq!(c.yaw_rad(), 0.0);
}

#[test]
fn with_a_sum_the_heading_is_the_integral_of_the_mean_of_the_samples() {
    let g = closed_loop_genome();
    let mut c = controller(&g);
    c.set_gyro_bias_raw([0, 0, 131]);
    // The latest reading says 0 °/s over the bias, but the period's ten samples had a
    // mean of 20 °/s over it (an impact between two updates): 30 periods are 60°.
    let kicked = Sensors {
        gyro_raw: [0, 0, 131],
        gyro_sum: GyroSum {
            sum_raw: [0, 0, 131 * 21 * 10],
            samples: 10,
        },
        ..Sensors::LEVEL
    };
    for _ in 0..31 {
        c.step_with(&kicked);
    }
    let deg = c.yaw_rad().to_degrees();
    assert!((deg - 60.0).abs() < 1e-3, "{deg}");
    // The mean, not the sum: 11 samples of the same rate integrate to the same heading.
    let mut d = controller(&g);
    d.set_gyro_bias_raw([0, 0, 131]);
    let eleven = Sensors {
        gyro_sum: GyroSum {
            sum_raw: [0, 0, 131 * 21 * 11],
            samples: 11,
        },
        ..kicked
    };
    for _ in 0..31 {
        d.step_with(&eleven);
    }
    assert_eq!(d.yaw_rad().to_bits(), c.yaw_rad().to_bits());
    // Without samples the one reading stands for the period: it says 0 °/s.
    let mut e = controller(&g);
    e.set_gyro_bias_raw([0, 0, 131]);
    for _ in 0..31 {
        e.step_with(&Sensors {
            gyro_sum: GyroSum::NONE,
            ..kicked
        });
    }
    assert_eq!(e.yaw_rad(), 0.0);
}
