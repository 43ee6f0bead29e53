//! The engine-independent half of the servo coupling ("variant E", [`crate::world`] module
//! docs): the motor inside the gear's dead band, the engaged → free switch, the impact that
//! closes the dead band, and the energy accounting. Every physics engine
//! ([`crate::world::World`] in rapier, `crate::mujoco::MujocoWorld` behind the feature
//! `mujoco`) calls these same functions; an engine only supplies the joint state and
//! integrates the multibody with the terms the gear state asks for:
//!
//! - **engaged**: armature J_m, damping [`engaged_damping`] and dry friction `coulomb_nm` on
//!   the DoF, implicit in the engine; the explicit torque `drive + impulse` on the DoF;
//! - **free**: nothing on the DoF; the motor is stepped by [`free_motor_step`].
//!
//! After the engine's step, [`after_step`] decides the next state.

use crate::servo::{Ax12, Ax12Params};
use crate::world::GearState;

/// The back-EMF damping the motor puts on its shaft, N·m·s/rad: η·k²/R while torque is on
/// (the H-bridge keeps the windings closed), none while off.
pub fn emf_damping(p: &Ax12Params, torque_enable: bool) -> f32 {
    if torque_enable {
        p.back_emf_damping()
    } else {
        0.0
    }
}

/// The implicit damping of an engaged DoF, N·m·s/rad: back-EMF plus viscous friction.
pub fn engaged_damping(p: &Ax12Params, torque_enable: bool) -> f32 {
    emf_damping(p, torque_enable) + p.viscous_nms
}

/// The implicit terms of a DoF in gear state `gear`: (armature kg·m², damping N·m·s/rad,
/// dry friction N·m). Free: all zero, the output swings with its load alone.
pub fn implicit_terms(gear: &GearState, s: &Ax12) -> (f32, f32, f32) {
    if gear.engaged {
        (
            s.params.armature_kgm2,
            engaged_damping(&s.params, s.registers.torque_enable),
            s.params.coulomb_nm,
        )
    } else {
        (0.0, 0.0, 0.0)
    }
}

/// One step of the motor alone inside the dead band: J·(ω⁺ − ω) = dt·(τ − b·ω⁺ − τ_c·sign ω⁺),
/// backward Euler, with the drive torque `drive_nm` and the back-EMF damping `emf`.
pub fn free_motor_step(gear: &mut GearState, p: &Ax12Params, drive_nm: f32, emf: f32, dt: f32) {
    let b = emf + p.viscous_nms;
    let mom = p.armature_kgm2 * gear.motor_rad_s + dt * drive_nm;
    let stick = dt * p.coulomb_nm;
    let denom = p.armature_kgm2 + dt * b;
    gear.motor_rad_s = if mom > stick {
        (mom - stick) / denom
    } else if mom < -stick {
        (mom + stick) / denom
    } else {
        0.0
    };
    gear.motor_rad += dt * gear.motor_rad_s;
}

/// What [`after_step`] decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GearEvent {
    /// No change of contact (or engaged → free, which needs nothing from the engine).
    None,
    /// The teeth met: hand this torque (N·m) to the DoF over the next step, explicitly. It is
    /// the motor's momentum relative to the output, J_m·(ω_m − q̇), spread over one step.
    Impact(f32),
}

