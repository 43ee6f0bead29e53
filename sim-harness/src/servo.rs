//! The ROBOTIS AX-12 servo: its control table inputs in register units, its firmware's
//! position controller, and the physical constants of its DC motor and gearbox.
//!
//! Everything here is independent of the physics engine: [`Ax12::update`] turns a sensor
//! reading into a PWM duty, and [`Ax12Params`] turns a duty and a speed into a torque. The
//! coupling to rapier (implicit armature, back-EMF and friction; explicit drive torque;
//! the backlash switch) lives in [`crate::world`].
//!
//! # Sources
//! - ROBOTIS e-manual, AX-12/AX-12A (`emanual.robotis.com/docs/en/dxl/ax/ax-12a`):
//!   stall torque 1.5 N·m at 12 V and 1.5 A, no-load speed 59 rpm at 12 V, 254:1 gear,
//!   position 0–1023 over 0–300°, present speed ≈ 0.111 rpm/unit, present load ≈ 0.1 %/unit
//!   ("an inferred value, not a measured value"), default compliance margin 1, slope 32,
//!   punch 32, torque limit 1023.
//! - Compliance regions: AX-12 manual p. 17 and the RX-64 manual's worked example (goal 512,
//!   margin 5, slope 16, punch 10: beyond 491 full torque, 491→507 falling to punch,
//!   507–517 zero torque), and the e-manual's compliance-slope table (7 steps: 2, 4, … 128).
//! - Torque limit and punch cap the PWM duty (the AX has no current sensor; Trossen forum
//!   t-7527), so the firmware output here is a duty in [−1, 1].
//! - DC motor through the gearbox, output side: τ = η·k·(V·duty − k·ω)/R (Rhoban BAM,
//!   `docs/theory/dc_motor.rst`, with the gearbox efficiency η of Maximo et al. for the
//!   mismatch between the datasheet's current and its speed). See [`Ax12Params::datasheet`].

use core::f32::consts::PI;

use controller::JointLayout;
use servo_bus::registers::PositionTicks;
use servo_bus::startup::GoalLimits;

/// Position units per radian: 1024 steps over 300° (e-manual: "0.29°" resolution).
pub const POSITION_UNITS_PER_RAD: f32 = 1024.0 / (300.0 * PI / 180.0);
/// The raw goal/present position that is 0 rad at the joint (the middle of 0..=1023).
pub const POSITION_CENTRE_RAW: u16 = 512;
/// Largest raw position / speed / torque value of a 10-bit register.
pub const RAW_MAX: u16 = 1023;
/// Moving-speed and present-speed units: 0.111 rpm per unit (e-manual), in rad/s.
pub const SPEED_RAD_S_PER_UNIT: f32 = 0.111 * 2.0 * PI / 60.0;
/// Datasheet stall torque at 12 V, N·m (e-manual, AX-12A).
pub const DATASHEET_STALL_TORQUE_NM: f32 = 1.5;
/// Datasheet stall current at 12 V, A (e-manual, AX-12A).
pub const DATASHEET_STALL_CURRENT_A: f32 = 1.5;
/// Datasheet no-load speed at 12 V, rad/s (59 rpm, e-manual, AX-12A).
pub const DATASHEET_NO_LOAD_SPEED_RAD_S: f32 = 59.0 * 2.0 * PI / 60.0;
/// The only supply voltage ROBOTIS publishes figures for, V.
pub const DATASHEET_VOLTAGE_V: f32 = 12.0;

/// Converts a joint angle to the nearest raw position, clamped to 0..=1023 (NaN lands on
/// the centre).
///
/// This is `servo_bus`'s conversion. An episode's goals go through [`goal_limits`]
/// instead, which also clamps them to the joint's limits as the player does.
pub fn rad_to_raw(rad: f32) -> u16 {
    match PositionTicks::from_radians(rad) {
        Some(t) => t.0,
        None if rad.is_nan() => POSITION_CENTRE_RAW,
        None if rad > 0.0 => RAW_MAX,
        None => 0,
    }
}

