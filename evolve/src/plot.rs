//! `fitness.png`: best, mean and worst fitness per generation, like the paper's Fig. 5.

use std::path::Path;

use plotters::prelude::*;

use crate::history::GenStats;

/// Why the plot could not be made.
#[derive(Debug)]
pub enum PlotError {
    /// The file could not be written or replaced.
    Io(std::io::Error),
    /// plotters could not draw or encode the image (its message: plotters' drawing
    /// errors are generic over the backend, so only their text is kept).
    Draw(String),
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlotError::Io(e) => write!(f, "fitness plot: {e}"),
            PlotError::Draw(m) => write!(f, "fitness plot: cannot draw: {m}"),
        }
    }
}

impl std::error::Error for PlotError {}

impl From<std::io::Error> for PlotError {
    fn from(e: std::io::Error) -> PlotError {
        PlotError::Io(e)
    }
}

fn draw_error(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// Draws the fitness curves of `history` to a PNG at `path`, atomically and durably
/// ([`atomic_file::write_via_path`]): it is redrawn after every generation.
pub fn fitness_png(path: &Path, history: &[GenStats]) -> Result<(), PlotError> {
    if history.is_empty() {
        return Ok(());
    }
    atomic_file::write_via_path(path, |tmp| draw(tmp, history))
}

fn draw(path: &Path, history: &[GenStats]) -> Result<(), PlotError> {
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
    root.fill(&WHITE).map_err(draw_error)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Fitness per generation", ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(0u64..last, (lo - pad)..(hi + pad))
        .map_err(draw_error)?;
    chart
        .configure_mesh()
        .x_desc("generation")
        .y_desc("fitness (m)")
        .draw()
        .map_err(draw_error)?;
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
            .map_err(draw_error)?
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
        .map_err(draw_error)?;
    root.present().map_err(draw_error)?;
    Ok(())
}
