//! Adam (Kingma & Ba 2015) on plain parameter tensors, with the moments held here in the open so a
//! checkpoint can save and restore them exactly (tch's `nn::Optimizer` keeps them out of reach).
//! Also the global gradient-norm clip that precedes every step. Same update rule as
//! `torch.optim.Adam` without weight decay or amsgrad.
use tch::Tensor;

#[derive(Debug)]
pub struct Adam {
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// Steps taken so far (drives the bias corrections).
    pub step: i64,
    /// First moments, one per parameter in the policy's `parameters()` order.
    pub exp_avg: Vec<Tensor>,
    /// Second moments.
    pub exp_avg_sq: Vec<Tensor>,
}

impl Adam {
    pub fn new(params: &[&Tensor], beta1: f64, beta2: f64, eps: f64) -> Result<Self, tch::TchError> {
        let zeros = |p: &&Tensor| p.f_detach()?.f_zeros_like();
        Ok(Self {
            beta1,
            beta2,
            eps,
            step: 0,
            exp_avg: params.iter().map(zeros).collect::<Result<_, _>>()?,
            exp_avg_sq: params.iter().map(zeros).collect::<Result<_, _>>()?,
        })
    }

    /// One Adam step with learning rate `lr` on the gradients currently held by `params`.
    pub fn step(&mut self, params: &[&Tensor], lr: f64) -> Result<(), tch::TchError> {
        self.step_with_rates(params, &vec![lr; params.len()])
    }

    /// One Adam step where parameter `i` moves with learning rate `rates[i]` (the moments are
    /// the same as for one shared rate; only the step size differs per parameter).
    pub fn step_with_rates(&mut self, params: &[&Tensor], rates: &[f64]) -> Result<(), tch::TchError> {
        if rates.len() != params.len() {
            return Err(tch::TchError::Shape(format!(
                "Adam: {} learning rates for {} parameters",
                rates.len(),
                params.len()
            )));
        }
        let _guard = tch::no_grad_guard();
        self.step += 1;
        let bias1 = 1.0 - self.beta1.powi(self.step as i32);
        let bias2 = 1.0 - self.beta2.powi(self.step as i32);
        for (((p, m), v), &lr) in params.iter().zip(&mut self.exp_avg).zip(&mut self.exp_avg_sq).zip(rates) {
            let g = p.grad();
            if !g.defined() {
                continue;
            }
            // In-place forms (lerp, addcdiv) keep the passes over the 1.4 M teacher weights few.
            let _ = m.f_lerp_(&g, 1.0 - self.beta1)?;
            let _ = v.f_lerp_(&g.f_square()?, 1.0 - self.beta2)?;
            let mut denom = v.f_div_scalar(bias2)?;
            let _ = denom.f_sqrt_()?.f_add_scalar_(self.eps)?;
            let step = m.f_mul_scalar(-lr / bias1)?;
            let mut p = p.shallow_clone();
            let _ = p.f_addcdiv_(&step, &denom)?;
        }
        Ok(())
    }
}

/// Clears the gradients of `params`.
pub fn zero_grad(params: &[&Tensor]) {
    for p in params {
        let mut p = p.shallow_clone();
        p.zero_grad();
    }
}

/// Scales all gradients so that their joint L2 norm is at most `max_norm` (as
/// `torch.nn.utils.clip_grad_norm_`); returns the norm before scaling.
pub fn clip_grad_norm(params: &[&Tensor], max_norm: f64) -> Result<f64, tch::TchError> {
    let _guard = tch::no_grad_guard();
    let grads: Vec<Tensor> = params.iter().map(|p| p.grad()).filter(Tensor::defined).collect();
    if grads.is_empty() {
        return Ok(0.0);
    }
    let norms: Vec<Tensor> = grads.iter().map(|g| g.f_norm()).collect::<Result<_, _>>()?;
    let total = f64::try_from(Tensor::f_stack(&norms, 0)?.f_norm()?)?;
    let coef = max_norm / (total + 1e-6);
    if coef < 1.0 {
        for g in &grads {
            let mut g = g.shallow_clone();
            let _ = g.f_mul_scalar_(coef)?;
        }
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn first_adam_step_moves_each_weight_by_lr_against_its_gradient_sign() -> Result<(), tch::TchError> {
        // With zero moments, step 1 gives m̂ = g and v̂ = g², so Δ = −lr·g/(|g| + ε) ≈ −lr·sign(g).
        let p = Tensor::from_slice(&[1.0f32, -2.0, 3.0]).set_requires_grad(true);
        let loss = (&p * Tensor::from_slice(&[2.0f32, -0.5, 0.1])).sum(Kind::Float);
        loss.backward();
        let mut adam = Adam::new(&[&p], 0.9, 0.999, 1e-8)?;
        adam.step(&[&p], 0.01)?;
        let want = Tensor::from_slice(&[0.99f32, -1.99, 2.99]);
        assert!(f64::try_from((p.detach() - want).abs().max())? < 1e-5);
        Ok(())
    }

    #[test]
    fn each_parameter_moves_by_its_own_rate_and_a_rate_count_mismatch_is_refused() -> Result<(), tch::TchError> {
        let a = Tensor::from_slice(&[1.0f32, 1.0]).set_requires_grad(true);
        let b = Tensor::from_slice(&[1.0f32]).set_requires_grad(true);
        (a.sum(Kind::Float) - b.sum(Kind::Float)).backward();
        let mut adam = Adam::new(&[&a, &b], 0.9, 0.999, 1e-8)?;
        assert!(adam.step_with_rates(&[&a, &b], &[0.1]).is_err());
        assert_eq!(adam.step, 0, "a refused step leaves the optimiser as it was");
        adam.step_with_rates(&[&a, &b], &[0.1, 0.001])?;
        assert!(f64::try_from((a.detach() - 0.9).abs().max())? < 1e-5);
        assert!(f64::try_from((b.detach() - 1.001).abs().max())? < 1e-6);
        Ok(())
    }

    #[test]
    fn clip_grad_norm_rescales_to_the_bound_and_reports_the_prior_norm() -> Result<(), tch::TchError> {
        let p = Tensor::zeros([2], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        (&p * Tensor::from_slice(&[3.0f32, 4.0])).sum(Kind::Float).backward();
        let before = clip_grad_norm(&[&p], 1.0)?;
        assert!((before - 5.0).abs() < 1e-6);
        assert!((f64::try_from(p.grad().norm())? - 1.0).abs() < 1e-5);
        Ok(())
    }
}
