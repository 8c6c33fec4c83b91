//! Minibatches for the PPO epochs. MLP: all T·M samples shuffled flat. LSTM: the rollout is cut
//! into sequences of `seq_len` steps of one env; a minibatch is a shuffled set of such sequences,
//! carrying the hidden state stored at each sequence's first step and a mask of the steps inside
//! it where a new episode began (the LSTM state is reset there, as the actor did).
use tch::{Kind, Tensor};

use promptpick_common::models::RecurrentState;

use super::rollout::{RolloutStorage, StorageError};
use super::shuffle::Shuffler;

/// One minibatch. Per-sample tensors are `[B, …]` (flat) or `[L, K, …]` (sequences).
#[derive(Debug)]
pub struct MiniBatch {
    pub obs: Tensor,
    pub actions: Tensor,
    pub old_log_probs: Tensor,
    pub old_values: Tensor,
    pub advantages: Tensor,
    pub returns: Tensor,
    pub old_mean: Tensor,
    pub old_std: Tensor,
    /// Decoupled PPO only (lagged samples): π_prox / π_behaviour per sample, capped at
    /// [`MAX_BEHAVIOUR_WEIGHT`]; `old_log_probs` are then the proximal policy's.
    pub behaviour_weight: Option<Tensor>,
    /// Recurrent only: state at the first step of each sequence, and the `[L, K]` episode starts.
    pub sequence: Option<(RecurrentState, Tensor)>,
}

/// Cap of the importance weight π_prox / π_behaviour of a lagged sample: a rare action that the
/// proximal policy finds far likelier than the behaviour policy did would otherwise scale its
/// advantage without bound (truncated importance weights, as V-trace's ρ̄).
pub const MAX_BEHAVIOUR_WEIGHT: f64 = 2.0;

impl MiniBatch {
    pub fn num_samples(&self) -> i64 {
        self.old_log_probs.numel() as i64
    }
}

impl RolloutStorage {
    /// The log-probabilities the ratio is taken against and, for lagged samples, the behaviour
    /// weights π_prox / π_behaviour (both `[T, M]`).
    fn ratio_anchor(&self) -> Result<(Tensor, Option<Tensor>), StorageError> {
        Ok(match &self.proximal_log_probs {
            None => (self.log_probs.shallow_clone(), None),
            Some(prox) => {
                let weight = prox.f_sub(&self.log_probs)?.f_exp()?.f_clamp_max(MAX_BEHAVIOUR_WEIGHT)?;
                (prox.shallow_clone(), Some(weight))
            }
        })
    }

    /// `num_minibatches` shuffled flat minibatches covering every sample once.
    pub fn flat_minibatches(&self, num_minibatches: i64, rng: &mut Shuffler) -> Result<Vec<MiniBatch>, StorageError> {
        let n = self.num_samples();
        if num_minibatches <= 0 || n % num_minibatches != 0 {
            return Err(StorageError::Config(format!(
                "{n} samples cannot be split into {num_minibatches} equal minibatches"
            )));
        }
        let flat = |t: &Tensor| -> Result<Tensor, StorageError> {
            let dims = t.size();
            let mut shape = vec![n];
            shape.extend_from_slice(&dims[2..]);
            Ok(t.f_reshape(shape.as_slice())?)
        };
        let (anchor, weight) = self.ratio_anchor()?;
        let weight = weight.as_ref().map(flat).transpose()?;
        let fields = [
            flat(&self.obs)?,
            flat(&self.actions)?,
            flat(&anchor)?,
            flat(&self.values)?,
            flat(&self.advantages)?,
            flat(&self.returns)?,
            flat(&self.action_mean)?,
            flat(&self.action_std)?,
        ];
        let perm = Tensor::from_slice(&rng.permutation(n as usize)).to_device(self.obs.device());
        let size = n / num_minibatches;
        let mut out = Vec::with_capacity(num_minibatches as usize);
        for i in 0..num_minibatches {
            let idx = perm.f_narrow(0, i * size, size)?;
            let pick = |k: usize| fields[k].f_index_select(0, &idx);
            out.push(MiniBatch {
                obs: pick(0)?,
                actions: pick(1)?,
                old_log_probs: pick(2)?,
                old_values: pick(3)?,
                advantages: pick(4)?,
                returns: pick(5)?,
                old_mean: pick(6)?,
                old_std: pick(7)?,
                behaviour_weight: weight.as_ref().map(|w| w.f_index_select(0, &idx)).transpose()?,
                sequence: None,
            });
        }
        Ok(out)
    }

