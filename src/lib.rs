//! The `promptpick` package's library: the run configuration (presets + overrides), the mapping
//! from it to each role's config, the mini-cluster supervisor behind `promptpick train`, and the
//! deployed student's server (`promptpick policy serve`).
pub mod cluster;
pub mod context_study;
pub mod eval;
pub mod eval_student;
pub mod eval_trace;
pub mod overrides;
pub mod policy_serve;
pub mod report;
pub mod report_cache;
pub mod robustness_study;
pub mod roles;
pub mod run_config;
pub mod student_stage;
