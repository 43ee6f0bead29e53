//! The paper's Fig. 4 for a genome: the SO(2) oscillator's phase trajectory in (a1, a2)
//! space and its two neurons' outputs over the net updates, from the initial activation
//! a = (0.01, 0) (`controller::INITIAL_ACTIVATION`). For a genome with output neurons, a
//! third panel shows the ten outputs o_0..o_9 that drive the joints (right side).
//!
//! The trace is computed by the `controller` crate itself ([`BioloidController::step`]),
//! the one implementation that the simulation and the firmware run.

use std::path::Path;

use controller::{BIOLOID_19, BioloidController, Genome, NUM_NEURONS};
use plotters::prelude::*;

use crate::filmstrip::register_font;

/// The paper's example weights of Fig. 4: ω11 = 1.17, ω12 = 0.61, ω21 = −0.47, ω22 = 0.83.
pub const PAPER_FIG4_WEIGHTS: [f32; 4] = [1.17, 0.61, -0.47, 0.83];

/// Why the figure cannot be made.
#[derive(Debug, Clone, PartialEq)]
pub enum OscillatorPlotError {
    /// The genome does not fit the Bioloid layout or this build's math backend.
    Genome(String),
    /// Weights that are not a valid genome (non-finite or beyond the gene bound).
    Weights(String),
    /// Drawing or writing the PNG failed (the message is plotters').
    Draw(String),
}

impl core::fmt::Display for OscillatorPlotError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            OscillatorPlotError::Genome(e) => write!(f, "the genome cannot drive the Bioloid: {e}"),
            OscillatorPlotError::Weights(e) => write!(f, "not valid oscillator weights: {e}"),
            OscillatorPlotError::Draw(e) => write!(f, "cannot draw the figure: {e}"),
        }
    }
}

impl std::error::Error for OscillatorPlotError {}

/// The oscillator of a genome over `steps` net updates, step 0 (the initial activation)
/// included.
#[derive(Clone, Debug, PartialEq)]
pub struct OscillatorTrace {
    /// (a1, a2) per step.
    pub activation: Vec<[f32; 2]>,
    /// The outputs o_0..o_9 (right side and centre) per step.
    pub outputs: Vec<[f32; NUM_NEURONS]>,
}

/// The trace of `genome`'s controller for `steps` net updates after step 0.
pub fn trace(genome: &Genome, steps: usize) -> Result<OscillatorTrace, OscillatorPlotError> {
    let mut c = BioloidController::new(genome, &BIOLOID_19)
        .map_err(|e| OscillatorPlotError::Genome(e.to_string()))?;
    let mut t = OscillatorTrace {
        activation: vec![c.activation()],
        outputs: vec![*c.outputs()],
    };
    for _ in 0..steps {
        c.step();
        t.activation.push(c.activation());
        t.outputs.push(*c.outputs());
    }
    Ok(t)
}

/// A genome with the oscillator weights `[ω11, ω12, ω21, ω22]` and no output neurons (the
/// standing genome's), for the oscillator alone.
pub fn weights_genome(w: [f32; 4]) -> Result<Genome, OscillatorPlotError> {
    let standing = Genome::standing();
    let mut genes = *standing.genes();
    genes[..4].copy_from_slice(&w);
    standing
        .with_genes(genes)
        .map_err(|e| OscillatorPlotError::Weights(e.to_string()))
}

