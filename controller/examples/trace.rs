//! Steps the controller and prints its state as CSV.
//!
//! ```sh
//! cargo run -p controller --example trace -- --paper-initial --seed 1 --steps 100
//! ```

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Parser;
use controller::{BIOLOID_19, BioloidController, GENOME_LEN, Genome, MathBackend};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

/// Print the oscillator state, the 10 output neurons and the 19 Bioloid joint targets of
/// a genome as CSV, one row per net update (step 0 is the initial state).
///
/// Columns: step,a1,a2,o0..o9,j1..j19; joints by servo ID, in radians.
#[derive(Parser, Debug)]
#[command(version, about, long_about)]
struct Args {
    /// A genome file, binary (SO2G) or JSON.
    #[arg(long, conflicts_with_all = ["paper_initial", "weights"])]
    genome: Option<PathBuf>,
    /// The paper's initial genome (N(0, 0.01²), oscillator 1.1, 0.7, -0.7, 1.1), drawn
    /// with ChaCha8 seeded by --seed.
    #[arg(long, conflicts_with = "weights")]
    paper_initial: bool,
    /// Seed for --paper-initial.
    #[arg(long, default_value_t = 0, requires = "paper_initial")]
    seed: u64,
    /// The oscillator alone: w11,w12,w21,w22 (all neuron genes 0), e.g. the paper's
    /// Fig. 4 weights 1.17,0.61,-0.47,0.83.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    weights: Option<Vec<f32>>,
    /// Net updates to step after step 0.
    #[arg(long, default_value_t = 100)]
    steps: u64,
    /// Also write the genome used to this file: binary (SO2G) if it ends in `.bin`,
    /// JSON otherwise.
    #[arg(long)]
    save: Option<PathBuf>,
    /// Compute with this build's backend even if the genome was evolved with another.
    #[arg(long)]
    override_backend: bool,
}

fn genome(args: &Args) -> Result<Genome> {
    if let Some(path) = &args.genome {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        return Genome::from_file_bytes(&bytes).with_context(|| format!("in {}", path.display()));
    }
    if args.paper_initial {
        return Ok(Genome::paper_initial(&mut ChaCha8Rng::seed_from_u64(
            args.seed,
        )));
    }
    if let Some(w) = &args.weights {
        if w.len() != 4 {
            bail!(
                "--weights takes exactly 4 values, w11,w12,w21,w22; got {}",
                w.len()
            );
        }
        let mut genes = [0.0f32; GENOME_LEN];
        genes[..4].copy_from_slice(w);
        return Ok(Genome::for_layout(genes, &BIOLOID_19)?);
    }
    bail!("give one of --genome FILE, --paper-initial [--seed N] or --weights W11,W12,W21,W22")
}

fn main() -> Result<()> {
    let args = Args::parse();
    let g = genome(&args)?;
    if let Some(path) = &args.save {
        let bytes = if path.extension().is_some_and(|e| e == "bin") {
            controller::GenomeFile::emit(&g).to_vec()
        } else {
            g.to_json().into_bytes()
        };
        std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))?;
    }
    let mut c = if args.override_backend {
        BioloidController::with_backend_override(&g, &BIOLOID_19, MathBackend::NATIVE)?
    } else {
        BioloidController::new(&g, &BIOLOID_19)?
    };
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let mut header = String::from("step,a1,a2");
    for j in 0..10 {
        header.push_str(&format!(",o{j}"));
    }
    for joint in &BIOLOID_19.joints {
        header.push_str(&format!(",j{}", joint.servo_id));
    }
    writeln!(out, "{header}")?;
    for step in 0..=args.steps {
        if step > 0 {
            c.step();
        }
        let [a1, a2] = c.activation();
        write!(out, "{step},{a1},{a2}")?;
        for o in c.outputs() {
            write!(out, ",{o}")?;
        }
        for t in c.targets() {
            write!(out, ",{t}")?;
        }
        writeln!(out)?;
    }
    out.flush()?;
    Ok(())
}
