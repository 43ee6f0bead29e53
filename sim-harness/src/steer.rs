//! The steering test of a closed-loop genome: the heading setpoint steps by `turn_deg` at
//! `at_s` into the run, and the robot must turn and then hold the new heading within
//! `tolerance_deg` for the rest of the episode, without falling.
//!
//! The setpoint reaches the controller as `Sensors::heading_setpoint_cdeg` through the
//! episode's heading schedule ([`EpisodeConfig::heading_schedule_deg`]), exactly as
//! `play --heading-deg` and the stdin `h D` command send it on the robot. The path's limits
//! are lifted (they are drawn for the straight walk), so only a fall ends an episode. The
//! robot is given `turn_s` to turn; from `at_s + turn_s` to the end its torso heading
//! (the yaw of the torso's x axis, [`crate::Metrics::heading_rad`]) is compared with the new
//! setpoint at every sample.
//!
//! Deterministic: each seed's episode is a function of the genome, the configuration and
//! the seed; the seeds run in parallel on the current rayon pool and are collected in
//! order.

use std::path::Path;

use controller::Genome;
use plotters::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::episode::{Episode, EpisodeConfig, SimError};
use crate::model::RobotModel;

/// What the test asks.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteerTest {
    /// Run time of the setpoint step, s.
    pub at_s: f64,
    /// The new setpoint, degrees counterclockwise seen from above (the old one is 0).
    pub turn_deg: f32,
    /// Time allowed for the turn, s: the heading is judged from `at_s + turn_s` on.
    pub turn_s: f64,
    /// Largest allowed |heading − setpoint| while judged, degrees.
    pub tolerance_deg: f32,
    /// Time between two samples of the track, s.
    pub sample_s: f64,
}

impl Default for SteerTest {
    /// The closed-loop issue's test: 45° at 30 s, held within 10°; 15 s to turn.
    fn default() -> Self {
        SteerTest {
            at_s: 30.0,
            turn_deg: 45.0,
            turn_s: 15.0,
            tolerance_deg: 10.0,
            sample_s: 0.5,
        }
    }
}

/// One sample of a seed's track.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackPoint {
    /// Run time, s.
    pub t_s: f64,
    /// Torso position on the floor, m (x forward at the start, y left).
    pub x_m: f32,
    /// See `x_m`.
    pub y_m: f32,
    /// Torso heading, degrees.
    pub heading_deg: f32,
    /// The heading as the controller knows it: the yaw it integrated from the gyro, plus
    /// the torso heading at the run's start (its zero), degrees. Its difference from
    /// `heading_deg` is what the heading error input is off by.
    pub estimate_deg: f32,
}

/// One seed's episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteerRun {
    /// The noise seed.
    pub seed: u64,
    /// It fell (or the simulation went unstable) before the end.
    pub fell: bool,
    /// Run time survived, s.
    pub survived_s: f64,
    /// Largest |heading| before the step, degrees.
    pub max_error_before_deg: f32,
    /// Largest |heading − setpoint| while judged, degrees (NaN if it fell before).
    pub max_error_after_deg: f32,
    /// Mean heading while judged, degrees.
    pub mean_heading_after_deg: f32,
    /// Median |heading − setpoint| of the judged samples, degrees (NaN if none): how
    /// close the robot keeps the heading most of the time, where the largest error also
    /// counts every step's yaw sway and every push.
    #[serde(default)]
    pub median_error_after_deg: f32,
    /// Share of the judged samples within the tolerance, 0 to 1 (NaN if none).
    #[serde(default)]
    pub within_tolerance_share: f32,
    /// Largest |estimate − heading| of the track ([`TrackPoint::estimate_deg`]), degrees:
    /// how far the controller's own heading strayed from the true one.
    pub max_estimate_error_deg: f32,
    /// No fall, and the heading within the tolerance all the while it was judged.
    pub passed: bool,
    /// The track, one point per `sample_s`.
    pub track: Vec<TrackPoint>,
}

