//! A single-servo test rig, like the paper's "servo motor torque and friction experiment
//! setup" (Fig. 1): a fixed base, one AX-12 and an arm, with a dynamometer load torque.
//! It runs the same [`World`] code as the robot.

use crate::engine::{Engine, build_engine};
use crate::model::RobotModel;
use crate::servo::Ax12Params;
use crate::world::{SimConfig, World, WorldError};

/// The rig's arm: mass (kg) and length (m); a uniform 20 × 20 mm bar from the axis.
pub const RIG_ARM_MASS_KG: f32 = 0.2;
/// The rig's arm length, m.
pub const RIG_ARM_LENGTH_M: f32 = 0.1;

/// The rig's URDF with the joint axis `axis` (in the base frame; the arm points along +x).
pub fn rig_urdf(axis: [f32; 3]) -> String {
    let (m, l, w) = (RIG_ARM_MASS_KG, RIG_ARM_LENGTH_M, 0.02f32);
    let ixx = m / 12.0 * (w * w + w * w);
    let iyy = m / 12.0 * (l * l + w * w);
    format!(
        r#"<?xml version="1.0"?>
<robot name="ax12_rig">
  <link name="base">
    <inertial><origin xyz="0 0 0"/><mass value="1"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.05 0.04 0.032"/></geometry></collision>
  </link>
  <link name="arm">
    <inertial><origin xyz="{hx} 0 0"/><mass value="{m}"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{iyy}"/></inertial>
    <collision><origin xyz="{hx} 0 0"/><geometry><box size="{l} {w} {w}"/></geometry></collision>
  </link>
  <joint name="id1_rig" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="{ax} {ay} {az}"/>
    <limit lower="-2.6" upper="2.6" effort="1.5" velocity="6.18"/>
  </joint>
</robot>
"#,
        hx = l / 2.0,
        ax = axis[0],
        ay = axis[1],
        az = axis[2],
    )
}

/// Builds the rig: base fixed 0.5 m above the floor, the servo holding 0 rad.
pub fn rig_world(axis: [f32; 3], params: Ax12Params, cfg: &SimConfig) -> Result<World, WorldError> {
    let model = RobotModel::from_urdf_str(&rig_urdf(axis))
        .map_err(|_| WorldError::BadConfig("rig URDF"))?;
    World::new(&model, cfg, &[params], 0.5, true)
}

/// The rig in the engine `cfg.engine` names (rapier or MuJoCo), the same servo model.
pub fn rig_engine(
    axis: [f32; 3],
    params: Ax12Params,
    cfg: &SimConfig,
) -> Result<Box<dyn Engine>, WorldError> {
    let model = RobotModel::from_urdf_str(&rig_urdf(axis))
        .map_err(|_| WorldError::BadConfig("rig URDF"))?;
    build_engine(&model, cfg, &[params], 0.5, true)
}

/// The dynamometer's stall torque: the load at which the least-squares line through the
/// measured `(load, speed)` points reaches zero speed, N·m.
pub fn stall_torque_from(loads: &[f32], speeds: &[f32]) -> f32 {
    let n = loads.len() as f32;
    let mx = loads.iter().sum::<f32>() / n;
    let my = speeds.iter().sum::<f32>() / n;
    let sxy: f32 = loads
        .iter()
        .zip(speeds)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum();
    let sxx: f32 = loads.iter().map(|x| (x - mx) * (x - mx)).sum();
    mx - my / (sxy / sxx)
}
