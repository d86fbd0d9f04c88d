//! Meshes in scenes: loading from the scene's folder, instancing, normals,
//! and every kind of bad mesh input.

use std::path::{Path, PathBuf};

use dusk_renderer::mesh::generate::{icosphere, to_obj};
use dusk_renderer::scene::{self, Scene};
use dusk_renderer::{PrepareError, PreparedScene};
use glam::Vec3;

use crate::util::assert_finite;

/// A scratch scene folder holding `files`, with `scene.json` = `json`.
fn folder(name: &str, files: &[(&str, &str)], json: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dusk-mesh-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (file, text) in files {
        let path = dir.join(file);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }
    std::fs::write(dir.join("scene.json"), json).unwrap();
    dir
}

fn prepare(dir: &Path) -> Result<PreparedScene, PrepareError> {
    let s = scene::load(&dir.join("scene.json")).unwrap_or_else(|e| panic!("{e}"));
    PreparedScene::new(&s)
}

fn mesh_scene(nodes: &str) -> String {
    format!(
        r#"{{"materials": {{"m": {{"kd": [0.8, 0.6, 0.4], "ks": [0.5, 0.5, 0.5], "shininess": 30}}}},
            "root": {{"children": [{nodes}]}},
            "lights": [{{"pos": [4, 6, 8]}}],
            "camera": {{"pos": [0, 0, 6]}},
            "render": {{"width": 40, "height": 40, "aa": 1}}}}"#
    )
}

