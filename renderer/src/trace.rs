//! The Whitted integrator: direct Phong light plus mirror and refracted
//! rays, mixed as in the seed.
//!
//! At each hit the colour is direct·(ambient + Σ lights) plus
//! reflected·L(mirror) plus refracted·L(transmitted), with the weights of
//! [`MixWeights`]. A
//! secondary ray is cast only where its weight is positive and the ray's
//! depth is below `maxDepth` (the light it would have brought is then
//! lost: black, as in any Whitted tracer). Media are not nested: a ray
//! entering a surface goes from air into the material and a ray leaving it
//! goes back to air, as in the seed.
//!
//! Each ray also carries its weight in the pixel: the product of the mixing
//! weights along its path. A secondary ray whose weight would fall below
//! [`MIN_RAY_WEIGHT`] is not cast (Hall and Greenberg's adaptive tree-depth
//! control, 1983), so a stack of glass spheres cannot grow the ray tree
//! exponentially with `maxDepth`; what is lost is at most that weight times
//! the radiance it would have brought.
//!
//! Glossy materials (seed section 3): a material with `glossiness` g > 0
//! replaces each mirror and refracted ray by `render.glossySamples` rays,
//! each its canonical direction plus g times a random unit vector,
//! normalised, and averages them. To bound the ray count, a path splits
//! only at its first glossy hit; deeper glossy hits on the same path take
//! one perturbed ray each. A perturbed direction that falls on the wrong
//! side of the surface (a reflection below it, a refraction back out), or
//! a sum too short to normalise (possible when g ≥ 1), is drawn again, up
//! to 16 times, and then the canonical direction is used. g = 0 takes the
//! plain mirror path, so it renders exactly the mirror result.

use std::sync::Arc;

use glam::Vec3;

use crate::geometry::{Ray, SelfHit, offset_ray_origin};
use crate::prepare::{Hit, PreparedScene, SceneGeometry, SpawnedFrom, SurfaceMaterial};
use crate::sampler::{Rng, SampleKey};
use crate::shading::{Interface, MixWeights, phong, reflect, refract, schlick};
use crate::sky::{FrameSky, PixelSky};
use crate::stats::RayStats;

/// Secondary rays that would carry less of the pixel than this are not cast.
pub const MIN_RAY_WEIGHT: f32 = 1e-4;

/// Redraws allowed for a perturbed glossy direction.
const GLOSSY_TRIES: u32 = 16;

/// Where a ray stands in its ray tree.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PathState {
    /// Bounces from the camera (0 for primary rays).
    pub depth: u32,
    /// Share of the pixel this ray's radiance contributes.
    pub weight: f32,
    /// The ray's random stream: its sample's key, extended per branch.
    pub key: SampleKey,
    /// Whether the path has already split at a glossy hit.
    pub split: bool,
}

impl PathState {
    pub fn primary(key: SampleKey) -> PathState {
        PathState {
            depth: 0,
            weight: 1.0,
            key,
            split: false,
        }
    }

    fn child(self, weight: f32, key: SampleKey) -> PathState {
        PathState {
            depth: self.depth + 1,
            weight: self.weight * weight,
            key,
            split: self.split,
        }
    }
}

/// A secondary ray's kind, with the side of the surface it must leave on
/// (the facing normal for reflection, its opposite for refraction).
#[derive(Debug, Clone, Copy)]
enum Branch {
    Reflected { side: Vec3 },
    Refracted { side: Vec3 },
}

/// Branch numbers of a ray's children in its key.
const REFLECTED: u32 = 0;
const REFRACTED: u32 = 1;

/// One frame of a prepared scene: the scene plus what depends on the
/// frame's time (the sky and its sun), shared with the
/// [`crate::render::PreparedFrame`] it was taken from.
#[derive(Debug)]
pub(crate) struct Frame<'a> {
    pub scene: &'a PreparedScene,
    /// The geometry at the frame's time.
    pub geometry: Arc<SceneGeometry>,
    pub sky: Option<Arc<FrameSky>>,
}

