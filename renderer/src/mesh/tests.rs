//! Tests of mesh loading and ray queries.

use glam::Vec3;

use super::generate::{bumpy_torus, icosphere, to_obj};
use super::*;
use crate::sampler::SampleKey;

fn mesh((p, t): generate::MeshData) -> TriangleMesh {
    TriangleMesh::new(p, None, t)
}

/// A bumpy torus as a mesh, with its positions and triangles for brute
/// force.
fn torus_and_triangles(u: u32, v: u32) -> (TriangleMesh, Vec<Vec3>, Vec<[u32; 3]>) {
    let data = bumpy_torus(u, v, 0.35, 0.2);
    let (positions, triangles) = data.clone();
    (mesh(data), positions, triangles)
}

fn random_unit(rng: &mut crate::sampler::Rng) -> Vec3 {
    loop {
        let v = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - Vec3::ONE;
        if v.length_squared() > 1e-6 && v.length_squared() <= 1.0 {
            return v.normalize();
        }
    }
}

#[test]
fn icosphere_is_closed_and_outward() {
    let (p, t) = icosphere(2);
    assert_eq!(t.len(), 320);
    for tri in &t {
        let [a, b, c] = tri.map(|i| p[i as usize]);
        assert!(
            (b - a).cross(c - a).dot(a + b + c) > 0.0,
            "inward triangle {tri:?}"
        );
    }
}

#[test]
fn closest_hit_equals_brute_force() {
    let (m, positions, triangles) = torus_and_triangles(60, 40);
    let mut rng = SampleKey::pixel(3, 0.0, 0, 0).rng();
    let mut hits = 0;
    for _ in 0..3000 {
        let o = random_unit(&mut rng) * 3.0;
        let target = random_unit(&mut rng) * 1.2;
        let d = (target - o).normalize();
        let shear = crate::geometry::RayShear::new(o, d);
        let brute = triangles
            .iter()
            .enumerate()
            .filter_map(|(i, t)| {
                let [a, b, c] = t.map(|k| positions[k as usize]);
                shear
                    .intersect(a, b, c, f32::INFINITY)
                    .map(|h| (h.t, i as u32))
            })
            .min_by(|x, y| x.0.total_cmp(&y.0));
        let bvh = m.closest(o, d, f32::INFINITY, None);
        match (brute, bvh) {
            (None, None) => {}
            (Some((t, i)), Some(h)) => {
                assert_eq!(h.hit.t, t, "distance");
                assert_eq!(m.file_triangle(h.triangle), i, "triangle id");
                hits += 1;
            }
            other => panic!("brute force and BVH disagree: {other:?}"),
        }
    }
    assert!(hits > 1000, "only {hits} hits");
}

#[test]
fn crossings_count_every_triangle_on_the_segment_but_the_skipped_one() {
    let (m, positions, triangles) = torus_and_triangles(40, 20);
    let mut rng = SampleKey::pixel(5, 0.0, 0, 0).rng();
    let mut crossed = 0;
    for ray in 0..1500 {
        let o = random_unit(&mut rng) * 2.0;
        let d = (random_unit(&mut rng) * 0.5 - o).normalize();
        let t_max = if ray % 2 == 0 { f32::INFINITY } else { 2.0 };
        let shear = crate::geometry::RayShear::new(o, d);
        let hit: Vec<u32> = (0..triangles.len() as u32)
            .filter(|&i| {
                let [a, b, c] = triangles[i as usize].map(|k| positions[k as usize]);
                shear.intersect(a, b, c, t_max).is_some()
            })
            .collect();
        // Skip the nearest triangle's slot, as a ray leaving it would.
        let skip = m.closest(o, d, t_max, None).map(|h| h.triangle);
        let mut n = 0;
        m.crossings(o, d, t_max, skip, || {
            n += 1;
            Visit::Continue
        });
        assert_eq!(n, hit.len() - usize::from(skip.is_some()), "ray {ray}");
        crossed += n;
    }
    assert!(crossed > 500, "only {crossed} crossings");
}

