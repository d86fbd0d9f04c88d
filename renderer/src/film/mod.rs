//! From linear radiance to image files.
//!
//! The renderer produces a linear HDR framebuffer. For 8-bit output each
//! pixel is scaled by the exposure, passed through Hable's filmic curve per
//! channel, sRGB-encoded and rounded. Every step is per pixel, so tiles
//! tone-map independently and assemble into the same bytes as a whole
//! frame.

mod output;
mod srgb;
mod tonemap;

pub use output::{OutputError, encode_png, write_exr, write_png};
pub use srgb::{linear_to_srgb, quantize};
pub use tonemap::{FilmicCurve, ToneMapper};
