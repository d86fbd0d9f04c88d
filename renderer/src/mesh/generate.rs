//! Deterministic procedural meshes, for tests, benchmarks and sample
//! assets (no downloads needed).

use std::collections::HashMap;
use std::fmt::Write as _;

use glam::Vec3;

/// Positions and counter-clockwise (outward) triangles.
pub type MeshData = (Vec<Vec3>, Vec<[u32; 3]>);

/// A unit icosphere: an icosahedron with each triangle split in four
/// `subdivisions` times (20·4ⁿ triangles), vertices pushed onto the sphere.
/// Closed and consistently wound, with shared vertices.
pub fn icosphere(subdivisions: u32) -> MeshData {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<Vec3>| {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push(((positions[a as usize] + positions[b as usize]) * 0.5).normalize());
                (positions.len() - 1) as u32
            })
        };
        triangles = triangles
            .iter()
            .flat_map(|&[a, b, c]| {
                let ab = midpoint(a, b, &mut positions);
                let bc = midpoint(b, c, &mut positions);
                let ca = midpoint(c, a, &mut positions);
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    (positions, triangles)
}

/// A torus (major radius 1, minor `r`) on a `u`×`v` grid with a ripple of
/// relative height `bump`: a closed, curved benchmark surface with 2·u·v
/// triangles.
pub fn bumpy_torus(u: u32, v: u32, r: f32, bump: f32) -> MeshData {
    let mut positions = Vec::with_capacity((u * v) as usize);
    for i in 0..u {
        let a = i as f32 / u as f32 * std::f32::consts::TAU;
        for j in 0..v {
            let b = j as f32 / v as f32 * std::f32::consts::TAU;
            let rr = r * (1.0 + bump * libm::sinf(7.0 * a) * libm::sinf(5.0 * b));
            let ring = 1.0 + rr * libm::cosf(b);
            positions.push(Vec3::new(
                ring * libm::cosf(a),
                rr * libm::sinf(b),
                ring * libm::sinf(a),
            ));
        }
    }
    let index = |i: u32, j: u32| (i % u) * v + (j % v);
    let mut triangles = Vec::with_capacity((2 * u * v) as usize);
    for i in 0..u {
        for j in 0..v {
            let (a, b, c, d) = (
                index(i, j),
                index(i + 1, j),
                index(i + 1, j + 1),
                index(i, j + 1),
            );
            triangles.push([a, c, b]);
            triangles.push([a, d, c]);
        }
    }
    (positions, triangles)
}

/// A square grid of `n`×`n` cells over [−1, 1]² in the xz plane, its height
/// y = `amplitude`·sin(waves·x)·cos(waves·z) (a water surface), facing +y.
pub fn wave_grid(n: u32, waves: f32, amplitude: f32) -> MeshData {
    let mut positions = Vec::with_capacity(((n + 1) * (n + 1)) as usize);
    for i in 0..=n {
        for j in 0..=n {
            let x = -1.0 + 2.0 * i as f32 / n as f32;
            let z = -1.0 + 2.0 * j as f32 / n as f32;
            let y = amplitude * libm::sinf(waves * x) * libm::cosf(waves * z);
            positions.push(Vec3::new(x, y, z));
        }
    }
    let index = |i: u32, j: u32| i * (n + 1) + j;
    let mut triangles = Vec::with_capacity((2 * n * n) as usize);
    for i in 0..n {
        for j in 0..n {
            let (a, b, c, d) = (
                index(i, j),
                index(i + 1, j),
                index(i + 1, j + 1),
                index(i, j + 1),
            );
            triangles.push([a, d, c]);
            triangles.push([a, c, b]);
        }
    }
    (positions, triangles)
}

/// The mesh as OBJ text (1-based indices, 6 significant decimals).
pub fn to_obj((positions, triangles): &MeshData) -> String {
    let mut out = String::with_capacity(positions.len() * 40 + triangles.len() * 24);
    for p in positions {
        let _ = writeln!(out, "v {:.6} {:.6} {:.6}", p.x, p.y, p.z);
    }
    for t in triangles {
        let _ = writeln!(out, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    out
}