    /// Minibatches of whole env sequences of `seq_len` steps (`T` must be a multiple of it).
    pub fn sequence_minibatches(
        &self,
        seq_len: i64,
        num_minibatches: i64,
        rng: &mut Shuffler,
    ) -> Result<Vec<MiniBatch>, StorageError> {
        let (t, m) = (self.shape.steps, self.shape.envs);
        let (Some(hh), Some(hc)) = (&self.hidden_h, &self.hidden_c) else {
            return Err(StorageError::Config("sequence minibatches need a recurrent storage".into()));
        };
        if seq_len <= 0 || t % seq_len != 0 {
            return Err(StorageError::Config(format!("rollout length {t} is not a multiple of seq_len {seq_len}")));
        }
        let chunks = t / seq_len;
        let sequences = chunks * m;
        if num_minibatches <= 0 || sequences % num_minibatches != 0 {
            return Err(StorageError::Config(format!(
                "{sequences} sequences cannot be split into {num_minibatches} equal minibatches"
            )));
        }
        // [T, M, …] → [L, C·M, …] with sequence id s = c·M + m.
        let seqs = |x: &Tensor| -> Result<Tensor, StorageError> {
            let dims = x.size();
            let tail = &dims[2..];
            let mut split = vec![chunks, seq_len, m];
            split.extend_from_slice(tail);
            let mut perm = vec![1i64, 0, 2];
            perm.extend((3..3 + tail.len() as i64).collect::<Vec<_>>());
            let mut joined = vec![seq_len, sequences];
            joined.extend_from_slice(tail);
            Ok(x.f_reshape(split.as_slice())?.f_permute(perm.as_slice())?.f_reshape(joined.as_slice())?)
        };
        // Stored hidden states [T, S, M, H] at every chunk's first step → [S, C·M, H].
        let starts = |x: &Tensor| -> Result<Tensor, StorageError> {
            let d = x.size();
            let first = x.f_reshape([chunks, seq_len, d[1], m, d[3]])?.f_select(1, 0)?;
            Ok(first.f_permute([1, 0, 2, 3])?.f_reshape([d[1], sequences, d[3]])?)
        };
        // A new episode begins at step l > 0 of a sequence if the env was done after step l-1; at
        // l = 0 the stored state is already the reset one.
        let done = self.dones.f_reshape([chunks, seq_len, m])?;
        let shifted = Tensor::f_cat(&[done.f_narrow(1, 0, 1)?.f_zeros_like()?, done.f_narrow(1, 0, seq_len - 1)?], 1)?;
        let episode_starts = shifted.f_permute([1, 0, 2])?.f_reshape([seq_len, sequences])?.f_to_kind(Kind::Float)?;
        let (anchor, weight) = self.ratio_anchor()?;
        let weight = weight.as_ref().map(seqs).transpose()?;
        let fields = [
            seqs(&self.obs)?,
            seqs(&self.actions)?,
            seqs(&anchor)?,
            seqs(&self.values)?,
            seqs(&self.advantages)?,
            seqs(&self.returns)?,
            seqs(&self.action_mean)?,
            seqs(&self.action_std)?,
            episode_starts,
        ];
        let (h0, c0) = (starts(hh)?, starts(hc)?);
        let perm = Tensor::from_slice(&rng.permutation(sequences as usize)).to_device(self.obs.device());
        let size = sequences / num_minibatches;
        let mut out = Vec::with_capacity(num_minibatches as usize);
        for i in 0..num_minibatches {
            let idx = perm.f_narrow(0, i * size, size)?;
            let pick = |k: usize| fields[k].f_index_select(1, &idx);
            let state = RecurrentState { h: h0.f_index_select(1, &idx)?, c: c0.f_index_select(1, &idx)? };
            out.push(MiniBatch {
                obs: pick(0)?,
                actions: pick(1)?,
                old_log_probs: pick(2)?,
                old_values: pick(3)?,
                advantages: pick(4)?,
                returns: pick(5)?,
                old_mean: pick(6)?,
                old_std: pick(7)?,
                behaviour_weight: weight.as_ref().map(|w| w.f_index_select(1, &idx)).transpose()?,
                sequence: Some((state, pick(8)?)),
            });
        }
        Ok(out)
    }
}
