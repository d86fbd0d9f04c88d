//! Every kind of bad scene is refused with the JSON path of the bad value.

use crate::util::{rejection, scene};

const OK: &str = r#"{"root": {"children": [{"type": "sphere"}]}}"#;

/// A minimal valid scene with `patch` merged into its top level.
fn with(patch: &str) -> String {
    format!(r#"{{"root": {{"children": [{{"type": "sphere"}}]}}, {patch}}}"#)
}

fn assert_rejected(json: &str, path: &str, words: &str) {
    let msg = rejection(json);
    assert!(
        msg.starts_with(&format!("{path}: ")),
        "expected the error at {path}, got: {msg}"
    );
    assert!(msg.contains(words), "expected {words:?} in: {msg}");
}

#[test]
fn minimal_scene_is_accepted() {
    scene(OK);
    scene(r#"{"root": {}}"#);
}

#[test]
fn unknown_material_names_its_node() {
    let json = r#"{"materials": {"glass": {}},
        "root": {"children": [{}, {}, {}, {"type": "sphere", "mat": "glas"}]}}"#;
    assert_rejected(json, "root.children[3].mat", "unknown material \"glas\"");
}

#[test]
fn unknown_fields_are_rejected_everywhere() {
    assert_rejected(&with(r#""lites": []"#), "lites", "unknown field `lites`");
    assert_rejected(
        r#"{"root": {"children": [{"type": "sphere", "colour": 1}]}}"#,
        "root.children[0].colour",
        "unknown field `colour`",
    );
    assert_rejected(
        &with(r#""materials": {"m": {"kd": [1, 1, 1], "shiny": 3}}"#),
        "materials.m.shiny",
        "unknown field `shiny`",
    );
    assert_rejected(
        &with(r#""render": {"widht": 3}"#),
        "render.widht",
        "unknown field `widht`",
    );
    assert_rejected(
        &with(r#""camera": {"fov": 30, "eye": [0, 0, 0]}"#),
        "camera.eye",
        "unknown field `eye`",
    );
}

#[test]
fn wrong_types_are_rejected() {
    assert_rejected(
        r#"{"root": {"children": [{"type": "sphere", "tra": "up"}]}}"#,
        "root.children[0].tra",
        "invalid type",
    );
    assert_rejected(
        &with(r#""render": {"width": -3}"#),
        "render.width",
        "invalid value",
    );
    assert_rejected(
        &with(r#""render": {"aa": 1.5}"#),
        "render.aa",
        "invalid type",
    );
    assert_rejected(
        r#"{"root": {"children": [{"type": "torus"}]}}"#,
        "root.children[0].type",
        "unknown variant `torus`",
    );
    assert_rejected(
        r#"{"root": {"children": [{"type": "cube", "sca": [1, 2]}]}}"#,
        "root.children[0].sca",
        "expected [x, y, z]",
    );
    assert_rejected(
        r#"{"root": {"children": [{"type": "cube", "rot": ["q", 2]}]}}"#,
        "root.children[0].rot",
        "unknown axis",
    );
    assert_rejected(
        &with(r#""lights": [{"color": [1, 1, 1]}]"#),
        "lights[0]",
        "missing field `pos`",
    );
    assert_rejected(r#"{"materials": {}}"#, "scene", "missing field `root`");
}

#[test]
fn malformed_json_is_rejected_with_its_position() {
    let msg = rejection(r#"{"root": {"children": [}"#);
    assert!(
        msg.contains("invalid JSON") && msg.contains("line 1"),
        "{msg}"
    );
    let msg = rejection(r#"{"root": {}} trailing"#);
    assert!(msg.contains("trailing"), "{msg}");
}

/// A number that is no finite f32 is refused at its path: by the parser
/// ("number out of range", at the element) or by validation ("not a
/// finite", at the field).
fn assert_non_finite_rejected(json: &str, path: &str) {
    let msg = rejection(json);
    assert!(
        msg.starts_with(path),
        "expected the error at {path}, got: {msg}"
    );
    assert!(
        msg.contains("not a finite") || msg.contains("out of range"),
        "{msg}"
    );
}

#[test]
fn non_finite_numbers_are_rejected() {
    // JSON has no NaN or Infinity; numbers beyond f32 are refused.
    assert_non_finite_rejected(
        r#"{"root": {"children": [{"type": "sphere", "tra": [1e39, 0, 0]}]}}"#,
        "root.children[0].tra",
    );
    assert_non_finite_rejected(
        r#"{"root": {"children": [{"type": "sphere", "sca": 1e39}]}}"#,
        "root.children[0].sca",
    );
    assert_non_finite_rejected(&with(r#""camera": {"pos": [0, 0, 1e40]}"#), "camera.pos");
    assert_non_finite_rejected(
        &with(r#""lights": [{"pos": [0, 1e300, 0]}]"#),
        "lights[0].pos",
    );
    let msg = rejection(&with(r#""ambientLight": [NaN, 0, 0]"#));
    assert!(msg.contains("invalid JSON"), "{msg}");
}

#[test]
fn out_of_range_values_are_rejected() {
    let m = |field: &str| with(&format!(r#""materials": {{"m": {{{field}}}}}"#));
    assert_rejected(
        &m(r#""reflectivity": 1.5"#),
        "materials.m.reflectivity",
        "[0, 1]",
    );
    assert_rejected(
        &m(r#""reflectivity": -0.1"#),
        "materials.m.reflectivity",
        "[0, 1]",
    );
    assert_rejected(
        &m(r#""transparency": 2"#),
        "materials.m.transparency",
        "[0, 1]",
    );
    assert_rejected(
        &m(r#""refractiveIndex": 0.5"#),
        "materials.m.refractiveIndex",
        "[1, 10]",
    );
    assert_rejected(&m(r#""kd": [0.5, 1.2, 0]"#), "materials.m.kd", "[0, 1]");
    assert_rejected(
        &m(r#""shininess": -1"#),
        "materials.m.shininess",
        "[0, 1000000]",
    );
    assert_rejected(
        &with(r#""render": {"width": 0}"#),
        "render.width",
        "1..=16384",
    );
    assert_rejected(
        &with(r#""render": {"height": 16385}"#),
        "render.height",
        "1..=16384",
    );
    assert_rejected(&with(r#""render": {"aa": 0}"#), "render.aa", "1..=16");
    assert_rejected(
        &with(r#""render": {"maxDepth": 65}"#),
        "render.maxDepth",
        "0..=64",
    );
    assert_rejected(
        &with(r#""render": {"exposure": 0}"#),
        "render.exposure",
        "(0, 1e6]",
    );
    assert_rejected(
        &with(r#""render": {"background": [0, -1, 0]}"#),
        "render.background",
        "negative",
    );
    assert_rejected(
        &with(r#""render": {"toneMap": {"toeStrength": 2}}"#),
        "render.toneMap.toeStrength",
        "[0, 1]",
    );
    assert_rejected(&with(r#""camera": {"fov": 180}"#), "camera.fov", "(0, 180)");
    assert_rejected(&with(r#""camera": {"fov": 0}"#), "camera.fov", "(0, 180)");
    assert_rejected(
        &with(r#""ambientLight": [0, 0, -0.1]"#),
        "ambientLight",
        "negative",
    );
    assert_rejected(
        &with(r#""lights": [{"pos": [0, 0, 0], "color": [-1, 0, 0]}]"#),
        "lights[0].color",
        "negative",
    );
    assert_rejected(
        &with(r#""lights": [{"pos": [0, 0, 0], "falloff": [0, 0, 0]}]"#),
        "lights[0].falloff",
        "all zero",
    );
}

#[test]
fn bad_cameras_are_rejected() {
    assert_rejected(&with(r#""camera": {"up": [0, 0, 0]}"#), "camera.up", "zero");
    assert_rejected(
        &with(r#""camera": {"dir": [0, 2, 0]}"#),
        "camera.up",
        "parallel",
    );
    assert_rejected(
        &with(r#""camera": {"dir": [0, 0, 0]}"#),
        "camera.dir",
        "zero",
    );
    assert_rejected(
        &with(r#""camera": {"pos": [1, 2, 3], "lookAt": [1, 2, 3]}"#),
        "camera.lookAt",
        "zero",
    );
    assert_rejected(
        &with(r#""camera": {"dir": [0, 0, -1], "lookAt": [0, 0, 0]}"#),
        "camera",
        "not both",
    );
}

#[test]
fn deep_nesting_is_rejected() {
    let depth = dusk_renderer::scene::MAX_NODE_DEPTH + 1;
    let mut json = String::from(r#"{"type": "sphere"}"#);
    for _ in 0..depth {
        json = format!(r#"{{"children": [{json}]}}"#);
    }
    let msg = rejection(&format!(r#"{{"root": {json}}}"#));
    assert!(msg.contains("nested deeper than"), "{msg}");
    assert!(msg.starts_with("root.children[0]"), "{msg}");
    // Far deeper input stops at the JSON parser's own limit, not a stack overflow.
    let mut json = String::from("{}");
    for _ in 0..10_000 {
        json = format!(r#"{{"children": [{json}]}}"#);
    }
    let msg = rejection(&format!(r#"{{"root": {json}}}"#));
    assert!(msg.contains("recursion limit"), "{msg}");
}

#[test]
fn glossy_settings_are_range_checked() {
    let m = |field: &str| with(&format!(r#""materials": {{"m": {{{field}}}}}"#));
    assert_rejected(
        &m(r#""glossiness": -0.1"#),
        "materials.m.glossiness",
        "[0, 10]",
    );
    assert_rejected(
        &with(r#""render": {"glossySamples": 0}"#),
        "render.glossySamples",
        "1..=256",
    );
    scene(&m(r#""glossiness": 0.05"#));
}

#[test]
fn every_sample_scene_is_valid() {
    let dir = crate::util::scenes_dir();
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            dusk_renderer::scene::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            count += 1;
        }
    }
    assert!(count >= 4, "found only {count} scenes in {}", dir.display());
}

#[test]
fn bad_sky_settings_are_rejected() {
    assert_rejected(&with(r#""sky": {"mieG": 1.0}"#), "sky.mieG", "[0, 0.9999]");
    assert_rejected(
        &with(r#""sky": {"turbidity": -1}"#),
        "sky.turbidity",
        "[0, 50]",
    );
    assert_rejected(
        &with(r#""sky": {"fogScale": 0}"#),
        "sky.fogScale",
        "(0, 1e6]",
    );
    assert_rejected(
        &with(r#""sky": {"viewSamples": 0}"#),
        "sky.viewSamples",
        "1..=65536",
    );
    assert_rejected(
        &with(r#""sky": {"lightSamples": 8}"#),
        "sky.lightSamples",
        "only the `seed` method",
    );
    assert_rejected(
        &with(r#""sky": {"method": "magic"}"#),
        "sky.method",
        "unknown variant",
    );
    assert_rejected(
        &with(r#""sky": {"sunlight": "x"}"#),
        "sky.sunlight",
        "unknown field",
    );
    scene(&with(
        r#""sky": {"method": "seed", "viewSamples": 4, "lightSamples": 8, "timeOfDay": 17.5}"#,
    ));
}

#[test]
fn adaptive_sampling_settings_are_checked_together() {
    scene(&with(r#""render": {"targetError": 0.02}"#));
    scene(&with(
        r#""render": {"targetError": 0.02, "minPasses": 3, "maxPasses": 16}"#,
    ));
    assert_rejected(
        &with(r#""render": {"targetError": 0}"#),
        "render.targetError",
        "(0, 1]",
    );
    assert_rejected(
        &with(r#""render": {"targetError": 0.02, "minPasses": 1}"#),
        "render.minPasses",
        "2..=16",
    );
    assert_rejected(
        &with(r#""render": {"targetError": 0.02, "maxPasses": 17}"#),
        "render.maxPasses",
        "..=16",
    );
    assert_rejected(
        &with(r#""render": {"targetError": 0.02, "minPasses": 6, "maxPasses": 4}"#),
        "render.maxPasses",
        "6..=16",
    );
    assert_rejected(
        &with(r#""render": {"maxPasses": 4}"#),
        "render.maxPasses",
        "only used with render.targetError",
    );
}
