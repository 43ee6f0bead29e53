//! Sensor feedback: what the robot feels, in the raw integer units its hardware reports,
//! and the one conversion of those readings into the controller's inputs.
//!
//! The readings come from an MPU-6050 on the torso (gyro and accelerometer registers) and
//! from the two ankle-pitch servos' Present Load registers. The conversion to f32 lives
//! here, and only here, so that the same readings give the same joint targets bit for bit
//! on x86-64 and on Cortex-M: it uses integer arithmetic, IEEE-754 single-precision
//! operations and `libm` (a pure-Rust port of musl's libm), never the platform's math.
//!
//! # The inputs
//! [`SENSOR_INPUTS`] = 8 values, in this order (the index is the gene's column in
//! [`Feedback`]):
//!
//! | # | input | unit | from |
//! |---|---|---|---|
//! | 0 | roll rate | rad/s | gyro X |
//! | 1 | pitch rate | rad/s | gyro Y |
//! | 2 | yaw rate | rad/s | gyro Z |
//! | 3 | tilt, roll | rad | `atan2(a_y, a_z)` |
//! | 4 | tilt, pitch | rad | `atan2(−a_x, √(a_y² + a_z²))` |
//! | 5 | left foot load | fraction of full scale, signed | left ankle pitch Present Load |
//! | 6 | right foot load | fraction of full scale, signed | right ankle pitch Present Load |
//! | 7 | heading error | rad, in (−π, π] | setpoint − integrated yaw rate |
//!
//! Axes are the robot frame of [`crate::layout`]: x forward, y left, z up; the IMU is
//! mounted with its axes on the robot's. Rates are gyro readings minus the bias measured
//! at start-up ([`crate::Controller::set_gyro_bias_raw`]).
//!
//! # Mirroring (the sagittal symmetry)
//! The left side of the robot sees the mirror image of what the right side sees, so the
//! left copy of each output neuron is driven by [`mirrored`] inputs. Mirroring the robot
//! through its sagittal plane (y → −y) turns an angular rate, an axial vector, into
//! (−ω_x, ω_y, −ω_z) and the acceleration into (a_x, −a_y, a_z). So roll rate, yaw rate,
//! roll tilt and the heading error change sign; pitch rate and pitch tilt do not; and the
//! two feet swap. Together with the negated oscillator state of the left side, the left
//! neuron under inputs `s` computes exactly what the right neuron computes under the
//! mirrored situation (test `mirrored_inputs_give_mirrored_outputs`).

/// Number of sensor inputs each output neuron can weigh.
pub const SENSOR_INPUTS: usize = 8;

/// The names of the inputs, in order.
pub const INPUT_NAMES: [&str; SENSOR_INPUTS] = [
    "roll_rate",
    "pitch_rate",
    "yaw_rate",
    "tilt_roll",
    "tilt_pitch",
    "load_left",
    "load_right",
    "heading_error",
];

/// Gyro sensitivity at the ±250 °/s full scale (FS_SEL = 0), LSB per °/s
/// (MPU-6050 product specification, section 6.1).
pub const GYRO_LSB_PER_DPS: f32 = 131.0;

/// Accelerometer sensitivity at the ±2 g full scale (AFS_SEL = 0), LSB per g
/// (MPU-6050 product specification, section 6.2).
pub const ACCEL_LSB_PER_G: i16 = 16384;

/// Present Load magnitude at full scale: bits 0–9 of registers 40–41, "about 0.1 % of
/// maximum torque" per unit (ROBOTIS AX-12A e-manual).
pub const LOAD_FULL_SCALE_RAW: u16 = 1023;

/// Bit 10 of Present Load: set for a clockwise load (AX-12A e-manual).
pub const LOAD_DIRECTION_CW: u16 = 1 << 10;

