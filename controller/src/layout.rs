//! Joint layouts: how the 10 output neurons map onto the joints of a robot.
//!
//! A layout is data, so any servo-driven biped can be described. Each joint names its
//! servo ID, its side, the neuron that drives it, a mirror sign (the mounting direction),
//! a zero offset, an amplitude scale and joint limits:
//!
//! ```text
//! target = clamp(zero_offset_rad + mirror · scale_rad · o, min_rad, max_rad)
//! ```
//!
//! where `o` is the neuron's output: `o_j` on the right side and the centre, and the
//! half-period copy `tanh(−w_j1·a1 − w_j2·a2 + θ_j)` on the left (see the crate docs).
//!
//! # Angle convention of [`BIOLOID_19`]
//! Angles are radians at the joint and 0 is standing straight, arms hanging. All joint
//! axes are expressed in one robot frame, x forward, y left, z up, for both sides:
//! pitch joints turn about +y, roll joints about +x, yaw joints about +z. A positive
//! pitch therefore swings a limb backward (knee flexion is positive). Under this
//! convention a mirror-image movement has the same sign on pitch joints and the opposite
//! sign on roll and yaw joints, so left roll and yaw joints carry `mirror = −1`.

use crate::NUM_NEURONS;

/// Which side of the robot a joint is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// Right side: driven by `o_j`.
    Right,
    /// Left side: driven by the half-period copy of neuron j.
    Left,
    /// On the sagittal plane (e.g. the head pan): driven by `o_j`.
    Centre,
}

impl Side {
    const fn code(self) -> u8 {
        match self {
            Side::Right => 0,
            Side::Left => 1,
            Side::Centre => 2,
        }
    }
}

/// One joint of a layout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    /// A human-readable name, e.g. `"r_knee"`.
    pub name: &'static str,
    /// The Dynamixel ID of the servo that drives it.
    pub servo_id: u8,
    /// Which side it is on.
    pub side: Side,
    /// The output neuron (0..10) that drives it.
    pub neuron: u8,
    /// +1 or −1: the mounting direction.
    pub mirror: i8,
    /// The joint angle for a neuron output of 0, radians.
    pub zero_offset_rad: f32,
    /// Radians of joint angle per unit of neuron output.
    pub scale_rad: f32,
    /// Lower joint limit, radians.
    pub min_rad: f32,
    /// Upper joint limit, radians.
    pub max_rad: f32,
}

impl Joint {
    /// The joint target for a neuron output `o`, clamped to the joint limits.
    ///
    /// Never panics: for a non-finite `o` the result is still within the limits
    /// (NaN maps to the lower limit), which is what the controller relies on.
    #[inline]
    pub fn target_rad(&self, o: f32) -> f32 {
        let raw = self.zero_offset_rad + f32::from(self.mirror) * self.scale_rad * o;
        // Written out rather than `f32::clamp`, which panics on NaN bounds and keeps NaN.
        if raw >= self.max_rad {
            self.max_rad
        } else if raw >= self.min_rad {
            raw
        } else {
            self.min_rad
        }
    }
}

/// Why a layout cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutError {
    /// Joint `index` names a neuron outside 0..10.
    NeuronOutOfRange {
        /// Index of the joint in the layout.
        index: usize,
    },
    /// Joint `index` has a mirror sign other than ±1.
    BadMirror {
        /// Index of the joint in the layout.
        index: usize,
    },
    /// Joint `index` has a non-finite number, or `min_rad > max_rad`.
    BadLimits {
        /// Index of the joint in the layout.
        index: usize,
    },
    /// Two joints share a servo ID.
    DuplicateServoId {
        /// The ID used twice.
        servo_id: u8,
    },
}

impl core::fmt::Display for LayoutError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LayoutError::NeuronOutOfRange { index } => {
                write!(f, "joint {index}: neuron index is not in 0..{NUM_NEURONS}")
            }
            LayoutError::BadMirror { index } => write!(f, "joint {index}: mirror must be +1 or -1"),
            LayoutError::BadLimits { index } => write!(
                f,
                "joint {index}: offset, scale and limits must be finite with min <= max"
            ),
            LayoutError::DuplicateServoId { servo_id } => {
                write!(f, "servo ID {servo_id} is used by two joints")
            }
        }
    }
}

impl core::error::Error for LayoutError {}

/// A robot's joints, in the order the controller reports targets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLayout<const J: usize> {
    /// A short name, e.g. `"bioloid-19"`.
    pub name: &'static str,
    /// The joints.
    pub joints: [Joint; J],
}

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

