//! What the closed-loop controller feels in an episode: the torso IMU ([`crate::imu`])
//! and the ankle servos' Present Load, gathered into [`controller::Sensors`] at each net
//! update.
//!
//! The IMU is driven by the torso's motion as the physics engine moves it, read from its
//! poses alone: the angular velocity from two successive orientations and the linear
//! acceleration from three successive positions (finite differences over the physics
//! step). So it sees exactly what the body does, in either engine, contact shocks
//! included, as a real accelerometer does.
//!
//! **Timing.** The controller reads the IMU's data registers and the two Present Load
//! registers at each net update, as the player and the firmware read them over the bus
//! before they compute the next goals. The IMU's registers hold the last sample (100 Hz:
//! up to 10 ms old); the loads are the servos' state after the last physics step. The
//! goals computed from them then reach the servos after the bus latency of the servo
//! model, so the loop's delay is sample age + latency.
//!
//! **Calibration.** The bias the controller subtracts is the mean of the last
//! [`GYRO_BIAS_SAMPLES`] gyro samples of the settle, rounded as the player and the firmware
//! round theirs ([`supervisor::sensing::bias_from_sum`]): they measure it standing still on
//! step 0, just before the gait. Not the whole settle: in its first part the robot is
//! still settling onto its feet and turns by 1–5° (seeds 8500–8502,
//! `docs/transfer/runs/feedback-steer-best.json`). A mean over that motion was a bias of
//! up to 611 LSB (4.7 °/s) on an ideal gyro, a heading that drifted by up to 280° a
//! minute.

use controller::Sensors;

use crate::engine::Engine;
use crate::imu::{Imu, ImuSpec, TorsoMotion};

/// How many gyro samples the bias is the mean of: the player's and the firmware's count.
pub const GYRO_BIAS_SAMPLES: usize = supervisor::sensing::GYRO_BIAS_SAMPLES as usize;

/// Layout indices (servo IDs 15 and 16, joints `r_ankle_pitch` and `l_ankle_pitch`) of the
/// servos whose Present Load is the foot load: left first, as [`Sensors::foot_load_raw`].
pub const ANKLE_PITCH_LEFT_RIGHT: [usize; 2] = [15, 14];