/// The test over many seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteerReport {
    /// The test.
    pub test: SteerTest,
    /// Episode length, s.
    pub seconds: f64,
    /// The SHA-256 of the genome's binary file.
    pub genome_sha256: String,
    /// Seeds that passed.
    pub passed: usize,
    /// Every seed's episode, in seed order.
    pub runs: Vec<SteerRun>,
}

/// The configuration of a steering episode: `nominal` with the setpoint step and without
/// the path's limits.
pub fn steer_config(nominal: &EpisodeConfig, test: &SteerTest) -> EpisodeConfig {
    let mut cfg = nominal.clone();
    cfg.heading_schedule_deg = vec![(test.at_s, test.turn_deg)];
    cfg.abort = cfg.abort.falls_only();
    cfg
}

/// `a − b` wrapped into (−180°, 180°].
fn angle_diff_deg(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(360.0);
    if d > 180.0 { d - 360.0 } else { d }
}

/// Runs one seed.
pub fn run_one(
    genome: &Genome,
    cfg: &EpisodeConfig,
    test: &SteerTest,
    seed: u64,
) -> Result<SteerRun, SimError> {
    let mut ep = Episode::new(genome, cfg, seed)?;
    let torso = RobotModel::bioloid().root_link();
    let mut track = Vec::new();
    let mut next_sample = 0.0;
    let (mut before, mut sum) = (0.0f32, 0.0f64);
    // |heading − setpoint| of every judged sample.
    let mut judged = Vec::new();
    let mut zero_deg = None;
    let mut estimate_error = 0.0f32;
    while !ep.is_done() {
        ep.step();
        let m = ep.metrics();
        // Before the run starts the survived time stays at 0: sample from its first step.
        if m.survived_s <= 0.0 || m.survived_s + 1e-9 < next_sample {
            continue;
        }
        next_sample += test.sample_s;
        let (p, _) = ep.world().link_pose(torso);
        let heading = m.heading_rad.to_degrees() as f32;
        let zero = *zero_deg.get_or_insert(heading);
        let estimate = zero + ep.controller().yaw_rad().to_degrees();
        estimate_error = estimate_error.max(angle_diff_deg(estimate, heading).abs());
        track.push(TrackPoint {
            t_s: m.survived_s,
            x_m: p[0],
            y_m: p[1],
            heading_deg: heading,
            estimate_deg: estimate,
        });
        if m.survived_s < test.at_s {
            before = before.max(heading.abs());
        } else if m.survived_s >= test.at_s + test.turn_s {
            judged.push(angle_diff_deg(heading, test.turn_deg).abs());
            sum += f64::from(heading);
        }
    }
    let m = ep.metrics();
    let fell = m.aborted.is_some();
    let n = judged.len();
    let after = judged.iter().copied().reduce(f32::max).unwrap_or(f32::NAN);
    let (mean_heading_after_deg, within_tolerance_share) = if n > 0 {
        let within = judged.iter().filter(|e| **e <= test.tolerance_deg).count();
        ((sum / n as f64) as f32, within as f32 / n as f32)
    } else {
        (f32::NAN, f32::NAN)
    };
    Ok(SteerRun {
        seed,
        fell,
        survived_s: m.survived_s,
        max_error_before_deg: before,
        max_error_after_deg: after,
        mean_heading_after_deg,
        median_error_after_deg: median(judged).unwrap_or(f32::NAN),
        within_tolerance_share,
        max_estimate_error_deg: estimate_error,
        passed: !fell && n > 0 && after <= test.tolerance_deg,
        track,
    })
}

/// The median of `v` (the upper one of an even count), `None` if empty.
fn median(mut v: Vec<f32>) -> Option<f32> {
    v.sort_by(f32::total_cmp);
    v.get(v.len() / 2).copied()
}

