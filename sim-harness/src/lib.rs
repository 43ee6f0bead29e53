#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod episode;
pub mod filmstrip;
pub mod gaits;
pub mod imu;
pub mod model;
pub mod record;
pub mod rig;
pub mod serve;
pub mod servo;
pub mod world;

pub use episode::{
    AbortReason, AbortThresholds, Episode, EpisodeConfig, Metrics, NoiseConfig, NoiseLevel,
    SimError, all_survived, run_episode, run_episode_recorded, run_episodes,
};
pub use model::{ModelError, RobotModel};
pub use record::Recording;
pub use serve::{ServePhase, SimPlant};
pub use servo::{Ax12, Ax12Params, Ax12Registers};
pub use world::{SimConfig, World, WorldError};
