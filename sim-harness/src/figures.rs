//! The figures of a genome for a run directory: `best.html`, the replay of its nominal
//! episode ([`crate::view`]), and `fig4.png`, the paper's Fig. 4 of its oscillator
//! ([`crate::oscillator_plot`]). `evolve` calls [`write_run_figures`] at the end of a run.

use std::path::{Path, PathBuf};

use controller::Genome;

use crate::episode::{EpisodeConfig, SimError, run_episode_recorded};
use crate::oscillator_plot::{self, OscillatorPlotError};
use crate::view::{self, Track, ViewError};

/// Time between the replay's frames, s (20 frames per second; the page interpolates).
pub const REPLAY_EVERY_S: f64 = 0.05;
/// Net updates in `fig4.png` (the paper's Fig. 4 shows the first 100).
pub const FIG4_STEPS: usize = 100;

/// Why the figures cannot be written.
#[derive(Debug)]
pub enum FiguresError {
    /// The episode cannot run.
    Sim(SimError),
    /// The page cannot be made.
    View(ViewError),
    /// Fig. 4 cannot be drawn.
    Plot(OscillatorPlotError),
    /// Writing a file failed.
    Io(PathBuf, std::io::Error),
}

impl core::fmt::Display for FiguresError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FiguresError::Sim(e) => write!(f, "{e}"),
            FiguresError::View(e) => write!(f, "{e}"),
            FiguresError::Plot(e) => write!(f, "{e}"),
            FiguresError::Io(p, e) => write!(f, "cannot write {}: {e}", p.display()),
        }
    }
}

impl std::error::Error for FiguresError {}

/// Writes `dir/best.html`, the replay of `genome`'s episode `cfg` with noise seed 0, and
/// `dir/fig4.png`, each through a temporary file and a rename.
pub fn write_run_figures(
    genome: &Genome,
    cfg: &EpisodeConfig,
    dir: &Path,
) -> Result<(), FiguresError> {
    let (_, rec) =
        run_episode_recorded(genome, cfg, 0, REPLAY_EVERY_S).map_err(FiguresError::Sim)?;
    let html = view::page(&[Track {
        name: "best genome, nominal episode (seed 0)",
        recording: &rec,
    }])
    .map_err(FiguresError::View)?;
    let page = dir.join("best.html");
    let tmp = dir.join("best.html.tmp");
    std::fs::write(&tmp, html).map_err(|e| FiguresError::Io(tmp.clone(), e))?;
    std::fs::rename(&tmp, &page).map_err(|e| FiguresError::Io(page.clone(), e))?;
    let fig = dir.join("fig4.png");
    let tmp = dir.join("fig4.tmp.png");
    oscillator_plot::draw(genome, FIG4_STEPS, true, "best genome", &tmp)
        .map_err(FiguresError::Plot)?;
    std::fs::rename(&tmp, &fig).map_err(|e| FiguresError::Io(fig, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_directory_gets_a_replay_and_fig4() {
        let dir = std::env::temp_dir().join(format!("sim-harness-figures-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
        let cfg = EpisodeConfig {
            duration_s: 0.5,
            ..EpisodeConfig::default()
        };
        write_run_figures(&crate::gaits::marching(), &cfg, &dir).unwrap_or_else(|e| panic!("{e}"));
        let html = std::fs::read_to_string(dir.join("best.html")).unwrap_or_default();
        let data = view::read_page(&html).unwrap_or_else(|e| panic!("{e}"));
        // 1 s settle + 0.5 s at 20 frames per second, both ends included.
        assert_eq!(data.tracks[0].frames, 31);
        let png = std::fs::read(dir.join("fig4.png")).unwrap_or_default();
        assert_eq!(png.get(1..4), Some(&b"PNG"[..]));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
