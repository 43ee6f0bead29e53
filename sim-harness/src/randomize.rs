//! Domain randomisation: ranges of robot and floor settings, one draw per episode from that
//! episode's seed, so a search breeds a gait for many robots instead of one. `evolve`'s
//! `[randomize]` table is a [`Randomization`].
//!
//! A draw is a pure function of the ranges, the nominal episode and the seed (its own
//! random stream of the seed, apart from the servo, push and floor streams), so a
//! randomised episode is reproduced from its seed alone.

use rand_core::Rng;
use serde::{Deserialize, Serialize};

use crate::episode::{EpisodeConfig, stream};

/// The random stream of a seed that the draw uses (the episode uses 1 to 3).
const RANDOMIZE_STREAM: u64 = 4;

/// Ranges to draw an episode's robot from. Every key is optional; an absent one keeps the
/// nominal value. `[lo, hi]` ranges are uniform.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Randomization {
    /// Gear backlash of every joint, degrees (then spread per joint by the noise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backlash_deg: Option<[f32; 2]>,
    /// Servo supply voltage, V.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supply_v: Option<[f32; 2]>,
    /// Floor friction coefficient.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<[f32; 2]>,
    /// The servos' relative spread (each servo is drawn within ± it), replacing the
    /// noise's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub servo_spread: Option<[f32; 2]>,
    /// Bus latency added to the nominal one, ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extra_latency_ms: Option<[f32; 2]>,
    /// The torso's mass and inertia times this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torso_mass_scale: Option<[f32; 2]>,
    /// The torso's centre of mass moved forward (x) and sideways (y) by up to ± this, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torso_com_offset_mm: Option<f32>,
    /// Every push's force times this.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub push_scale: Option<[f32; 2]>,
    /// The compliance slope of every servo: one of the e-manual's levels (2, 4, … 128)
    /// within `[lo, hi]`, each equally likely.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compliance_slope: Option<[u8; 2]>,
}

/// Why a [`Randomization`] cannot be used: the key and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct RandomizeError {
    /// The key.
    pub key: &'static str,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl core::fmt::Display for RandomizeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "randomize.{}: {}", self.key, self.reason)
    }
}

impl std::error::Error for RandomizeError {}

/// The e-manual's compliance-slope levels within `[lo, hi]`.
fn slope_levels([lo, hi]: [u8; 2]) -> impl Iterator<Item = u8> {
    [2u8, 4, 8, 16, 32, 64, 128]
        .into_iter()
        .filter(move |l| (lo..=hi).contains(l))
}