/// The backlash switch after an engine step, for a joint at angle `q` and speed `v` that had
/// speed `qdot_before` before the step and carried the explicit torque `explicit_nm` (drive,
/// impulse and any implicit spring's torque) over it.
///
/// - Engaged → free when the estimated torque on the gear flank,
///   τ_f = τ_explicit − b·q̇ − J_m·Δq̇/dt − τ_friction, has turned against the contact side.
/// - Free → engaged when the motor–output gap reaches b/2: an inelastic impact, the motor
///   put back at the contact (its overshoot within the step is not seen by the output-side
///   sensor), its relative momentum returned as [`GearEvent::Impact`].
///
/// With no backlash the gear is always engaged and the motor follows the output.
#[allow(clippy::too_many_arguments)]
pub fn after_step(
    gear: &mut GearState,
    p: &Ax12Params,
    torque_enable: bool,
    q: f32,
    v: f32,
    qdot_before: f32,
    explicit_nm: f32,
    dt: f32,
) -> GearEvent {
    let half = 0.5 * p.backlash_rad;
    if half <= 0.0 {
        gear.engaged = true;
        gear.motor_rad = q;
        gear.motor_rad_s = v;
        return GearEvent::None;
    }
    if gear.engaged {
        let b = engaged_damping(p, torque_enable);
        // Dry friction: known when sliding; when sticking, take the value that keeps the
        // teeth together (the flank may carry less than the estimate says).
        let friction = if v.abs() > 1e-3 {
            p.coulomb_nm * v.signum()
        } else {
            -gear.side * p.coulomb_nm
        };
        let flank = explicit_nm - b * v - p.armature_kgm2 * (v - qdot_before) / dt - friction;
        gear.motor_rad = q + gear.side * half;
        gear.motor_rad_s = v;
        if gear.side * flank < 0.0 {
            gear.engaged = false;
        }
        GearEvent::None
    } else {
        let gap = gear.motor_rad - q;
        if gap.abs() >= half {
            let side = gap.signum();
            let impulse = p.armature_kgm2 * (gear.motor_rad_s - v) / dt;
            *gear = GearState {
                engaged: true,
                side,
                motor_rad: q + side * half,
                motor_rad_s: v,
            };
            GearEvent::Impact(impulse)
        } else {
            GearEvent::None
        }
    }
}

/// Energy drawn from the supply over a step of `dt` (V·duty·I, regeneration not credited), J,
/// and |motor torque at the output|, N·m, of a servo whose motor turns at `motor_speed`.
/// Zero while torque is off.
pub fn supply_energy_and_torque(s: &Ax12, motor_speed: f32, dt: f32) -> (f64, f64) {
    if !s.registers.torque_enable {
        return (0.0, 0.0);
    }
    let p = &s.params;
    let duty = s.duty();
    let i = p.current(duty, motor_speed);
    let power = p.supply_v * duty * i;
    let energy = if power > 0.0 {
        f64::from(power * dt)
    } else {
        0.0
    };
    let emf = p.back_emf_damping();
    (
        energy,
        f64::from((s.drive_torque() - emf * motor_speed).abs()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn engaged(side: f32) -> GearState {
        GearState {
            engaged: true,
            side,
            motor_rad: 0.0,
            motor_rad_s: 0.0,
        }
    }

    #[test]
    fn a_reversed_flank_torque_frees_the_gear_and_the_gap_closes_it_again() {
        let p = Ax12Params::datasheet(12.0, 1f32.to_radians());
        let dt = 1.0 / 120.0;
        let mut g = engaged(1.0);
        // Pushing on side +1: stays engaged.
        assert_eq!(
            after_step(&mut g, &p, true, 0.0, 0.0, 0.0, 0.5, dt),
            GearEvent::None
        );
        assert!(g.engaged);
        // The drive reverses: the teeth part.
        after_step(&mut g, &p, true, 0.0, 0.0, 0.0, -0.5, dt);
        assert!(!g.engaged);
        // The free motor is driven back across the band and meets the other flank.
        let mut steps = 0;
        loop {
            free_motor_step(&mut g, &p, -0.5, p.back_emf_damping(), dt);
            steps += 1;
            if let GearEvent::Impact(tau) = after_step(&mut g, &p, true, 0.0, 0.0, 0.0, 0.0, dt) {
                assert!(tau < 0.0, "{tau}");
                break;
            }
            assert!(steps < 100, "never closed");
        }
        assert!(g.engaged);
        assert_eq!(g.side, -1.0);
        assert!((g.motor_rad + 0.5 * p.backlash_rad).abs() < 1e-7);
    }

    #[test]
    fn the_free_motor_sticks_below_its_dry_friction() {
        let p = Ax12Params::datasheet(12.0, 1f32.to_radians());
        let mut g = engaged(1.0);
        g.engaged = false;
        free_motor_step(&mut g, &p, 0.5 * p.coulomb_nm, 0.0, 0.01);
        assert_eq!(g.motor_rad_s, 0.0);
        free_motor_step(&mut g, &p, 2.0 * p.coulomb_nm, 0.0, 0.01);
        assert!(g.motor_rad_s > 0.0);
    }
}