impl Frame<'_> {
    /// Radiance arriving along `ray`.
    pub(crate) fn trace(
        &self,
        ray: &Ray,
        from: Option<SpawnedFrom>,
        path: PathState,
        stats: &mut RayStats,
    ) -> Vec3 {
        self.trace_seeing(ray, from, path, stats, None)
    }

    /// [`Frame::trace`] for a camera ray of the pixel whose directly
    /// integrated sky `pixel` keeps (see [`PixelSky`]).
    pub(crate) fn trace_camera(
        &self,
        ray: &Ray,
        path: PathState,
        stats: &mut RayStats,
        pixel: &mut PixelSky,
    ) -> Vec3 {
        self.trace_seeing(ray, None, path, stats, Some(pixel))
    }

    fn trace_seeing(
        &self,
        ray: &Ray,
        from: Option<SpawnedFrom>,
        path: PathState,
        stats: &mut RayStats,
        pixel: Option<&mut PixelSky>,
    ) -> Vec3 {
        let Some(hit) = self.geometry.intersect(ray, f32::INFINITY, from) else {
            return self.leaving(ray, stats, pixel);
        };
        let color = self.shade(ray, &hit, path, stats);
        match &self.sky {
            Some(sky) if sky.model.fog => {
                stats.fog += 1;
                sky.fog(ray.origin, ray.dir, (hit.p - ray.origin).length(), color)
            }
            _ => color,
        }
    }

    /// What a ray that leaves the scene sees: the sky, or the background.
    fn leaving(&self, ray: &Ray, stats: &mut RayStats, pixel: Option<&mut PixelSky>) -> Vec3 {
        match &self.sky {
            Some(sky) => {
                stats.sky += 1;
                match pixel {
                    Some(pixel) => sky.radiance_in_pixel(ray.origin, ray.dir, pixel),
                    None => sky.radiance(ray.origin, ray.dir),
                }
            }
            None => self.scene.background(ray.dir),
        }
    }

    /// The light leaving a hit toward the ray's origin.
    fn shade(&self, ray: &Ray, hit: &Hit, path: PathState, stats: &mut RayStats) -> Vec3 {
        let m = &self.scene.materials[hit.material as usize];
        let entering = ray.dir.dot(hit.n) < 0.0;
        // Geometric and shading normals, both on the side the ray came from.
        let (facing, shading) = if entering {
            (hit.n, hit.shading_n)
        } else {
            (-hit.n, -hit.shading_n)
        };
        let interface = Interface::new(m.ior, entering);

        let transmitted = if m.transparency > 0.0 {
            transmit(ray.dir, shading, facing, interface)
        } else {
            None
        };
        let fresnel = match (m.transparency > 0.0, transmitted) {
            (false, _) => 0.0,
            // Total internal reflection: everything goes to the mirror ray.
            (true, None) => 1.0,
            (true, Some(_)) => schlick(-ray.dir.dot(shading), interface),
        };
        let w = MixWeights::new(m.reflectivity, m.transparency, fresnel);

        let mut color = Vec3::ZERO;
        if w.direct > 0.0 {
            color += w.direct * self.direct_light(hit, m, facing, shading, -ray.dir, stats);
        }
        if path.depth >= self.scene.max_depth {
            return color;
        }
        let worth_casting = |weight: f32| weight > 0.0 && path.weight * weight >= MIN_RAY_WEIGHT;
        if worth_casting(w.reflected) {
            let dir = mirror(ray.dir, shading, facing);
            let branch = Branch::Reflected { side: facing };
            color += w.reflected * self.secondary(hit, dir, branch, m, path, w.reflected, stats);
        }
        if let (true, Some(dir)) = (worth_casting(w.refracted), transmitted) {
            let branch = Branch::Refracted { side: -facing };
            color += w.refracted * self.secondary(hit, dir, branch, m, path, w.refracted, stats);
        }
        color
    }

    /// The radiance a mirror or refracted ray (of mixing weight `weight`)
    /// brings: one ray, or a glossy set about `dir` kept on the branch's
    /// side of the surface.
    #[allow(clippy::too_many_arguments)]
    fn secondary(
        &self,
        hit: &Hit,
        dir: Vec3,
        branch: Branch,
        m: &SurfaceMaterial,
        path: PathState,
        weight: f32,
        stats: &mut RayStats,
    ) -> Vec3 {
        let (number, side) = match branch {
            Branch::Reflected { side } => (REFLECTED, side),
            Branch::Refracted { side } => (REFRACTED, side),
        };
        let key = path.key.child(number);
        if m.glossiness > 0.0 {
            return self.glossy(hit, dir, side, m.glossiness, path, weight, key, stats);
        }
        match branch {
            Branch::Reflected { .. } => stats.reflected += 1,
            Branch::Refracted { .. } => stats.refracted += 1,
        }
        self.spawn(hit, dir, path.child(weight, key), stats)
    }

    /// The mean radiance of glossy rays about `canonical`, kept on the side
    /// of `side` (the facing normal for reflection, its opposite for
    /// refraction). `weight` is the branch's mixing weight.
    #[allow(clippy::too_many_arguments)]
    fn glossy(
        &self,
        hit: &Hit,
        canonical: Vec3,
        side: Vec3,
        g: f32,
        path: PathState,
        weight: f32,
        key: SampleKey,
        stats: &mut RayStats,
    ) -> Vec3 {
        let n = if path.split {
            1
        } else {
            self.scene.glossy_samples
        };
        let mut sum = Vec3::ZERO;
        for k in 0..n {
            let sample_key = key.child(k);
            let dir = perturb(canonical, side, g, &mut sample_key.rng());
            let mut child = path.child(weight / n as f32, sample_key);
            child.split = true;
            stats.glossy += 1;
            sum += self.spawn(hit, dir, child, stats);
        }
        sum / n as f32
    }

    /// Traces a secondary ray leaving `hit` in direction `dir`.
    fn spawn(&self, hit: &Hit, dir: Vec3, path: PathState, stats: &mut RayStats) -> Vec3 {
        let (ray, from) = leave(hit, dir);
        self.trace(&ray, Some(from), path, stats)
    }

    /// Ambient (constant, or the sky's light at the shading normal) plus
    /// Phong light from every visible point light and the sun.
    /// Lights below the geometric surface (`facing`) are not seen; the Phong
    /// terms use the shading normal.
    fn direct_light(
        &self,
        hit: &Hit,
        m: &SurfaceMaterial,
        facing: Vec3,
        shading: Vec3,
        to_viewer: Vec3,
        stats: &mut RayStats,
    ) -> Vec3 {
        let mut color = m.kd
            * match (self.scene.ambient, &self.sky) {
                (Some(constant), _) => constant,
                (None, Some(sky)) => sky.ambient(shading),
                (None, None) => Vec3::ZERO,
            };
        if let Some(sky) = self.sky.as_ref().filter(|s| s.sun_light != Vec3::ZERO) {
            let l = sky.sun.as_vec3();
            if facing.dot(l) > 0.0 {
                let (shadow_ray, from) = leave(hit, l);
                stats.shadow += 1;
                let visible = self.geometry.transmittance(
                    &shadow_ray,
                    f32::INFINITY,
                    Some(from),
                    &self.scene.materials,
                );
                if visible > 0.0 {
                    let arriving = sky.sun_light * visible;
                    color += phong(m.kd, m.ks, m.shininess, shading, to_viewer, l, arriving);
                }
            }
        }
        for light in &self.scene.lights {
            let to_light = light.pos - hit.p;
            let dist = to_light.length();
            if !(dist > 0.0) {
                continue;
            }
            let l = to_light / dist;
            if facing.dot(l) <= 0.0 {
                continue;
            }
            let [c0, c1, c2] = light.falloff;
            // Validation keeps the coefficients non-negative and not all 0;
            // the floor only matters for a light sitting on the surface.
            let attenuation = 1.0 / (c0 + c1 * dist + c2 * dist * dist).max(1e-12);
            let (shadow_ray, from) = leave(hit, l);
            stats.shadow += 1;
            let visible =
                self.geometry
                    .transmittance(&shadow_ray, dist, Some(from), &self.scene.materials);
            if visible > 0.0 {
                let arriving = light.color * (attenuation * visible);
                color += phong(m.kd, m.ks, m.shininess, shading, to_viewer, l, arriving);
            }
        }
        color
    }
}

