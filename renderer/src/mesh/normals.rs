//! Vertex normals for meshes whose file has none.

use glam::Vec3;

/// Angle-weighted vertex normals (Thürmer and Wüthrich 1998): each
/// triangle adds its unit normal times its corner angle at the vertex, so
/// the result does not depend on how a surface is split into triangles.
/// A vertex with no usable neighbour gets the zero vector, which shading
/// treats as "use the face normal".
pub fn angle_weighted(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let p = t.map(|i| positions[i as usize]);
        let Some(face) = (p[1] - p[0]).cross(p[2] - p[0]).try_normalize() else {
            continue;
        };
        for k in 0..3 {
            let e1 = p[(k + 1) % 3] - p[k];
            let e2 = p[(k + 2) % 3] - p[k];
            let angle = e1.angle_between(e2);
            if angle.is_finite() {
                normals[t[k] as usize] += face * angle;
            }
        }
    }
    normals.into_iter().map(Vec3::normalize_or_zero).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cube_corner_normal_points_along_the_diagonal() {
        // Three faces of a cube meeting at the origin corner, two triangles
        // each, split differently: angle weighting still gives the diagonal.
        let p = vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::Y,
            Vec3::Z,
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
        ];
        // Outward normals are −x, −y, −z at this corner.
        let tris = vec![
            [0, 2, 4],
            [0, 4, 1], // z = 0 face, normal −z
            [0, 3, 5],
            [0, 5, 2], // x = 0 face, normal −x
            [0, 1, 6],
            [0, 6, 3], // y = 0 face, normal −y
        ];
        let n = angle_weighted(&p, &tris);
        let expect = -Vec3::ONE.normalize();
        assert!((n[0] - expect).length() < 1e-6, "{}", n[0]);
    }

    #[test]
    fn flat_patch_gets_the_face_normal() {
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)];
        let n = angle_weighted(&p, &[[0, 1, 2], [1, 3, 2]]);
        for v in n {
            assert!((v - Vec3::Z).length() < 1e-6);
        }
    }

    #[test]
    fn unused_vertex_is_zero() {
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::splat(5.0)];
        assert_eq!(angle_weighted(&p, &[[0, 1, 2]])[3], Vec3::ZERO);
    }
}
