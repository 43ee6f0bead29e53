//! The robot description: a URDF file parsed once into rapier objects plus the facts the
//! harness needs about it (which joint is which servo, which links are the torso and feet).

use std::path::Path;
use std::sync::OnceLock;

use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};

/// The Bioloid URDF shipped with this crate (`assets/bioloid19.urdf`).
pub const BIOLOID_URDF: &str = include_str!("../assets/bioloid19.urdf");

/// Why a URDF cannot be used as a robot model.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// The URDF text does not parse (the message is the parser's).
    Urdf(String),
    /// A revolute joint's name does not start with `id<N>_`, the servo ID.
    UnnamedServo(String),
    /// Two joints carry the same servo ID.
    DuplicateServo(u8),
    /// The servo IDs are not 1..=N without gaps.
    ServoIdsNotContiguous,
    /// A link the harness needs is missing.
    MissingLink(&'static str),
    /// A joint type other than revolute or fixed.
    UnsupportedJoint(String),
}

impl core::fmt::Display for ModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ModelError::Urdf(e) => write!(f, "URDF does not parse: {e}"),
            ModelError::UnnamedServo(n) => {
                write!(
                    f,
                    "revolute joint {n:?} does not name its servo (id<N>_...)"
                )
            }
            ModelError::DuplicateServo(id) => write!(f, "servo ID {id} is used by two joints"),
            ModelError::ServoIdsNotContiguous => write!(f, "servo IDs must be 1..=N without gaps"),
            ModelError::MissingLink(l) => write!(f, "the URDF has no link {l:?}"),
            ModelError::UnsupportedJoint(n) => {
                write!(f, "joint {n:?} is neither revolute nor fixed")
            }
        }
    }
}

impl std::error::Error for ModelError {}

/// Which collision group a link belongs to: legs collide with the floor and the other leg,
/// everything else with the floor only (the layout's limits keep the arms off the torso).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkGroup {
    /// Torso, head and arms.
    Body,
    /// A link of the left leg (hip yaw down to the foot).
    LeftLeg,
    /// A link of the right leg.
    RightLeg,
}

/// One servo-driven revolute joint of the model.
#[derive(Clone, Debug, PartialEq)]
pub struct ServoJoint {
    /// The URDF joint name, e.g. `id13_r_knee`.
    pub name: String,
    /// The servo ID parsed from the name.
    pub servo_id: u8,
    /// Index of the parent link in [`RobotModel::link_names`].
    pub parent_link: usize,
    /// Index of the child link.
    pub child_link: usize,
    /// The rotation axis in the child (and parent) link frame, unit length.
    pub axis: [f32; 3],
    /// Lower limit, rad.
    pub lower_rad: f32,
    /// Upper limit, rad.
    pub upper_rad: f32,
}

/// A parsed robot: rapier bodies, colliders and joints ready to be inserted in a world, plus
/// the servo joints sorted by servo ID (index k = servo k + 1, the controller's order).
#[derive(Clone, Debug)]
pub struct RobotModel {
    pub(crate) urdf: UrdfRobot,
    link_names: Vec<String>,
    link_groups: Vec<LinkGroup>,
    servos: Vec<ServoJoint>,
    root_link: usize,
    total_mass_kg: f32,
    /// The URDF text it was parsed from (the MuJoCo engine builds its MJCF from it).
    source: String,
}

