//! The sky in rendered scenes: what sees it, what it costs when absent.

use crate::util::{render, scene};

#[test]
fn without_a_sky_no_atmosphere_work_is_done() {
    let (_, tile) = render(&scene(
        r#"{"root": {"children": [{"type": "sphere"}]}, "render": {"width": 16, "height": 16}}"#,
    ));
    assert_eq!((tile.stats.sky, tile.stats.fog), (0, 0));
}

#[test]
fn primary_and_secondary_rays_that_leave_see_the_sky() {
    let json = r#"{"materials": {"mirror": {"reflectivity": 1}},
        "root": {"children": [{"type": "sphere", "mat": "mirror"}]},
        "camera": {"pos": [0, 0, 4], "fov": 30},
        "render": {"width": 16, "height": 16, "aa": 1},
        "sky": {"timeOfDay": 15, "fog": false}}"#;
    let (_, tile) = render(&scene(json));
    let s = tile.stats;
    assert!(s.reflected > 0 && s.sky > 0 && s.fog == 0);
    // Every primary ray either misses (sky) or reflects off the mirror,
    // whose reflection then leaves toward the sky.
    assert_eq!(s.sky, s.primary, "{s:?}");
    assert!(
        tile.pixels
            .iter()
            .all(|p| p.is_finite() && p.min_element() >= 0.0)
    );
}

#[test]
fn sunlight_lights_the_ground_and_fades_after_sunset() {
    let at = |time: f64| {
        let json = format!(
            r#"{{"materials": {{"g": {{"kd": [0.5, 0.5, 0.5]}}}},
                "root": {{"children": [{{"type": "plane", "mat": "g", "sca": 1000}}]}},
                "ambientLight": [0, 0, 0],
                "camera": {{"pos": [0, 2, 0], "dir": [0, -1, 0], "up": [0, 0, -1]}},
                "render": {{"width": 4, "height": 4, "aa": 1}},
                "sky": {{"timeOfDay": {time}, "fog": false}}}}"#
        );
        let (_, tile) = render(&scene(&json));
        tile.pixels[5]
    };
    let (noon, evening, night) = (at(12.0), at(17.8), at(18.3));
    assert!(noon.x > 1.0, "noon sun on a grey floor: {noon}");
    assert!(
        evening.x < noon.x && evening.x / evening.z > noon.x / noon.z,
        "redder and dimmer: {evening}"
    );
    assert_eq!(
        night.max_element(),
        0.0,
        "no sun, no ambient, no lights: {night}"
    );
}
