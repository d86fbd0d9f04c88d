//! From linear radiance to image files.
//!
//! The renderer produces a linear HDR framebuffer. For 8-bit output each
//! pixel is scaled by the exposure, passed through Hable's filmic curve per
//! channel, sRGB-encoded and rounded. Every step is per pixel, so tiles
//! tone-map independently and assemble into the same bytes as a whole
//! frame. For 16-bit output the same curve is quantised to 16 bits; EXR
//! keeps the linear radiance. [`Format`] picks one of the three.

mod format;
mod output;
mod srgb;
mod tonemap;

pub use format::{Format, UnknownFormat};
pub use output::{
    OutputError, encode_exr, encode_png, encode_png16, write_exr, write_file, write_png,
};
pub use srgb::{linear_to_srgb, quantize, quantize16};
pub use tonemap::{FilmicCurve, ToneMapper};