impl<const J: usize> JointLayout<J> {
    /// Checks the layout: neurons in range, mirror ±1, finite numbers, ordered limits,
    /// unique servo IDs.
    pub fn validate(&self) -> Result<(), LayoutError> {
        for (index, j) in self.joints.iter().enumerate() {
            if usize::from(j.neuron) >= NUM_NEURONS {
                return Err(LayoutError::NeuronOutOfRange { index });
            }
            if j.mirror != 1 && j.mirror != -1 {
                return Err(LayoutError::BadMirror { index });
            }
            let finite = j.zero_offset_rad.is_finite()
                && j.scale_rad.is_finite()
                && j.min_rad.is_finite()
                && j.max_rad.is_finite();
            if !finite || j.min_rad > j.max_rad {
                return Err(LayoutError::BadLimits { index });
            }
            if self.joints[..index]
                .iter()
                .any(|o| o.servo_id == j.servo_id)
            {
                return Err(LayoutError::DuplicateServoId {
                    servo_id: j.servo_id,
                });
            }
        }
        Ok(())
    }

    /// The layout identifier stored in genome files: a CRC-32 over everything that
    /// changes the meaning of a genome (joint count, IDs, sides, neurons, signs, and the
    /// bits of offsets, scales and limits). Names do not count.
    pub fn fingerprint(&self) -> u32 {
        let mut d = CRC32.digest();
        d.update(&(J as u32).to_le_bytes());
        for j in &self.joints {
            d.update(&[j.servo_id, j.side.code(), j.neuron, j.mirror as u8]);
            for x in [j.zero_offset_rad, j.scale_rad, j.min_rad, j.max_rad] {
                d.update(&x.to_bits().to_le_bytes());
            }
        }
        d.finalize()
    }

    /// The index of the joint driven by servo `servo_id`, if any.
    pub fn index_of_servo(&self, servo_id: u8) -> Option<usize> {
        self.joints.iter().position(|j| j.servo_id == servo_id)
    }
}

/// Number of joints of the Bioloid layout.
pub const BIOLOID_JOINTS: usize = 19;

const fn joint(
    name: &'static str,
    servo_id: u8,
    side: Side,
    neuron: u8,
    mirror: i8,
    limits: (f32, f32),
) -> Joint {
    Joint {
        name,
        servo_id,
        side,
        neuron,
        mirror,
        zero_offset_rad: 0.0,
        // One radian per unit of neuron output: tanh spans (−1, 1), so a saturated
        // neuron commands ±57°, well inside the AX-12's ±150°, and the joint limits
        // below cut it further where the body needs it.
        scale_rad: 1.0,
        min_rad: limits.0,
        max_rad: limits.1,
    }
}

use Side::{Centre, Left, Right};

