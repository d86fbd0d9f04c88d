//! A scene made ready to render: the node tree flattened into world-space
//! primitives, meshes loaded once each, the acceleration structure, and
//! the shading data.
//!
//! Preparing is done once per scene; rendering any number of tiles of it
//! afterwards only reads this structure, from any number of threads.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DAffine3, DMat3, DQuat, DVec3, Vec3};

use crate::accel::Bvh;
use crate::anim::keyframe_fraction;
use crate::camera::Camera;
use crate::estimate::{Adaptive, Probes};
use crate::film::ToneMapper;
use crate::geometry::{Aabb, Ray, Shape, Transform};
use crate::mesh::{MeshError, TriangleMesh, parse_obj};
pub(crate) use crate::primitive::SpawnedFrom;
use crate::primitive::{Geometry, Primitive};
use crate::sampler::sobol;
use crate::scene::{AmbientLight, Background, Material, Node, NodeKind, Scene};
use crate::sky::{FogExtent, SkyModel};

/// A material in the form the shader uses.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SurfaceMaterial {
    pub kd: Vec3,
    pub ks: Vec3,
    pub shininess: f32,
    pub reflectivity: f32,
    pub transparency: f32,
    pub ior: f32,
    pub glossiness: f32,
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
            glossiness: m.glossiness,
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

/// The nearest surface a ray meets, in world space.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hit {
    pub p: Vec3,
    /// Bound on the rounding error of `p`, per component.
    pub p_err: Vec3,
    /// Unit geometric normal, pointing out of the shape.
    pub n: Vec3,
    /// Unit shading normal (interpolated on smooth meshes), same side as `n`.
    pub shading_n: Vec3,
    pub prim: u32,
    /// Cube face / cylinder part, or mesh triangle slot.
    pub part: u32,
    pub material: u32,
}

/// A scene that cannot be prepared: one of its meshes is missing or bad.
#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    #[error(
        "{path}: mesh {file:?} cannot be loaded: the scene has no folder (it was not read from a file)"
    )]
    NoAssetFolder { path: String, file: String },
    #[error("{path}: mesh {file:?} resolves outside the scene's folder")]
    OutsideSceneFolder { path: String, file: String },
    #[error("{path}: cannot read mesh {}: {source}", file.display())]
    Read {
        path: String,
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: mesh {}: {source}", file.display())]
    Mesh {
        path: String,
        file: PathBuf,
        #[source]
        source: MeshError,
    },
}

/// The primitives of one moment, and their acceleration structure.
#[derive(Debug, Clone)]
pub(crate) struct SceneGeometry {
    pub prims: Vec<Primitive>,
    pub bvh: Bvh,
}

/// What it takes to place a scene's nodes at any time without I/O.
#[derive(Debug)]
struct AnimatedNodes {
    root: Node,
    material_index: BTreeMap<String, u32>,
    meshes: HashMap<PathBuf, Arc<TriangleMesh>>,
    asset_dir: Option<PathBuf>,
}

/// Everything the tracer needs, built once from a validated [`Scene`].
#[derive(Debug, Clone)]
pub struct PreparedScene {
    /// The geometry at the scene's default time; for a scene without
    /// keyframes, at every time.
    pub(crate) geometry: Arc<SceneGeometry>,
    /// The node tree, material names and loaded meshes, kept to place
    /// animated nodes at each frame's time (None for a static scene).
    animation: Option<Arc<AnimatedNodes>>,
    pub(crate) materials: Vec<SurfaceMaterial>,
    pub(crate) lights: Vec<PointLight>,
    /// The constant ambient light, or None for the sky's (`"sky"`).
    pub(crate) ambient: Option<Vec3>,
    pub(crate) background: Background,
    /// The sky, if the scene has one.
    pub sky: Option<SkyModel>,
    pub(crate) camera: Camera,
    /// Frame size, samples and depth from `render`.
    pub width: u32,
    pub height: u32,
    pub aa: u32,
    pub max_depth: u32,
    pub seed: u64,
    /// Rays per glossy split.
    pub glossy_samples: u32,
    /// Lens grid size without anti-aliasing.
    pub dof_samples: u32,
    /// Independent passes per pixel asked for (for the error estimate);
    /// with adaptive sampling, the most a pixel takes.
    pub passes: u32,
    /// Passes actually rendered: 1 when nothing in a pixel is random (one
    /// centre ray, no lens, no glossy material), since every pass would be
    /// the same; the error estimate is then exactly 0.
    pub effective_passes: u32,
    /// Adaptive sampling (`render.targetError`), when asked for and
    /// something in a pixel is random.
    pub adaptive: Option<Adaptive>,
    /// The pixels that estimate the frame's error, when positions come
    /// from Sobol sequences (aa 2ᵏ) and something in a pixel is random;
    /// otherwise every pixel's passes do.
    pub probes: Option<Probes>,
    /// Tone curve and exposure for 8-bit output.
    pub tone_mapper: ToneMapper,
    /// Things worth telling the user that do not stop the render.
    pub warnings: Vec<String>,
    /// Distinct mesh files loaded, and their triangles in total.
    pub mesh_files: usize,
    pub mesh_triangles: usize,
}