/// Runs the test on every seed of `seeds`, in parallel on the current rayon pool.
pub fn run_steer(
    genome: &Genome,
    nominal: &EpisodeConfig,
    test: &SteerTest,
    seeds: &[u64],
) -> Result<SteerReport, SimError> {
    let cfg = steer_config(nominal, test);
    let runs = seeds
        .par_iter()
        .map(|&s| run_one(genome, &cfg, test, s))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(SteerReport {
        test: *test,
        seconds: nominal.duration_s,
        genome_sha256: genome.sha256_hex(),
        passed: runs.iter().filter(|r| r.passed).count(),
        runs,
    })
}

impl SteerReport {
    /// One line: the seeds that passed and the figures behind it.
    pub fn summary(&self) -> String {
        let fell = self.runs.iter().filter(|r| r.fell).count();
        let standing = || self.runs.iter().filter(|r| !r.fell);
        let worst = match standing().map(|r| r.max_error_after_deg).reduce(f32::max) {
            Some(w) => format!("largest error of those standing {w:.1}°"),
            None => "none stood to the end".to_string(),
        };
        let estimate = median(self.runs.iter().map(|r| r.max_estimate_error_deg).collect())
            .map_or(String::new(), |m| {
                format!("; the controller's heading off by up to {m:.1}° (median seed)")
            });
        let typical = match (
            median(standing().map(|r| r.median_error_after_deg).collect()),
            median(standing().map(|r| r.within_tolerance_share).collect()),
        ) {
            (Some(e), Some(share)) => format!(
                "; median error {e:.1}°, within {}° {:.0} % of the time (median seed)",
                self.test.tolerance_deg,
                100.0 * share
            ),
            _ => String::new(),
        };
        format!(
            "steering {}° at {} s, held within {}° from {} s: {}/{} seeds passed ({} fell; \
             {worst}{typical}{estimate})",
            self.test.turn_deg,
            self.test.at_s,
            self.test.tolerance_deg,
            self.test.at_s + self.test.turn_s,
            self.passed,
            self.runs.len(),
            fell,
        )
    }

    /// Draws the tracks seen from above: green the seeds that passed, red the others, a
    /// dot where the setpoint stepped, and the two headings as dashed rays from the start.
    pub fn draw_png(&self, path: &Path, title: &str) -> Result<(), String> {
        crate::filmstrip::register_font();
        let pts = self.runs.iter().flat_map(|r| r.track.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (-0.2f32, 0.5f32, -0.5f32, 0.5f32);
        for p in pts {
            x0 = x0.min(p.x_m);
            x1 = x1.max(p.x_m);
            y0 = y0.min(p.y_m);
            y1 = y1.max(p.y_m);
        }
        // Equal scales on both axes.
        let span = (x1 - x0).max(y1 - y0) * 1.08;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let (x0, x1, y0, y1) = (
            cx - span / 2.0,
            cx + span / 2.0,
            cy - span / 2.0,
            cy + span / 2.0,
        );
        let root = BitMapBackend::new(path, (820, 880)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        // The summary wrapped at its "; " to fit the width (about 115 characters a line).
        let mut lines = vec![title.to_string()];
        let mut line = String::new();
        for part in self.summary().split_inclusive("; ") {
            if !line.is_empty() && line.len() + part.len() > 115 {
                lines.push(std::mem::take(&mut line));
            }
            line.push_str(part);
        }
        lines.push(line);
        let (head, body) = root.split_vertically(16 + 18 * lines.len() as u32);
        for (k, text) in lines.into_iter().enumerate() {
            let (y, px) = if k == 0 {
                (8, 18)
            } else {
                (16 + 18 * k as i32, 13)
            };
            head.draw(&Text::new(
                text,
                (14, y),
                ("sans-serif", px).into_font().color(&BLACK),
            ))
            .map_err(|e| e.to_string())?;
        }
        let mut chart = ChartBuilder::on(&body)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc("x, m (the walking direction at the start)")
            .y_desc("y, m (left)")
            .draw()
            .map_err(|e| e.to_string())?;
        let ray = |deg: f32| {
            let r = span;
            let (s, c) = deg.to_radians().sin_cos();
            vec![(0.0, 0.0), (r * c, r * s)]
        };
        for deg in [0.0, self.test.turn_deg] {
            chart
                .draw_series(DashedLineSeries::new(
                    ray(deg),
                    6,
                    4,
                    ShapeStyle::from(&BLACK.mix(0.4)).stroke_width(1),
                ))
                .map_err(|e| e.to_string())?;
        }
        for r in &self.runs {
            let color = if r.passed {
                RGBColor(40, 150, 60)
            } else {
                RGBColor(200, 50, 40)
            };
            chart
                .draw_series(LineSeries::new(
                    r.track.iter().map(|p| (p.x_m, p.y_m)),
                    ShapeStyle::from(&color.mix(0.8)).stroke_width(2),
                ))
                .map_err(|e| e.to_string())?;
            if let Some(p) = r.track.iter().find(|p| p.t_s >= self.test.at_s) {
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (p.x_m, p.y_m),
                        3,
                        color.filled(),
                    )))
                    .map_err(|e| e.to_string())?;
            }
        }
        root.present().map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::NoiseLevel;