/// Converts a raw position to a joint angle (`servo_bus`'s conversion).
pub fn raw_to_rad(raw: u16) -> f32 {
    PositionTicks(raw).to_radians()
}

/// The effective compliance slope of a register value: the e-manual's 7 steps
/// (0–3 → 2, 4–7 → 4, 8–15 → 8, 16–31 → 16, 32–63 → 32, 64–127 → 64, 128–254 → 128).
pub fn effective_slope(register: u8) -> u16 {
    match register {
        0..=3 => 2,
        4..=7 => 4,
        8..=15 => 8,
        16..=31 => 16,
        32..=63 => 32,
        64..=127 => 64,
        _ => 128,
    }
}

/// The AX-12 control-table entries that drive the motor, in register units. These are what a
/// bus master writes; [`Ax12Registers::default`] is the factory state with torque on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ax12Registers {
    /// Torque Enable (register 24). Off: the motor is unpowered and the output is limp.
    pub torque_enable: bool,
    /// Goal Position (registers 30/31), 0..=1023 over 0..300°, 512 = 0 rad at the joint.
    pub goal_position_raw: u16,
    /// Moving Speed (registers 32/33), 0.111 rpm/unit; 0 means "as fast as it can".
    pub moving_speed_raw: u16,
    /// Torque Limit (registers 34/35), 0..=1023: the largest PWM duty, 1023 = 100 %.
    pub torque_limit_raw: u16,
    /// CW Compliance Margin (register 26), position units, used when the goal is below the
    /// present position.
    pub cw_compliance_margin: u8,
    /// CCW Compliance Margin (register 27), used when the goal is above the present position.
    pub ccw_compliance_margin: u8,
    /// CW Compliance Slope (register 28), quantised by [`effective_slope`].
    pub cw_compliance_slope: u8,
    /// CCW Compliance Slope (register 29).
    pub ccw_compliance_slope: u8,
    /// Punch (registers 48/49), 0..=1023: the duty at the edge of the margin.
    pub punch_raw: u16,
}

impl Default for Ax12Registers {
    /// The e-manual's defaults (margin 1, slope 32, punch 32, torque limit 1023), goal at the
    /// centre, no speed limit, torque on.
    fn default() -> Self {
        Ax12Registers {
            torque_enable: true,
            goal_position_raw: POSITION_CENTRE_RAW,
            moving_speed_raw: 0,
            torque_limit_raw: RAW_MAX,
            cw_compliance_margin: 1,
            ccw_compliance_margin: 1,
            cw_compliance_slope: 32,
            ccw_compliance_slope: 32,
            punch_raw: 32,
        }
    }
}

impl Ax12Registers {
    /// Sets the goal from a joint angle, quantised to the nearest position unit.
    pub fn set_goal_rad(&mut self, rad: f32) {
        self.goal_position_raw = rad_to_raw(rad);
    }

    /// The goal as a joint angle.
    pub fn goal_rad(&self) -> f32 {
        raw_to_rad(self.goal_position_raw)
    }

    /// The firmware's duty for a position error `goal − present` in position units, in
    /// [−limit, limit] with limit = torque limit / 1023: zero within the compliance margin,
    /// punch at its edge, rising linearly to the limit over the effective compliance slope.
    pub fn compliance_duty(&self, error_units: i32) -> f32 {
        let (margin, slope) = if error_units > 0 {
            (self.ccw_compliance_margin, self.ccw_compliance_slope)
        } else {
            (self.cw_compliance_margin, self.cw_compliance_slope)
        };
        let e = error_units.unsigned_abs();
        if e <= u32::from(margin) {
            return 0.0;
        }
        let limit = f32::from(self.torque_limit_raw.min(RAW_MAX)) / f32::from(RAW_MAX);
        let punch = (f32::from(self.punch_raw.min(RAW_MAX)) / f32::from(RAW_MAX)).min(limit);
        let ramp = (e - u32::from(margin)) as f32 / f32::from(effective_slope(slope));
        let duty = (punch + ramp * (limit - punch)).min(limit);
        if error_units > 0 { duty } else { -duty }
    }
}

