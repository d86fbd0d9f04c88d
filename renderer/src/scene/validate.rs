//! Range and consistency checks on a parsed scene.
//!
//! serde has already rejected unknown fields and wrong types; this module
//! rejects values of the right type that the renderer cannot honour, each
//! with the JSON path of the value. Nothing is clamped or fixed silently:
//! a scene either passes unchanged or is refused.

use glam::Vec3;

use super::error::SceneError;
use super::format::{
    Camera, Light, Material, Node, NodeKind, RenderSettings, Scene, SkyMethod, SkySettings,
    ToneMapSettings,
};
use super::values::{AmbientLight, Background};

/// Deepest node nesting accepted (the root is depth 0).
pub const MAX_NODE_DEPTH: usize = 48;
/// Largest image side in pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// Largest anti-aliasing grid size n (n×n samples per pixel).
pub const MAX_AA: u32 = 16;
/// Longest ray chain after the primary ray.
pub const MAX_TRACE_DEPTH: u32 = 64;
/// Most replicate passes per pixel.
pub const MAX_PASSES: u32 = 16;

type Check = Result<(), SceneError>;

/// Checks every value of `scene`; the first problem found is returned.
pub fn validate(scene: &Scene) -> Check {
    for (name, material) in &scene.materials {
        check_material(&format!("materials.{name}"), material)?;
    }
    for (i, light) in scene.lights.iter().enumerate() {
        check_light(&format!("lights[{i}]"), light)?;
    }
    check_ambient(scene)?;
    check_camera(&scene.camera)?;
    check_render(&scene.render)?;
    if let Some(sky) = &scene.sky {
        check_sky(sky)?;
    }
    if let Some(a) = &scene.animation {
        if let Some(t) = a.start_time_of_day {
            in_range64("animation.startTimeOfDay", t, -1e6, 1e6)?;
        }
        in_range64("animation.timeIncrement", a.time_increment, -1e3, 1e3)?;
        if a.num_frames == 0 || a.num_frames > 1_000_000 {
            return Err(SceneError::invalid(
                "animation.numFrames",
                format!("must be in 1..=1000000, got {}", a.num_frames),
            ));
        }
    }
    check_node(scene, &scene.root, "root", 0)
}

fn check_material(path: &str, m: &Material) -> Check {
    in_range3(&format!("{path}.kd"), &m.kd, 0.0, 1.0)?;
    in_range3(&format!("{path}.ks"), &m.ks, 0.0, 1.0)?;
    in_range(&format!("{path}.shininess"), m.shininess, 0.0, 1e6)?;
    in_range(&format!("{path}.reflectivity"), m.reflectivity, 0.0, 1.0)?;
    in_range(&format!("{path}.transparency"), m.transparency, 0.0, 1.0)?;
    in_range(
        &format!("{path}.refractiveIndex"),
        m.refractive_index,
        1.0,
        10.0,
    )?;
    in_range(&format!("{path}.glossiness"), m.glossiness, 0.0, 10.0)
}

fn check_light(path: &str, light: &Light) -> Check {
    finite3(&format!("{path}.pos"), &light.pos)?;
    non_negative(&format!("{path}.color"), &light.color)?;
    non_negative(&format!("{path}.falloff"), &light.falloff)?;
    if light.falloff.iter().all(|c| *c == 0.0) {
        return Err(SceneError::invalid(
            format!("{path}.falloff"),
            "must not be all zero (attenuation is 1 / (c0 + c1·d + c2·d²))",
        ));
    }
    Ok(())
}

