//! The diagonal Gaussian action distribution: log-density, entropy, KL and sampling, summed over
//! action dimensions.
use tch::{Kind, Tensor};

use super::ModelError;

const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_7;

/// `log N(a; μ, σ)` summed over the last dim.
pub fn log_prob(actions: &Tensor, mean: &Tensor, log_std: &Tensor) -> Result<Tensor, ModelError> {
    let z = actions.f_sub(mean)?.f_div(&log_std.f_exp()?)?;
    let per_dim = z.f_square()?.f_mul_scalar(-0.5)?.f_sub(log_std)?.f_sub_scalar(HALF_LOG_2PI)?;
    Ok(per_dim.f_sum_dim_intlist(-1, false, Kind::Float)?)
}

/// Entropy `Σ (½ + ½ log 2π + log σ)`, broadcast to the batch shape of `mean`.
pub fn entropy(mean: &Tensor, log_std: &Tensor) -> Result<Tensor, ModelError> {
    let per_dim = log_std.f_add_scalar(0.5 + HALF_LOG_2PI)?.f_expand_as(mean)?;
    Ok(per_dim.f_sum_dim_intlist(-1, false, Kind::Float)?)
}

/// `KL(old ‖ new)` of two diagonal Gaussians, summed over the last dim.
pub fn kl_divergence(
    old_mean: &Tensor,
    old_std: &Tensor,
    new_mean: &Tensor,
    new_std: &Tensor,
) -> Result<Tensor, ModelError> {
    let ratio = new_std.f_div(old_std)?.f_log()?;
    let num = old_std.f_square()?.f_add(&old_mean.f_sub(new_mean)?.f_square()?)?;
    let per_dim = ratio.f_add(&num.f_div(&new_std.f_square()?.f_mul_scalar(2.0)?)?)?.f_sub_scalar(0.5)?;
    Ok(per_dim.f_sum_dim_intlist(-1, false, Kind::Float)?)
}

/// A sample `μ + σ ε` for given unit-variance noise `eps` (one value per element of `mean`,
/// row-major), e.g. from [`standard_normal`]: a ChaCha generator seeded per step gives the same
/// actions on any thread, whatever else uses libtorch's global generator.
pub fn sample_with_noise(mean: &Tensor, log_std: &Tensor, eps: &[f32]) -> Result<Tensor, ModelError> {
    let shape = mean.size();
    let count: i64 = shape.iter().product();
    if eps.len() as i64 != count {
        return Err(ModelError::Input {
            what: "exploration noise",
            expected: format!("{count} values (the action batch)"),
            found: format!("{} values", eps.len()),
        });
    }
    let eps = Tensor::from_slice(eps).f_reshape(&shape)?.f_to_device(mean.device())?.f_to_kind(mean.kind())?;
    Ok(mean.f_add(&eps.f_mul(&log_std.f_exp()?)?)?)
}

/// `count` independent N(0, 1) draws by the Box–Muller transform.
pub fn standard_normal(seed: u64, count: usize) -> Vec<f32> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count + 1);
    while out.len() < count {
        // 1 - u lies in (0, 1], so its log is finite.
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        let radius = (-2.0 * u1.ln()).sqrt();
        let angle = std::f64::consts::TAU * u2;
        out.push((radius * angle.cos()) as f32);
        out.push((radius * angle.sin()) as f32);
    }
    out.truncate(count);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_muller_draws_have_zero_mean_and_unit_variance() {
        let draws = standard_normal(11, 200_000);
        let n = draws.len() as f64;
        let mean = draws.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = draws.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        assert_ne!(standard_normal(11, 8), standard_normal(12, 8));
        assert_eq!(standard_normal(11, 7), standard_normal(11, 8)[..7]);
    }
}
