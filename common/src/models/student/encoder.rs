//! The per-step encoder: a PointNet-like shared MLP over the N × 4 cloud, pooled twice — a max over
//! all points (the scene) and a max over only the points the segmenter flags as the target (zeros
//! when it flags none) — concatenated with the normalised proprioception and fused into one
//! feature vector. The second pool keeps the target's shape from being drowned by the clutter
//! around it, which dominates the first.
use tch::{Device, Kind, Tensor};

use super::super::ModelError;
use super::super::layers::{Linear, Mlp};
use super::super::normalizer::RunningNorm;
use super::config::StudentConfig;

/// Mask flags above this count as "target"; the segmenter writes exactly 0 or 1.
const FLAG_THRESHOLD: f64 = 0.5;
/// Subtracted from the features of unflagged points before the target max-pool; ELU outputs are
/// ≥ −1 and the last layer is followed by an ELU, so a flagged point always wins.
const UNFLAGGED_PENALTY: f64 = 1e9;

#[derive(Debug)]
pub struct CloudEncoder {
    /// Shared per-point layers (ELU after each, the last included).
    pub point_layers: Vec<Linear>,
    /// Fusion of [scene pool, target pool, proprio] into the step feature (ELU after it).
    pub fuse: Mlp,
    pub proprio_norm: RunningNorm,
    pub num_points: i64,
    pub proprio_dim: i64,
    pub obs_clip: f64,
    /// (x, y, z) ↦ (x, y, z − centre) / scale before the per-point MLP, as `(p − shift) · mul`
    /// over the 4 channels (the flag's entries are 0 and 1), built once on the network's device.
    cloud_shift: Tensor,
    cloud_mul: Tensor,
}

impl CloudEncoder {
    pub fn new(cfg: &StudentConfig, device: Device) -> Result<Self, ModelError> {
        let mut point_layers = Vec::with_capacity(cfg.point_mlp.len());
        let mut width = 4;
        for &w in &cfg.point_mlp {
            point_layers.push(Linear::new(width, w, device)?);
            width = w;
        }
        let fuse_in = 2 * cfg.point_feature_dim() + cfg.proprio_dim;
        let [cx, cy, cz] = cfg.cloud_center;
        let inv = 1.0 / cfg.cloud_scale;
        Ok(Self {
            point_layers,
            fuse: Mlp::new(fuse_in, &[], cfg.feature_dim, device)?,
            proprio_norm: RunningNorm::new(cfg.proprio_dim, device),
            num_points: cfg.num_points,
            proprio_dim: cfg.proprio_dim,
            obs_clip: cfg.obs_clip,
            cloud_shift: Tensor::f_from_slice(&[cx as f32, cy as f32, cz as f32, 0.0])?.f_to(device)?,
            cloud_mul: Tensor::f_from_slice(&[inv as f32, inv as f32, inv as f32, 1.0])?.f_to(device)?,
        })
    }

    fn check(&self, proprio: &Tensor, cloud: &Tensor) -> Result<Vec<i64>, ModelError> {
        let p = proprio.size();
        let c = cloud.size();
        let lead = &p[..p.len().saturating_sub(1)];
        let ok_p = p.last() == Some(&self.proprio_dim);
        let ok_c = c.len() == p.len() + 1 && &c[..lead.len()] == lead && c[lead.len()..] == [self.num_points, 4];
        if !ok_p || !ok_c {
            return Err(ModelError::Input {
                what: "student observation",
                expected: format!(
                    "proprio [.., {}] and cloud [.., {}, 4] with the same leading dims",
                    self.proprio_dim, self.num_points
                ),
                found: format!("proprio {p:?}, cloud {c:?}"),
            });
        }
        Ok(lead.to_vec())
    }

    /// The scene and target max-pools `[M, C]` of clouds `[M, N, 4]`.
    pub fn pools(&self, points: &Tensor) -> Result<(Tensor, Tensor), ModelError> {
        let mut f = points.shallow_clone();
        for layer in &self.point_layers {
            f = layer.forward(&f, Kind::Float)?.f_elu()?;
        }
        let scene = f.f_amax([1i64].as_slice(), false)?;
        let flagged = points.f_select(-1, 3)?.f_gt(FLAG_THRESHOLD)?;
        let penalty = flagged.f_logical_not()?.f_to_kind(Kind::Float)?.f_mul_scalar(UNFLAGGED_PENALTY)?;
        let target = f.f_sub(&penalty.f_unsqueeze(-1)?)?.f_amax([1i64].as_slice(), false)?;
        let any = flagged.f_any_dim(1, true)?;
        let target = target.f_where_self(&any, &target.f_zeros_like()?)?;
        Ok((scene, target))
    }

    /// Clouds `[M, N, 4]` with their coordinates centred and scaled (the flag channel untouched).
    pub fn normalize_points(&self, points: &Tensor) -> Result<Tensor, ModelError> {
        Ok(points.f_sub(&self.cloud_shift)?.f_mul(&self.cloud_mul)?)
    }

    /// Step features `[.., F]` of proprio `[.., P]` and cloud `[.., N, 4]` (any equal leading dims).
    pub fn forward(&self, proprio: &Tensor, cloud: &Tensor) -> Result<Tensor, ModelError> {
        let lead = self.check(proprio, cloud)?;
        let points = cloud.f_to_kind(Kind::Float)?.f_reshape([-1, self.num_points, 4])?;
        let (scene, target) = self.pools(&self.normalize_points(&points)?)?;
        let z = self.proprio_norm.normalize(&proprio.f_to_kind(Kind::Float)?, Some(self.obs_clip))?;
        let z = z.f_reshape([-1, self.proprio_dim])?;
        let joined = Tensor::f_cat(&[scene, target, z], -1)?;
        let feat = self.fuse.forward(&joined, Kind::Float)?.f_elu()?;
        let mut shape = lead;
        shape.push(-1);
        Ok(feat.f_reshape(shape.as_slice())?)
    }

    pub fn named<'a>(&'a self, prefix: &str, out: &mut Vec<(String, &'a Tensor)>) {
        for (i, layer) in self.point_layers.iter().enumerate() {
            out.push((format!("{prefix}.point_mlp.{}.weight", 2 * i), &layer.weight));
            out.push((format!("{prefix}.point_mlp.{}.bias", 2 * i), &layer.bias));
        }
        self.fuse.named(&format!("{prefix}.fuse"), out);
    }
}
