//! PromptPick actors: simulation shards (arm + hand on rapier3d, scenes, objects, camera) and the actor role.
pub mod actor;
pub mod camera;
pub mod geometry;
pub mod objects;
pub mod sim;
pub mod student_view;
pub mod view;
pub mod weighted_draw;
