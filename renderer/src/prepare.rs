//! A scene made ready to render: the node tree flattened into world-space
//! primitives, their acceleration structure, and the shading data.
//!
//! Preparing is done once per scene; rendering any number of tiles of it
//! afterwards only reads this structure, from any number of threads.

use glam::{DAffine3, DMat3, DQuat, DVec3, Vec3};

use crate::accel::{Bvh, Visit};
use crate::camera::Camera;
use crate::film::ToneMapper;
use crate::geometry::{Face, Ray, SelfHit, Shape, Transform};
use crate::scene::{Background, Material, Node, NodeKind, Scene};

/// One shape placed in the world.
#[derive(Debug, Clone)]
pub(crate) struct Primitive {
    pub shape: Shape,
    pub transform: Transform,
    pub material: u32,
}

/// A material in the form the shader uses.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SurfaceMaterial {
    pub kd: Vec3,
    pub ks: Vec3,
    pub shininess: f32,
    pub reflectivity: f32,
    pub transparency: f32,
    pub ior: f32,
}

impl From<&Material> for SurfaceMaterial {
    fn from(m: &Material) -> Self {
        Self {
            kd: m.kd.into(),
            ks: m.ks.into(),
            shininess: m.shininess,
            reflectivity: m.reflectivity,
            transparency: m.transparency,
            ior: m.refractive_index,
        }
    }
}

/// A point light with its attenuation coefficients.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PointLight {
    pub pos: Vec3,
    pub color: Vec3,
    pub falloff: [f32; 3],
}

/// Where a secondary ray was spawned: the primitive it leaves and how.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SpawnedFrom {
    pub prim: u32,
    pub rule: SelfHit,
}

/// The nearest surface a ray meets, in world space.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hit {
    pub p: Vec3,
    /// Bound on the rounding error of `p`, per component.
    pub p_err: Vec3,
    /// Unit geometric normal, pointing out of the shape.
    pub n: Vec3,
    pub prim: u32,
    pub material: u32,
}

/// Everything the tracer needs, built once from a validated [`Scene`].
#[derive(Debug, Clone)]
pub struct PreparedScene {
    pub(crate) prims: Vec<Primitive>,
    pub(crate) bvh: Bvh,
    pub(crate) materials: Vec<SurfaceMaterial>,
    pub(crate) lights: Vec<PointLight>,
    pub(crate) ambient: Vec3,
    pub(crate) background: Background,
    pub(crate) camera: Camera,
    /// Frame size, samples and depth from `render`.
    pub width: u32,
    pub height: u32,
    pub aa: u32,
    pub max_depth: u32,
    pub seed: u64,
    /// Tone curve and exposure for 8-bit output.
    pub tone_mapper: ToneMapper,
    /// Things worth telling the user that do not stop the render.
    pub warnings: Vec<String>,
}

impl PreparedScene {
    /// Flattens and indexes a validated scene.
    pub fn new(scene: &Scene) -> Self {
        // Material 0 is the default for nodes that name none.
        let mut materials = vec![SurfaceMaterial::from(&Material::default())];
        let mut material_index = std::collections::BTreeMap::new();
        for (name, m) in &scene.materials {
            material_index.insert(name.as_str(), materials.len() as u32);
            materials.push(m.into());
        }
        let mut flat = Flattener {
            material_index: &material_index,
            prims: Vec::new(),
            warnings: Vec::new(),
        };
        flat.node(&scene.root, "root", DAffine3::IDENTITY, 0);
        let Flattener {
            prims, warnings, ..
        } = flat;
        let bounds: Vec<_> = prims
            .iter()
            .map(|p| p.transform.bounds_to_world(p.shape.object_bounds()))
            .collect();
        let bvh = Bvh::build(&bounds);
        let r = &scene.render;
        Self {
            bvh,
            prims,
            materials,
            lights: scene
                .lights
                .iter()
                .map(|l| PointLight {
                    pos: l.pos.into(),
                    color: l.color.into(),
                    falloff: l.falloff,
                })
                .collect(),
            ambient: scene.ambient_light.into(),
            background: r.background,
            camera: Camera::new(&scene.camera, r.width, r.height),
            width: r.width,
            height: r.height,
            aa: r.aa,
            max_depth: r.max_depth,
            seed: r.seed,
            tone_mapper: ToneMapper::new(&r.tone_map, r.exposure),
            warnings,
        }
    }

