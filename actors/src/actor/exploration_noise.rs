//! The unit-variance noise behind an actor's sampled actions, one value per env and action
//! dimension. With correlation ρ each env's noise follows the AR(1) process
//! ε_t = ρ ε_{t−1} + √(1−ρ²) ξ_t, ξ_t ~ N(0, 1), started afresh with every episode: every step's
//! noise is still N(0, 1) — the density PPO's ratio uses — but a push in one direction lasts about
//! (1+ρ)/(1−ρ) steps instead of one. ρ = 0 gives exactly the white noise `ActorCritic::act` draws
//! for the same seed.

use promptpick_common::models::gaussian::standard_normal;

pub struct ExplorationNoise {
    action_dim: usize,
    /// `[envs, action_dim]`, the noise of the previous step.
    values: Vec<f32>,
    /// Envs whose next step opens an episode (their noise restarts from a fresh draw).
    fresh: Vec<bool>,
}

impl ExplorationNoise {
    pub fn new(envs: usize, action_dim: usize) -> Self {
        Self { action_dim, values: vec![0.0; envs * action_dim], fresh: vec![true; envs] }
    }

    /// The noise of the next step, drawn from `seed` (`[envs, action_dim]` row-major).
    pub fn next(&mut self, correlation: f64, seed: u64) -> &[f32] {
        let innovation = standard_normal(seed, self.values.len());
        let rho = correlation as f32;
        let keep = (1.0 - rho * rho).max(0.0).sqrt();
        let a = self.action_dim;
        for (e, fresh) in self.fresh.iter_mut().enumerate() {
            let (row, xi) = (&mut self.values[e * a..(e + 1) * a], &innovation[e * a..(e + 1) * a]);
            if *fresh || rho == 0.0 {
                row.copy_from_slice(xi);
            } else {
                for (v, &x) in row.iter_mut().zip(xi) {
                    *v = rho * *v + keep * x;
                }
            }
            *fresh = false;
        }
        &self.values
    }

    /// Marks the envs whose episode just ended (`done` is `[envs]` 0/1).
    pub fn restart_where(&mut self, done: &[u8]) {
        for (fresh, &d) in self.fresh.iter_mut().zip(done) {
            *fresh |= d != 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean, variance and lag-1 autocorrelation of one env-dimension's noise over `steps` steps.
    fn moments(rho: f64, steps: usize) -> (f64, f64, f64) {
        let mut noise = ExplorationNoise::new(2, 3);
        let series: Vec<f64> = (0..steps).map(|t| noise.next(rho, 1000 + t as u64)[4] as f64).collect();
        let n = steps as f64;
        let mean = series.iter().sum::<f64>() / n;
        let var = series.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let cov = series.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum::<f64>() / (n - 1.0);
        (mean, var, cov / var)
    }

    #[test]
    fn correlated_noise_keeps_unit_variance_and_has_the_asked_autocorrelation() {
        for rho in [0.0, 0.5, 0.9] {
            let (mean, var, lag1) = moments(rho, 200_000);
            let mean_tolerance = 0.01 * ((1.0 + rho) / (1.0 - rho)).sqrt() * 3.0;
            assert!(mean.abs() < mean_tolerance, "ρ {rho}: mean {mean}");
            assert!((var - 1.0).abs() < 0.04, "ρ {rho}: variance {var}");
            assert!((lag1 - rho).abs() < 0.01, "ρ {rho}: lag-1 autocorrelation {lag1}");
        }
    }

    #[test]
    fn white_noise_is_the_plain_gaussian_draw_and_a_finished_episode_restarts_its_env() {
        let mut noise = ExplorationNoise::new(2, 3);
        assert_eq!(noise.next(0.0, 7), standard_normal(7, 6).as_slice());
        // Correlated: the first step of an episode is a plain draw, later steps lean on the last.
        let mut noise = ExplorationNoise::new(2, 3);
        let first = noise.next(0.9, 7).to_vec();
        assert_eq!(first, standard_normal(7, 6));
        let second = noise.next(0.9, 8).to_vec();
        let xi = standard_normal(8, 6);
        for ((s, p), x) in second.iter().zip(&first).zip(&xi) {
            let expected = 0.9 * p + 0.19f32.sqrt() * x;
            assert!((s - expected).abs() < 1e-6, "{s} != 0.9 · {p} + √0.19 · {x}");
        }
        // Env 1 ends its episode: its next noise is a fresh draw, env 0 keeps its memory.
        noise.restart_where(&[0, 1]);
        let third = noise.next(0.9, 9).to_vec();
        let xi = standard_normal(9, 6);
        assert_eq!(third[3..], xi[3..]);
        assert_ne!(third[..3], xi[..3]);
    }
}
