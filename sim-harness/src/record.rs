//! Recordings of body poses over time (`sim-harness run --record FILE`), as JSON.
//!
//! ```json
//! {
//!   "format": "sim-harness-record", "version": 1, "every_s": 0.1,
//!   "links": [{"name": "torso", "boxes": [{"centre": [0, 0, 0.01], "half_extents": [0.035, 0.05, 0.06]}]}, "..."],
//!   "frames": [{"t_s": 0.0, "poses": [[x, y, z, qx, qy, qz, qw], "... one per link"]}, "..."]
//! }
//! ```
//! Positions are metres in the world frame (z up, walking direction +x); the quaternion
//! turns the link frame into the world frame.

use serde::{Deserialize, Serialize};

use crate::model::RobotModel;

/// The `format` tag of a recording.
pub const FORMAT: &str = "sim-harness-record";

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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Simulated time since the reset, s.
    pub t_s: f64,
    /// Per link: `[x, y, z, qx, qy, qz, qw]`.
    pub poses: Vec<[f32; 7]>,
}

/// A recording: links and frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    /// Always [`FORMAT`].
    pub format: String,
    /// Format version, 1.
    pub version: u32,
    /// Time between frames, s.
    pub every_s: f64,
    /// The links, in pose order.
    pub links: Vec<LinkInfo>,
    /// The frames, in time order.
    pub frames: Vec<Frame>,
}

impl Default for Recording {
    fn default() -> Self {
        Recording {
            format: FORMAT.into(),
            version: 1,
            every_s: 0.0,
            links: Vec::new(),
            frames: Vec::new(),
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
    /// A frame has a different number of poses than there are links, or non-finite values.
    Inconsistent(usize),
}

impl core::fmt::Display for RecordError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RecordError::Syntax(e) => write!(f, "not a recording: {e}"),
            RecordError::WrongFormat(s) => {
                write!(f, "not a {FORMAT} version 1 file (format {s:?})")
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
        if r.format != FORMAT || r.version != 1 {
            return Err(RecordError::WrongFormat(r.format));
        }
        for (i, f) in r.frames.iter().enumerate() {
            let finite = f.t_s.is_finite() && f.poses.iter().flatten().all(|x| x.is_finite());
            if f.poses.len() != r.links.len() || !finite {
                return Err(RecordError::Inconsistent(i));
            }
        }
        Ok(r)
    }
}
