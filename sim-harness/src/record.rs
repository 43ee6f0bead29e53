//! Recordings of an episode over time (`sim-harness run --record FILE`), as JSON: the link
//! poses for `filmstrip` and `view`, and since version 2 what the viewer shows besides.
//!
//! ```json
//! {
//!   "format": "sim-harness-record", "version": 2, "every_s": 0.05,
//!   "links": [{"name": "torso", "boxes": [{"centre": [0, 0, 0.01], "half_extents": [0.035, 0.05, 0.06]}]}, "..."],
//!   "joints": ["id1_r_shoulder_pitch", "... one per servo, servo ID order"],
//!   "frames": [{"t_s": 0.0, "poses": [[x, y, z, qx, qy, qz, qw], "... one per link"],
//!               "goal": ["... rad, one per joint"], "present": ["..."], "motor": ["..."],
//!               "contacts": ["... indices of the links touching the floor"]}, "..."],
//!   "pushes": [{"t_s": 3.2, "duration_s": 0.1, "link": 0, "force_n": [0.3, -1.1, 0.0]}],
//!   "run_start_s": 1.0, "end_s": 21.0, "metrics": {"...": "the episode's Metrics"}
//! }
//! ```
//! Positions are metres in the world frame (z up, walking direction +x); the quaternion
//! turns the link frame into the world frame. Per joint, `goal` is the servo's Goal
//! Position (rad, quantised as the register is), `present` the output (link) angle, which
//! the servo's sensor reads, and `motor` the motor side of the gear referred to the output:
//! the two differ by up to half the backlash either way.
//!
//! Version 1 files (poses only) still load: the version 2 fields are empty.

use serde::{Deserialize, Serialize};

use crate::episode::Metrics;
use crate::model::RobotModel;

/// The `format` tag of a recording.
pub const FORMAT: &str = "sim-harness-record";
/// The version this build writes; it reads 1 to this.
pub const VERSION: u32 = 2;

/// A collision box of a link, in the link frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkBox {
    /// Box centre, m.
    pub centre: [f32; 3],
    /// Half extents, m (boxes are axis-aligned in the link frame).
    pub half_extents: [f32; 3],
}

/// A link's name and shapes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkInfo {
    /// The URDF link name.
    pub name: String,
    /// Its collision boxes.
    pub boxes: Vec<LinkBox>,
}

/// The poses of all links at one time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Simulated time since the reset, s.
    pub t_s: f64,
    /// Per link: `[x, y, z, qx, qy, qz, qw]`.
    pub poses: Vec<[f32; 7]>,
    /// Per joint: the Goal Position, rad (version 2; empty in version 1).
    #[serde(default)]
    pub goal: Vec<f32>,
    /// Per joint: the output (link) angle, rad (version 2).
    #[serde(default)]
    pub present: Vec<f32>,
    /// Per joint: the motor side of the gear referred to the output, rad (version 2).
    #[serde(default)]
    pub motor: Vec<f32>,
    /// The links touching the floor, by index, ascending (version 2).
    #[serde(default)]
    pub contacts: Vec<usize>,
}

/// A push on the robot (the episode's noise).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushEvent {
    /// Start, s since the reset.
    pub t_s: f64,
    /// How long it acts, s.
    pub duration_s: f64,
    /// The link pushed, at its centre of mass.
    pub link: usize,
    /// The force, N, world frame.
    pub force_n: [f32; 3],
}