/// Draws Fig. 4 of `genome` over `steps` net updates into a PNG at `out`; `title` heads it.
/// With `outputs`, a third panel shows the ten output neurons.
pub fn draw(
    genome: &Genome,
    steps: usize,
    outputs: bool,
    title: &str,
    out: &Path,
) -> Result<(), OscillatorPlotError> {
    let t = trace(genome, steps.max(1))?;
    register_font();
    let panels = if outputs { 3 } else { 2 };
    let err = |e: &dyn std::fmt::Display| OscillatorPlotError::Draw(e.to_string());
    let root = BitMapBackend::new(out, (460 * panels as u32, 440)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let [[w11, w12], [w21, w22]] = genome.omega();
    let heading = format!(
        "{title}   ω11 = {w11:.3}, ω12 = {w12:.3}, ω21 = {w21:.3}, ω22 = {w22:.3}, a(0) = (0.01, 0)"
    );
    let root = root
        .titled(&heading, ("sans-serif", 17).into_font())
        .map_err(|e| err(&e))?;
    let cells = root.split_evenly((1, panels));
    let lim = t
        .activation
        .iter()
        .flatten()
        .fold(0.05f32, |m, v| m.max(v.abs()))
        .min(1.0) as f64
        * 1.1;
    let a1 = RGBColor(37, 99, 235);
    let a2 = RGBColor(220, 38, 38);

    // Left: the phase trajectory.
    let mut chart = ChartBuilder::on(&cells[0])
        .caption("phase trajectory", ("sans-serif", 15))
        .margin(14)
        .x_label_area_size(36)
        .y_label_area_size(46)
        .build_cartesian_2d(-lim..lim, -lim..lim)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("a1")
        .y_desc("a2")
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| err(&e))?;
    let pts: Vec<(f64, f64)> = t
        .activation
        .iter()
        .map(|a| (f64::from(a[0]), f64::from(a[1])))
        .collect();
    chart
        .draw_series(LineSeries::new(pts.clone(), RGBColor(150, 150, 150)))
        .map_err(|e| err(&e))?;
    chart
        .draw_series(pts.iter().map(|&p| Circle::new(p, 2, a1.filled())))
        .map_err(|e| err(&e))?;

    // Middle: the two oscillator neurons over time.
    let n = t.activation.len() as f64 - 1.0;
    let mut chart = ChartBuilder::on(&cells[1])
        .caption("oscillator outputs", ("sans-serif", 15))
        .margin(14)
        .x_label_area_size(36)
        .y_label_area_size(46)
        .build_cartesian_2d(0.0..n, -lim..lim)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("net update (time step)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_desc("activation")
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| err(&e))?;
    for (k, colour, name) in [(0, a1, "a1"), (1, a2, "a2")] {
        chart
            .draw_series(LineSeries::new(
                t.activation
                    .iter()
                    .enumerate()
                    .map(|(i, a)| (i as f64, f64::from(a[k]))),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(200, 200, 200))
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|e| err(&e))?;

    if outputs {
        let mut chart = ChartBuilder::on(&cells[2])
            .caption("output neurons o0-o9 (right side)", ("sans-serif", 15))
            .margin(14)
            .x_label_area_size(36)
            .y_label_area_size(46)
            .build_cartesian_2d(0.0..n, -1.05f64..1.05f64)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("net update (time step)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_desc("output")
            .light_line_style(WHITE)
            .draw()
            .map_err(|e| err(&e))?;
        for j in 0..NUM_NEURONS {
            let colour = Palette99::pick(j).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    t.outputs
                        .iter()
                        .enumerate()
                        .map(|(i, o)| (i as f64, f64::from(o[j]))),
                    colour.stroke_width(1),
                ))
                .map_err(|e| err(&e))?;
        }
    }
    root.present().map_err(|e| err(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_trace_starts_at_the_papers_initial_activation_and_follows_tanh_omega_a() {
        let g = weights_genome(PAPER_FIG4_WEIGHTS).unwrap_or_else(|e| panic!("{e}"));
        let t = trace(&g, 100).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(t.activation.len(), 101);
        assert_eq!(t.activation[0], [0.01, 0.0]);
        let [w11, w12, w21, w22] = PAPER_FIG4_WEIGHTS;
        // One step by hand: a(1) = tanh(Ω a(0)).
        let a1 = [(w11 * 0.01f32).tanh(), (w21 * 0.01f32).tanh()];
        assert!((t.activation[1][0] - a1[0]).abs() < 1e-6);
        assert!((t.activation[1][1] - a1[1]).abs() < 1e-6);
        let _ = w12 + w22;
        // The paper's weights reach a quasi-periodic attractor: away from the origin, bounded.
        let late = &t.activation[60..];
        assert!(late.iter().all(|a| a[0].abs() < 1.0 && a[1].abs() < 1.0));
        assert!(late.iter().any(|a| a[0].hypot(a[1]) > 0.3), "{late:?}");
        // No output neurons: every output is tanh(0) = 0.
        assert!(t.outputs.iter().flatten().all(|&o| o == 0.0));
    }

    #[test]
    fn weights_beyond_the_gene_bound_are_refused() {
        assert!(matches!(
            weights_genome([f32::NAN, 0.0, 0.0, 0.0]),
            Err(OscillatorPlotError::Weights(_))
        ));
    }
}
