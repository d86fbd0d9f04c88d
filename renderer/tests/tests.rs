//! Scene-level tests of the renderer: validation, determinism, physical
//! invariants and numerical extremes. One test binary, one module per theme.

mod util;

mod analytic;
mod cityscape;
mod cli;
mod determinism;
mod dof;
mod estimate;
mod extremes;
mod glossy;
mod keyframes;
mod meshes;
mod plan;
mod sky;
mod sky_light;
mod validation;