/// Physical constants of one servo, referred to the output shaft, SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ax12Params {
    /// Supply voltage, V.
    pub supply_v: f32,
    /// Winding resistance, Ω.
    pub resistance_ohm: f32,
    /// Torque (= back-EMF) constant at the output, N·m/A = V·s/rad (motor constant × 254).
    pub torque_constant: f32,
    /// Gearbox efficiency η: the fraction of the motor's torque that reaches the output.
    pub gear_efficiency: f32,
    /// Reflected rotor and gear inertia at the output (armature), kg·m².
    pub armature_kgm2: f32,
    /// Coulomb (dry) friction at the output, N·m.
    pub coulomb_nm: f32,
    /// Viscous friction at the output, N·m·s/rad.
    pub viscous_nms: f32,
    /// Total gear backlash (dead band between motor and output side), rad.
    pub backlash_rad: f32,
}

impl Ax12Params {
    /// The datasheet servo at `supply_v`, with `backlash_rad` of gear play.
    ///
    /// Derivation (output side, 12 V figures of the e-manual):
    /// - R = 12 V / 1.5 A = 8 Ω (stall current).
    /// - Friction: no AX-12 identification was found. The values are interpolated on a
    ///   log–log line through Rhoban BAM's identified M1 parameters of the XL-320
    ///   (stall 0.39 N·m: K_c 0.0275, K_v 0.0033, armature 0.00112) and the MX-64 (stall
    ///   6.0 N·m: K_c 0.090, K_v 0.0117, armature 0.0120) at the AX-12's 1.5 N·m:
    ///   K_c ≈ 0.049 N·m, K_v ≈ 0.0062 N·m·s/rad, armature ≈ 0.0036 kg·m².
    /// - The motor's torque at stall, η·k·V/R, is the datasheet stall torque plus the
    ///   Coulomb friction (the datasheet figure is what reaches a load), and the no-load
    ///   speed ω₀ solves η·k·(V − k·ω₀)/R = K_c + K_v·ω₀. With ω₀ = 59 rpm:
    ///   η·k²/R = 1.5/ω₀ − K_v, hence k = (η·k²/R)·V/(η·k·V/R) ≈ 1.80 V·s/rad and η ≈ 0.57
    ///   (the 1.94 V·s/rad that 59 rpm implies against a current-derived k_t ≈ 1.0 N·m/A is
    ///   the gearbox loss the reference notes).
    ///
    /// At another voltage the same motor gives proportionally more or less stall torque
    /// and speed (an assumption: ROBOTIS publishes 12 V figures only).
    pub fn datasheet(supply_v: f32, backlash_rad: f32) -> Ax12Params {
        const COULOMB: f32 = 0.049;
        const VISCOUS: f32 = 0.0062;
        let r = DATASHEET_VOLTAGE_V / DATASHEET_STALL_CURRENT_A;
        let motor_stall = DATASHEET_STALL_TORQUE_NM + COULOMB; // η·k·V/R
        let emf_slope = DATASHEET_STALL_TORQUE_NM / DATASHEET_NO_LOAD_SPEED_RAD_S - VISCOUS; // η·k²/R
        let k = emf_slope * DATASHEET_VOLTAGE_V / motor_stall;
        let eta = motor_stall * r / (k * DATASHEET_VOLTAGE_V);
        Ax12Params {
            supply_v,
            resistance_ohm: r,
            torque_constant: k,
            gear_efficiency: eta,
            armature_kgm2: 0.0036,
            coulomb_nm: COULOMB,
            viscous_nms: VISCOUS,
            backlash_rad,
        }
    }

    /// The drive torque of a PWM duty at zero speed, N·m: η·k·V·duty/R.
    pub fn drive_torque(&self, duty: f32) -> f32 {
        self.gear_efficiency * self.torque_constant * self.supply_v * duty / self.resistance_ohm
    }

    /// The back-EMF damping η·k²/R, N·m·s/rad: with the windings driven (torque on) the
    /// H-bridge keeps them closed, so the motor brakes in proportion to its speed.
    pub fn back_emf_damping(&self) -> f32 {
        self.gear_efficiency * self.torque_constant * self.torque_constant / self.resistance_ohm
    }

