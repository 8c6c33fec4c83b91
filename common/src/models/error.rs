//! Errors of building, running and (de)serialising the policy networks.
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ModelError {
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    #[error("invalid model config: {0}")]
    Config(String),
    #[error("malformed safetensors data: {0}")]
    Safetensors(String),
    #[error("weights metadata: {0}")]
    Metadata(String),
    #[error("weights are missing tensor `{0}`")]
    MissingTensor(String),
    #[error("weights carry unexpected tensor `{0}`")]
    UnexpectedTensor(String),
    #[error("tensor `{name}`: expected shape {expected:?}, found {found:?}")]
    ShapeMismatch { name: String, expected: Vec<i64>, found: Vec<i64> },
    #[error("tensor `{name}`: unsupported or unexpected dtype {found}")]
    Dtype { name: String, found: String },
    #[error("weights were saved for model config {found}, this network is {expected}")]
    ConfigMismatch { expected: String, found: String },
    #[error("{what}: expected {expected}, got {found}")]
    Input { what: &'static str, expected: String, found: String },
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    /// `comparison` reads "expected <this network's config>, the file has <the file's>".
    #[error("{path}: its network differs from this one in {fields}: {comparison}")]
    ArchitectureMismatch { path: String, fields: String, comparison: String },
    #[error("{path}: {source}")]
    InFile { path: String, source: Box<ModelError> },
}