impl RobotModel {
    /// The Bioloid of this crate, parsed once per process.
    ///
    /// # Panics
    /// Never with the shipped URDF: a test parses it. A broken edit of the asset would
    /// panic here, on first use.
    pub fn bioloid() -> &'static RobotModel {
        static MODEL: OnceLock<RobotModel> = OnceLock::new();
        MODEL.get_or_init(|| match RobotModel::from_urdf_str(BIOLOID_URDF) {
            Ok(m) => m,
            Err(e) => panic!("the shipped assets/bioloid19.urdf is broken: {e}"),
        })
    }

    /// Parses a URDF whose revolute joints are named `id<N>_…` with servo IDs 1..=N.
    pub fn from_urdf_str(text: &str) -> Result<RobotModel, ModelError> {
        let options = UrdfLoaderOptions {
            // Adjacent links overlap at their joints; the collision groups below decide
            // the rest (see [`LinkGroup`]).
            enable_joint_collisions: false,
            squeeze_empty_fixed_links: false,
            rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
            ..UrdfLoaderOptions::default()
        };
        let (urdf, robot) = UrdfRobot::from_str(text, options, Path::new("."))
            .map_err(|e| ModelError::Urdf(format!("{e:#}")))?;
        let link_names: Vec<String> = urdf
            .links
            .iter()
            .map(|l| robot.links[l.urdf_link_index].name.clone())
            .collect();
        let link_groups = link_names.iter().map(|n| group_of(n)).collect();
        let mut servos = Vec::new();
        for j in urdf.joints.iter() {
            let uj = &robot.joints[j.urdf_joint_index];
            match uj.joint_type {
                rapier3d_urdf::urdf_rs::JointType::Revolute => {}
                rapier3d_urdf::urdf_rs::JointType::Fixed => continue,
                _ => return Err(ModelError::UnsupportedJoint(uj.name.clone())),
            }
            let servo_id = parse_servo_id(&uj.name)
                .ok_or_else(|| ModelError::UnnamedServo(uj.name.clone()))?;
            let a = [
                uj.axis.xyz[0] as f32,
                uj.axis.xyz[1] as f32,
                uj.axis.xyz[2] as f32,
            ];
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if servos.iter().any(|s: &ServoJoint| s.servo_id == servo_id) {
                return Err(ModelError::DuplicateServo(servo_id));
            }
            servos.push(ServoJoint {
                name: uj.name.clone(),
                servo_id,
                parent_link: j.link1,
                child_link: j.link2,
                axis: [a[0] / n, a[1] / n, a[2] / n],
                lower_rad: uj.limit.lower as f32,
                upper_rad: uj.limit.upper as f32,
            });
        }
        let mut order: Vec<usize> = (0..servos.len()).collect();
        order.sort_by_key(|&i| servos[i].servo_id);
        let servos: Vec<ServoJoint> = order.iter().map(|&i| servos[i].clone()).collect();
        if servos
            .iter()
            .enumerate()
            .any(|(k, s)| usize::from(s.servo_id) != k + 1)
        {
            return Err(ModelError::ServoIdsNotContiguous);
        }
        let mut is_child = vec![false; urdf.links.len()];
        for j in &urdf.joints {
            is_child[j.link2] = true;
        }
        let root_link = is_child
            .iter()
            .position(|c| !c)
            .ok_or(ModelError::MissingLink("root"))?;
        let total_mass_kg = robot
            .links
            .iter()
            .map(|l| l.inertial.mass.value as f32)
            .sum();
        Ok(RobotModel {
            urdf,
            link_names,
            link_groups,
            servos,
            root_link,
            total_mass_kg,
            source: text.to_string(),
        })
    }

    /// The URDF text the model was parsed from.
    pub fn urdf_source(&self) -> &str {
        &self.source
    }

    /// Link names, in the order of the model's links.
    pub fn link_names(&self) -> &[String] {
        &self.link_names
    }

    /// The index of the link called `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.link_names.iter().position(|n| n == name)
    }

    /// The collision group of each link.
    pub fn link_groups(&self) -> &[LinkGroup] {
        &self.link_groups
    }

    /// The servo joints, sorted by servo ID: `servos()[k]` is servo k + 1.
    pub fn servos(&self) -> &[ServoJoint] {
        &self.servos
    }

    /// The root link (the torso for the Bioloid).
    pub fn root_link(&self) -> usize {
        self.root_link
    }

    /// Sum of the URDF link masses, kg.
    pub fn total_mass_kg(&self) -> f32 {
        self.total_mass_kg
    }

    /// The world-frame pose of every link at q = 0 with the root at the origin (the URDF's
    /// zero configuration).
    pub fn zero_pose_link_positions(&self) -> Vec<[f32; 3]> {
        self.urdf
            .links
            .iter()
            .map(|l| {
                let t = l.body.position().translation;
                [t.x, t.y, t.z]
            })
            .collect()
    }

    /// The lowest point of any collider at q = 0 (root at the origin), m: the torso height
    /// above a flat floor is minus this value.
    pub fn zero_pose_lowest_point(&self) -> f32 {
        let mut lowest = f32::INFINITY;
        for l in &self.urdf.links {
            for c in &l.colliders {
                // Before insertion a collider's position is its pose in the link frame.
                let pose = *l.body.position() * *c.collider.position();
                let aabb = c.collider.shape().compute_aabb(&pose);
                lowest = lowest.min(aabb.mins.z);
            }
        }
        lowest
    }
}