fn check_camera(camera: &Camera) -> Check {
    finite3("camera.pos", &camera.pos)?;
    finite3("camera.up", &camera.up)?;
    if let Some(dir) = &camera.dir {
        finite3("camera.dir", dir)?;
    }
    if let Some(target) = &camera.look_at {
        finite3("camera.lookAt", target)?;
    }
    let (dir_path, dir) = match (camera.dir, camera.look_at) {
        (Some(_), Some(_)) => {
            return Err(SceneError::invalid(
                "camera",
                "give either `dir` or `lookAt`, not both",
            ));
        }
        (Some(dir), None) => ("camera.dir", Vec3::from(dir)),
        (None, Some(target)) => ("camera.lookAt", Vec3::from(target) - Vec3::from(camera.pos)),
        (None, None) => ("camera.dir", Vec3::NEG_Z),
    };
    let dir = dir
        .try_normalize()
        .ok_or_else(|| SceneError::invalid(dir_path, "gives a zero or unusable view direction"))?;
    let up = Vec3::from(camera.up)
        .try_normalize()
        .ok_or_else(|| SceneError::invalid("camera.up", "must not be zero"))?;
    if dir.cross(up).length() < 1e-4 {
        return Err(SceneError::invalid(
            "camera.up",
            "is parallel to the view direction",
        ));
    }
    if !(camera.focal_distance > 0.0 && camera.focal_distance <= 1e9) {
        return Err(SceneError::invalid(
            "camera.focalDistance",
            format!("must be in (0, 1e9], got {}", camera.focal_distance),
        ));
    }
    in_range("camera.blurAmount", camera.blur_amount, 0.0, 10.0)?;
    if !(camera.fov > 0.0 && camera.fov < 180.0) {
        return Err(SceneError::invalid(
            "camera.fov",
            format!("must be in (0, 180) degrees, got {}", camera.fov),
        ));
    }
    Ok(())
}

fn check_render(r: &RenderSettings) -> Check {
    for (name, side) in [("width", r.width), ("height", r.height)] {
        if side == 0 || side > MAX_IMAGE_SIDE {
            return Err(SceneError::invalid(
                format!("render.{name}"),
                format!("must be in 1..={MAX_IMAGE_SIDE}, got {side}"),
            ));
        }
    }
    if r.aa == 0 || r.aa > MAX_AA {
        return Err(SceneError::invalid(
            "render.aa",
            format!(
                "must be in 1..={MAX_AA} (an n×n grid; 1 is off), got {}",
                r.aa
            ),
        ));
    }
    if r.passes == 0 || r.passes > MAX_PASSES {
        return Err(SceneError::invalid(
            "render.passes",
            format!("must be in 1..={MAX_PASSES}, got {}", r.passes),
        ));
    }
    check_adaptive(r)?;
    if r.dof_samples == 0 || r.dof_samples > MAX_AA {
        return Err(SceneError::invalid(
            "render.dofSamples",
            format!("must be in 1..={MAX_AA}, got {}", r.dof_samples),
        ));
    }
    if r.glossy_samples == 0 || r.glossy_samples > 256 {
        return Err(SceneError::invalid(
            "render.glossySamples",
            format!("must be in 1..=256, got {}", r.glossy_samples),
        ));
    }
    if r.max_depth > MAX_TRACE_DEPTH {
        return Err(SceneError::invalid(
            "render.maxDepth",
            format!("must be in 0..={MAX_TRACE_DEPTH}, got {}", r.max_depth),
        ));
    }
    match &r.background {
        Background::Solid(c) => non_negative("render.background", c)?,
        Background::Gradient { top, bottom } => {
            non_negative("render.background.top", top)?;
            non_negative("render.background.bottom", bottom)?;
        }
    }
    if !(r.exposure > 0.0 && r.exposure <= 1e6) {
        return Err(SceneError::invalid(
            "render.exposure",
            format!("must be in (0, 1e6], got {}", r.exposure),
        ));
    }
    check_tone_map(&r.tone_map)
}