/// One set of readings, in raw integer units as they come from the hardware.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Sensors {
    /// GYRO_XOUT, GYRO_YOUT, GYRO_ZOUT (roll, pitch, yaw rate), LSB at ±250 °/s.
    pub gyro_raw: [i16; 3],
    /// ACCEL_XOUT, ACCEL_YOUT, ACCEL_ZOUT, LSB at ±2 g.
    pub accel_raw: [i16; 3],
    /// Present Load of the left and the right ankle-pitch servo, as read from registers
    /// 40–41 (0–1023 CCW, 1024–2047 CW). Values above 2047 are garbage from the bus and
    /// read as zero load.
    pub foot_load_raw: [u16; 2],
    /// The heading to walk, centidegrees, counterclockwise seen from above; 0 is the
    /// heading at start-up. Not a sensor but a command, carried here so that everything
    /// that changes the targets is one value that can be recorded and replayed.
    pub heading_setpoint_cdeg: i16,
}

impl Sensors {
    /// A robot standing still and level, feet unloaded, heading 0: the inputs of an
    /// open-loop run.
    pub const LEVEL: Sensors = Sensors {
        gyro_raw: [0; 3],
        accel_raw: [0, 0, ACCEL_LSB_PER_G],
        foot_load_raw: [0; 2],
        heading_setpoint_cdeg: 0,
    };
}

impl Sensors {
    /// The readings of the mirror-image robot (through its sagittal plane, y → −y): gyro
    /// X and Z and accelerometer Y negated, the feet swapped, the heading setpoint
    /// negated. Negation saturates at `i16::MIN`.
    pub fn mirrored(&self) -> Sensors {
        let [gx, gy, gz] = self.gyro_raw;
        let [ax, ay, az] = self.accel_raw;
        let [left, right] = self.foot_load_raw;
        Sensors {
            gyro_raw: [gx.saturating_neg(), gy, gz.saturating_neg()],
            accel_raw: [ax, ay.saturating_neg(), az],
            foot_load_raw: [right, left],
            heading_setpoint_cdeg: self.heading_setpoint_cdeg.saturating_neg(),
        }
    }
}

impl Default for Sensors {
    fn default() -> Self {
        Sensors::LEVEL
    }
}

const DEG_TO_RAD: f32 = core::f32::consts::PI / 180.0;

/// A gyro reading less its bias, in rad/s. The difference is taken in i32, so no reading
/// or bias overflows.
pub fn gyro_rad_s(raw: i16, bias_raw: i16) -> f32 {
    let counts = i32::from(raw) - i32::from(bias_raw);
    counts as f32 / GYRO_LSB_PER_DPS * DEG_TO_RAD
}

/// A Present Load reading as a signed fraction of full scale: + for a counterclockwise
/// load, − for a clockwise one; 0 for a value outside the register's range.
pub fn load_fraction(raw: u16) -> f32 {
    if raw > (LOAD_DIRECTION_CW | LOAD_FULL_SCALE_RAW) {
        return 0.0;
    }
    let magnitude = f32::from(raw & LOAD_FULL_SCALE_RAW) / f32::from(LOAD_FULL_SCALE_RAW);
    if raw & LOAD_DIRECTION_CW != 0 {
        -magnitude
    } else {
        magnitude
    }
}

/// Torso tilt `(roll, pitch)` in radians from an accelerometer reading: the direction of
/// gravity, valid while the torso does not accelerate much. Level gives (0, 0).
pub fn tilt_rad(accel_raw: [i16; 3]) -> (f32, f32) {
    let [ax, ay, az] = accel_raw.map(f32::from);
    let roll = libm::atan2f(ay, az);
    let pitch = libm::atan2f(-ax, libm::sqrtf(ay * ay + az * az));
    (roll, pitch)
}

/// `x` wrapped into (−π, π].
pub fn wrap_pi(x: f32) -> f32 {
    use core::f32::consts::PI;
    if !x.is_finite() {
        return 0.0;
    }
    let r = libm::remainderf(x, 2.0 * PI);
    if r <= -PI { r + 2.0 * PI } else { r }
}

/// The heading setpoint in radians.
pub fn heading_setpoint_rad(cdeg: i16) -> f32 {
    f32::from(cdeg) / 100.0 * DEG_TO_RAD
}

