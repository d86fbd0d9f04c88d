//! Animation: easing curves, keyframe transforms, and frame lists.

mod ease;
mod frames;

pub use ease::{ease, keyframe_fraction};
pub use frames::{FrameList, FrameListError};