    #[test]
    fn angles_wrap() {
        assert_eq!(angle_diff_deg(50.0, 45.0), 5.0);
        assert_eq!(angle_diff_deg(-170.0, 170.0), 20.0);
        assert_eq!(angle_diff_deg(170.0, -170.0), -20.0);
    }

    #[test]
    fn the_step_and_the_lifted_limits_reach_the_episode() {
        let nominal = EpisodeConfig::with_noise(NoiseLevel::Paper);
        let cfg = steer_config(&nominal, &SteerTest::default());
        assert_eq!(cfg.heading_schedule_deg, vec![(30.0, 45.0)]);
        assert!(cfg.abort.max_lateral_m.is_infinite());
        assert!(cfg.abort.max_heading_rad.is_infinite());
        assert_eq!(cfg.abort.max_tilt_rad, nominal.abort.max_tilt_rad);
    }

    #[test]
    fn an_open_loop_gait_ignores_the_setpoint_and_fails() {
        // The committed open-loop walker cannot feel its heading: the step changes nothing
        // and it fails the test, while the track and the figures are those of its walk.
        let genome =
            Genome::from_json(include_str!("../../evolve/examples/walker-paper.json")).unwrap();
        let mut nominal = EpisodeConfig::with_noise(NoiseLevel::Paper);
        nominal.duration_s = 6.0;
        let test = SteerTest {
            at_s: 2.0,
            turn_s: 2.0,
            ..SteerTest::default()
        };
        let r = run_steer(&genome, &nominal, &test, &[3]).unwrap();
        let run = &r.runs[0];
        assert!(!run.fell, "{run:?}");
        assert!(!run.passed);
        assert!(run.max_error_after_deg > 30.0, "{run:?}");
        // Most of the time it is as far off: the median error of the judged samples is
        // past 30° too, none is within the tolerance, and the median is not the largest.
        assert!(run.median_error_after_deg > 30.0, "{run:?}");
        assert!(run.median_error_after_deg <= run.max_error_after_deg);
        assert_eq!(run.within_tolerance_share, 0.0);
        // A sample every 0.5 s of the 6 s, and it walks forward.
        assert!((12..=13).contains(&run.track.len()), "{:?}", run.track);
        let (first, last) = (run.track[0], *run.track.last().unwrap());
        assert!(last.t_s > 5.4 && last.x_m > first.x_m + 0.1, "{run:?}");
        assert_eq!(r.passed, 0);
        assert_eq!(r, run_steer(&genome, &nominal, &test, &[3]).unwrap());
    }
}
