//! Wavefront OBJ files, through `tobj`.
//!
//! Polygons are triangulated; every object and group in the file becomes
//! part of one mesh; materials (MTL files) are ignored, since the scene
//! assigns them. Vertex normals are used when every vertex has one. Bad
//! input is an error, never a panic.

use glam::Vec3;

use super::TriangleMesh;

/// An OBJ file that cannot be used as a mesh.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MeshError {
    #[error("malformed OBJ: {0}")]
    Malformed(tobj::LoadError),
    #[error("vertex {vertex} has a coordinate that is not a finite number")]
    NonFiniteVertex { vertex: usize },
    #[error("normal {normal} has a coordinate that is not a finite number")]
    NonFiniteNormal { normal: usize },
    #[error("face corner refers to vertex {index}, but the file has {count} vertices")]
    IndexOutOfRange { index: u32, count: usize },
    #[error("has no triangles with any area")]
    Empty,
}

/// Parses OBJ text into a mesh.
pub fn parse_obj(bytes: &[u8]) -> Result<TriangleMesh, MeshError> {
    read_obj(&mut &bytes[..])
}

/// Reads OBJ text into a mesh as it comes, so that a file need not be in
/// memory whole (the coordinator checks uploads from its spool file).
pub fn read_obj(reader: &mut impl std::io::BufRead) -> Result<TriangleMesh, MeshError> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _materials) =
        tobj::load_obj_buf(reader, &options, |_| Ok((Vec::new(), Default::default())))
            .map_err(MeshError::Malformed)?;

    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut all_have_normals = true;
    let mut triangles = Vec::new();
    for model in &models {
        let m = &model.mesh;
        let base = positions.len();
        let count = m.positions.len() / 3;
        for (i, p) in m.positions.chunks_exact(3).enumerate() {
            let v = Vec3::new(p[0], p[1], p[2]);
            if !v.is_finite() {
                return Err(MeshError::NonFiniteVertex {
                    vertex: base + i + 1,
                });
            }
            positions.push(v);
        }
        if m.normals.len() == m.positions.len() {
            for (i, n) in m.normals.chunks_exact(3).enumerate() {
                let v = Vec3::new(n[0], n[1], n[2]);
                if !v.is_finite() {
                    return Err(MeshError::NonFiniteNormal {
                        normal: base + i + 1,
                    });
                }
                normals.push(v);
            }
        } else {
            all_have_normals = false;
        }
        for tri in m.indices.chunks_exact(3) {
            let mut t = [0u32; 3];
            for (k, &index) in tri.iter().enumerate() {
                if index as usize >= count {
                    return Err(MeshError::IndexOutOfRange {
                        index: index + 1,
                        count,
                    });
                }
                t[k] = (base as u32) + index;
            }
            triangles.push(t);
        }
    }
    let mesh = TriangleMesh::new(positions, all_have_normals.then_some(normals), triangles);
    if mesh.triangle_count() == 0 {
        return Err(MeshError::Empty);
    }
    Ok(mesh)
}