    /// The motor current at a duty and an output speed, A.
    pub fn current(&self, duty: f32, speed_rad_s: f32) -> f32 {
        (self.supply_v * duty - self.torque_constant * speed_rad_s) / self.resistance_ohm
    }

    /// The ideal stall torque at full duty, N·m (what the motor can hold minus friction).
    pub fn stall_torque(&self) -> f32 {
        self.drive_torque(1.0) - self.coulomb_nm
    }

    /// The ideal no-load speed at full duty, rad/s.
    pub fn no_load_speed(&self) -> f32 {
        (self.drive_torque(1.0) - self.coulomb_nm) / (self.back_emf_damping() + self.viscous_nms)
    }
}

/// One AX-12: its registers, its physical constants and its firmware state.
#[derive(Clone, Debug)]
pub struct Ax12 {
    /// The control-table inputs.
    pub registers: Ax12Registers,
    /// The physical constants.
    pub params: Ax12Params,
    /// Firmware state: the internal set point in position units, which slews toward the goal
    /// at the moving speed (or jumps to it when the moving speed is 0).
    reference_units: f32,
    /// The duty the firmware applied at its last update, in [−1, 1].
    duty: f32,
    /// Present position (output-side sensor), raw.
    present_position_raw: u16,
    /// Present output speed, rad/s.
    present_speed_rad_s: f32,
    /// d(duty)/d(−output) on the compliance slope, per rad.
    duty_gain: f32,
}

impl Ax12 {
    /// A servo with factory registers, holding `start_rad`.
    pub fn new(params: Ax12Params, start_rad: f32) -> Ax12 {
        let mut registers = Ax12Registers::default();
        registers.set_goal_rad(start_rad);
        let raw = rad_to_raw(start_rad);
        Ax12 {
            registers,
            params,
            reference_units: f32::from(raw),
            duty: 0.0,
            present_position_raw: raw,
            present_speed_rad_s: 0.0,
            duty_gain: 0.0,
        }
    }

    /// One firmware update: reads the output-side sensor (the potentiometer is on the output
    /// shaft, so gear play is inside the loop), slews the set point over `dt_s` and returns
    /// the new PWM duty.
    pub fn update(&mut self, output_rad: f32, output_speed_rad_s: f32, dt_s: f32) -> f32 {
        self.present_position_raw = rad_to_raw(output_rad);
        self.present_speed_rad_s = output_speed_rad_s;
        let goal = f32::from(self.registers.goal_position_raw.min(RAW_MAX));
        if self.registers.moving_speed_raw == 0 {
            self.reference_units = goal;
        } else {
            let max_step = f32::from(self.registers.moving_speed_raw.min(RAW_MAX))
                * SPEED_RAD_S_PER_UNIT
                * POSITION_UNITS_PER_RAD
                * dt_s;
            let d = goal - self.reference_units;
            self.reference_units += if d > max_step {
                max_step
            } else if d < -max_step {
                -max_step
            } else {
                d
            };
        }
        self.duty_gain = 0.0;
        self.duty = if self.registers.torque_enable {
            let error = (self.reference_units + 0.5) as i32 - i32::from(self.present_position_raw);
            let duty = self.registers.compliance_duty(error);
            let limit =
                f32::from(self.registers.torque_limit_raw.min(RAW_MAX)) / f32::from(RAW_MAX);
            if duty != 0.0 && duty.abs() < limit {
                // On the compliance slope: the duty falls by (limit − punch)/slope per unit
                // the output moves towards the goal.
                let (margin, slope) = if error > 0 {
                    (
                        self.registers.ccw_compliance_margin,
                        self.registers.ccw_compliance_slope,
                    )
                } else {
                    (
                        self.registers.cw_compliance_margin,
                        self.registers.cw_compliance_slope,
                    )
                };
                let _ = margin;
                let punch = (f32::from(self.registers.punch_raw.min(RAW_MAX)) / f32::from(RAW_MAX))
                    .min(limit);
                self.duty_gain =
                    (limit - punch) / f32::from(effective_slope(slope)) * POSITION_UNITS_PER_RAD;
            }
            duty
        } else {
            0.0
        };
        self.duty
    }

