//! CMA-ES, ask/tell, with IPOP restarts and serialisable state.
//!
//! Written here because no Rust crate offers ask/tell with a state that can be
//! checkpointed: `cmaes` 0.2 samples and evaluates inside `next()` and has no serde, and
//! `haru_cmaes` has ask/tell but no serde state (`shared/reference/evolution-and-scaling.md`
//! §3). It follows Hansen's `purecma` and "The CMA Evolution Strategy: A Tutorial"
//! (arXiv:1604.00772, Table 1 for the default parameters); the linear algebra is nalgebra.
//!
//! The strategy maximises: `tell` takes fitness values where larger is better.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand_core::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// The strategy parameters that depend only on n and λ (tutorial, Table 1).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
struct Params {
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mueff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
}

impl Params {
    fn new(n: usize, lambda: usize) -> Params {
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let damps = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Params {
            lambda,
            mu,
            weights,
            mueff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
        }
    }
}

/// Settings of a CMA-ES instance.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct CmaesSettings {
    /// The initial mean.
    pub mean0: Vec<f64>,
    /// Per-coordinate initial standard deviation, relative (C0 = diag(scale²)).
    pub scale0: Vec<f64>,
    /// Initial step size.
    pub sigma0: f64,
    /// Initial population size λ.
    pub lambda0: usize,
    /// IPOP restarts allowed.
    pub max_restarts: u32,
    /// Restart when σ·max(D) falls below this.
    pub tol_x: f64,
    /// Restart when the median fitness of the last half of this many generations is no
    /// better than that of the first half (see [`Cmaes::tell`]).
    pub stagnation_generations: u64,
    /// Where a restart puts the mean.
    #[serde(default)]
    pub restart_from: RestartFrom,
}

/// Where an IPOP restart puts the mean of the new, doubled population.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum RestartFrom {
    /// Back at `mean0`: a fresh search (Auger & Hansen's IPOP-CMA-ES).
    #[default]
    Start,
    /// At the mean the search had reached, with σ0 and C0 again: the doubled population
    /// explores around what was found rather than starting over.
    Mean,
}

/// The full state of a CMA-ES run: enough to resume it exactly.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Cmaes {
    settings: CmaesSettings,
    params: Params,
    mean: DVector<f64>,
    sigma: f64,
    c: DMatrix<f64>,
    b: DMatrix<f64>,
    d: DVector<f64>,
    pc: DVector<f64>,
    ps: DVector<f64>,
    /// Generations since the current (re)start.
    generation: u64,
    restarts: u32,
    /// The median fitness of every generation since the current (re)start.
    #[serde(default)]
    medians: Vec<f64>,
    /// The candidates handed out by the last `ask`, awaiting `tell`.
    pending: Vec<DVector<f64>>,
}

impl Cmaes {
    /// A new instance.
    ///
    /// # Panics
    /// If `mean0` and `scale0` differ in length or `lambda0 < 4`; callers validate the
    /// configuration first.
    pub fn new(settings: CmaesSettings) -> Cmaes {
        assert_eq!(settings.mean0.len(), settings.scale0.len());
        assert!(settings.lambda0 >= 4);
        let lambda = settings.lambda0;
        let mut c = Cmaes {
            params: Params::new(settings.mean0.len(), lambda),
            mean: DVector::zeros(0),
            sigma: 0.0,
            c: DMatrix::zeros(0, 0),
            b: DMatrix::zeros(0, 0),
            d: DVector::zeros(0),
            pc: DVector::zeros(0),
            ps: DVector::zeros(0),
            generation: 0,
            restarts: 0,
            medians: Vec::new(),
            pending: Vec::new(),
            settings,
        };
        c.mean = DVector::from_vec(c.settings.mean0.clone());
        c.restart_with(lambda);
        c
    }

    /// Resets everything but the mean to the start, with population size λ.
    fn restart_with(&mut self, lambda: usize) {
        let n = self.settings.mean0.len();
        self.params = Params::new(n, lambda);
        self.sigma = self.settings.sigma0;
        let s = DVector::from_vec(self.settings.scale0.clone());
        self.c = DMatrix::from_diagonal(&s.component_mul(&s));
        self.b = DMatrix::identity(n, n);
        self.d = s;
        self.pc = DVector::zeros(n);
        self.ps = DVector::zeros(n);
        self.generation = 0;
        self.medians.clear();
        self.pending.clear();
    }

    /// Starts again from `mean0` with the current population size: σ0, C0 and the paths
    /// reset, as at the start. Not an IPOP restart: λ stays, and it does not count against
    /// `max_restarts` (the run's fall guard, `cmaes.fall_restart_generations`). The
    /// samples that follow differ from the first start's, because `ask`'s random stream
    /// depends on the run's generation.
    pub fn start_again(&mut self) {
        self.mean = DVector::from_vec(self.settings.mean0.clone());
        self.restart_with(self.params.lambda);
    }

