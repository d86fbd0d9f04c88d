//! Frame-render benchmark: scenes/reflections.json at 1024×1024 with 3×3
//! anti-aliasing, on 1 and on 2 threads, interleaved run by run so that
//! both thread counts see the same machine noise.
//!
//! ```text
//! cargo bench -p dusk-renderer --bench render [-- RUNS [SCENE.json]]
//! ```
//!
//! Prints medians (and min/max) of seconds per frame and of rays per
//! second, and the 2-thread speed-up. Not a test: nothing is asserted.

use std::path::PathBuf;
use std::time::Instant;

use dusk_renderer::PreparedScene;
use dusk_renderer::scene;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let runs: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(5);
    let scene_path = args.get(1).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes/reflections.json"),
        PathBuf::from,
    );
    let mut s =
        scene::load(&scene_path).unwrap_or_else(|e| panic!("{}: {e}", scene_path.display()));
    s.render.width = 1024;
    s.render.height = 1024;
    s.render.aa = 3;
    // One pass: the figures in BENCHMARKS.md are for 9 samples per pixel.
    s.render.passes = 1;
    s.validate().expect("benchmark overrides are valid");
    let prepared = PreparedScene::new(&s).unwrap();

    let thread_counts = [1usize, 2];
    let pools: Vec<_> = thread_counts
        .iter()
        .map(|&n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .collect();
    let mut seconds = vec![Vec::new(); thread_counts.len()];
    let mut rays = 0u64;
    println!(
        "scene {} at 1024x1024, 3x3 AA, {runs} runs per thread count (interleaved)",
        scene_path.display()
    );
    for run in 0..runs {
        for (k, pool) in pools.iter().enumerate() {
            let start = Instant::now();
            let tile = pool.install(|| {
                prepared
                    .render_tile(12.0, prepared.frame_rect(), &|_| {})
                    .unwrap()
            });
            let rgb = pool.install(|| tile.to_rgb8(&prepared));
            let t = start.elapsed().as_secs_f64();
            std::hint::black_box(rgb);
            rays = tile.stats.total_rays();
            seconds[k].push(t);
            println!("run {run}: {} thread(s) {t:.3} s", thread_counts[k]);
        }
    }
    println!("rays per frame: {rays}");
    println!("| threads | median s/frame | min | max | median Mrays/s |");
    println!("|---|---|---|---|---|");
    let mut medians = Vec::new();
    for (k, &n) in thread_counts.iter().enumerate() {
        let (lo, hi) = seconds[k]
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), &t| {
                (lo.min(t), hi.max(t))
            });
        let med = median(&mut seconds[k]);
        medians.push(med);
        println!(
            "| {n} | {med:.3} | {lo:.3} | {hi:.3} | {:.2} |",
            rays as f64 / med / 1e6
        );
    }
    println!(
        "speed-up 2 threads / 1 thread: {:.2}x",
        medians[0] / medians[1]
    );
}
