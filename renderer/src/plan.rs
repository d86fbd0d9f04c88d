//! What a scene needs, derived before rendering, so that the renderer runs
//! only that: the plan `dusk-render explain` prints.
//!
//! Each step is skipped where the scene does not need it: no glossy sample
//! loops where no material is glossy, no sky or fog work without a sky, no
//! fog work when fog is off, no keyframe evaluation in a static scene (one
//! geometry serves every frame), no lens sampling with `blurAmount` 0, one
//! centre ray per pixel with `aa: 1`, no secondary ray of zero weight. The
//! renderer's ray and evaluation counters ([`crate::RayStats`]) show it.

use std::fmt;

use crate::PreparedScene;

/// The steps a prepared scene's frames take.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RenderPlan {
    /// Samples per pixel side (1: one centre ray).
    pub aa: u32,
    /// How many passes a pixel takes (see `passes`/`targetError` in
    /// scenes/README.md).
    pub passes: String,
    pub reflection: bool,
    pub refraction: bool,
    /// Rays per glossy split, if any material is glossy.
    pub glossy: Option<u32>,
    /// Lens grid side without anti-aliasing, if the camera has a lens.
    pub depth_of_field: Option<u32>,
    pub sky: bool,
    /// Surfaces lit by the sky's irradiance (`"ambientLight": "sky"`).
    pub sky_light: bool,
    /// The planet's ground below the horizon (`sky.groundAlbedo` > 0).
    pub ground: bool,
    pub fog: bool,
    pub keyframes: bool,
    pub mesh_files: usize,
    pub mesh_triangles: usize,
    pub primitives: usize,
    /// Point lights plus the sun, each with shadow rays.
    pub lights: usize,
    pub max_depth: u32,
}

impl RenderPlan {
    pub fn of(scene: &PreparedScene) -> Self {
        let used: Vec<_> = scene
            .geometry
            .prims
            .iter()
            .map(|p| &scene.materials[p.material as usize])
            .collect();
        let sky = scene.sky.is_some();
        Self {
            aa: scene.aa,
            passes: match scene.adaptive {
                Some(a) => format!(
                    "{} to {} (adaptive: until a pixel's luminance error is {}% or below {:.2e}); the render prints the mean taken",
                    a.min_passes,
                    a.max_passes,
                    a.target * 100.0,
                    a.floor
                ),
                None => scene.effective_passes.to_string(),
            },
            reflection: used
                .iter()
                .any(|m| m.reflectivity > 0.0 || m.transparency > 0.0),
            refraction: used.iter().any(|m| m.transparency > 0.0),
            glossy: used
                .iter()
                .any(|m| m.glossiness > 0.0)
                .then_some(scene.glossy_samples),
            depth_of_field: scene.camera.has_lens().then_some(scene.dof_samples),
            sky,
            sky_light: scene.sky.as_ref().is_some_and(|s| s.sky_light),
            ground: scene.sky.as_ref().is_some_and(|s| s.ground.is_some()),
            fog: scene.sky.as_ref().is_some_and(|s| s.fog),
            keyframes: scene.is_animated(),
            mesh_files: scene.mesh_files,
            mesh_triangles: scene.mesh_triangles,
            primitives: scene.primitive_count(),
            lights: scene.lights.len() + usize::from(sky),
            max_depth: scene.max_depth,
        }
    }
}

impl fmt::Display for RenderPlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let on = |b: bool| if b { "yes" } else { "no (skipped)" };
        match self.aa {
            1 => writeln!(
                f,
                "anti-aliasing:   off (one ray through each pixel centre)"
            )?,
            n => writeln!(f, "anti-aliasing:   {n}×{n} jittered samples per pixel")?,
        }
        writeln!(f, "passes:          {}", self.passes)?;
        match self.depth_of_field {
            Some(m) if self.aa == 1 => {
                writeln!(f, "depth of field:  yes, {m}×{m} lens grid per pixel")?
            }
            Some(_) => writeln!(f, "depth of field:  yes, one lens position per sample")?,
            None => writeln!(f, "depth of field:  no (pinhole; no lens sampling)")?,
        }
        writeln!(f, "reflection:      {}", on(self.reflection))?;
        writeln!(f, "refraction:      {}", on(self.refraction))?;
        match self.glossy {
            Some(n) => writeln!(
                f,
                "glossy:          yes, {n} rays at a path's first glossy hit"
            )?,
            None => writeln!(f, "glossy:          no (skipped)")?,
        }
        writeln!(f, "sky:             {}", on(self.sky))?;
        if self.sky_light {
            writeln!(
                f,
                "sky light:       yes, projected once a frame (4,096 sky directions; no rays)"
            )?;
        } else {
            writeln!(f, "sky light:       no (constant ambient)")?;
        }
        if self.ground {
            writeln!(
                f,
                "planet ground:   yes, lit by the sun and the sky (a table built once a scene)"
            )?;
        } else {
            writeln!(f, "planet ground:   no (black below the horizon)")?;
        }
        writeln!(f, "fog:             {}", on(self.fog))?;
        writeln!(
            f,
            "keyframes:       {}",
            if self.keyframes {
                "yes (instances re-placed each frame)"
            } else {
                "no (one geometry for every frame)"
            }
        )?;
        writeln!(
            f,
            "meshes:          {} files, {} triangles",
            self.mesh_files, self.mesh_triangles
        )?;
        writeln!(f, "primitives:      {}", self.primitives)?;
        writeln!(f, "shadowed lights: {}", self.lights)?;
        write!(f, "max depth:       {}", self.max_depth)
    }
}