    /// Population size of the current (re)start.
    pub fn lambda(&self) -> usize {
        self.params.lambda
    }

    /// The global step size σ times the largest axis of the distribution.
    pub fn step_size(&self) -> f64 {
        self.sigma * self.d.max()
    }

    /// Restarts so far.
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// The current mean.
    pub fn mean(&self) -> &[f64] {
        self.mean.as_slice()
    }

    /// Samples λ candidates: x = m + σ·B·(D ∘ z), z ~ N(0, I).
    pub fn ask<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Vec<Vec<f64>> {
        let n = self.mean.len();
        self.pending = (0..self.params.lambda)
            .map(|_| {
                let z = DVector::from_fn(n, |_, _| StandardNormal.sample(rng));
                let y = &self.b * z.component_mul(&self.d);
                &self.mean + y * self.sigma
            })
            .collect();
        self.pending.iter().map(|x| x.as_slice().to_vec()).collect()
    }

    /// Takes the fitness of the candidates of the last `ask` (larger is better) and
    /// updates the distribution; restarts it (IPOP: doubled λ) when it has converged or
    /// stagnated. Returns true when it restarted.
    ///
    /// # Panics
    /// If `fitness.len()` is not the λ of the last `ask`.
    pub fn tell(&mut self, fitness: &[f64]) -> bool {
        assert_eq!(
            fitness.len(),
            self.pending.len(),
            "tell needs one fitness per candidate"
        );
        let p = self.params.clone();
        let n = self.mean.len() as f64;
        // Best first; NaN counts as worst; ties keep the ask order, so it is deterministic.
        let mut order: Vec<usize> = (0..fitness.len()).collect();
        let key = |i: usize| {
            if fitness[i].is_nan() {
                f64::NEG_INFINITY
            } else {
                fitness[i]
            }
        };
        order.sort_by(|&a, &b| key(b).total_cmp(&key(a)));

        let old = self.mean.clone();
        let ys: Vec<DVector<f64>> = order[..p.mu]
            .iter()
            .map(|&i| (&self.pending[i] - &old) / self.sigma)
            .collect();
        let mut yw = DVector::zeros(old.len());
        for (w, y) in p.weights.iter().zip(&ys) {
            yw += y * *w;
        }
        self.mean = &old + &yw * self.sigma;

        // C^{-1/2} = B D^{-1} B^T
        let dinv = self.d.map(|x| 1.0 / x);
        let c_inv_sqrt_yw = &self.b * dinv.component_mul(&(self.b.transpose() * &yw));
        self.ps = &self.ps * (1.0 - p.cs) + c_inv_sqrt_yw * (p.cs * (2.0 - p.cs) * p.mueff).sqrt();
        let g = (self.generation + 1) as f64;
        let ps_norm = self.ps.norm();
        let hsig =
            ps_norm / (1.0 - (1.0 - p.cs).powf(2.0 * g)).sqrt() / p.chi_n < 1.4 + 2.0 / (n + 1.0);
        let hs = if hsig { 1.0 } else { 0.0 };
        self.pc = &self.pc * (1.0 - p.cc) + &yw * (hs * (p.cc * (2.0 - p.cc) * p.mueff).sqrt());

        let mut rank_mu = DMatrix::zeros(old.len(), old.len());
        for (w, y) in p.weights.iter().zip(&ys) {
            rank_mu += y * y.transpose() * *w;
        }
        let c1a = p.c1 * (1.0 - (1.0 - hs) * p.cc * (2.0 - p.cc));
        self.c =
            &self.c * (1.0 - c1a - p.cmu) + &self.pc * self.pc.transpose() * p.c1 + rank_mu * p.cmu;
        self.sigma *= ((p.cs / p.damps) * (ps_norm / p.chi_n - 1.0))
            .min(1.0)
            .exp();

        // Symmetrise against rounding, then C = B diag(D²) B^T.
        let sym = (&self.c + self.c.transpose()) * 0.5;
        self.c = sym;
        let eig = SymmetricEigen::new(self.c.clone());
        self.b = eig.eigenvectors;
        self.d = eig.eigenvalues.map(|e| e.max(1e-300).sqrt());
        self.generation += 1;

        self.pending.clear();

        self.medians.push(key(order[order.len() / 2]));

        let converged = self.step_size() < self.settings.tol_x;
        let stagnated = self.stagnated();
        let cond = self.d.max() / self.d.min();
        let ill = !cond.is_finite() || cond > 1e7 || !self.sigma.is_finite();
        if (converged || stagnated || ill) && self.restarts < self.settings.max_restarts {
            self.restarts += 1;
            let lambda = self.params.lambda * 2;
            // A mean that is not finite (an ill-conditioned end) cannot be kept.
            let keep = self.settings.restart_from == RestartFrom::Mean
                && self.mean.iter().all(|x| x.is_finite());
            if !keep {
                self.mean = DVector::from_vec(self.settings.mean0.clone());
            }
            self.restart_with(lambda);
            return true;
        }
        false
    }

