//! Named tensors to and from safetensors bytes, with a string metadata map. One encoder and one
//! decoder shared by the weight broadcasts and the learner's checkpoints; the bytes load in Python
//! with `safetensors.torch.load(...)` / `load_file(...)`.
use std::borrow::Cow;
use std::collections::HashMap;

use safetensors::{Dtype, SafeTensors, View};
use tch::{Device, Kind, Tensor};

use super::ModelError;

/// A tensor with the name it is stored under.
pub type NamedTensor = (String, Tensor);

/// Host bytes of one tensor, ready for the safetensors writer.
struct HostBytes {
    dtype: Dtype,
    shape: Vec<usize>,
    bytes: Vec<u8>,
}

impl View for HostBytes {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> Cow<'_, [u8]> {
        Cow::Borrowed(&self.bytes)
    }
    fn data_len(&self) -> usize {
        self.bytes.len()
    }
}

fn dtype_of(name: &str, kind: Kind) -> Result<Dtype, ModelError> {
    Ok(match kind {
        Kind::Float => Dtype::F32,
        Kind::Double => Dtype::F64,
        Kind::BFloat16 => Dtype::BF16,
        Kind::Half => Dtype::F16,
        Kind::Int64 => Dtype::I64,
        Kind::Int => Dtype::I32,
        Kind::Uint8 => Dtype::U8,
        other => {
            return Err(ModelError::Dtype { name: name.to_owned(), found: format!("{other:?}") });
        }
    })
}

fn kind_of(name: &str, dtype: Dtype) -> Result<Kind, ModelError> {
    Ok(match dtype {
        Dtype::F32 => Kind::Float,
        Dtype::F64 => Kind::Double,
        Dtype::BF16 => Kind::BFloat16,
        Dtype::F16 => Kind::Half,
        Dtype::I64 => Kind::Int64,
        Dtype::I32 => Kind::Int,
        Dtype::U8 => Kind::Uint8,
        other => {
            return Err(ModelError::Dtype { name: name.to_owned(), found: format!("{other:?}") });
        }
    })
}

fn host_bytes(name: &str, tensor: &Tensor) -> Result<HostBytes, ModelError> {
    let host = tensor.f_detach()?.f_to_device(Device::Cpu)?.f_contiguous()?;
    let kind = host.f_kind()?;
    let dtype = dtype_of(name, kind)?;
    let numel = host.numel();
    let mut bytes = vec![0u8; numel * kind.elt_size_in_bytes()];
    // libtorch copies in host byte order; safetensors is little-endian, as is every target we build.
    host.f_copy_data_u8(&mut bytes, numel)?;
    let shape = host.size().iter().map(|&d| d as usize).collect();
    Ok(HostBytes { dtype, shape, bytes })
}

/// Serialises `tensors` (any device, any order) with `metadata` into safetensors bytes.
pub fn encode_tensors<'a>(
    tensors: impl IntoIterator<Item = (&'a str, &'a Tensor)>,
    metadata: HashMap<String, String>,
) -> Result<Vec<u8>, ModelError> {
    let mut views = Vec::new();
    for (name, tensor) in tensors {
        views.push((name.to_owned(), host_bytes(name, tensor)?));
    }
    safetensors::serialize(views, Some(metadata)).map_err(|e| ModelError::Safetensors(e.to_string()))
}

/// Parses safetensors bytes into named tensors on `device` plus the metadata map. Truncated or
/// inconsistent buffers are refused by the safetensors header checks before any tensor is built.
pub fn decode_tensors(bytes: &[u8], device: Device) -> Result<(Vec<NamedTensor>, HashMap<String, String>), ModelError> {
    let parsed = SafeTensors::deserialize(bytes).map_err(|e| ModelError::Safetensors(e.to_string()))?;
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| ModelError::Safetensors(e.to_string()))?;
    let metadata = header.metadata().clone().unwrap_or_default();
    let mut out = Vec::with_capacity(parsed.len());
    for (name, view) in parsed.iter() {
        let kind = kind_of(name, view.dtype())?;
        let shape: Vec<i64> = view.shape().iter().map(|&d| d as i64).collect();
        let numel: usize = view.shape().iter().product();
        if view.data().len() != numel * kind.elt_size_in_bytes() {
            return Err(ModelError::Safetensors(format!(
                "tensor `{name}` holds {} bytes, its shape {shape:?} needs {}",
                view.data().len(),
                numel * kind.elt_size_in_bytes()
            )));
        }
        let tensor = Tensor::f_from_data_size(view.data(), &shape, kind)?.f_to_device(device)?;
        out.push((name.to_owned(), tensor));
    }
    Ok((out, metadata))
}

