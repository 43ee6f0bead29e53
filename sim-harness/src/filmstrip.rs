//! Side and front views of a recording at regular times, like the paper's Fig. 6.
//!
//! Top row: the side view (x forward to the right, z up); bottom row: the front view (the
//! robot seen from ahead, its left on the right). Each panel is centred on the torso and
//! spans 0.5 m; a grey line is the floor, a tick under each side view marks x = 0 (the
//! start). Links are their collision boxes, projected; legs are blue (right) and red (left).
//! The frames are evenly spaced over the recording, first and last included; each side view
//! is labelled with its time and the torso's x, each front view with its y.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use crate::record::Recording;

/// Registers DejaVu Sans (shipped inside the `dejavu` crate, so text needs no system fonts)
/// as plotters' `"sans-serif"`, once per process. Every plot of the workspace calls this.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // Fails only for a malformed font, and the font is a constant.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Why a filmstrip cannot be drawn.
#[derive(Debug)]
pub enum FilmstripError {
    /// The recording has no frames.
    Empty,
    /// Drawing or writing the PNG failed (the message is plotters').
    Draw(String),
}

impl core::fmt::Display for FilmstripError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FilmstripError::Empty => write!(f, "the recording has no frames"),
            FilmstripError::Draw(e) => write!(f, "cannot draw the filmstrip: {e}"),
        }
    }
}

impl std::error::Error for FilmstripError {}

fn rotate(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    let [x, y, z, w] = q;
    // v' = v + 2w(u×v) + 2u×(u×v), u = (x, y, z)
    let u = [x, y, z];
    let cross = |a: [f32; 3], b: [f32; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let t = cross(u, v);
    let t = [2.0 * t[0], 2.0 * t[1], 2.0 * t[2]];
    let c = cross(u, t);
    [
        v[0] + w * t[0] + c[0],
        v[1] + w * t[1] + c[1],
        v[2] + w * t[2] + c[2],
    ]
}

/// Convex hull (monotone chain) of 2-D points.
fn hull(mut p: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    p.sort_by(|a, b| a.partial_cmp(b).unwrap_or(core::cmp::Ordering::Equal));
    if p.len() < 3 {
        return p;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut lower: Vec<(f64, f64)> = Vec::new();
    for &q in &p {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], q) <= 0.0 {
            lower.pop();
        }
        lower.push(q);
    }
    let mut upper: Vec<(f64, f64)> = Vec::new();
    for &q in p.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], q) <= 0.0 {
            upper.pop();
        }
        upper.push(q);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// Draws `frames` evenly spaced frames of `rec` into a PNG at `out`.
pub fn draw(rec: &Recording, out: &Path, frames: usize) -> Result<(), FilmstripError> {
    if rec.frames.is_empty() {
        return Err(FilmstripError::Empty);
    }
    let frames = frames.clamp(1, 40).min(rec.frames.len());
    let picks: Vec<usize> = (0..frames)
        .map(|i| {
            if frames == 1 {
                0
            } else {
                i * (rec.frames.len() - 1) / (frames - 1)
            }
        })
        .collect();
    register_font();
    let panel = 200u32;
    let root = BitMapBackend::new(out, (panel * frames as u32, 2 * panel)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| FilmstripError::Draw(e.to_string());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let cells = root.split_evenly((2, frames));
    let torso = rec
        .links
        .iter()
        .position(|l| l.name == "torso")
        .unwrap_or(0);
    for (col, &fi) in picks.iter().enumerate() {
        let f = &rec.frames[fi];
        let centre = f.poses.get(torso).copied().unwrap_or([0.0; 7]);
        for view in 0..2 {
            let area = &cells[view * frames + col];
            // Side view (from the robot's right): horizontal = world x. Front view (from
            // ahead, looking along −x): horizontal = world y, so the robot's left is on the
            // right of the picture.
            let h = |p: [f32; 3]| -> f64 {
                if view == 0 {
                    f64::from(p[0] - centre[0])
                } else {
                    f64::from(p[1] - centre[1])
                }
            };
            let label = if view == 0 {
                format!("t {:.2} s   x {:+.2} m", f.t_s, centre[0])
            } else {
                format!("front   y {:+.2} m", centre[1])
            };
            area.draw(&Text::new(label, (6, 4), ("sans-serif", 13).into_font()))
                .map_err(|e| err(&e))?;
            let mut chart = ChartBuilder::on(area)
                .margin(4)
                .build_cartesian_2d(-0.25f64..0.25f64, -0.02f64..0.48f64)
                .map_err(|e| err(&e))?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(-0.25, 0.0), (0.25, 0.0)],
                    RGBColor(150, 150, 150).stroke_width(2),
                )))
                .map_err(|e| err(&e))?;
            if view == 0 {
                let x0 = -f64::from(centre[0]);
                if (-0.25..=0.25).contains(&x0) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(x0, -0.02), (x0, 0.0)],
                            BLACK.stroke_width(2),
                        )))
                        .map_err(|e| err(&e))?;
                }
            }
            for (li, link) in rec.links.iter().enumerate() {
                let Some(pose) = f.poses.get(li) else {
                    continue;
                };
                let t = [pose[0], pose[1], pose[2]];
                let q = [pose[3], pose[4], pose[5], pose[6]];
                let colour = if link.name.starts_with("r_")
                    && !link.name.contains("arm")
                    && !link.name.contains("shoulder")
                {
                    RGBColor(60, 90, 200)
                } else if link.name.starts_with("l_")
                    && !link.name.contains("arm")
                    && !link.name.contains("shoulder")
                {
                    RGBColor(200, 60, 60)
                } else {
                    RGBColor(90, 90, 90)
                };
                for b in &link.boxes {
                    let mut pts = Vec::with_capacity(8);
                    for sx in [-1.0f32, 1.0] {
                        for sy in [-1.0f32, 1.0] {
                            for sz in [-1.0f32, 1.0] {
                                let local = [
                                    b.centre[0] + sx * b.half_extents[0],
                                    b.centre[1] + sy * b.half_extents[1],
                                    b.centre[2] + sz * b.half_extents[2],
                                ];
                                let r = rotate(q, local);
                                let w = [t[0] + r[0], t[1] + r[1], t[2] + r[2]];
                                pts.push((h(w), f64::from(w[2])));
                            }
                        }
                    }
                    let poly = hull(pts);
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            poly.clone(),
                            colour.mix(0.35).filled(),
                        )))
                        .map_err(|e| err(&e))?;
                    let mut outline = poly;
                    if let Some(&first) = outline.first() {
                        outline.push(first);
                    }
                    chart
                        .draw_series(std::iter::once(PathElement::new(outline, colour)))
                        .map_err(|e| err(&e))?;
                }
            }
        }
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_rotation_and_hull() {
        // 90° about z: x → y.
        let s = core::f32::consts::FRAC_1_SQRT_2;
        let r = rotate([0.0, 0.0, s, s], [1.0, 0.0, 0.0]);
        assert!((r[0]).abs() < 1e-6 && (r[1] - 1.0).abs() < 1e-6);
        let h = hull(vec![
            (0.0, 0.0),
            (1.0, 0.0),
            (0.5, 0.5),
            (1.0, 1.0),
            (0.0, 1.0),
        ]);
        assert_eq!(h.len(), 4);
    }
}