#[test]
fn a_mesh_used_by_several_nodes_is_loaded_once() {
    let obj = to_obj(&icosphere(2));
    let nodes = r#"{"type": "mesh", "mesh": "assets/ball.obj", "mat": "m", "tra": [-2, 0, 0]},
                   {"type": "mesh", "mesh": "assets/ball.obj", "mat": "m", "smooth": true},
                   {"type": "mesh", "mesh": "./assets/ball.obj", "mat": "m", "tra": [2, 0, 0], "sca": [0.5, 1, 1]}"#;
    let dir = folder(
        "instances",
        &[("assets/ball.obj", &obj)],
        &mesh_scene(nodes),
    );
    let prepared = prepare(&dir).unwrap();
    assert_eq!(prepared.primitive_count(), 3);
    assert_eq!(prepared.mesh_files, 1);
    assert_eq!(prepared.mesh_triangles, 320);
    let tile = prepared
        .render_tile(12.0, prepared.frame_rect(), &|_| {})
        .unwrap();
    assert_finite(&tile, "instances");
    assert!(
        tile.pixels
            .iter()
            .filter(|p| p.max_element() > 0.05)
            .count()
            > 200
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_fine_mesh_sphere_looks_like_the_analytic_sphere() {
    let obj = to_obj(&icosphere(5));
    let with = |node: &str| {
        let dir = folder(
            &format!("vs-{}", node.len()),
            &[("ball.obj", &obj)],
            &mesh_scene(node),
        );
        let p = prepare(&dir).unwrap();
        std::fs::remove_dir_all(dir).unwrap();
        p.render_tile(12.0, p.frame_rect(), &|_| {}).unwrap().pixels
    };
    let mesh = with(r#"{"type": "mesh", "mesh": "ball.obj", "mat": "m", "smooth": true}"#);
    let sphere = with(r#"{"type": "sphere", "mat": "m"}"#);
    let mean_diff: f32 = mesh
        .iter()
        .zip(&sphere)
        .map(|(a, b)| (*a - *b).abs().max_element())
        .sum::<f32>()
        / mesh.len() as f32;
    assert!(mean_diff < 0.01, "mean difference {mean_diff}");
}

#[test]
fn non_uniform_scale_keeps_mesh_normals_perpendicular() {
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let nodes =
        r#"{"type": "mesh", "mesh": "tri.obj", "sca": [3, 0.5, 1], "rot": [["x", 30], ["y", 20]]}"#;
    let dir = folder("normals", &[("tri.obj", obj)], &mesh_scene(nodes));
    let s: Scene = scene::load(&dir.join("scene.json")).unwrap();
    let prepared = PreparedScene::new(&s).unwrap();
    // Render a pixel-sized tile where the triangle is and check shading is
    // that of a normal perpendicular to the transformed edges: compare with
    // the same triangle written out in world space.
    let world = |v: Vec3| {
        let q = glam::Quat::from_rotation_y(20f32.to_radians())
            * glam::Quat::from_rotation_x(30f32.to_radians());
        q * (v * Vec3::new(3.0, 0.5, 1.0))
    };
    let [a, b, c] = [Vec3::ZERO, Vec3::X, Vec3::Y].map(world);
    let world_obj = format!(
        "v {} {} {}\nv {} {} {}\nv {} {} {}\nf 1 2 3\n",
        a.x, a.y, a.z, b.x, b.y, b.z, c.x, c.y, c.z
    );
    let dir2 = folder(
        "normals-world",
        &[("tri.obj", &world_obj)],
        &mesh_scene(r#"{"type": "mesh", "mesh": "tri.obj"}"#),
    );
    let baked = prepare(&dir2).unwrap();
    let pa = prepared
        .render_tile(12.0, prepared.frame_rect(), &|_| {})
        .unwrap()
        .pixels;
    let pb = baked
        .render_tile(12.0, baked.frame_rect(), &|_| {})
        .unwrap()
        .pixels;
    let lit = pa.iter().filter(|p| p.max_element() > 0.2).count();
    assert!(lit > 20, "the triangle is in view and lit ({lit} pixels)");
    for (x, y) in pa.iter().zip(&pb) {
        assert!((*x - *y).abs().max_element() < 2e-3, "{x} vs {y}");
    }
    std::fs::remove_dir_all(dir).unwrap();
    std::fs::remove_dir_all(dir2).unwrap();
}

#[test]
fn smooth_and_flat_shading_differ_on_a_coarse_mesh() {
    let obj = to_obj(&icosphere(1));
    let render = |smooth: bool| {
        let node =
            format!(r#"{{"type": "mesh", "mesh": "ball.obj", "mat": "m", "smooth": {smooth}}}"#);
        let dir = folder(
            &format!("smooth-{smooth}"),
            &[("ball.obj", &obj)],
            &mesh_scene(&node),
        );
        let p = prepare(&dir).unwrap();
        std::fs::remove_dir_all(dir).unwrap();
        p.render_tile(12.0, p.frame_rect(), &|_| {}).unwrap().pixels
    };
    let (flat, smooth) = (render(false), render(true));
    let differing = flat
        .iter()
        .zip(&smooth)
        .filter(|(a, b)| (**a - **b).length() > 0.02)
        .count();
    assert!(differing > 100, "only {differing} pixels differ");
    // Interpolated normals approximate the true sphere much better.
    let dir = folder(
        "smooth-ref",
        &[],
        &mesh_scene(r#"{"type": "sphere", "mat": "m"}"#),
    );
    let reference = prepare(&dir).unwrap();
    std::fs::remove_dir_all(dir).unwrap();
    let truth = reference
        .render_tile(12.0, reference.frame_rect(), &|_| {})
        .unwrap()
        .pixels;
    let error = |p: &[Vec3]| {
        p.iter()
            .zip(&truth)
            .map(|(a, b)| (*a - *b).length())
            .sum::<f32>()
    };
    assert!(
        error(&smooth) < 0.7 * error(&flat),
        "smooth {} flat {}",
        error(&smooth),
        error(&flat)
    );
}

fn expect_error(name: &str, files: &[(&str, &str)], node: &str, words: &[&str]) {
    let dir = folder(name, files, &mesh_scene(node));
    let err = match prepare(&dir) {
        Ok(_) => panic!("{name}: accepted"),
        Err(e) => e.to_string(),
    };
    for w in words {
        assert!(err.contains(w), "{name}: expected {w:?} in: {err}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_meshes_are_refused_with_their_node_path() {
    let node = r#"{"type": "mesh", "mesh": "m.obj"}"#;
    expect_error(
        "missing",
        &[],
        node,
        &["root.children[0].mesh", "cannot read mesh", "m.obj"],
    );
    expect_error(
        "malformed",
        &[("m.obj", "v 0 0 0\nv 1 x 0\nf 1 2 3\n")],
        node,
        &["root.children[0].mesh", "malformed OBJ"],
    );
    expect_error(
        "range",
        &[("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")],
        node,
        &["out of bounds"],
    );
    expect_error(
        "nan",
        &[("m.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")],
        node,
        &["vertex 2", "not a finite"],
    );
    expect_error("empty", &[("m.obj", "v 0 0 0\n")], node, &["no triangles"]);
}

#[test]
fn degenerate_triangles_are_dropped_with_a_warning() {
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 2 2 3\n";
    let dir = folder(
        "degenerate",
        &[("m.obj", obj)],
        &mesh_scene(r#"{"type": "mesh", "mesh": "m.obj"}"#),
    );
    let p = prepare(&dir).unwrap();
    assert_eq!(p.mesh_triangles, 1);
    assert!(
        p.warnings.iter().any(|w| w.contains("2 degenerate")),
        "{:?}",
        p.warnings
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn mesh_paths_must_stay_inside_the_scene_folder() {
    let rejected = |file: &str, words: &str| {
        let json = mesh_scene(&format!(r#"{{"type": "mesh", "mesh": "{file}"}}"#));
        let err = Scene::from_json(&json)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.starts_with("root.children[0].mesh: ") && err.contains(words),
            "{file}: {err}"
        );
    };
    rejected("/etc/passwd", "absolute");
    rejected("../outside.obj", "leaves the scene's folder");
    rejected("assets/../../x.obj", "leaves the scene's folder");
    rejected("", "empty");
    // A symbolic link out of the folder is caught when the file is opened.
    let dir = folder(
        "symlink",
        &[],
        &mesh_scene(r#"{"type": "mesh", "mesh": "link.obj"}"#),
    );
    let outside = dir.with_extension("outside.obj");
    std::fs::write(&outside, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    std::os::unix::fs::symlink(&outside, dir.join("link.obj")).unwrap();
    let err = prepare(&dir)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.contains("outside the scene's folder"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_file(outside).unwrap();
}

#[test]
fn mesh_fields_belong_to_mesh_nodes() {
    let err = Scene::from_json(&mesh_scene(r#"{"type": "sphere", "mesh": "a.obj"}"#)).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("root.children[0].mesh: only mesh nodes"),
        "{err}"
    );
    let err = Scene::from_json(&mesh_scene(r#"{"type": "cube", "smooth": true}"#)).unwrap_err();
    assert!(
        err.to_string().starts_with("root.children[0].smooth:"),
        "{err}"
    );
    let err = Scene::from_json(&mesh_scene(r#"{"type": "mesh"}"#)).unwrap_err();
    assert!(err.to_string().contains("needs `mesh`"), "{err}");
    // A scene parsed from a string has no folder to load meshes from.
    let s = Scene::from_json(&mesh_scene(r#"{"type": "mesh", "mesh": "a.obj"}"#)).unwrap();
    let err = PreparedScene::new(&s)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.contains("no folder"), "{err}");
}