    /// The local slope of the firmware's duty against the output angle at the last update,
    /// duty per rad (≥ 0: the duty falls as the output moves towards the goal). Non-zero only
    /// on the compliance slope, where the simulation treats it as an implicit spring.
    pub fn duty_gain_per_rad(&self) -> f32 {
        self.duty_gain
    }

    /// Re-synchronises the firmware to a pose without dynamics (after a reset).
    pub fn reset_to(&mut self, output_rad: f32) {
        self.present_position_raw = rad_to_raw(output_rad);
        self.reference_units = f32::from(self.present_position_raw);
        self.registers.goal_position_raw = self.present_position_raw;
        self.duty = 0.0;
        self.duty_gain = 0.0;
        self.present_speed_rad_s = 0.0;
    }

    /// The PWM duty of the last update, in [−1, 1].
    pub fn duty(&self) -> f32 {
        self.duty
    }

    /// The drive torque of the last update at zero speed, N·m.
    pub fn drive_torque(&self) -> f32 {
        self.params.drive_torque(self.duty)
    }

    /// Present Position (registers 36/37), raw.
    pub fn present_position_raw(&self) -> u16 {
        self.present_position_raw
    }

    /// Present Position as a joint angle (quantised like the register).
    pub fn present_position_rad(&self) -> f32 {
        raw_to_rad(self.present_position_raw)
    }

    /// Present Speed, rad/s (output side).
    pub fn present_speed_rad_s(&self) -> f32 {
        self.present_speed_rad_s
    }

    /// Present Speed (registers 38/39) in the register's format: 0..=1023 units of
    /// 0.111 rpm, bit 10 set for CW (negative) rotation.
    pub fn present_speed_raw(&self) -> u16 {
        direction_magnitude(self.present_speed_rad_s / SPEED_RAD_S_PER_UNIT)
    }

    /// Present Load (registers 40/41) in the register's format: the PWM duty in 0..=1023
    /// (the AX infers it, it does not measure it), bit 10 set for CW.
    pub fn present_load_raw(&self) -> u16 {
        direction_magnitude(self.duty * f32::from(RAW_MAX))
    }
}

