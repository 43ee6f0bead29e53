//! Closed loop: sensor inputs through the coupling weights. Open-loop genomes are
//! unchanged, bit for bit; the mirror-image robot gets the mirror-image gait.

use controller::{
    BIOLOID_19, BioloidController, Entrainment, Feedback, Genome, GenomeFile, GyroSum, MathBackend,
    OSCILLATOR_INPUTS, SENSOR_INPUTS, Sensors,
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
    for name in ["walker.json", "fast-walker-5.json"] {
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
    let base = committed("walker.json");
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
    let open = committed("walker.json");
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
    let only = committed("walker.json")
        .with_entrainment(*g.entrainment())
        .unwrap();
    assert!(only.is_closed_loop() && only.is_entrained());
    assert!(controller(&only).is_closed_loop());
    let mut open = controller(&committed("walker.json"));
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
