//! Surface optics: mirror and Snell directions, Schlick's Fresnel, the
//! seed's mixing weights, and Phong direct lighting.

mod fresnel;
mod optics;
mod phong;

pub use fresnel::{Interface, MixWeights, schlick};
pub use optics::{reflect, refract};
pub use phong::phong;