impl PreparedScene {
    /// Flattens and indexes a validated scene, loading its meshes from the
    /// scene's folder.
    pub fn new(scene: &Scene) -> Result<Self, PrepareError> {
        // Material 0 is the default for nodes that name none.
        let mut materials = vec![SurfaceMaterial::from(&Material::default())];
        let mut material_index = BTreeMap::new();
        for (name, m) in &scene.materials {
            material_index.insert(name.clone(), materials.len() as u32);
            materials.push(m.into());
        }
        let mut flat = Flattener {
            material_index: &material_index,
            asset_dir: scene.asset_dir.as_deref(),
            meshes: HashMap::new(),
            prims: Vec::new(),
            warnings: Vec::new(),
            time: scene.default_time(),
        };
        flat.node(&scene.root, "root", DAffine3::IDENTITY, 0)?;
        let Flattener {
            prims,
            warnings,
            meshes,
            ..
        } = flat;
        let geometry = Arc::new(SceneGeometry::new(prims));
        let mesh_files = meshes.len();
        let mesh_triangles = meshes.values().map(|m| m.triangle_count()).sum();
        let animation = scene.is_animated().then(|| {
            Arc::new(AnimatedNodes {
                root: scene.root.clone(),
                material_index: material_index.clone(),
                meshes,
                asset_dir: scene.asset_dir.clone(),
            })
        });
        let r = &scene.render;
        let random = r.aa > 1
            || scene.camera.blur_amount > 0.0
            || scene.materials.values().any(|m| m.glossiness > 0.0);
        let tone_mapper = ToneMapper::new(&r.tone_map, r.exposure);
        let adaptive = r
            .adaptive()
            .filter(|_| random)
            .map(|(target, min, max)| Adaptive::new(target, min, max, &tone_mapper));
        Ok(Self {
            geometry,
            animation,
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
            ambient: match scene.ambient_light {
                AmbientLight::Constant(c) => Some(c.into()),
                AmbientLight::Sky => None,
            },
            background: r.background,
            sky: scene
                .sky
                .as_ref()
                .map(|s| SkyModel::new(s).with_sky_light(scene.ambient_light == AmbientLight::Sky)),
            camera: Camera::new(&scene.camera, r.width, r.height),
            width: r.width,
            height: r.height,
            aa: r.aa,
            max_depth: r.max_depth,
            seed: r.seed,
            glossy_samples: r.glossy_samples,
            dof_samples: r.dof_samples,
            passes: adaptive.map_or(r.passes, |a| a.max_passes),
            effective_passes: if random { r.passes } else { 1 },
            adaptive,
            probes: (random && sobol::used_for(r.aa)).then(|| Probes::new(r.width, r.height)),
            tone_mapper,
            warnings,
            mesh_files,
            mesh_triangles,
        })
    }

    /// Number of primitives (shapes and mesh instances) in the world.
    pub fn primitive_count(&self) -> usize {
        self.geometry.prims.len()
    }

    /// Where each primitive's object-space origin is in the world at
    /// `time` (e.g. to check where keyframes put a node).
    pub fn primitive_origins(&self, time: f64) -> Vec<Vec3> {
        self.geometry_at(time)
            .prims
            .iter()
            .map(|p| Vec3::from(p.transform.world_from_object.translation))
            .collect()
    }

    /// Whether the geometry moves with time (the scene has keyframes).
    pub fn is_animated(&self) -> bool {
        self.animation.is_some()
    }

    /// The geometry at `time`: shared for a static scene; for an animated
    /// one, every node placed at that time (meshes and their BVHs are
    /// reused; only instance transforms and the top-level BVH are new).
    pub(crate) fn geometry_at(&self, time: f64) -> Arc<SceneGeometry> {
        let Some(nodes) = &self.animation else {
            return Arc::clone(&self.geometry);
        };
        let mut flat = Flattener {
            material_index: &nodes.material_index,
            asset_dir: nodes.asset_dir.as_deref(),
            meshes: nodes.meshes.clone(),
            prims: Vec::new(),
            warnings: Vec::new(),
            time,
        };
        // Every mesh is already loaded, so placing nodes cannot fail.
        flat.node(&nodes.root, "root", DAffine3::IDENTITY, 0)
            .expect("meshes were loaded when the scene was prepared");
        Arc::new(SceneGeometry::new(flat.prims))
    }