/// Copies `tensors` into a network's `named` tensors after checking that every name is present with
/// its shape and that no tensor is left over (shared by every network's `assign`).
pub fn assign_named(named: &[(String, &Tensor)], tensors: &[(String, Tensor)]) -> Result<(), ModelError> {
    let by_name: HashMap<&str, &Tensor> = tensors.iter().map(|(n, t)| (n.as_str(), t)).collect();
    for (name, own) in named {
        let src = by_name.get(name.as_str()).ok_or_else(|| ModelError::MissingTensor(name.clone()))?;
        if src.size() != own.size() {
            return Err(ModelError::ShapeMismatch { name: name.clone(), expected: own.size(), found: src.size() });
        }
    }
    if let Some((extra, _)) = tensors.iter().find(|(n, _)| !named.iter().any(|(m, _)| m == n)) {
        return Err(ModelError::UnexpectedTensor(extra.clone()));
    }
    let _guard = tch::no_grad_guard();
    for (name, own) in named {
        if let Some(src) = by_name.get(name.as_str()) {
            let mut dst = own.shallow_clone();
            dst.f_copy_(&src.f_to_kind(own.kind())?.f_to_device(own.device())?)?;
        }
    }
    Ok(())
}

/// Writes weights bytes to `path` (not atomically; checkpoints use the learner's atomic writer).
pub fn write_weights_file(path: &std::path::Path, bytes: &[u8]) -> Result<(), ModelError> {
    std::fs::write(path, bytes).map_err(|source| ModelError::Io { path: path.display().to_string(), source })
}

/// Reads a weights file's bytes, naming the file on failure.
pub fn read_weights_file(path: &std::path::Path) -> Result<Vec<u8>, ModelError> {
    std::fs::read(path).map_err(|source| ModelError::Io { path: path.display().to_string(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_decode_round_trip_keeps_values_dtypes_and_metadata() -> Result<(), ModelError> {
        let a = Tensor::from_slice(&[1.5f32, -2.0, 3.25, 0.0, 7.0, 8.0]).reshape([2, 3]);
        let b = Tensor::from_slice(&[42i64]);
        let meta = HashMap::from([("k".to_owned(), "v".to_owned())]);
        let bytes = encode_tensors([("a", &a), ("b", &b)], meta)?;
        let (back, meta) = decode_tensors(&bytes, Device::Cpu)?;
        assert_eq!(meta.get("k").map(String::as_str), Some("v"));
        let find = |n: &str| back.iter().find(|(k, _)| k == n).map(|(_, t)| t.shallow_clone());
        let a2 = find("a").ok_or_else(|| ModelError::MissingTensor("a".into()))?;
        assert_eq!(a2.size(), vec![2, 3]);
        assert_eq!(f64::try_from((a2 - &a).abs().max())?, 0.0);
        let b2 = find("b").ok_or_else(|| ModelError::MissingTensor("b".into()))?;
        assert_eq!(b2.kind(), Kind::Int64);
        assert_eq!(i64::try_from(b2.sum(Kind::Int64))?, 42);
        Ok(())
    }

    #[test]
    fn truncated_bytes_are_refused() -> Result<(), ModelError> {
        let a = Tensor::ones([16], (Kind::Float, Device::Cpu));
        let bytes = encode_tensors([("a", &a)], HashMap::new())?;
        for cut in [0, 4, 8, bytes.len() / 2, bytes.len() - 1] {
            assert!(decode_tensors(&bytes[..cut], Device::Cpu).is_err(), "cut at {cut} accepted");
        }
        Ok(())
    }
}
