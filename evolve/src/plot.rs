//! `fitness.png`: best, mean and worst fitness per generation, like the paper's Fig. 5.

use std::path::Path;

use plotters::prelude::*;

use crate::history::GenStats;

/// Draws the fitness curves of `history` to a PNG at `path`, atomically (drawn to a
/// temporary file beside it, then renamed): it is redrawn after every generation.
pub fn fitness_png(path: &Path, history: &[GenStats]) -> Result<(), String> {
    if history.is_empty() {
        return Ok(());
    }
    let tmp = path.with_extension("tmp.png");
    draw(&tmp, history)?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

fn draw(path: &Path, history: &[GenStats]) -> Result<(), String> {
    sim_harness::filmstrip::register_font();
    let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
    let lo = history
        .iter()
        .map(|h| finite(h.worst))
        .fold(f64::INFINITY, f64::min);
    let hi = history
        .iter()
        .map(|h| finite(h.best))
        .fold(f64::NEG_INFINITY, f64::max);
    let pad = ((hi - lo) * 0.05).max(1e-6);
    let last = history.last().map_or(1, |h| h.generation.max(1));
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Fitness per generation", ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(0u64..last, (lo - pad)..(hi + pad))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("generation")
        .y_desc("fitness (m)")
        .draw()
        .map_err(|e| e.to_string())?;
    type Series = (&'static str, RGBColor, fn(&GenStats) -> f64);
    let series: [Series; 3] = [
        ("best", RGBColor(0, 114, 178), |h| h.best),
        ("mean", RGBColor(0, 158, 115), |h| h.mean),
        ("worst", RGBColor(213, 94, 0), |h| h.worst),
    ];
    for (name, color, f) in series {
        chart
            .draw_series(LineSeries::new(
                history.iter().map(|h| (h.generation, finite(f(h)))),
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}