    /// The part of the atmosphere a frame's fog paths can reach, for its
    /// aerial-perspective table: origins up to the top of the frame's
    /// finite geometry and the camera, paths as long as the diagonal of
    /// both (in metres of air, times `fog_scale`), with a margin for the
    /// lens. Infinite shapes do not count; paths to them beyond the reach
    /// are marched.
    pub(crate) fn fog_extent(&self, geometry: &SceneGeometry, fog_scale: f64) -> FogExtent {
        let eye = self.camera.position();
        let bounds = geometry
            .prims
            .iter()
            .map(Primitive::bounds)
            .filter(|b| b.min.is_finite() && b.max.is_finite())
            .fold(Aabb::new(eye, eye), Aabb::union);
        let margin = 1.01;
        FogExtent {
            top: f64::from(bounds.max.y.max(0.0)) * margin + 1.0,
            reach: f64::from(bounds.extent().length()) * fog_scale * margin + 1.0,
        }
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

impl SceneGeometry {
    fn new(prims: Vec<Primitive>) -> Self {
        let bounds: Vec<_> = prims.iter().map(Primitive::bounds).collect();
        Self {
            bvh: Bvh::build(&bounds),
            prims,
        }
    }

    /// The nearest surface along `ray` in (0, t_max).
    pub(crate) fn intersect(
        &self,
        ray: &Ray,
        t_max: f32,
        from: Option<SpawnedFrom>,
    ) -> Option<Hit> {
        let mut best = None;
        self.bvh.closest(ray.origin, ray.dir, t_max, |i, t_max| {
            let own = from.filter(|f| f.prim == i);
            let hit = self.prims[i as usize].closest(ray, t_max, own)?;
            best = Some((i, hit));
            Some(hit.t)
        })?;
        let (i, hit) = best?;
        let prim = &self.prims[i as usize];
        let s = prim.surface(ray, &hit);
        Some(Hit {
            p: s.p,
            p_err: s.p_err,
            n: s.n,
            shading_n: s.shading_n,
            prim: i,
            part: hit.part,
            material: prim.material,
        })
    }

    /// The fraction of light that gets through the segment (0, t_max) of
    /// `ray`: each surface crossing multiplies by the crossed material's
    /// transparency (so an opaque occluder gives 0 and a clear one 1).
    /// Shadow rays are not bent by refraction.
    pub(crate) fn transmittance(
        &self,
        ray: &Ray,
        t_max: f32,
        from: Option<SpawnedFrom>,
        materials: &[SurfaceMaterial],
    ) -> f32 {
        let mut transmitted = 1.0f32;
        self.bvh.any(ray.origin, ray.dir, t_max, |i| {
            let prim = &self.prims[i as usize];
            let clear = materials[prim.material as usize].transparency;
            let own = from.filter(|f| f.prim == i);
            prim.attenuate(ray, t_max, own, clear, &mut transmitted)
        });
        transmitted
    }
}

/// Walks the node tree, composing matrices, inheriting materials and
/// loading each mesh file once.
struct Flattener<'a> {
    material_index: &'a BTreeMap<String, u32>,
    asset_dir: Option<&'a Path>,
    meshes: HashMap<PathBuf, Arc<TriangleMesh>>,
    prims: Vec<Primitive>,
    warnings: Vec<String>,
    /// The time keyframes are evaluated at.
    time: f64,
}

impl Flattener<'_> {
    fn node(
        &mut self,
        node: &Node,
        path: &str,
        parent: DAffine3,
        parent_material: u32,
    ) -> Result<(), PrepareError> {
        let matrix = parent * local_matrix(node, self.time);
        let material = node
            .mat
            .as_deref()
            .map_or(parent_material, |name| self.material_index[name]);
        let geometry = match node.kind {
            NodeKind::Group | NodeKind::Keyframe => None,
            NodeKind::Sphere => Some(Geometry::Shape(Shape::Sphere)),
            NodeKind::Cube => Some(Geometry::Shape(Shape::Cube)),
            NodeKind::Cylinder => Some(Geometry::Shape(Shape::Cylinder)),
            NodeKind::Plane => Some(Geometry::Shape(Shape::Plane)),
            NodeKind::Mesh => {
                // Validation guarantees a mesh node names its file.
                let file = node.mesh.as_deref().unwrap_or_default();
                Some(Geometry::Mesh {
                    mesh: self.mesh(path, file)?,
                    smooth: node.smooth.unwrap_or(false),
                })
            }
        };
        if let Some(geometry) = geometry {
            match Transform::new(matrix) {
                Some(transform) => self.prims.push(Primitive {
                    geometry,
                    transform,
                    material,
                }),
                None => self.warnings.push(format!(
                    "{path}: its matrix is singular (a zero or vanishingly small scale), so it has no volume or area to render; skipped"
                )),
            }
        }
        for (i, child) in node.children.iter().enumerate() {
            self.node(child, &format!("{path}.children[{i}]"), matrix, material)?;
        }
        Ok(())
    }