/// The inputs of `sensors` as the controller weighs them (the table in the module docs),
/// for a gyro bias and a yaw integrated so far.
pub fn inputs(sensors: &Sensors, gyro_bias_raw: [i16; 3], yaw_rad: f32) -> [f32; SENSOR_INPUTS] {
    let [gx, gy, gz] = sensors.gyro_raw;
    let [bx, by, bz] = gyro_bias_raw;
    let (tilt_roll, tilt_pitch) = tilt_rad(sensors.accel_raw);
    [
        gyro_rad_s(gx, bx),
        gyro_rad_s(gy, by),
        gyro_rad_s(gz, bz),
        tilt_roll,
        tilt_pitch,
        load_fraction(sensors.foot_load_raw[0]),
        load_fraction(sensors.foot_load_raw[1]),
        wrap_pi(heading_setpoint_rad(sensors.heading_setpoint_cdeg) - yaw_rad),
    ]
}

/// The inputs the left side sees: the mirror image through the sagittal plane (see the
/// module docs). Exact: only negations and a swap, so mirroring twice is the identity,
/// bit for bit.
pub fn mirrored(x: &[f32; SENSOR_INPUTS]) -> [f32; SENSOR_INPUTS] {
    [-x[0], x[1], -x[2], -x[3], x[4], x[6], x[5], -x[7]]
}

/// The evolvable coupling from the sensor inputs to the 10 output neurons:
/// `weights[j][k]` is what neuron j adds to its sum per unit of input k.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feedback {
    /// `weights[neuron][input]`.
    pub weights: [[f32; SENSOR_INPUTS]; crate::NUM_NEURONS],
}

impl Feedback {
    /// No coupling: the open-loop gait.
    pub const NONE: Feedback = Feedback {
        weights: [[0.0; SENSOR_INPUTS]; crate::NUM_NEURONS],
    };

    /// Number of coupling genes.
    pub const LEN: usize = SENSOR_INPUTS * crate::NUM_NEURONS;

    /// Whether any weight is not zero (a closed-loop genome). `-0.0` counts as zero.
    pub fn is_active(&self) -> bool {
        weights::any_nonzero(&self.weights)
    }

    /// The weights flattened neuron by neuron: `[c0_0 .. c0_7, c1_0, ..]`.
    pub fn flat(&self) -> [f32; Feedback::LEN] {
        let mut out = [0.0; Feedback::LEN];
        weights::flatten(&self.weights, &mut out);
        out
    }

    /// The inverse of [`Feedback::flat`].
    pub fn from_flat(flat: &[f32; Feedback::LEN]) -> Feedback {
        let mut f = Feedback::NONE;
        weights::unflatten(flat, &mut f.weights);
        f
    }

    /// What neuron `j` adds to its sum for `inputs`, summed in input order.
    pub fn drive(&self, j: usize, inputs: &[f32; SENSOR_INPUTS]) -> f32 {
        weights::drive(&self.weights, j, inputs)
    }
}

/// What the two weight tables ([`Feedback`], [`Entrainment`]) do alike, on rows of `C`.
mod weights {
    pub(super) fn any_nonzero<const C: usize>(rows: &[[f32; C]]) -> bool {
        rows.iter().flatten().any(|w| *w != 0.0)
    }

    pub(super) fn flatten<const C: usize>(rows: &[[f32; C]], out: &mut [f32]) {
        for (o, w) in out.iter_mut().zip(rows.iter().flatten()) {
            *o = *w;
        }
    }

    pub(super) fn unflatten<const C: usize>(flat: &[f32], rows: &mut [[f32; C]]) {
        for (w, x) in rows.iter_mut().flatten().zip(flat.iter()) {
            *w = *x;
        }
    }

    /// Row `j`'s weighted sum of `x`, in input order (0 past the last row).
    pub(super) fn drive<const C: usize>(rows: &[[f32; C]], j: usize, x: &[f32; C]) -> f32 {
        let Some(row) = rows.get(j) else {
            return 0.0;
        };
        let mut sum = 0.0f32;
        for (w, x) in row.iter().zip(x.iter()) {
            sum += w * x;
        }
        sum
    }
}