/// Draws a uniform number in [lo, hi].
fn draw(rng: &mut impl Rng, [lo, hi]: [f32; 2]) -> f32 {
    let u = (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32;
    lo + (hi - lo) * u
}

impl Randomization {
    /// Every key drawn, over ranges that span the default transfer matrix's rows
    /// (backlash 0.5–3°, 10.5–12.6 V, friction 0.5–1.0, spread ±5–20 %, up to 10 ms more
    /// latency, torso +0–15 % and 10 mm, pushes ×1–2, slopes 16–64): the widest robot
    /// family the matrix judges, for tests and as a start for a `[randomize]` table.
    pub fn wide() -> Randomization {
        Randomization {
            backlash_deg: Some([0.5, 3.0]),
            supply_v: Some([10.5, 12.6]),
            friction: Some([0.5, 1.0]),
            servo_spread: Some([0.05, 0.2]),
            extra_latency_ms: Some([0.0, 10.0]),
            torso_mass_scale: Some([1.0, 1.15]),
            torso_com_offset_mm: Some(10.0),
            push_scale: Some([1.0, 2.0]),
            compliance_slope: Some([16, 64]),
        }
    }

    /// True when nothing is randomised.
    pub fn is_empty(&self) -> bool {
        *self == Randomization::default()
    }

    /// Checks that every range is finite, ordered and within what the world accepts (a
    /// draw of a checked randomisation on a valid episode is a valid episode).
    pub fn validate(&self) -> Result<(), RandomizeError> {
        let range = |key, r: Option<[f32; 2]>, min: f32, max: f32| match r {
            Some([lo, hi]) if !(lo.is_finite() && hi.is_finite() && lo <= hi) => {
                Err(RandomizeError {
                    key,
                    reason: "must be [lo, hi] with lo <= hi",
                })
            }
            Some([lo, hi]) if lo < min || hi > max => Err(RandomizeError {
                key,
                reason: "out of range (see the README)",
            }),
            _ => Ok(()),
        };
        range("backlash_deg", self.backlash_deg, 0.0, 10.0)?;
        range("supply_v", self.supply_v, 5.0, 15.0)?;
        range("friction", self.friction, 0.05, 2.0)?;
        range("servo_spread", self.servo_spread, 0.0, 0.5)?;
        range("extra_latency_ms", self.extra_latency_ms, 0.0, 100.0)?;
        range("torso_mass_scale", self.torso_mass_scale, 0.5, 2.0)?;
        range("push_scale", self.push_scale, 0.0, 10.0)?;
        if let Some(o) = self.torso_com_offset_mm {
            if !(o.is_finite() && (0.0..=30.0).contains(&o)) {
                return Err(RandomizeError {
                    key: "torso_com_offset_mm",
                    reason: "must be in [0, 30] mm",
                });
            }
        }
        if let Some(r) = self.compliance_slope {
            if slope_levels(r).next().is_none() {
                return Err(RandomizeError {
                    key: "compliance_slope",
                    reason: "must be [lo, hi] holding one of 2, 4, 8, 16, 32, 64, 128",
                });
            }
        }
        Ok(())
    }

    /// The episode of `seed`: `nominal` with every randomised setting drawn from the
    /// seed's own stream. The draws are made in a fixed order whether a key is set or not,
    /// so adding a key does not change the others' values.
    pub fn apply(&self, nominal: &EpisodeConfig, seed: u64) -> EpisodeConfig {
        let mut rng = stream(seed, RANDOMIZE_STREAM);
        let mut c = nominal.clone();
        let mut next = |r: Option<[f32; 2]>| {
            let v = draw(&mut rng, r.unwrap_or([0.0, 0.0]));
            r.map(|_| v)
        };
        if let Some(b) = next(self.backlash_deg) {
            c.sim.backlash_rad = b.to_radians();
        }
        if let Some(v) = next(self.supply_v) {
            c.sim.supply_v = v;
        }
        if let Some(f) = next(self.friction) {
            c.sim.floor_friction = f;
        }
        if let Some(s) = next(self.servo_spread) {
            c.noise.servo_spread = s;
        }
        if let Some(ms) = next(self.extra_latency_ms) {
            c.sim.bus_latency_s += ms / 1000.0;
        }
        if let Some(k) = next(self.torso_mass_scale) {
            c.sim.torso_mass_scale *= k;
        }
        let off = self.torso_com_offset_mm.map(|o| [-o, o]);
        if let (Some(x), Some(y)) = (next(off), next(off)) {
            c.sim.torso_com_offset_m[0] += x / 1000.0;
            c.sim.torso_com_offset_m[1] += y / 1000.0;
        }
        if let Some(k) = next(self.push_scale) {
            c.noise = c.noise.with_push_scale(k);
        }
        let pick = rng.next_u32();
        if let Some(r) = self.compliance_slope {
            let n = slope_levels(r).count();
            if let Some(l) = slope_levels(r).nth(pick as usize % n.max(1)) {
                c.sim.compliance_slope = l;
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_draw_is_a_function_of_the_seed_within_the_ranges() {
        let r = Randomization::wide();
        r.validate().unwrap();
        let nominal = EpisodeConfig::default();
        let a = r.apply(&nominal, 7);
        assert_eq!(a, r.apply(&nominal, 7));
        assert_ne!(a, r.apply(&nominal, 8));
        for seed in 0..200 {
            let c = r.apply(&nominal, seed);
            let b = c.sim.backlash_rad.to_degrees();
            assert!((0.5 - 1e-4..=3.0 + 1e-4).contains(&b), "{b}");
            assert!((10.5..=12.6).contains(&c.sim.supply_v));
            assert!((0.5..=1.0).contains(&c.sim.floor_friction));
            assert!((0.05..=0.2).contains(&c.noise.servo_spread));
            let extra = c.sim.bus_latency_s - nominal.sim.bus_latency_s;
            assert!((-1e-6..=0.010 + 1e-6).contains(&extra));
            assert!((1.0..=1.15).contains(&c.sim.torso_mass_scale));
            assert!(
                c.sim.torso_com_offset_m[..2]
                    .iter()
                    .all(|o| o.abs() <= 0.010)
            );
            assert_eq!(c.sim.torso_com_offset_m[2], 0.0);
            assert!([16, 32, 64].contains(&c.sim.compliance_slope));
            c.sim.validate().unwrap();
        }
        // Nothing randomised: the nominal episode.
        assert_eq!(Randomization::default().apply(&nominal, 3), nominal);
        // A key's draw does not move when another key is added.
        let only_v = Randomization {
            supply_v: Some([10.5, 12.6]),
            ..Randomization::default()
        };
        assert_eq!(
            only_v.apply(&nominal, 11).sim.supply_v,
            r.apply(&nominal, 11).sim.supply_v
        );
    }

    #[test]
    fn bad_ranges_name_their_key() {
        let bad = Randomization {
            friction: Some([1.0, 0.5]),
            ..Randomization::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "friction");
        let bad = Randomization {
            supply_v: Some([10.0, 40.0]),
            ..Randomization::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("randomize.supply_v")
        );
        let bad = Randomization {
            compliance_slope: Some([33, 63]),
            ..Randomization::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "compliance_slope");
    }
}