/// A recording: links and frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    /// Always [`FORMAT`].
    pub format: String,
    /// Format version, 1 or 2 ([`VERSION`]).
    pub version: u32,
    /// Time between frames, s.
    pub every_s: f64,
    /// The links, in pose order.
    pub links: Vec<LinkInfo>,
    /// The servo joint names, servo ID order (version 2; empty in version 1).
    #[serde(default)]
    pub joints: Vec<String>,
    /// The frames, in time order.
    pub frames: Vec<Frame>,
    /// The pushes, in time order (version 2).
    #[serde(default)]
    pub pushes: Vec<PushEvent>,
    /// When the controller run began (the end of the settle phase), s (version 2).
    #[serde(default)]
    pub run_start_s: Option<f64>,
    /// When the episode ended (time up or abort), s (version 2).
    #[serde(default)]
    pub end_s: Option<f64>,
    /// The episode's metrics: the abort reason, distance, ... (version 2).
    #[serde(default)]
    pub metrics: Option<Metrics>,
}

impl Default for Recording {
    fn default() -> Self {
        Recording {
            format: FORMAT.into(),
            version: VERSION,
            every_s: 0.0,
            links: Vec::new(),
            joints: Vec::new(),
            frames: Vec::new(),
            pushes: Vec::new(),
            run_start_s: None,
            end_s: None,
            metrics: None,
        }
    }
}

/// Why a recording file cannot be read.
#[derive(Debug)]
pub enum RecordError {
    /// Not JSON, or not the expected fields.
    Syntax(serde_json::Error),
    /// The `format` tag or version is not this one.
    WrongFormat(String),
    /// A frame has a different number of poses than there are links (or of joint angles
    /// than joints, or a contact with no such link), or non-finite values.
    Inconsistent(usize),
}

impl core::fmt::Display for RecordError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RecordError::Syntax(e) => write!(f, "not a recording: {e}"),
            RecordError::WrongFormat(s) => {
                write!(f, "not a {FORMAT} file of version 1 to {VERSION} ({s})")
            }
            RecordError::Inconsistent(i) => {
                write!(f, "frame {i} does not match the link list or is not finite")
            }
        }
    }
}

impl std::error::Error for RecordError {}

impl Recording {
    /// An empty recording of `model`'s links.
    pub fn new(model: &RobotModel, every_s: f64) -> Recording {
        let links = model
            .urdf
            .links
            .iter()
            .zip(model.link_names())
            .map(|(l, name)| LinkInfo {
                name: name.clone(),
                boxes: l
                    .colliders
                    .iter()
                    .filter_map(|c| {
                        let cub = c.collider.shape().as_cuboid()?;
                        // Not inserted: the position is the pose in the link frame.
                        let t = c.collider.position().translation;
                        let h = cub.half_extents;
                        Some(LinkBox {
                            centre: [t.x, t.y, t.z],
                            half_extents: [h.x, h.y, h.z],
                        })
                    })
                    .collect(),
            })
            .collect();
        Recording {
            every_s,
            links,
            joints: model.servos().iter().map(|s| s.name.clone()).collect(),
            ..Recording::default()
        }
    }

    /// The recording as JSON.
    pub fn to_json(&self) -> String {
        // Plain numbers, strings and arrays: serialising cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Reads and checks a recording.
    pub fn from_json(text: &str) -> Result<Recording, RecordError> {
        let r: Recording = serde_json::from_str(text).map_err(RecordError::Syntax)?;
        if r.format != FORMAT || !(1..=VERSION).contains(&r.version) {
            return Err(RecordError::WrongFormat(format!(
                "format {:?}, version {}",
                r.format, r.version
            )));
        }
        let joints = r.joints.len();
        for (i, f) in r.frames.iter().enumerate() {
            let finite = f.t_s.is_finite()
                && f.poses.iter().flatten().all(|x| x.is_finite())
                && [&f.goal, &f.present, &f.motor]
                    .iter()
                    .all(|v| v.iter().all(|x| x.is_finite()));
            let angles = [&f.goal, &f.present, &f.motor]
                .iter()
                .all(|v| v.is_empty() || v.len() == joints);
            let contacts = f.contacts.iter().all(|&l| l < r.links.len());
            if f.poses.len() != r.links.len() || !finite || !angles || !contacts {
                return Err(RecordError::Inconsistent(i));
            }
        }
        Ok(r)
    }
}