fn direction_magnitude(x: f32) -> u16 {
    let m = x.abs().min(f32::from(RAW_MAX)) + 0.5;
    let m = if m.is_finite() { m as u16 } else { 0 };
    if x < 0.0 { m | 0x400 } else { m }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_units_round_trip_and_clamp() {
        assert_eq!(rad_to_raw(0.0), 512);
        assert_eq!(rad_to_raw(150f32.to_radians()), 1023);
        assert_eq!(rad_to_raw(-150f32.to_radians()), 0);
        assert_eq!(rad_to_raw(10.0), 1023);
        assert_eq!(rad_to_raw(f32::NAN), 512);
        // 0.29° per unit (e-manual)
        assert!((raw_to_rad(513).to_degrees() - 0.293).abs() < 1e-3);
        for raw in [0u16, 1, 511, 512, 700, 1023] {
            assert_eq!(rad_to_raw(raw_to_rad(raw)), raw);
        }
    }

    #[test]
    fn compliance_slope_has_seven_steps() {
        let steps: Vec<u16> = [0u8, 3, 4, 7, 8, 15, 16, 31, 32, 63, 64, 127, 128, 254]
            .iter()
            .map(|&r| effective_slope(r))
            .collect();
        assert_eq!(steps, [2, 2, 4, 4, 8, 8, 16, 16, 32, 32, 64, 64, 128, 128]);
    }

    /// The RX-64 manual's worked example (same firmware family): goal 512, margin 5,
    /// slope 16, punch 10. Beyond 491 full torque, 491→507 falling linearly to punch,
    /// 507–517 no torque, and the mirror image above the goal.
    #[test]
    fn compliance_regions_match_the_manuals_worked_example() {
        let regs = Ax12Registers {
            goal_position_raw: 512,
            cw_compliance_margin: 5,
            ccw_compliance_margin: 5,
            cw_compliance_slope: 16,
            ccw_compliance_slope: 16,
            punch_raw: 10,
            ..Ax12Registers::default()
        };
        let duty_at = |present: i32| regs.compliance_duty(512 - present);
        // Full torque beyond 491 (and below 533 on the other side).
        for p in [0, 300, 480, 491] {
            assert_eq!(duty_at(p), 1.0, "present {p}");
        }
        for p in [533, 600, 1023] {
            assert_eq!(duty_at(p), -1.0, "present {p}");
        }
        // Zero torque for 507..=517.
        for p in 507..=517 {
            assert_eq!(duty_at(p), 0.0, "present {p}");
        }
        // Linear between: at 506 one unit past the margin, at 499 halfway.
        let punch = 10.0 / 1023.0;
        assert!((duty_at(506) - (punch + (1.0 - punch) / 16.0)).abs() < 1e-6);
        assert!((duty_at(499) - (punch + (1.0 - punch) * 8.0 / 16.0)).abs() < 1e-6);
        let mut last = 0.0;
        for p in (491..=506).rev() {
            let d = duty_at(p);
            assert!(d > last, "monotonic at {p}");
            last = d;
        }
        // Symmetric above the goal.
        assert_eq!(duty_at(518), -duty_at(506));
    }

    #[test]
    fn torque_limit_caps_duty_and_punch() {
        let regs = Ax12Registers {
            torque_limit_raw: 512,
            punch_raw: 800,
            ..Ax12Registers::default()
        };
        let cap = 512.0 / 1023.0;
        assert!((regs.compliance_duty(500) - cap).abs() < 1e-6);
        assert!((regs.compliance_duty(2) - cap).abs() < 1e-6);
        assert_eq!(regs.compliance_duty(1), 0.0);
    }

    #[test]
    fn datasheet_constants_reproduce_the_datasheet() {
        let p = Ax12Params::datasheet(12.0, 0.0);
        assert!((p.stall_torque() - 1.5).abs() < 1e-4);
        assert!((p.no_load_speed() - DATASHEET_NO_LOAD_SPEED_RAD_S).abs() < 1e-3);
        assert!((p.current(1.0, 0.0) - 1.5).abs() < 1e-5);
        assert!(p.gear_efficiency > 0.4 && p.gear_efficiency < 0.8);
        // Half the voltage: the motor torque halves.
        let half = Ax12Params::datasheet(6.0, 0.0);
        assert!((half.drive_torque(1.0) - p.drive_torque(1.0) / 2.0).abs() < 1e-5);
    }

    #[test]
    fn moving_speed_slews_the_set_point() {
        let mut s = Ax12::new(Ax12Params::datasheet(12.0, 0.0), 0.0);
        // 100 units = 11.1 rpm ≈ 1.162 rad/s ≈ 341 position units/s.
        s.registers.moving_speed_raw = 100;
        s.registers.set_goal_rad(1.0);
        for _ in 0..10 {
            s.update(0.0, 0.0, 0.01);
        }
        let expected = 512.0 + 100.0 * SPEED_RAD_S_PER_UNIT * POSITION_UNITS_PER_RAD * 0.1;
        assert!((s.reference_units - expected).abs() < 0.01);
        s.registers.moving_speed_raw = 0;
        s.update(0.0, 0.0, 0.01);
        assert_eq!(s.reference_units, f32::from(rad_to_raw(1.0)));
    }

    #[test]
    fn torque_off_gives_no_duty_and_registers_report_direction() {
        let mut s = Ax12::new(Ax12Params::datasheet(12.0, 0.0), 0.0);
        s.registers.set_goal_rad(-0.5);
        assert!(s.update(0.0, -1.0, 0.01) < 0.0);
        assert!(s.present_load_raw() & 0x400 != 0);
        assert_eq!(s.present_load_raw() & 0x3FF, 1023);
        assert_eq!(s.present_speed_raw(), 0x400 | 86); // 1 rad/s = 86.0 units
        s.registers.torque_enable = false;
        assert_eq!(s.update(0.0, 0.0, 0.01), 0.0);
    }
}

