//! Ray-casting benchmark on a deterministic ~1M-triangle mesh, and the dusk
//! side of the comparison with Embree (`benches/embree_compare.py`).
//!
//! ```text
//! cargo bench -p dusk-renderer --bench raycast -- [--triangles N] [--runs R] [--out DIR]
//!     [--only primary|incoherent] [--threads 1,2] [--side S]
//! ```
//!
//! Builds a bumpy torus of about N triangles (default 1,000,000), then
//! times, on 1 and on 2 threads: the BVH build (single-threaded), and
//! closest-hit queries for 1024×1024 coherent primary rays (a pinhole
//! camera) and 1M incoherent rays (random origins in the mesh's bounds,
//! uniformly random directions). With `--out DIR` it writes the mesh, the
//! rays and dusk's hits as raw little-endian arrays for the Python side.
//! Medians of R runs (default 3), thread counts interleaved; it also prints
//! the tree's shape (nodes, children a node, leaves, leaf depth), and with
//! RAYCAST_VERBOSE set every run's time.

use std::path::PathBuf;
use std::time::Instant;

use dusk_renderer::mesh::TriangleMesh;
use dusk_renderer::mesh::generate::bumpy_torus;
use dusk_renderer::sampler::SampleKey;
use glam::Vec3;
use rayon::prelude::*;

struct Options {
    triangles: u32,
    runs: usize,
    out: Option<PathBuf>,
    side: u32,
    only: Option<String>,
    threads: Vec<usize>,
}

fn options() -> Options {
    let mut o = Options {
        triangles: 1_000_000,
        runs: 3,
        out: None,
        side: 1024,
        only: None,
        threads: vec![1, 2],
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        let value = || args.get(i + 1).cloned().unwrap_or_default();
        match args[i].as_str() {
            "--triangles" => o.triangles = value().parse().expect("--triangles N"),
            "--runs" => o.runs = value().parse().expect("--runs R"),
            "--side" => o.side = value().parse().expect("--side S"),
            "--out" => o.out = Some(PathBuf::from(value())),
            "--only" => o.only = Some(value()),
            "--threads" => {
                o.threads = value()
                    .split(',')
                    .map(|n| n.parse().expect("--threads N[,N...]"))
                    .collect()
            }
            _ => {
                i += 1;
                continue;
            }
        }
        i += 2;
    }
    o
}

/// Rays as (origin, direction) pairs.
type Rays = Vec<(Vec3, Vec3)>;

fn primary_rays(side: u32) -> Rays {
    let eye = Vec3::new(0.0, 1.6, 2.6);
    let forward = (Vec3::new(0.0, 0.0, 0.0) - eye).normalize();
    let right = forward.cross(Vec3::Y).normalize();
    let up = right.cross(forward);
    let half = libm::tanf(25f32.to_radians());
    let mut rays = Vec::with_capacity((side * side) as usize);
    for y in 0..side {
        for x in 0..side {
            let u = (2.0 * (x as f32 + 0.5) / side as f32 - 1.0) * half;
            let v = (1.0 - 2.0 * (y as f32 + 0.5) / side as f32) * half;
            rays.push((eye, (forward + u * right + v * up).normalize()));
        }
    }
    rays
}

fn random_rays(count: u32, bounds_min: Vec3, bounds_max: Vec3) -> Rays {
    (0..count)
        .map(|i| {
            let mut rng = SampleKey::pixel(42, 0.0, i, 0).rng();
            let mut r = || rng.next_f32();
            let o = bounds_min + (bounds_max - bounds_min) * Vec3::new(r(), r(), r());
            let d = loop {
                let v = Vec3::new(r(), r(), r()) * 2.0 - Vec3::ONE;
                if v.length_squared() > 1e-6 && v.length_squared() <= 1.0 {
                    break v.normalize();
                }
            };
            (o, d)
        })
        .collect()
}

/// dusk's answer for each ray: distance (∞ for a miss), file triangle id
/// (−1), and the barycentrics of v1 and v2.
#[derive(Clone, Copy, Default)]
struct Answer {
    t: f32,
    triangle: i32,
    b1: f32,
    b2: f32,
}