/// The seed's glossy perturbation: unit(canonical + g·u) for a uniformly
/// random unit vector u, drawn again while it leaves `side`'s hemisphere
/// or cannot be normalised; the canonical direction after 16 failures.
fn perturb(canonical: Vec3, side: Vec3, g: f32, rng: &mut Rng) -> Vec3 {
    for _ in 0..GLOSSY_TRIES {
        let u = random_unit(rng);
        if let Some(d) = (canonical + g * u)
            .try_normalize()
            .filter(|d| d.dot(side) > 0.0)
        {
            return d;
        }
    }
    canonical
}

/// A uniformly random unit vector (rejection from the cube).
fn random_unit(rng: &mut Rng) -> Vec3 {
    loop {
        let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - Vec3::ONE;
        let l2 = p.length_squared();
        if l2 > 1e-12 && l2 <= 1.0 {
            return p / l2.sqrt();
        }
    }
}

/// The mirror direction about the shading normal, or about the geometric
/// one where an interpolated normal would send it into the surface.
fn mirror(d: Vec3, shading: Vec3, facing: Vec3) -> Vec3 {
    let r = reflect(d, shading).normalize();
    if r.dot(facing) > 0.0 {
        r
    } else {
        reflect(d, facing).normalize()
    }
}

/// The refracted direction about the shading normal, or about the
/// geometric one where an interpolated normal would send it back out.
fn transmit(d: Vec3, shading: Vec3, facing: Vec3, interface: Interface) -> Option<Vec3> {
    let t = refract(d, shading, interface.n1, interface.n2)?;
    if t.dot(facing) < 0.0 {
        Some(t)
    } else {
        refract(d, facing, interface.n1, interface.n2)
    }
}