impl Default for Feedback {
    fn default() -> Self {
        Feedback::NONE
    }
}

/// Number of inputs the oscillator can weigh ([`Entrainment`]).
pub const OSCILLATOR_INPUTS: usize = 5;

/// The names of the oscillator's inputs, in order ([`odd_inputs`]).
pub const OSCILLATOR_INPUT_NAMES: [&str; OSCILLATOR_INPUTS] = [
    "roll_rate",
    "yaw_rate",
    "tilt_roll",
    "heading_error",
    "load_left_minus_right",
];

/// The inputs the oscillator weighs: those that change sign in the mirror image, roll
/// rate, yaw rate, roll tilt, heading error, and the left foot's load less the right's.
///
/// The oscillator is one for both sides (the left side runs on its negated state −a), so
/// it may only weigh inputs u with u(mirrored x) = −u(x): then the mirror-image robot,
/// whose oscillator is in state −a, steps to exactly −a' (tanh is odd), and the
/// sagittal symmetry holds. Pitch rate, pitch tilt and the sum of the loads are even and
/// stay out. Exact: `x5 − x6` and `x6 − x5` are negatives of each other in IEEE-754.
pub fn odd_inputs(x: &[f32; SENSOR_INPUTS]) -> [f32; OSCILLATOR_INPUTS] {
    [x[0], x[2], x[3], x[7], x[5] - x[6]]
}

/// The evolvable coupling from the sensors into the oscillator (entrainment): the
/// oscillator steps as `a_i ← tanh(Σ_l ω_il·a_l + Σ_k e_ik·u_k)` with `u` the
/// [`odd_inputs`], so a sway or a foot contact can speed, slow or shift the rhythm.
/// `weights[i][k]` is what oscillator neuron i adds per unit of input k.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entrainment {
    /// `weights[oscillator neuron][odd input]`.
    pub weights: [[f32; OSCILLATOR_INPUTS]; 2],
}

impl Entrainment {
    /// No coupling into the oscillator: it runs as in the open loop.
    pub const NONE: Entrainment = Entrainment {
        weights: [[0.0; OSCILLATOR_INPUTS]; 2],
    };

    /// Number of entrainment genes.
    pub const LEN: usize = OSCILLATOR_INPUTS * 2;

    /// Whether any weight is not zero. `-0.0` counts as zero.
    pub fn is_active(&self) -> bool {
        weights::any_nonzero(&self.weights)
    }

    /// The weights flattened neuron by neuron: `[e0_0 .. e0_4, e1_0 .. e1_4]`.
    pub fn flat(&self) -> [f32; Entrainment::LEN] {
        let mut out = [0.0; Entrainment::LEN];
        weights::flatten(&self.weights, &mut out);
        out
    }

    /// The inverse of [`Entrainment::flat`].
    pub fn from_flat(flat: &[f32; Entrainment::LEN]) -> Entrainment {
        let mut e = Entrainment::NONE;
        weights::unflatten(flat, &mut e.weights);
        e
    }

    /// What oscillator neuron `i` adds to its sum for the odd inputs `u`, in input order.
    pub fn drive(&self, i: usize, u: &[f32; OSCILLATOR_INPUTS]) -> f32 {
        weights::drive(&self.weights, i, u)
    }
}