/// Casts every ray into its slot of `answers` (as long as `rays`), in
/// chunks over the current rayon pool. Answers go straight to their slots:
/// collecting per-chunk iterators into a new vector cost ~24 ns a ray,
/// an eighth of a primary ray's time, which is harness, not ray casting.
fn cast(mesh: &TriangleMesh, rays: &[(Vec3, Vec3)], answers: &mut [Answer]) {
    answers
        .par_chunks_mut(4096)
        .zip(rays.par_chunks(4096))
        .for_each(|(answers, rays)| {
            for (answer, &(o, d)) in answers.iter_mut().zip(rays) {
                *answer = match mesh.closest(o, d, f32::INFINITY, None) {
                    Some(h) => Answer {
                        t: h.hit.t,
                        triangle: mesh.file_triangle(h.triangle) as i32,
                        b1: h.hit.b[1],
                        b2: h.hit.b[2],
                    },
                    None => Answer {
                        t: f32::INFINITY,
                        triangle: -1,
                        ..Answer::default()
                    },
                };
            }
        });
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn write_f32(path: PathBuf, values: impl Iterator<Item = f32>) {
    let bytes: Vec<u8> = values.flat_map(f32::to_le_bytes).collect();
    std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

fn main() {
    let o = options();
    // 2·u·v triangles with u = 2v.
    let v = ((o.triangles as f64 / 4.0).sqrt().round() as u32).max(4);
    let (positions, triangles) = bumpy_torus(2 * v, v, 0.35, 0.15);
    println!(
        "mesh: bumpy torus, {} triangles, {} vertices",
        triangles.len(),
        positions.len()
    );

    let mut build_times = Vec::new();
    let mut mesh = None;
    for _ in 0..o.runs {
        let start = Instant::now();
        let m = TriangleMesh::new(positions.clone(), None, triangles.clone());
        build_times.push(start.elapsed().as_secs_f64());
        mesh = Some(m);
    }
    let mesh = mesh.expect("at least one run");
    println!(
        "packets: {} ({:.0}% of their lanes used)",
        mesh.packet_count(),
        100.0 * mesh.triangle_count() as f64 / (4 * mesh.packet_count()) as f64
    );
    let shape = mesh.tree_shape();
    println!(
        "tree: {} nodes ({:.2} children each), {} leaves ({:.2} triangles each), leaf depth mean {:.2}, max {}",
        shape.nodes,
        shape.children as f64 / shape.nodes as f64,
        shape.leaves,
        mesh.triangle_count() as f64 / shape.leaves as f64,
        shape.mean_depth,
        shape.max_depth
    );
    println!(
        "BVH build (1 thread, includes vertex normals): median {:.3} s",
        median(build_times)
    );

    let b = mesh.bounds();
    let sets = [
        ("primary", primary_rays(o.side)),
        ("incoherent", random_rays(o.side * o.side, b.min, b.max)),
    ];
    let pools: Vec<_> = o
        .threads
        .iter()
        .map(|&n| {
            (
                n,
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .unwrap(),
            )
        })
        .collect();
    println!("| rays | threads | median Mrays/s | hits |");
    println!("|---|---|---|---|");
    for (name, rays) in &sets {
        if o.only.as_deref().is_some_and(|only| only != *name) {
            continue;
        }
        let mut times = vec![Vec::new(); pools.len()];
        // Warm-up: page in the mesh and the rays once before timing.
        let mut answers = vec![Answer::default(); rays.len()];
        pools[pools.len() - 1]
            .1
            .install(|| cast(&mesh, rays, &mut answers));
        for _ in 0..o.runs {
            for (k, (_, pool)) in pools.iter().enumerate() {
                let start = Instant::now();
                pool.install(|| cast(&mesh, rays, &mut answers));
                times[k].push(start.elapsed().as_secs_f64());
                if std::env::var_os("RAYCAST_VERBOSE").is_some() {
                    eprintln!("{name} pool {k}: {:.3} s", times[k].last().unwrap());
                }
            }
        }
        let hits = answers.iter().filter(|a| a.triangle >= 0).count();
        for (k, (n, _)) in pools.iter().enumerate() {
            let secs = median(times[k].clone());
            println!(
                "| {name} | {n} | {:.2} | {hits} |",
                rays.len() as f64 / secs / 1e6
            );
        }
        if let Some(dir) = &o.out {
            std::fs::create_dir_all(dir).unwrap();
            write_f32(
                dir.join(format!("{name}_rays.f32")),
                rays.iter()
                    .flat_map(|(o, d)| [o.x, o.y, o.z, d.x, d.y, d.z]),
            );
            write_f32(
                dir.join(format!("{name}_dusk.f32")),
                answers
                    .iter()
                    .flat_map(|a| [a.t, f32::from_bits(a.triangle as u32), a.b1, a.b2]),
            );
        }
    }
    if let Some(dir) = &o.out {
        write_f32(
            dir.join("positions.f32"),
            positions.iter().flat_map(|p| p.to_array()),
        );
        write_f32(
            dir.join("triangles.u32"),
            triangles.iter().flat_map(|t| t.map(f32::from_bits)),
        );
        println!("wrote mesh, rays and dusk hits to {}", dir.display());
    }
}
