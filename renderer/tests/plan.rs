//! Leaving out what a scene does not need: the plan, and the counters that
//! prove it.

use dusk_renderer::{PreparedScene, RenderPlan};

use crate::util::{render, scene, scenes_dir};

#[test]
fn a_matte_static_scene_does_only_direct_light() {
    let s = scene(
        r#"{"materials": {"m": {"kd": [0.7, 0.3, 0.2]}},
            "root": {"children": [{"type": "sphere", "mat": "m"}, {"type": "plane", "sca": 5, "tra": [0, -1, 0]}]},
            "lights": [{"pos": [3, 4, 5]}],
            "render": {"width": 16, "height": 16}}"#,
    );
    let plan = RenderPlan::of(&PreparedScene::new(&s).unwrap());
    assert!(!plan.keyframes && !plan.sky && !plan.fog && !plan.reflection && !plan.refraction);
    assert!(!plan.sky_light && !plan.ground);
    assert_eq!((plan.glossy, plan.depth_of_field), (None, None));
    let (_, tile) = render(&s);
    let st = tile.stats;
    assert_eq!(
        (
            st.reflected,
            st.refracted,
            st.glossy,
            st.lens,
            st.sky,
            st.fog
        ),
        (0, 0, 0, 0, 0, 0)
    );
    assert_eq!(st.primary, 16 * 16 * 9 * 2, "3×3 samples, 2 passes");
}

#[test]
fn each_feature_shows_in_the_plan_when_used() {
    let load = |name: &str| {
        let s = dusk_renderer::scene::load(&scenes_dir().join(name)).unwrap();
        RenderPlan::of(&PreparedScene::new(&s).unwrap())
    };
    assert!(load("glossy.json").glossy.is_some() && load("glossy.json").refraction);
    assert!(load("dof.json").depth_of_field.is_some());
    assert!(load("fog.json").sky && load("fog.json").fog);
    assert!(load("keyframes.json").keyframes);
    assert!(load("phong.json").mesh_triangles > 0);
    assert_eq!(load("aa.json").aa, 3);
    // The default sky has a ground; a constant ambient needs no sky light.
    let fog = load("fog.json");
    assert!(fog.ground && !fog.sky_light);
}

#[test]
fn sky_light_and_the_ground_are_left_out_unless_asked_for() {
    let plan = |ambient: &str, albedo: &str| {
        let s = scene(&format!(
            r#"{{"root": {{}}, "ambientLight": {ambient}, "sky": {{"groundAlbedo": {albedo}}}}}"#
        ));
        let prepared = PreparedScene::new(&s).unwrap();
        let sky = prepared.sky.as_ref().unwrap();
        let plan = RenderPlan::of(&prepared);
        assert_eq!(plan.sky_light, sky.sky_light);
        assert_eq!(plan.ground, sky.ground.is_some());
        (plan.sky_light, plan.ground, plan.to_string())
    };
    let (light, ground, text) = plan(r#""sky""#, "0.3");
    assert!(light && ground);
    assert!(text.contains("sky light:       yes") && text.contains("planet ground:   yes"));
    let (light, ground, text) = plan("[0.3, 0.3, 0.3]", "0");
    assert!(!light && !ground);
    assert!(text.contains("sky light:       no") && text.contains("planet ground:   no"));
}
