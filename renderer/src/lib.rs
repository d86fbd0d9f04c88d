//! dusk's renderer: a Whitted-style ray tracer with Fresnel mixing,
//! deterministic stratified anti-aliasing and filmic output.
//!
//! The crate is a library with no I/O beyond reading scene files and
//! writing images; the `dusk-render` command and the farm's worker are thin
//! layers over it. The usual flow is
//!
//! 1. [`scene::load`] (or [`scene::Scene::from_json`]) a validated scene,
//! 2. [`PreparedScene::new`] once per scene (transforms, acceleration
//!    structure),
//! 3. [`PreparedScene::render_tile`] for any rectangle of a frame at a time,
//!    as often as needed and on any machine: a pixel depends only on the
//!    scene, its time, its settings and its position (or
//!    [`PreparedScene::frame`] once per frame, then
//!    [`PreparedFrame::render_tile`] for each of its tiles),
//! 4. [`film`] to tone-map the linear result and write PNG or EXR.

pub mod accel;
pub mod anim;
pub mod camera;
pub mod estimate;
pub mod film;
pub mod fuzzing;
pub mod geometry;
pub mod memory;
pub mod mesh;
pub mod plan;
pub mod prepare;
mod primitive;
pub mod render;
pub mod sampler;
pub mod scene;
pub mod shading;
pub mod sky;
pub mod stats;
mod trace;

/// The renderer's build: its version and a hash of its sources, locked
/// dependencies, compiler and target (see `build.rs`). Two builds with the
/// same id render the same bytes.
pub const BUILD: &str = concat!(
    "dusk-renderer ",
    env!("CARGO_PKG_VERSION"),
    "+",
    env!("DUSK_BUILD_HASH")
);

pub use estimate::ErrorSums;
pub use plan::RenderPlan;
pub use prepare::{PrepareError, PreparedScene};
pub use render::{PreparedFrame, Rect, RenderError, Tile};
pub use stats::RayStats;