    /// The mesh in `file` (relative to the scene's folder), loaded once.
    fn mesh(&mut self, path: &str, file: &str) -> Result<Arc<TriangleMesh>, PrepareError> {
        let path_owned = || format!("{path}.mesh");
        let dir = self.asset_dir.ok_or_else(|| PrepareError::NoAssetFolder {
            path: path_owned(),
            file: file.to_string(),
        })?;
        let joined = dir.join(file);
        let read_error = |source| PrepareError::Read {
            path: path_owned(),
            file: joined.clone(),
            source,
        };
        let resolved = joined.canonicalize().map_err(read_error)?;
        let root = dir.canonicalize().map_err(read_error)?;
        if !resolved.starts_with(&root) {
            return Err(PrepareError::OutsideSceneFolder {
                path: path_owned(),
                file: file.to_string(),
            });
        }
        if let Some(mesh) = self.meshes.get(&resolved) {
            return Ok(Arc::clone(mesh));
        }
        let bytes = std::fs::read(&resolved).map_err(read_error)?;
        let mesh = parse_obj(&bytes).map_err(|source| PrepareError::Mesh {
            path: path_owned(),
            file: joined.clone(),
            source,
        })?;
        if mesh.degenerate_dropped > 0 {
            self.warnings.push(format!(
                "{}: mesh {file:?}: {} degenerate (zero-area) triangles dropped",
                path_owned(),
                mesh.degenerate_dropped
            ));
        }
        let mesh = Arc::new(mesh);
        self.meshes.insert(resolved, Arc::clone(&mesh));
        Ok(mesh)
    }
}

/// A node's own matrix T·R·S at `time`, rotations applied in the order
/// written. A keyframe node's transform is scaled by its eased fraction f:
/// translation f·tra, each rotation by f times its angle (about its own
/// axis), scale 1 + f·(sca − 1). Translation, rotation and scale are
/// interpolated separately, never the matrix entries (which would shear
/// and shrink).
fn local_matrix(node: &Node, time: f64) -> DAffine3 {
    let f = match (node.kind, node.t0, node.t1) {
        (NodeKind::Keyframe, Some(t0), Some(t1)) => {
            keyframe_fraction(t0, t1, node.ease.unwrap_or_default(), time)
        }
        _ => 1.0,
    };
    let rotation = node.rot.0.iter().fold(DMat3::IDENTITY, |acc, r| {
        let axis = DVec3::from(r.axis.map(f64::from)).normalize();
        let q = DQuat::from_axis_angle(axis, f * f64::from(r.degrees).to_radians());
        DMat3::from_quat(q) * acc
    });
    let target = DVec3::from(node.sca.0.map(f64::from));
    let scale = DMat3::from_diagonal(DVec3::ONE + (target - DVec3::ONE) * f);
    let translation = DVec3::from(node.tra.map(f64::from)) * f;
    DAffine3::from_mat3_translation(rotation * scale, translation)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(json: &str) -> PreparedScene {
        PreparedScene::new(&Scene::from_json(json).unwrap()).unwrap()
    }

    #[test]
    fn matrix_is_translate_rotate_scale() {
        let s = scene(
            r#"{"root": {"children": [{"type": "sphere", "tra": [10, 0, 0],
                "rot": ["z", 90], "sca": [2, 1, 1]}]}}"#,
        );
        let m = s.geometry.prims[0].transform.world_from_object;
        // Scale x by 2, turn x onto y, then move by 10 in x.
        let p = m.transform_point3(Vec3::X);
        assert!((p - Vec3::new(10.0, 2.0, 0.0)).length() < 1e-5, "{p}");
    }

    #[test]
    fn rotation_list_applies_in_order() {
        let s =
            scene(r#"{"root": {"children": [{"type": "sphere", "rot": [["z", 90], ["x", 90]]}]}}"#);
        let p = s.geometry.prims[0]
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
        let prim = &s.geometry.prims[0];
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
        let hit = |o: Vec3, d: Vec3| {
            s.geometry
                .intersect(&Ray::new(o, d), f32::INFINITY, None)
                .unwrap()
        };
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
                    let Some(h) = s.geometry.intersect(&Ray::new(o, d), f32::INFINITY, None) else {
                        continue;
                    };
                    let r = crate::shading::reflect(d, h.n);
                    let origin = offset_ray_origin(h.p, h.p_err, h.n, r);
                    if let Some(a) = s
                        .geometry
                        .intersect(&Ray::new(origin, r), f32::INFINITY, None)
                    {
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
