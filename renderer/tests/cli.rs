//! The `dusk-render` command, run as a real process.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::util::scenes_dir;

fn dusk_render(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dusk-render"))
        .args(args)
        .output()
        .expect("dusk-render runs")
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dusk-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn renders_a_frame_and_reports_rays() {
    let dir = scratch("frame");
    let out = dir.join("a.png");
    let scene = scenes_dir().join("reflections.json");
    let run = dusk_render(&[
        path(&scene),
        "-o",
        path(&out),
        "--size",
        "40x20",
        "--aa",
        "2",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        stdout.contains("Mrays/s") && stdout.contains("primary"),
        "{stdout}"
    );
    assert!(
        stdout.contains("6400 primary"),
        "40×20 pixels × 4 samples × 2 passes: {stdout}"
    );
    let img = image::open(&out).unwrap();
    assert_eq!((img.width(), img.height()), (40, 20));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_tile_is_the_same_pixels_as_that_part_of_the_frame() {
    let dir = scratch("tile");
    let (frame, tile) = (dir.join("frame.png"), dir.join("tile.png"));
    let scene = scenes_dir().join("refractions.json");
    let common = ["--size", "50x30", "--aa", "2", "--time", "17", "-q"];
    let run = dusk_render(&[&["render", path(&scene), "-o", path(&frame)], &common[..]].concat());
    assert!(run.status.success());
    let run = dusk_render(
        &[
            &[path(&scene), "-o", path(&tile), "--tile", "13,7,20,11"],
            &common[..],
        ]
        .concat(),
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let frame = image::open(&frame).unwrap().to_rgb8();
    let tile = image::open(&tile).unwrap().to_rgb8();
    assert_eq!(tile.dimensions(), (20, 11));
    for (x, y, p) in tile.enumerate_pixels() {
        assert_eq!(p, frame.get_pixel(x + 13, y + 7), "at ({x}, {y})");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn writes_linear_exr_on_request() {
    let dir = scratch("exr");
    let (png, exr) = (dir.join("a.png"), dir.join("a.exr"));
    let scene = scenes_dir().join("minimal.json");
    let run = dusk_render(&[
        path(&scene),
        "-o",
        path(&png),
        "--hdr",
        path(&exr),
        "--size",
        "16x16",
        "-q",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let hdr = image::open(&exr).unwrap().to_rgb32f();
    assert_eq!(hdr.dimensions(), (16, 16));
    assert!(
        hdr.pixels()
            .all(|p| p.0.iter().all(|c| c.is_finite() && *c >= 0.0))
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_input_gets_one_clear_error() {
    let dir = scratch("bad");
    let bad = dir.join("bad.json");
    std::fs::write(
        &bad,
        r#"{"root": {"children": [{"type": "sphere", "mat": "glas"}]}}"#,
    )
    .unwrap();
    let out = dir.join("x.png");
    let minimal = scenes_dir().join("minimal.json");
    let jpg = dir.join("x.jpg");
    let keyframes = scenes_dir().join("keyframes.json");
    let cases: [(&[&str], &str); 7] = [
        (
            &[path(&minimal), "-o", path(&jpg)],
            "--format png writes .png files; name it .png",
        ),
        (
            &["animate", path(&keyframes), "--out", "f/%04d.gif"],
            "--format png writes .png files",
        ),
        (
            &[path(&bad), "-o", path(&out)],
            "root.children[0].mat: unknown material \"glas\"",
        ),
        (
            &["missing.json", "-o", path(&out)],
            "cannot read scene missing.json",
        ),
        (
            &[path(&minimal), "-o", path(&out), "--aa", "0"],
            "render.aa: must be in 1..=16",
        ),
        (
            &[path(&minimal), "-o", path(&out), "--tile", "250,0,10,10"],
            "reaches outside",
        ),
        (
            &[
                path(&minimal),
                "-o",
                "/nonexistent/dir/x.png",
                "--size",
                "4x4",
            ],
            "cannot write",
        ),
    ];
    for (args, expect) in cases {
        let run = dusk_render(args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "errors are one line: {stderr}");
        assert!(
            stderr.contains(expect),
            "{args:?}: expected {expect:?} in {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let run = dusk_render(&[path(&bad), "-o", path(&out), "--size", "12"]);
    assert_eq!(run.status.code(), Some(2), "usage errors exit 2");
    let run = dusk_render(&["animat", path(&keyframes), "-o", "f/%04d.png"]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("did you mean \"animate\"?"), "{stderr}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn set_overrides_scene_values_and_is_validated() {
    let dir = scratch("set");
    let (on, off) = (dir.join("on.png"), dir.join("off.png"));
    let scene = scenes_dir().join("fog.json");
    let common = ["--size", "48x27", "--aa", "1"];
    let run = dusk_render(&[&[path(&scene), "-o", path(&on)], &common[..]].concat());
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(!stdout.contains("fog 0 evaluations"), "fog is on: {stdout}");
    let run = dusk_render(
        &[
            &[path(&scene), "-o", path(&off), "--set", "sky.fog=false"],
            &common[..],
        ]
        .concat(),
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("fog 0 evaluations"), "{stdout}");
    assert_ne!(std::fs::read(&on).unwrap(), std::fs::read(&off).unwrap());
    let run = dusk_render(&[path(&scene), "-o", path(&off), "--set", "sky.turbidity=-1"]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        run.status.code() == Some(1) && stderr.contains("sky.turbidity: must be in"),
        "{stderr}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn sky_export_writes_an_equirectangular_exr_and_png() {
    let dir = scratch("sky");
    let exr = dir.join("sky.exr");
    let run = dusk_render(&[
        "sky",
        "-o",
        path(&exr),
        "--time",
        "17.25",
        "--size",
        "64x32",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let hdr = image::open(&exr).unwrap().to_rgb32f();
    assert_eq!(hdr.dimensions(), (64, 32));
    let png = image::open(dir.join("sky.png")).unwrap();
    assert_eq!((png.width(), png.height()), (64, 32));
    // Upper half is sky, brightest toward the sun (centre column, low).
    let lum = |x: u32, y: u32| hdr.get_pixel(x, y).0.iter().sum::<f32>();
    assert!(lum(32, 14) > lum(0, 14), "toward the sun is brighter");
    assert!(lum(32, 14) > lum(32, 1));
    assert!(
        hdr.pixels()
            .all(|p| p.0.iter().all(|c| c.is_finite() && *c >= 0.0))
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn animate_writes_numbered_frames_that_match_single_renders() {
    let dir = scratch("animate");
    let scene = scenes_dir().join("keyframes.json");
    let pattern = dir.join("f%04d.png");
    let run = dusk_render(&[
        "animate",
        path(&scene),
        "--out",
        pattern.to_str().unwrap(),
        "--frames",
        "0-19x6,19",
        "--size",
        "32x24",
        "--aa",
        "2",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let mut written: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    written.sort();
    assert_eq!(
        written,
        [
            "f0000.png",
            "f0006.png",
            "f0012.png",
            "f0018.png",
            "f0019.png"
        ]
    );
    // Frame 12 is the scene at time 12 + 12·0.05 = 12.6.
    let single = dir.join("single.png");
    let run = dusk_render(&[
        path(&scene),
        "-o",
        path(&single),
        "--time",
        "12.6",
        "--size",
        "32x24",
        "--aa",
        "2",
        "-q",
    ]);
    assert!(run.status.success());
    assert_eq!(
        std::fs::read(dir.join("f0012.png")).unwrap(),
        std::fs::read(&single).unwrap()
    );
    assert_ne!(
        std::fs::read(dir.join("f0000.png")).unwrap(),
        std::fs::read(&single).unwrap()
    );
    // Errors: a frame past the end, a scene without animation.
    let run = dusk_render(&[
        "animate",
        path(&scene),
        "--out",
        pattern.to_str().unwrap(),
        "--frames",
        "0-20",
    ]);
    assert!(String::from_utf8_lossy(&run.stderr).contains("past the animation's last frame 19"));
    let still = scenes_dir().join("minimal.json");
    let run = dusk_render(&["animate", path(&still), "--out", pattern.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&run.stderr).contains("no `animation` block"));
    std::fs::remove_dir_all(dir).unwrap();
}