impl Default for Entrainment {
    fn default() -> Self {
        Entrainment::NONE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_still_level_imu_reads_zero_rate_and_zero_tilt() {
        let x = inputs(&Sensors::LEVEL, [0; 3], 0.0);
        for v in x {
            assert_eq!(v, 0.0, "{x:?}");
        }
    }

    #[test]
    fn datasheet_sensitivities_convert_to_si() {
        // 131 LSB = 1 °/s at ±250 °/s full scale.
        let r = gyro_rad_s(131 * 90, 0);
        assert!((r - core::f32::consts::FRAC_PI_2).abs() < 1e-5, "{r}");
        // The bias is subtracted in i32: no overflow at the extremes.
        assert!(gyro_rad_s(i16::MIN, i16::MAX) < -8.7);
        // A positive roll about +x (forward) leans the robot to its right and puts
        // +g·sin φ on y: 1 g along +y (lying on its right side) is a roll of 90°.
        let (roll, pitch) = tilt_rad([0, ACCEL_LSB_PER_G, 0]);
        assert!((roll - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(pitch, 0.0);
        // A forward lean of θ is a positive rotation about +y (x forward tips down); the
        // accelerometer, reading −gravity in the torso frame, then gives a_x = −g·sin θ,
        // a_z = g·cos θ. 45° forward:
        let (_, pitch) = tilt_rad([-ACCEL_LSB_PER_G / 2, 0, ACCEL_LSB_PER_G / 2]);
        assert!(
            (pitch - core::f32::consts::FRAC_PI_4).abs() < 1e-6,
            "{pitch}"
        );
    }

    #[test]
    fn present_load_keeps_its_direction_bit() {
        assert_eq!(load_fraction(0), 0.0);
        assert_eq!(load_fraction(1023), 1.0);
        assert_eq!(load_fraction(1024 + 1023), -1.0);
        assert!((load_fraction(512) - 0.5005).abs() < 1e-3);
        assert!((load_fraction(1024 + 512) + 0.5005).abs() < 1e-3);
        assert_eq!(load_fraction(2048), 0.0, "out of the register's range");
        assert_eq!(load_fraction(u16::MAX), 0.0);
    }

    #[test]
    fn heading_error_wraps() {
        use core::f32::consts::PI;
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-6);
        assert!((wrap_pi(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-6);
        assert_eq!(wrap_pi(f32::NAN), 0.0);
        let s = Sensors {
            heading_setpoint_cdeg: 4500,
            ..Sensors::LEVEL
        };
        let x = inputs(&s, [0; 3], 0.0);
        assert!((x[7] - PI / 4.0).abs() < 1e-6);
    }

    #[test]
    fn mirroring_twice_is_the_identity_bit_for_bit() {
        let x = [0.1, -0.2, 0.3, -0.0, 1e-30, 0.5, -0.7, 3.0];
        let back = mirrored(&mirrored(&x));
        assert_eq!(x.map(f32::to_bits), back.map(f32::to_bits));
        let m = mirrored(&x);
        assert_eq!(m[5], x[6]);
        assert_eq!(m[6], x[5]);
        assert_eq!(m[1], x[1]);
        assert_eq!(m[0], -x[0]);
    }

    #[test]
    fn the_oscillators_inputs_change_sign_in_the_mirror() {
        let x = [0.1, -0.2, 0.3, -0.4, 1e-30, 0.5, -0.7, 3.0];
        let u = odd_inputs(&x);
        let m = odd_inputs(&mirrored(&x));
        assert_eq!(u.map(|v| (-v).to_bits()), m.map(f32::to_bits));
        assert_eq!(u[4], x[5] - x[6]);
        let mut e = Entrainment::NONE;
        assert!(!e.is_active());
        e.weights[1][4] = 0.5;
        assert!(e.is_active());
        assert_eq!(Entrainment::from_flat(&e.flat()), e);
        assert_eq!(e.flat()[OSCILLATOR_INPUTS + 4], 0.5);
        assert_eq!(e.drive(1, &u), 0.5 * u[4]);
        assert_eq!(e.drive(2, &u), 0.0);
    }

    #[test]
    fn feedback_flattens_and_back() {
        let mut f = Feedback::NONE;
        assert!(!f.is_active());
        f.weights[3][7] = -0.0;
        assert!(!f.is_active(), "-0.0 is no coupling");
        f.weights[9][2] = 0.25;
        assert!(f.is_active());
        assert_eq!(Feedback::from_flat(&f.flat()), f);
        assert_eq!(f.flat()[9 * SENSOR_INPUTS + 2], 0.25);
        let mut x = [0.0; SENSOR_INPUTS];
        x[2] = 2.0;
        assert_eq!(f.drive(9, &x), 0.5);
        assert_eq!(f.drive(10, &x), 0.0);
    }
}
