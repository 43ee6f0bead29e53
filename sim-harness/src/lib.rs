#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod engine;
pub mod episode;
pub mod figures;
pub mod filmstrip;
pub mod gaits;
pub mod gear;
pub mod imu;
pub mod model;
#[cfg(feature = "mujoco")]
pub mod mujoco;
pub mod oscillator_plot;
pub mod randomize;
pub mod record;
pub mod rig;
pub mod sensing;
pub mod serve;
pub mod servo;
pub mod steer;
pub mod transfer;
pub mod view;
pub mod world;

pub use engine::{Engine, EngineKind, build_engine};
pub use episode::{
    AbortReason, AbortThresholds, Episode, EpisodeConfig, HeadingHold, Metrics, NoiseConfig,
    NoiseLevel, SimError, all_survived, run_episode, run_episode_recorded, run_episodes,
    run_episodes_until_abort,
};
pub use model::{ModelError, RobotModel};
pub use randomize::Randomization;
pub use record::Recording;
pub use serve::{ServePhase, SimPlant};
pub use servo::{Ax12, Ax12Params, Ax12Registers};
pub use transfer::{Condition, TransferMatrix, default_conditions, run_matrix};
pub use world::{ServoModel, SimConfig, World, WorldError};