fn parse_servo_id(name: &str) -> Option<u8> {
    let rest = name.strip_prefix("id")?;
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    if digits.is_empty() || !rest[digits.len()..].starts_with('_') {
        return None;
    }
    digits.parse().ok().filter(|&id: &u8| id > 0)
}

fn group_of(link: &str) -> LinkGroup {
    const LEG: [&str; 6] = ["hip_yaw", "hip_roll", "thigh", "shank", "ankle", "foot"];
    let leg = LEG.iter().any(|p| link.ends_with(p));
    match (leg, link.as_bytes().first()) {
        (true, Some(b'l')) => LinkGroup::LeftLeg,
        (true, Some(b'r')) => LinkGroup::RightLeg,
        _ => LinkGroup::Body,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::BIOLOID_19;

    #[test]
    fn servo_ids_parse_from_joint_names() {
        assert_eq!(parse_servo_id("id13_r_knee"), Some(13));
        assert_eq!(parse_servo_id("id1_x"), Some(1));
        assert_eq!(parse_servo_id("id0_x"), None);
        assert_eq!(parse_servo_id("idx_x"), None);
        assert_eq!(parse_servo_id("id13knee"), None);
        assert_eq!(parse_servo_id("r_knee"), None);
    }

    /// The URDF's joints are the controller's joints: same IDs, names, limits.
    #[test]
    fn urdf_joints_match_the_controller_layout() {
        let m = RobotModel::bioloid();
        assert_eq!(m.servos().len(), BIOLOID_19.joints.len());
        for (s, j) in m.servos().iter().zip(BIOLOID_19.joints.iter()) {
            assert_eq!(s.servo_id, j.servo_id);
            assert_eq!(s.name, format!("id{}_{}", j.servo_id, j.name));
            assert_eq!(s.lower_rad, j.min_rad, "{}", s.name);
            assert_eq!(s.upper_rad, j.max_rad, "{}", s.name);
            // Pitch about +y, roll (and the elbow, parallel to it) about +x, yaw about +z.
            let expected = if j.name.ends_with("pitch") || j.name.ends_with("knee") {
                [0.0, 1.0, 0.0]
            } else if j.name.ends_with("roll") || j.name.ends_with("elbow") {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            };
            assert_eq!(s.axis, expected, "{}", s.name);
        }
    }

    /// The paper's robot: "a shoulder height of 34cm and a weight of approx. 2.2kg".
    #[test]
    fn mass_and_shoulder_height_are_the_papers() {
        let m = RobotModel::bioloid();
        assert!(
            (m.total_mass_kg() - 2.2).abs() < 0.05,
            "{}",
            m.total_mass_kg()
        );
        let ground = m.zero_pose_lowest_point();
        let pos = m.zero_pose_link_positions();
        let shoulder = m.link_index("r_shoulder").unwrap();
        let h = pos[shoulder][2] - ground;
        assert!((h - 0.34).abs() < 0.01, "shoulder height {h}");
        // Feet are the lowest links and flat: both soles at the same height.
        let rf = m.link_index("r_foot").unwrap();
        let lf = m.link_index("l_foot").unwrap();
        assert_eq!(pos[rf][2], pos[lf][2]);
        assert_eq!(m.link_groups()[rf], LinkGroup::RightLeg);
        assert_eq!(m.link_groups()[lf], LinkGroup::LeftLeg);
        assert_eq!(m.link_groups()[m.root_link()], LinkGroup::Body);
        assert_eq!(m.link_names()[m.root_link()], "torso");
    }

    #[test]
    fn bad_urdfs_are_rejected_with_a_reason() {
        assert!(matches!(
            RobotModel::from_urdf_str("<robot"),
            Err(ModelError::Urdf(_))
        ));
        let unnamed = BIOLOID_URDF.replace("id13_r_knee", "r_knee");
        assert_eq!(
            RobotModel::from_urdf_str(&unnamed).unwrap_err(),
            ModelError::UnnamedServo("r_knee".into())
        );
        let dup = BIOLOID_URDF.replace("id13_r_knee", "id14_r_knee");
        assert_eq!(
            RobotModel::from_urdf_str(&dup).unwrap_err(),
            ModelError::DuplicateServo(14)
        );
    }
}