/// `targetError`, `minPasses` and `maxPasses`: the bounds only make sense
/// with a target, and need two passes for an estimate to stop on.
fn check_adaptive(r: &RenderSettings) -> Check {
    let Some((target, min, max)) = r.adaptive() else {
        for (name, given) in [("minPasses", r.min_passes), ("maxPasses", r.max_passes)] {
            if given.is_some() {
                return Err(SceneError::invalid(
                    format!("render.{name}"),
                    "is only used with render.targetError (adaptive sampling); set that too or use render.passes",
                ));
            }
        }
        return Ok(());
    };
    if !(target > 0.0 && target <= 1.0) {
        return Err(SceneError::invalid(
            "render.targetError",
            format!("must be in (0, 1] (a relative standard error, e.g. 0.02), got {target}"),
        ));
    }
    if !(2..=MAX_PASSES).contains(&min) {
        return Err(SceneError::invalid(
            "render.minPasses",
            format!(
                "must be in 2..={MAX_PASSES} (two passes give the first error estimate), got {min}"
            ),
        ));
    }
    if !(min..=MAX_PASSES).contains(&max) {
        return Err(SceneError::invalid(
            "render.maxPasses",
            format!(
                "must be in render.minPasses..={MAX_PASSES}, i.e. {min}..={MAX_PASSES}, got {max}"
            ),
        ));
    }
    Ok(())
}

fn check_ambient(scene: &Scene) -> Check {
    match scene.ambient_light {
        AmbientLight::Constant(c) => non_negative("ambientLight", &c),
        AmbientLight::Sky if scene.sky.is_none() => Err(SceneError::invalid(
            "ambientLight",
            "\"sky\" takes the light of the scene's sky, and the scene has no `sky`",
        )),
        AmbientLight::Sky => Ok(()),
    }
}

fn check_sky(s: &SkySettings) -> Check {
    in_range3("sky.groundAlbedo", &s.ground_albedo.0, 0.0, 1.0)?;
    in_range64("sky.timeOfDay", s.time_of_day, -48.0, 48.0)?;
    in_range64("sky.sunIntensity", s.sun_intensity, 0.0, 1e6)?;
    in_range64("sky.mieG", s.mie_g, 0.0, 0.9999)?;
    in_range64("sky.turbidity", s.turbidity, 0.0, 50.0)?;
    if !(s.fog_scale > 0.0 && s.fog_scale <= 1e6) {
        return Err(SceneError::invalid(
            "sky.fogScale",
            format!("must be in (0, 1e6], got {}", s.fog_scale),
        ));
    }
    for (name, value) in [
        ("viewSamples", s.view_samples),
        ("fogSamples", s.fog_samples),
        ("lightSamples", s.light_samples),
    ] {
        if let Some(n) = value.filter(|n| !(1..=65536).contains(n)) {
            return Err(SceneError::invalid(
                format!("sky.{name}"),
                format!("must be in 1..=65536, got {n}"),
            ));
        }
    }
    if s.light_samples.is_some() && s.method != SkyMethod::Seed {
        return Err(SceneError::invalid(
            "sky.lightSamples",
            "only the `seed` method marches light rays; the others integrate them exactly or by table",
        ));
    }
    Ok(())
}

fn in_range64(path: &str, x: f64, lo: f64, hi: f64) -> Check {
    if !(x >= lo && x <= hi) {
        return Err(SceneError::invalid(
            path,
            format!("must be in [{lo}, {hi}], got {x}"),
        ));
    }
    Ok(())
}

fn check_tone_map(t: &ToneMapSettings) -> Check {
    in_range("render.toneMap.toeStrength", t.toe_strength, 0.0, 1.0)?;
    in_range("render.toneMap.toeLength", t.toe_length, 0.0, 1.0)?;
    in_range(
        "render.toneMap.shoulderStrength",
        t.shoulder_strength,
        0.0,
        16.0,
    )?;
    in_range("render.toneMap.shoulderLength", t.shoulder_length, 0.0, 1.0)?;
    in_range("render.toneMap.shoulderAngle", t.shoulder_angle, 0.0, 1.0)?;
    in_range("render.toneMap.gamma", t.gamma, 0.1, 10.0)
}

fn check_node(scene: &Scene, node: &Node, path: &str, depth: usize) -> Check {
    if depth > MAX_NODE_DEPTH {
        return Err(SceneError::invalid(
            path,
            format!("nodes are nested deeper than {MAX_NODE_DEPTH} levels"),
        ));
    }
    if let Some(mat) = node
        .mat
        .as_ref()
        .filter(|m| !scene.materials.contains_key(*m))
    {
        return Err(SceneError::invalid(
            format!("{path}.mat"),
            format!("unknown material {mat:?}"),
        ));
    }
    finite3(&format!("{path}.tra"), &node.tra)?;
    check_mesh_fields(node, path)?;
    check_keyframe_fields(node, path)?;
    for (i, child) in node.children.iter().enumerate() {
        check_node(scene, child, &format!("{path}.children[{i}]"), depth + 1)?;
    }
    Ok(())
}