/// The 19-DoF Bioloid (ROBOTIS Type A humanoid plus a head-pan servo), in servo-ID order:
/// `joints[k]` is servo `k + 1`. Odd IDs are right, even IDs left (ROBOTIS Type A).
///
/// | Neuron | Joint | IDs (right/left) | mirror (R/L) |
/// |---|---|---|---|
/// | 0 | shoulder pitch | 1/2 | +1/+1 |
/// | 1 | shoulder roll | 3/4 | +1/−1 |
/// | 2 | elbow | 5/6 | +1/−1 |
/// | 3 | hip yaw | 7/8 | +1/−1 |
/// | 4 | hip roll | 9/10 | +1/−1 |
/// | 5 | hip pitch | 11/12 | +1/+1 |
/// | 6 | knee | 13/14 | +1/+1 |
/// | 7 | ankle pitch | 15/16 | +1/+1 |
/// | 8 | ankle roll | 17/18 | +1/−1 |
/// | 9 | head pan | 19 | +1 |
///
/// The elbow axis is parallel to the shoulder-roll axis in the Type A kinematics, so it
/// mirrors like a roll joint. Limits are the right-side limits of the public Type A xacro
/// (verlab/bioloid_common), re-expressed in the common frame and mirrored for the left
/// side where they are asymmetric; the shoulders use most of the AX-12's ±150° (±2.6 rad)
/// and stop the arms short of the torso in roll.
pub const BIOLOID_19: JointLayout<BIOLOID_JOINTS> = JointLayout {
    name: "bioloid-19",
    joints: [
        joint("r_shoulder_pitch", 1, Right, 0, 1, (-2.5, 2.5)),
        joint("l_shoulder_pitch", 2, Left, 0, 1, (-2.5, 2.5)),
        joint("r_shoulder_roll", 3, Right, 1, 1, (-1.6, 0.1)),
        joint("l_shoulder_roll", 4, Left, 1, -1, (-0.1, 1.6)),
        joint("r_elbow", 5, Right, 2, 1, (-1.77, 1.77)),
        joint("l_elbow", 6, Left, 2, -1, (-1.77, 1.77)),
        joint("r_hip_yaw", 7, Right, 3, 1, (-0.5, 0.5)),
        joint("l_hip_yaw", 8, Left, 3, -1, (-0.5, 0.5)),
        joint("r_hip_roll", 9, Right, 4, 1, (-0.8, 0.8)),
        joint("l_hip_roll", 10, Left, 4, -1, (-0.8, 0.8)),
        joint("r_hip_pitch", 11, Right, 5, 1, (-2.0, 0.4)),
        joint("l_hip_pitch", 12, Left, 5, 1, (-2.0, 0.4)),
        joint("r_knee", 13, Right, 6, 1, (0.0, 2.0)),
        joint("l_knee", 14, Left, 6, 1, (0.0, 2.0)),
        joint("r_ankle_pitch", 15, Right, 7, 1, (-0.4, 2.0)),
        joint("l_ankle_pitch", 16, Left, 7, 1, (-0.4, 2.0)),
        joint("r_ankle_roll", 17, Right, 8, 1, (-0.8, 0.8)),
        joint("l_ankle_roll", 18, Left, 8, -1, (-0.8, 0.8)),
        joint("head_pan", 19, Centre, 9, 1, (-1.5, 1.5)),
    ],
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bioloid_layout_is_valid_and_in_id_order() {
        BIOLOID_19.validate().unwrap();
        for (k, j) in BIOLOID_19.joints.iter().enumerate() {
            assert_eq!(usize::from(j.servo_id), k + 1);
            let expected = match j.servo_id {
                19 => Side::Centre,
                id if id % 2 == 1 => Side::Right,
                _ => Side::Left,
            };
            assert_eq!(j.side, expected, "{}", j.name);
        }
        // Each pair shares its neuron, the head has neuron 9.
        for pair in BIOLOID_19.joints[..18].chunks(2) {
            assert_eq!(pair[0].neuron, pair[1].neuron);
        }
        assert_eq!(BIOLOID_19.joints[18].neuron, 9);
    }

    #[test]
    fn mirrored_left_limits_are_the_mirror_of_the_right() {
        for pair in BIOLOID_19.joints[..18].chunks(2) {
            let (r, l) = (pair[0], pair[1]);
            if l.mirror == -1 {
                assert_eq!(
                    (l.min_rad, l.max_rad),
                    (-r.max_rad, -r.min_rad),
                    "{}",
                    l.name
                );
            } else {
                assert_eq!((l.min_rad, l.max_rad), (r.min_rad, r.max_rad), "{}", l.name);
            }
        }
    }

    #[test]
    fn targets_are_clamped_even_for_non_finite_outputs() {
        let knee = BIOLOID_19.joints[12];
        assert_eq!(knee.target_rad(0.5), 0.5);
        assert_eq!(knee.target_rad(-0.5), 0.0);
        assert_eq!(knee.target_rad(5.0), 2.0);
        assert_eq!(knee.target_rad(f32::NAN), 0.0);
        assert_eq!(knee.target_rad(f32::INFINITY), 2.0);
        assert_eq!(knee.target_rad(f32::NEG_INFINITY), 0.0);
    }

    #[test]
    fn validation_names_the_bad_joint() {
        let mut l = BIOLOID_19;
        l.joints[3].neuron = 10;
        assert_eq!(
            l.validate(),
            Err(LayoutError::NeuronOutOfRange { index: 3 })
        );
        let mut l = BIOLOID_19;
        l.joints[5].mirror = 0;
        assert_eq!(l.validate(), Err(LayoutError::BadMirror { index: 5 }));
        let mut l = BIOLOID_19;
        l.joints[7].min_rad = 1.0;
        assert_eq!(l.validate(), Err(LayoutError::BadLimits { index: 7 }));
        let mut l = BIOLOID_19;
        l.joints[8].scale_rad = f32::NAN;
        assert_eq!(l.validate(), Err(LayoutError::BadLimits { index: 8 }));
        let mut l = BIOLOID_19;
        l.joints[18].servo_id = 4;
        assert_eq!(
            l.validate(),
            Err(LayoutError::DuplicateServoId { servo_id: 4 })
        );
    }

    #[test]
    fn fingerprint_changes_with_meaning_not_with_names() {
        let base = BIOLOID_19.fingerprint();
        let mut renamed = BIOLOID_19;
        renamed.joints[0].name = "something else";
        renamed.name = "other";
        assert_eq!(renamed.fingerprint(), base);
        let mut moved = BIOLOID_19;
        moved.joints[12].max_rad = 1.9;
        assert_ne!(moved.fingerprint(), base);
        let mut resigned = BIOLOID_19;
        resigned.joints[1].mirror = -1;
        assert_ne!(resigned.fingerprint(), base);
    }
}