#[test]
fn rays_at_vertices_and_edges_from_inside_never_escape() {
    let (positions, triangles) = icosphere(3);
    let m = mesh((positions.clone(), triangles.clone()));
    let mut targets: Vec<Vec3> = positions.clone();
    for t in &triangles {
        for k in 0..3 {
            let (a, b) = (positions[t[k] as usize], positions[t[(k + 1) % 3] as usize]);
            targets.push((a + b) * 0.5);
            targets.push(a * 0.9 + b * 0.1);
        }
    }
    let origins = [
        Vec3::ZERO,
        Vec3::new(0.1, -0.2, 0.05),
        Vec3::new(-0.31, 0.4, 0.22),
    ];
    let mut rays = 0;
    for o in origins {
        for &target in &targets {
            let d = (target - o).normalize();
            assert!(
                m.closest(o, d, f32::INFINITY, None).is_some(),
                "ray from {o} to {target} escaped"
            );
            rays += 1;
        }
    }
    assert!(rays > 10_000);
}

#[test]
fn skipping_the_spawn_triangle() {
    let m = mesh(icosphere(1));
    // Off every edge, so exactly one triangle is hit on each side.
    let o = Vec3::new(0.05, 0.13, 3.0);
    let first = m.closest(o, Vec3::NEG_Z, f32::INFINITY, None).unwrap();
    let p = o + Vec3::NEG_Z * first.hit.t;
    // From the hit point onward the same triangle is skipped; the far side is next.
    let next = m
        .closest(p, Vec3::NEG_Z, f32::INFINITY, Some(first.triangle))
        .unwrap();
    assert!(next.hit.t > 1.5);
    let mut n = 0;
    m.crossings(o, Vec3::NEG_Z, f32::INFINITY, None, || {
        n += 1;
        Visit::Continue
    });
    assert_eq!(n, 2, "a line through a closed mesh crosses it twice");
}

#[test]
fn interpolated_normal_equals_vertex_normal_at_vertices() {
    let (p, t) = icosphere(1);
    let m = mesh((p, t));
    for slot in 0..m.triangles.len() as u32 {
        let tri = m.triangles[slot as usize];
        for k in 0..3 {
            let mut b = [0.0; 3];
            b[k] = 1.0;
            let s = m.surface(&MeshHit {
                triangle: slot,
                hit: TriangleHit { t: 1.0, b },
            });
            let expect = m.normals[tri[k] as usize];
            assert!((s.shading_n - expect).length() < 1e-6);
            // On a sphere, angle-weighted normals point along the position.
            assert!((expect - m.vertices(slot)[k]).length() < 0.05);
        }
    }
}

#[test]
fn degenerate_triangles_are_dropped_and_counted() {
    let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(2.0, 0.0, 0.0)];
    let m = TriangleMesh::new(p, None, vec![[0, 1, 2], [0, 1, 3], [1, 1, 2]]);
    assert_eq!(m.triangle_count(), 1);
    assert_eq!(m.degenerate_dropped, 2);
}

#[test]
fn obj_round_trip_and_file_normals() {
    let data = icosphere(1);
    let m = parse_obj(to_obj(&data).as_bytes()).unwrap();
    assert_eq!(m.triangle_count(), 80);
    assert!(!m.normals_from_file);
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 2\nf 1//1 2//1 3//1\n";
    let m = parse_obj(text.as_bytes()).unwrap();
    assert!(m.normals_from_file);
    assert_eq!(m.normals[0], Vec3::Z, "file normals are normalised");
    // Quads are triangulated; objects and groups are merged.
    let text = "o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\no b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 5 6 7\n";
    assert_eq!(parse_obj(text.as_bytes()).unwrap().triangle_count(), 3);
}

#[test]
fn bad_obj_files_are_refused() {
    let cases: [(&str, &str); 6] = [
        ("v 0 0 0\nv 1 0 0\nf 1 2 7\n", "out of bounds"),
        ("v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", "malformed OBJ"),
        ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "vertex 2"),
        ("v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n", "not a finite"),
        ("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "no triangles"),
        ("# nothing\n", "no triangles"),
    ];
    for (text, expect) in cases {
        let err = parse_obj(text.as_bytes())
            .err()
            .unwrap_or_else(|| panic!("accepted {text:?}"));
        assert!(err.to_string().contains(expect), "{text:?}: {err}");
    }
    assert!(parse_obj(&[0xff, 0xfe, 0x00, 0x41]).is_err(), "binary junk");
}