    /// Number of primitives placed in the world.
    pub fn primitive_count(&self) -> usize {
        self.prims.len()
    }

    /// The nearest surface along `ray` in (0, t_max).
    pub(crate) fn intersect(
        &self,
        ray: &Ray,
        t_max: f32,
        from: Option<SpawnedFrom>,
    ) -> Option<Hit> {
        let mut best: Option<(u32, f32, Face)> = None;
        self.bvh.closest(ray.origin, ray.dir, t_max, |i, t_max| {
            let prim = &self.prims[i as usize];
            let (o, d) = object_ray(prim, ray);
            let span = prim.shape.span(o, d)?;
            let rule = from.filter(|f| f.prim == i).map(|f| f.rule);
            let (t, face) = span.first_hit(t_max, rule)?;
            best = Some((i, t, face));
            Some(t)
        })?;
        let (i, t, face) = best?;
        let prim = &self.prims[i as usize];
        let (o, d) = object_ray(prim, ray);
        let surface = prim.shape.surface(o, d, t, face);
        let (p, p_err) = prim.transform.point_to_world(surface.p, surface.p_err);
        let n = prim
            .transform
            .normal_to_world(surface.n)
            .unwrap_or(-ray.dir);
        Some(Hit {
            p,
            p_err,
            n,
            prim: i,
            material: prim.material,
        })
    }

    /// The fraction of light that gets through the segment (0, t_max) of
    /// `ray`: each surface crossing multiplies by the crossed material's
    /// transparency (so an opaque occluder gives 0 and a clear one 1).
    /// Shadow rays are not bent by refraction.
    pub(crate) fn transmittance(&self, ray: &Ray, t_max: f32, from: Option<SpawnedFrom>) -> f32 {
        let mut transmitted = 1.0f32;
        self.bvh.any(ray.origin, ray.dir, t_max, |i| {
            let prim = &self.prims[i as usize];
            let (o, d) = object_ray(prim, ray);
            let Some(span) = prim.shape.span(o, d) else {
                return Visit::Continue;
            };
            let rule = from.filter(|f| f.prim == i).map(|f| f.rule);
            let crossings = span.crossings(t_max, rule);
            if crossings == 0 {
                return Visit::Continue;
            }
            let clear = self.materials[prim.material as usize].transparency;
            transmitted *= clear.powi(crossings as i32);
            if transmitted == 0.0 {
                Visit::Stop
            } else {
                Visit::Continue
            }
        });
        transmitted
    }

    /// What a ray leaving the scene in direction `dir` sees.
    pub(crate) fn background(&self, dir: Vec3) -> Vec3 {
        match self.background {
            Background::Solid(c) => c.into(),
            Background::Gradient { top, bottom } => {
                let s = (0.5 * (dir.y + 1.0)).clamp(0.0, 1.0);
                Vec3::from(bottom).lerp(Vec3::from(top), s)
            }
        }
    }
}

#[inline]
fn object_ray(prim: &Primitive, ray: &Ray) -> (Vec3, Vec3) {
    let m = &prim.transform.object_from_world;
    (m.transform_point3(ray.origin), m.transform_vector3(ray.dir))
}

/// Walks the node tree, composing matrices and inheriting materials.
struct Flattener<'a> {
    material_index: &'a std::collections::BTreeMap<&'a str, u32>,
    prims: Vec<Primitive>,
    warnings: Vec<String>,
}