fn check_keyframe_fields(node: &Node, path: &str) -> Check {
    if node.kind != NodeKind::Keyframe {
        for (field, present) in [
            ("t0", node.t0.is_some()),
            ("t1", node.t1.is_some()),
            ("ease", node.ease.is_some()),
        ] {
            if present {
                return Err(SceneError::invalid(
                    format!("{path}.{field}"),
                    "only keyframe nodes (\"type\": \"keyframe\") take this field",
                ));
            }
        }
        return Ok(());
    }
    let (Some(t0), Some(t1)) = (node.t0, node.t1) else {
        return Err(SceneError::invalid(
            path,
            "a keyframe node needs `t0` and `t1`, its start and end times in hours",
        ));
    };
    in_range64(&format!("{path}.t0"), t0, -1e6, 1e6)?;
    in_range64(&format!("{path}.t1"), t1, -1e6, 1e6)?;
    if t1 < t0 {
        return Err(SceneError::invalid(
            format!("{path}.t1"),
            format!("must not be before t0 ({t0}), got {t1}"),
        ));
    }
    Ok(())
}

fn check_mesh_fields(node: &Node, path: &str) -> Check {
    if node.kind != NodeKind::Mesh {
        for (field, present) in [
            ("mesh", node.mesh.is_some()),
            ("smooth", node.smooth.is_some()),
        ] {
            if present {
                return Err(SceneError::invalid(
                    format!("{path}.{field}"),
                    "only mesh nodes (\"type\": \"mesh\") take this field",
                ));
            }
        }
        return Ok(());
    }
    let Some(file) = &node.mesh else {
        return Err(SceneError::invalid(
            path,
            "a mesh node needs `mesh`, the OBJ file's path relative to the scene",
        ));
    };
    check_relative_path(&format!("{path}.mesh"), file)
}

/// A mesh path must stay inside the scene's folder: relative, with no `..`
/// (scenes come from strangers on the farm). Symbolic links are checked
/// when the file is opened.
fn check_relative_path(path: &str, file: &str) -> Check {
    use std::path::{Component, Path};
    if file.is_empty() {
        return Err(SceneError::invalid(path, "is empty"));
    }
    for component in Path::new(file).components() {
        match component {
            Component::Normal(_) | Component::CurDir => {}
            Component::ParentDir => {
                return Err(SceneError::invalid(
                    path,
                    format!("{file:?} leaves the scene's folder (`..` is not allowed)"),
                ));
            }
            Component::RootDir | Component::Prefix(_) => {
                return Err(SceneError::invalid(
                    path,
                    format!("{file:?} is absolute; give a path relative to the scene's folder"),
                ));
            }
        }
    }
    Ok(())
}

fn finite3(path: &str, v: &[f32; 3]) -> Check {
    if let Some(bad) = v.iter().find(|c| !c.is_finite()) {
        return Err(SceneError::invalid(
            path,
            format!("{bad} is not a finite 32-bit number"),
        ));
    }
    Ok(())
}

fn non_negative(path: &str, v: &[f32; 3]) -> Check {
    finite3(path, v)?;
    if let Some(bad) = v.iter().find(|c| **c < 0.0) {
        return Err(SceneError::invalid(
            path,
            format!("must not be negative, got {bad}"),
        ));
    }
    Ok(())
}

fn in_range(path: &str, x: f32, lo: f32, hi: f32) -> Check {
    // Written so that NaN fails too.
    if !(x >= lo && x <= hi) {
        return Err(SceneError::invalid(
            path,
            format!("must be in [{lo}, {hi}], got {x}"),
        ));
    }
    Ok(())
}

fn in_range3(path: &str, v: &[f32; 3], lo: f32, hi: f32) -> Check {
    for x in v {
        in_range(path, *x, lo, hi)?;
    }
    Ok(())
}
