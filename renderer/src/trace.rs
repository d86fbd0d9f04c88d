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

use glam::Vec3;

use crate::geometry::{Ray, SelfHit, offset_ray_origin};
use crate::prepare::{Hit, PreparedScene, SpawnedFrom, SurfaceMaterial};
use crate::shading::{Interface, MixWeights, phong, reflect, refract, schlick};
use crate::sky::FrameSky;
use crate::stats::RayStats;

/// Secondary rays that would carry less of the pixel than this are not cast.
pub const MIN_RAY_WEIGHT: f32 = 1e-4;

/// Where a ray stands in its ray tree.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PathState {
    /// Bounces from the camera (0 for primary rays).
    pub depth: u32,
    /// Share of the pixel this ray's radiance contributes.
    pub weight: f32,
}

impl PathState {
    pub const PRIMARY: PathState = PathState {
        depth: 0,
        weight: 1.0,
    };

    fn child(self, weight: f32) -> PathState {
        PathState {
            depth: self.depth + 1,
            weight: self.weight * weight,
        }
    }
}

/// One frame of a prepared scene: the scene plus what depends on the
/// frame's time (the sky and its sun).
#[derive(Debug)]
pub(crate) struct Frame<'a> {
    pub scene: &'a PreparedScene,
    pub sky: Option<FrameSky>,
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
        let Some(hit) = self.scene.intersect(ray, f32::INFINITY, from) else {
            return self.leaving(ray, stats);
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
    fn leaving(&self, ray: &Ray, stats: &mut RayStats) -> Vec3 {
        match &self.sky {
            Some(sky) => {
                stats.sky += 1;
                sky.radiance(ray.origin, ray.dir)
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
            stats.reflected += 1;
            color += w.reflected * self.spawn(hit, dir, path.child(w.reflected), stats);
        }
        if let (true, Some(dir)) = (worth_casting(w.refracted), transmitted) {
            stats.refracted += 1;
            color += w.refracted * self.spawn(hit, dir, path.child(w.refracted), stats);
        }
        color
    }

    /// Traces a secondary ray leaving `hit` in direction `dir`.
    fn spawn(&self, hit: &Hit, dir: Vec3, path: PathState, stats: &mut RayStats) -> Vec3 {
        let (ray, from) = leave(hit, dir);
        self.trace(&ray, Some(from), path, stats)
    }

    /// Ambient plus Phong light from every visible point light and the sun.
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
        let mut color = m.kd * self.scene.ambient;
        if let Some(sky) = self.sky.as_ref().filter(|s| s.sun_light != Vec3::ZERO) {
            let l = sky.sun.as_vec3();
            if facing.dot(l) > 0.0 {
                let (shadow_ray, from) = leave(hit, l);
                stats.shadow += 1;
                let visible = self
                    .scene
                    .transmittance(&shadow_ray, f32::INFINITY, Some(from));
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
            let visible = self.scene.transmittance(&shadow_ray, dist, Some(from));
            if visible > 0.0 {
                let arriving = light.color * (attenuation * visible);
                color += phong(m.kd, m.ks, m.shininess, shading, to_viewer, l, arriving);
            }
        }
        color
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