    /// Stagnation, judged on the generations' median fitness rather than on the best
    /// fitness ever seen: with noisy fitness the best is a lucky draw that later, better
    /// generations may not beat for a long time, and a restart then throws away a search
    /// that is still improving. Over the last `stagnation_generations` generations, the
    /// median of the recent half's medians must beat the median of the older half's (the
    /// idea of Hansen's TolStagnation).
    fn stagnated(&self) -> bool {
        let window = self.settings.stagnation_generations.max(2) as usize;
        if self.medians.len() < window {
            return false;
        }
        let recent = &self.medians[self.medians.len() - window..];
        let (older, newer) = recent.split_at(window / 2);
        median(newer) <= median(older)
    }
}

/// The median of a non-empty slice (the upper one for an even length); NaN counts as
/// the smallest.
fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v
        .iter()
        .map(|x| if x.is_nan() { f64::NEG_INFINITY } else { *x })
        .collect();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(f64::NEG_INFINITY)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::ChaCha8Rng;
    use rand_core::SeedableRng;

    fn settings(restart_from: RestartFrom) -> CmaesSettings {
        CmaesSettings {
            mean0: vec![0.0; 5],
            scale0: vec![1.0; 5],
            sigma0: 0.3,
            lambda0: 6,
            max_restarts: 1,
            tol_x: 1e-12,
            stagnation_generations: 10,
            restart_from,
        }
    }

    /// Runs on a fitness that rewards x0 until the medians stop rising (x0 is capped at
    /// 1, so they level off), and returns the mean just before the restart and the state
    /// after it.
    fn run_to_restart(restart_from: RestartFrom) -> (Vec<f64>, Cmaes) {
        let mut c = Cmaes::new(settings(restart_from));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..10_000 {
            let xs = c.ask(&mut rng);
            let f: Vec<f64> = xs.iter().map(|x| x[0].min(1.0)).collect();
            let before = c.mean().to_vec();
            if c.tell(&f) {
                return (before, c);
            }
        }
        panic!("no restart");
    }

    #[test]
    fn a_restart_from_the_mean_keeps_the_mean_and_resets_the_rest() {
        let (before, c) = run_to_restart(RestartFrom::Mean);
        assert!(before[0] > 0.5, "the search moved: {before:?}");
        assert_eq!(c.restarts(), 1);
        assert_eq!(c.lambda(), 12);
        assert_eq!(c.step_size(), 0.3);
        // The mean after the last update, not the start.
        assert!(c.mean()[0] > 0.5, "{:?}", c.mean());
        assert!(
            c.mean()
                .iter()
                .zip(&before)
                .all(|(a, b)| (a - b).abs() < 1.0)
        );
    }

    #[test]
    fn a_restart_from_the_start_goes_back_to_mean0() {
        let (before, c) = run_to_restart(RestartFrom::Start);
        assert!(before[0] > 0.5, "the search moved: {before:?}");
        assert_eq!(c.lambda(), 12);
        assert_eq!(c.mean(), &[0.0; 5]);
    }

    #[test]
    fn starting_again_goes_back_to_mean0_with_the_same_population() {
        let mut c = Cmaes::new(settings(RestartFrom::Mean));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20 {
            let xs = c.ask(&mut rng);
            let f: Vec<f64> = xs.iter().map(|x| x[0]).collect();
            c.tell(&f);
        }
        assert!(c.mean()[0] > 0.5, "the search moved: {:?}", c.mean());
        assert_ne!(c.step_size(), 0.3);
        c.start_again();
        assert_eq!(c.mean(), &[0.0; 5]);
        assert_eq!(c.step_size(), 0.3);
        assert_eq!(c.lambda(), 6);
        assert_eq!(c.restarts(), 0, "not an IPOP restart");
        assert_eq!(c.ask(&mut rng).len(), 6);
    }

    #[test]
    fn settings_without_restart_from_read_as_start() {
        let mut v = serde_json::to_value(settings(RestartFrom::Mean)).unwrap();
        v.as_object_mut().unwrap().remove("restart_from");
        let s: CmaesSettings = serde_json::from_value(v).unwrap();
        assert_eq!(s.restart_from, RestartFrom::Start);
    }
}