/// The ray leaving `hit` in unit direction `dir`, with its origin pushed off
/// the surface and the rule for meeting the same primitive again.
fn leave(hit: &Hit, dir: Vec3) -> (Ray, SpawnedFrom) {
    let origin = offset_ray_origin(hit.p, hit.p_err, hit.n, dir);
    let rule = if dir.dot(hit.n) > 0.0 {
        SelfHit::Outward
    } else {
        SelfHit::Inward
    };
    (
        Ray::new(origin, dir),
        SpawnedFrom {
            prim: hit.prim,
            part: hit.part,
            rule,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perturbed_directions_stay_on_their_side() {
        let mut rng = SampleKey::pixel(9, 0.0, 0, 0).rng();
        let canonical = Vec3::new(1.0, 0.05, 0.0).normalize();
        for g in [0.01f32, 0.3, 1.0, 3.0] {
            for _ in 0..2000 {
                let d = perturb(canonical, Vec3::Y, g, &mut rng);
                assert!(
                    d.dot(Vec3::Y) > 0.0 && (d.length() - 1.0).abs() < 1e-5,
                    "g {g}: {d}"
                );
            }
        }
    }

    #[test]
    fn small_glossiness_stays_close_to_the_canonical_direction() {
        let mut rng = SampleKey::pixel(2, 0.0, 0, 0).rng();
        let mut mean_cos = 0.0;
        for _ in 0..5000 {
            mean_cos += perturb(Vec3::Y, Vec3::Y, 0.05, &mut rng).dot(Vec3::Y);
        }
        mean_cos /= 5000.0;
        // |u| = 1 scaled by 0.05: angles of at most ~3°.
        assert!(mean_cos > 0.998, "{mean_cos}");
    }

    #[test]
    fn random_unit_vectors_are_uniform() {
        let mut rng = SampleKey::pixel(4, 0.0, 0, 0).rng();
        let n = 60_000;
        let mut octants = [0u32; 8];
        let mut mean = Vec3::ZERO;
        for _ in 0..n {
            let u = random_unit(&mut rng);
            assert!((u.length() - 1.0).abs() < 1e-5);
            mean += u;
            let o =
                usize::from(u.x > 0.0) | usize::from(u.y > 0.0) << 1 | usize::from(u.z > 0.0) << 2;
            octants[o] += 1;
        }
        assert!((mean / n as f32).length() < 0.02);
        let expect = f64::from(n) / 8.0;
        let chi2: f64 = octants
            .iter()
            .map(|&c| (f64::from(c) - expect).powi(2) / expect)
            .sum();
        assert!(chi2 < 24.3, "chi2 {chi2} (7 dof, 0.1%)");
    }
}
