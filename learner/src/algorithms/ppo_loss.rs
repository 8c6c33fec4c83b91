//! The PPO objective (Schulman et al. 2017) as used by rsl_rl: clipped surrogate, clipped value
//! loss, entropy bonus. Pure tensor maths, so the test against PyTorch can target exactly this.
use tch::{Kind, Tensor};

/// Inputs of the loss, all with the same batch shape (`[B]` or `[L, K]`).
#[derive(Debug)]
pub struct LossInputs<'a> {
    pub log_prob: &'a Tensor,
    pub old_log_prob: &'a Tensor,
    /// Advantages, already normalised if that is wanted.
    pub advantages: &'a Tensor,
    pub value: &'a Tensor,
    pub old_value: &'a Tensor,
    pub returns: &'a Tensor,
    pub entropy: &'a Tensor,
}

/// Scalar loss terms; `total` is what gets differentiated.
#[derive(Debug)]
pub struct LossTerms {
    pub total: Tensor,
    pub policy: Tensor,
    pub value: Tensor,
    pub entropy: Tensor,
    pub clip_fraction: Tensor,
}

/// `total = max(−A·r, −A·clip(r, 1±ε)).mean() + c_v·value_loss − c_e·entropy.mean()` with
/// `r = exp(log π − log π_old)`; the value loss is the mean of the larger of the plain and the
/// clipped squared errors when `clipped_value` is set.
pub fn ppo_loss(
    x: &LossInputs<'_>,
    clip: f64,
    clipped_value: bool,
    value_coef: f64,
    entropy_coef: f64,
) -> Result<LossTerms, tch::TchError> {
    let ratio = x.log_prob.f_sub(x.old_log_prob)?.f_exp()?;
    let surrogate = x.advantages.f_neg()?.f_mul(&ratio)?;
    let surrogate_clipped = x.advantages.f_neg()?.f_mul(&ratio.f_clamp(1.0 - clip, 1.0 + clip)?)?;
    let policy = surrogate.f_maximum(&surrogate_clipped)?.f_mean(Kind::Float)?;
    let err = x.value.f_sub(x.returns)?.f_square()?;
    let value = if clipped_value {
        let clipped = x.old_value.f_add(&x.value.f_sub(x.old_value)?.f_clamp(-clip, clip)?)?;
        err.f_maximum(&clipped.f_sub(x.returns)?.f_square()?)?.f_mean(Kind::Float)?
    } else {
        err.f_mean(Kind::Float)?
    };
    let entropy = x.entropy.f_mean(Kind::Float)?;
    let total = policy.f_add(&value.f_mul_scalar(value_coef)?)?.f_sub(&entropy.f_mul_scalar(entropy_coef)?)?;
    let clip_fraction =
        tch::no_grad(|| ratio.f_sub_scalar(1.0)?.f_abs()?.f_gt(clip)?.f_to_kind(Kind::Float)?.f_mean(Kind::Float))?;
    Ok(LossTerms { total, policy, value, entropy, clip_fraction })
}

/// `Σ_dims (max(μ − b, 0)² + max(−μ − b, 0)²)`, averaged over the leading (batch) dims: zero
/// while every action mean lies within ±`limit`.
pub fn action_bounds_loss(mean: &Tensor, limit: f64) -> Result<Tensor, tch::TchError> {
    let high = mean.f_sub_scalar(limit)?.f_clamp_min(0.0)?.f_square()?;
    let low = mean.f_neg()?.f_sub_scalar(limit)?.f_clamp_min(0.0)?.f_square()?;
    high.f_add(&low)?.f_sum_dim_intlist(-1, false, Kind::Float)?.f_mean(Kind::Float)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn surrogate_is_clipped_only_in_the_direction_that_would_profit() -> Result<(), tch::TchError> {
        // Sample 0: A = 1, r = e^0.5 ≈ 1.65 > 1.2 → clipped term −1.2 is the max → loss −1.2.
        // Sample 1: A = −1, r = 1.65 → unclipped 1.65 is the max (no clipping of a worsening move).
        let lp = Tensor::from_slice(&[0.5f32, 0.5]);
        let old = Tensor::from_slice(&[0.0f32, 0.0]);
        let adv = Tensor::from_slice(&[1.0f32, -1.0]);
        let zero = Tensor::from_slice(&[0.0f32, 0.0]);
        let x = LossInputs {
            log_prob: &lp,
            old_log_prob: &old,
            advantages: &adv,
            value: &zero,
            old_value: &zero,
            returns: &zero,
            entropy: &zero,
        };
        let terms = ppo_loss(&x, 0.2, true, 1.0, 0.0)?;
        let want = (-1.2 + 0.5f64.exp()) / 2.0;
        assert!((f64::try_from(&terms.policy)? - want).abs() < 1e-6);
        assert!((f64::try_from(&terms.clip_fraction)? - 1.0).abs() < 1e-6);
        Ok(())
    }

    #[test]
    fn clipped_value_loss_takes_the_worse_error() -> Result<(), tch::TchError> {
        // old V = 0, new V = 1, R = 1: plain error 0, clipped V = 0.2 → error 0.64 → loss 0.64.
        let z = Tensor::from_slice(&[0.0f32]);
        let one = Tensor::from_slice(&[1.0f32]);
        let x = LossInputs {
            log_prob: &z,
            old_log_prob: &z,
            advantages: &z,
            value: &one,
            old_value: &z,
            returns: &one,
            entropy: &z,
        };
        assert!((f64::try_from(&ppo_loss(&x, 0.2, true, 1.0, 0.0)?.value)? - 0.64).abs() < 1e-6);
        assert!(f64::try_from(&ppo_loss(&x, 0.2, false, 1.0, 0.0)?.value)?.abs() < 1e-9);
        Ok(())
    }

    #[test]
    fn the_bounds_loss_is_zero_inside_the_limit_and_quadratic_beyond() -> Result<(), tch::TchError> {
        let mean = Tensor::from_slice(&[0.5f32, -1.0, 1.3, -1.6]).view([2, 2]);
        // Row 0: both inside ±1.1 → 0. Row 1: 1.3 → 0.2², −1.6 → 0.5²; mean over rows.
        let got = f64::try_from(&action_bounds_loss(&mean, 1.1)?)?;
        assert!((got - (0.04 + 0.25) / 2.0).abs() < 1e-6, "{got}");
        let inside = Tensor::from_slice(&[0.9f32, -1.05]).view([1, 2]);
        assert_eq!(f64::try_from(&action_bounds_loss(&inside, 1.1)?)?, 0.0);
        Ok(())
    }
}