/// The sensors of one episode.
#[derive(Clone, Debug)]
pub struct SensorRig {
    imu: Imu,
    torso: usize,
    prev_pos: Option<[f32; 3]>,
    prev_vel: Option<[f32; 3]>,
    prev_rot: Option<[f32; 4]>,
    /// The last [`GYRO_BIAS_SAMPLES`] gyro samples while calibrating, a ring.
    bias_samples: [[i16; 3]; GYRO_BIAS_SAMPLES],
    bias_n: usize,
    last_count: u16,
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a ⊗ conj(b)` for unit quaternions `[x, y, z, w]`: the rotation from `b` to `a`,
/// world frame.
fn relative(a: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = [-b[0], -b[1], -b[2], b[3]];
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

impl SensorRig {
    /// An IMU of `spec` on link `torso`, its biases and noise from `seed`.
    pub fn new(spec: ImuSpec, seed: u64, torso: usize) -> SensorRig {
        SensorRig {
            imu: Imu::new(spec, seed),
            torso,
            prev_pos: None,
            prev_vel: None,
            prev_rot: None,
            bias_samples: [[0; 3]; GYRO_BIAS_SAMPLES],
            bias_n: 0,
            last_count: 0,
        }
    }

    /// The IMU.
    pub fn imu(&self) -> &Imu {
        &self.imu
    }

    /// Advances the IMU after a physics step of `world`; with `calibrating`, each new gyro
    /// sample joins the bias estimate, which keeps the last [`GYRO_BIAS_SAMPLES`].
    pub fn update(&mut self, world: &dyn Engine, calibrating: bool) {
        let dt = world.dt_s();
        let (pos, rot) = world.link_pose(self.torso);
        let vel = self.prev_pos.map(|p| sub(pos, p).map(|d| d / dt));
        let acc = match (vel, self.prev_vel) {
            (Some(v), Some(pv)) => sub(v, pv).map(|d| d / dt),
            _ => [0.0; 3],
        };
        let omega = match self.prev_rot {
            Some(prev) => {
                let mut d = relative(rot, prev);
                if d[3] < 0.0 {
                    d = d.map(|x| -x);
                }
                // Small rotation: d ≈ (ω dt / 2, 1).
                [d[0], d[1], d[2]].map(|x| 2.0 * x / dt)
            }
            None => [0.0; 3],
        };
        self.prev_pos = Some(pos);
        self.prev_vel = vel;
        self.prev_rot = Some(rot);
        self.imu.update(
            &TorsoMotion {
                orientation: rot,
                angular_velocity: omega,
                linear_acceleration: acc,
            },
            dt,
        );
        let s = self.imu.sample();
        if calibrating && s.count != self.last_count {
            self.bias_samples[self.bias_n % GYRO_BIAS_SAMPLES] = s.gyro_raw;
            self.bias_n += 1;
        }
        self.last_count = s.count;
    }

    /// The gyro bias measured while calibrating: the rounded mean of its last
    /// [`GYRO_BIAS_SAMPLES`] samples (fewer if it had fewer), LSB; 0 before any sample.
    pub fn gyro_bias_raw(&self) -> [i16; 3] {
        let n = self.bias_n.min(GYRO_BIAS_SAMPLES);
        let mut sum = [0i32; 3];
        for sample in &self.bias_samples[..n] {
            for (acc, g) in sum.iter_mut().zip(sample) {
                *acc += i32::from(*g);
            }
        }
        supervisor::sensing::bias_from_sum(sum, n as u16)
    }

    /// The readings a controller gets now: the IMU's registers, the ankle loads and the
    /// heading setpoint.
    pub fn read(&self, world: &dyn Engine, heading_setpoint_cdeg: i16) -> Sensors {
        let s = self.imu.sample();
        let load = |k: usize| world.servo(k).map_or(0, |s| s.present_load_raw());
        Sensors {
            gyro_raw: s.gyro_raw,
            accel_raw: s.accel_raw,
            foot_load_raw: ANKLE_PITCH_LEFT_RIGHT.map(load),
            heading_setpoint_cdeg,
        }
    }
}

/// The heading setpoint at run time `t_s` of a schedule of `(from_s, degrees)` steps in
/// time order (0° before the first; of steps out of order the last one listed that has
/// begun wins), in centidegrees, saturated to ±327°.
pub fn heading_setpoint_cdeg(schedule: &[(f64, f32)], t_s: f64) -> i16 {
    let deg = schedule
        .iter()
        .rev()
        .find(|(from, _)| *from <= t_s)
        .map_or(0.0, |(_, d)| *d);
    (deg * 100.0).round().clamp(-32_700.0, 32_700.0) as i16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ankle_indices_are_the_ankle_pitch_joints() {
        let j = &controller::BIOLOID_19.joints;
        assert_eq!(j[ANKLE_PITCH_LEFT_RIGHT[0]].name, "l_ankle_pitch");
        assert_eq!(j[ANKLE_PITCH_LEFT_RIGHT[1]].name, "r_ankle_pitch");
    }

    #[test]
    fn the_heading_schedule_steps() {
        let s = [(30.0, 45.0), (60.0, -10.5)];
        assert_eq!(heading_setpoint_cdeg(&s, 0.0), 0);
        assert_eq!(heading_setpoint_cdeg(&s, 30.0), 4500);
        assert_eq!(heading_setpoint_cdeg(&s, 59.9), 4500);
        assert_eq!(heading_setpoint_cdeg(&s, 61.0), -1050);
        assert_eq!(heading_setpoint_cdeg(&[(0.0, 1e9)], 1.0), 32_700);
    }

    #[test]
    fn relative_rotation_gives_the_rate() {
        // 0.01 rad about z between two poses.
        let h = 0.005f32;
        let q = [0.0, 0.0, h.sin(), h.cos()];
        let d = relative(q, [0.0, 0.0, 0.0, 1.0]);
        assert!((2.0 * d[2] - 0.01).abs() < 1e-6, "{d:?}");
    }
}