impl Flattener<'_> {
    fn node(&mut self, node: &Node, path: &str, parent: DAffine3, parent_material: u32) {
        let matrix = parent * local_matrix(node);
        let material = node
            .mat
            .as_deref()
            .map_or(parent_material, |name| self.material_index[name]);
        let shape = match node.kind {
            NodeKind::Group => None,
            NodeKind::Sphere => Some(Shape::Sphere),
            NodeKind::Cube => Some(Shape::Cube),
            NodeKind::Cylinder => Some(Shape::Cylinder),
            NodeKind::Plane => Some(Shape::Plane),
        };
        if let Some(shape) = shape {
            match Transform::new(matrix) {
                Some(transform) => self.prims.push(Primitive {
                    shape,
                    transform,
                    material,
                }),
                None => self.warnings.push(format!(
                    "{path}: its matrix is singular (a zero or vanishingly small scale), so it has no volume or area to render; skipped"
                )),
            }
        }
        for (i, child) in node.children.iter().enumerate() {
            self.node(child, &format!("{path}.children[{i}]"), matrix, material);
        }
    }
}

/// A node's own matrix T·R·S, rotations applied in the order written.
fn local_matrix(node: &Node) -> DAffine3 {
    let rotation = node.rot.0.iter().fold(DMat3::IDENTITY, |acc, r| {
        let axis = DVec3::from(r.axis.map(f64::from)).normalize();
        let q = DQuat::from_axis_angle(axis, f64::from(r.degrees).to_radians());
        DMat3::from_quat(q) * acc
    });
    let scale = DMat3::from_diagonal(DVec3::from(node.sca.0.map(f64::from)));
    DAffine3::from_mat3_translation(rotation * scale, DVec3::from(node.tra.map(f64::from)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(json: &str) -> PreparedScene {
        PreparedScene::new(&Scene::from_json(json).unwrap())
    }

    #[test]
    fn matrix_is_translate_rotate_scale() {
        let s = scene(
            r#"{"root": {"children": [{"type": "sphere", "tra": [10, 0, 0],
                "rot": ["z", 90], "sca": [2, 1, 1]}]}}"#,
        );
        let m = s.prims[0].transform.world_from_object;
        // Scale x by 2, turn x onto y, then move by 10 in x.
        let p = m.transform_point3(Vec3::X);
        assert!((p - Vec3::new(10.0, 2.0, 0.0)).length() < 1e-5, "{p}");
    }

    #[test]
    fn rotation_list_applies_in_order() {
        let s =
            scene(r#"{"root": {"children": [{"type": "sphere", "rot": [["z", 90], ["x", 90]]}]}}"#);
        let p = s.prims[0]
            .transform
            .world_from_object
            .transform_point3(Vec3::X);
        // z 90° takes x to y; then x 90° takes y to z.
        assert!((p - Vec3::Z).length() < 1e-6, "{p}");
    }

    #[test]
    fn children_compose_with_parents_and_inherit_material() {
        let s = scene(
            r#"{"materials": {"m": {}},
                "root": {"tra": [0, 5, 0], "mat": "m", "sca": 2,
                         "children": [{"tra": [1, 0, 0], "children": [{"type": "cube"}]}]}}"#,
        );
        let prim = &s.prims[0];
        assert_eq!(prim.material, 1);
        let p = prim
            .transform
            .world_from_object
            .transform_point3(Vec3::ZERO);
        assert!((p - Vec3::new(2.0, 5.0, 0.0)).length() < 1e-6, "{p}");
    }

    #[test]
    fn singular_nodes_are_skipped_with_a_warning() {
        let s =
            scene(r#"{"root": {"children": [{"type": "sphere", "sca": 0}, {"type": "cube"}]}}"#);
        assert_eq!(s.primitive_count(), 1);
        assert_eq!(s.warnings.len(), 1);
        assert!(s.warnings[0].starts_with("root.children[0]"));
    }

    #[test]
    fn transformed_shapes_hit_where_expected() {
        let s = scene(
            r#"{"root": {"children": [
                {"type": "sphere", "tra": [10, 0, 0], "sca": [2, 1, 1]},
                {"type": "cube", "tra": [0, 0, -10], "rot": ["y", 45]}]}}"#,
        );
        let hit = |o: Vec3, d: Vec3| s.intersect(&Ray::new(o, d), f32::INFINITY, None).unwrap();
        let h = hit(Vec3::new(10.0, 0.0, 10.0), Vec3::NEG_Z);
        assert!(
            (h.p - Vec3::new(10.0, 0.0, 1.0)).length() < 1e-5 && (h.n - Vec3::Z).length() < 1e-5
        );
        let h = hit(Vec3::new(20.0, 0.0, 0.0), Vec3::NEG_X);
        assert!(
            (h.p - Vec3::new(12.0, 0.0, 0.0)).length() < 1e-5 && (h.n - Vec3::X).length() < 1e-5
        );
        // The turned cube shows an edge toward +z at distance √2 from its centre.
        let h = hit(Vec3::new(0.0, 0.0, 0.0), Vec3::NEG_Z);
        assert!((h.p.z - (-10.0 + 2f32.sqrt())).abs() < 1e-5, "{}", h.p);
        let h = hit(Vec3::new(0.5, 0.0, 0.0), Vec3::NEG_Z);
        let expect = Vec3::new(1.0, 0.0, 1.0).normalize();
        assert!((h.n - expect).length() < 1e-5, "normal {}", h.n);
    }

    #[test]
    fn spawned_rays_never_meet_their_own_surface() {
        // Mirror directions from many hits on shapes at very different
        // scales, traced without the self-hit rule: the offset alone must
        // clear the surface the ray leaves.
        use crate::geometry::offset_ray_origin;
        for scale in [0.01f32, 1.0, 10_000.0] {
            let json = format!(
                r#"{{"root": {{"children": [
                    {{"type": "sphere", "sca": {scale}}},
                    {{"type": "cube", "tra": [{t}, 0, 0], "sca": {scale}, "rot": ["z", 30]}},
                    {{"type": "cylinder", "tra": [0, {t}, 0], "sca": {scale}}},
                    {{"type": "plane", "tra": [0, 0, {t}], "sca": {scale}, "rot": ["x", 80]}}]}}}}"#,
                t = 3.0 * scale
            );
            let s = scene(&json);
            let mut rng = crate::sampler::SampleKey::pixel(1, 0.0, 0, 0).rng();
            let mut checked = 0;
            let targets = [
                Vec3::ZERO,
                Vec3::new(3.0, 0.0, 0.0),
                Vec3::new(0.0, 3.0, 0.0),
                Vec3::new(0.0, 0.0, 3.0),
            ];
            for target in targets {
                for _ in 0..500 {
                    let d = Vec3::new(
                        rng.next_f32() - 0.5,
                        rng.next_f32() - 0.5,
                        rng.next_f32() - 0.5,
                    )
                    .normalize();
                    let o = (target - d * 5.0) * scale;
                    let Some(h) = s.intersect(&Ray::new(o, d), f32::INFINITY, None) else {
                        continue;
                    };
                    let r = crate::shading::reflect(d, h.n);
                    let origin = offset_ray_origin(h.p, h.p_err, h.n, r);
                    if let Some(a) = s.intersect(&Ray::new(origin, r), f32::INFINITY, None) {
                        assert!(
                            a.prim != h.prim || (a.p - h.p).length() > 1e-3 * scale,
                            "scale {scale}: reflected ray re-hit its surface at {}",
                            a.p
                        );
                    }
                    checked += 1;
                }
            }
            assert!(checked > 1000, "only {checked} hits at scale {scale}");
        }
    }
}