#[cfg(test)]
mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Whatever the registers, the duty stays within the torque limit, is zero within
        /// the margin, odd in the error when both sides are configured alike, and grows
        /// with the error.
        #[test]
        fn compliance_duty_is_bounded_odd_and_monotonic(
            margin in 0u8..=255, slope in 0u8..=255, punch in 0u16..=2000,
            limit in 0u16..=2000, e in 0i32..=1023,
        ) {
            let r = Ax12Registers {
                cw_compliance_margin: margin, ccw_compliance_margin: margin,
                cw_compliance_slope: slope, ccw_compliance_slope: slope,
                punch_raw: punch, torque_limit_raw: limit,
                ..Ax12Registers::default()
            };
            let cap = f32::from(limit.min(RAW_MAX)) / f32::from(RAW_MAX);
            let d = r.compliance_duty(e);
            prop_assert!((0.0..=cap + 1e-6).contains(&d));
            prop_assert_eq!(r.compliance_duty(-e), -d);
            if e <= i32::from(margin) { prop_assert_eq!(d, 0.0); }
            prop_assert!(r.compliance_duty(e + 1) >= d);
        }

        #[test]
        fn positions_round_trip_through_raw(raw in 0u16..=1023) {
            prop_assert_eq!(rad_to_raw(raw_to_rad(raw)), raw);
        }
    }
}

/// The goal limits of a joint layout, as the player and the firmware take them
/// (`servo_bus::startup::check_all`): the ticks nearest each joint's limits. A simulated
/// episode turns every target into [`GoalLimits::goal`] of these, the very tick the bus
/// carries, so a goal at a joint limit is the same tick in the sim and on a robot.
/// `None` if a joint's range holds no tick or its servo ID is not a servo's.
pub fn goal_limits<const J: usize>(layout: &JointLayout<J>) -> Option<[GoalLimits; J]> {
    let limits: Vec<GoalLimits> = layout
        .joints
        .iter()
        .map(|j| {
            GoalLimits::from_radians(servo_bus::Id::servo(j.servo_id).ok()?, j.min_rad, j.max_rad)
        })
        .collect::<Option<_>>()?;
    limits.try_into().ok()
}

/// The goal packets on their way to the servos, shared by both engines: a packet sent at
/// physics step `n` arrives at step `n + ⌈latency / dt⌉` (`SimConfig::bus_latency_s`).
#[derive(Clone, Debug, Default)]
pub(crate) struct GoalQueue(std::collections::VecDeque<(u64, Vec<(usize, PositionTicks)>)>);

impl GoalQueue {
    /// Queues `goals` (servo index, goal tick) sent at step `now`.
    pub(crate) fn send(
        &mut self,
        now: u64,
        latency_s: f32,
        dt_s: f32,
        goals: &[(usize, PositionTicks)],
    ) {
        let latency_steps = (latency_s / dt_s).ceil() as u64;
        self.0.push_back((now + latency_steps, goals.to_vec()));
    }

    /// Writes every packet due by step `now` into the servos' goal registers, in order.
    pub(crate) fn deliver(&mut self, now: u64, servos: &mut [Ax12]) {
        while self.0.front().is_some_and(|(due, _)| *due <= now) {
            if let Some((_, goals)) = self.0.pop_front() {
                for (k, g) in goals {
                    if let Some(s) = servos.get_mut(k) {
                        s.registers.goal_position_raw = g.0;
                    }
                }
            }
        }
    }

    /// Drops every packet in flight (a new pose).
    pub(crate) fn clear(&mut self) {
        self.0.clear();
    }
}

/// The servos' firmware on its own clock: on every `period_steps`-th physics step each
/// servo reads its joint's `(angle, velocity)` and updates its control loop over `dt_s`.
pub(crate) fn firmware_tick(
    servos: &mut [Ax12],
    states: &[(f32, f32)],
    step: u64,
    period_steps: u32,
    dt_s: f32,
) {
    if step % u64::from(period_steps) == 0 {
        for (s, &(q, v)) in servos.iter_mut().zip(states) {
            s.update(q, v, dt_s);
        }
    }
}
