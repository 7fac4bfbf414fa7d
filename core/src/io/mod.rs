//! Readers of outside files: tet meshes (Gmsh, TetGen) and users' surfaces (STL, OBJ, PLY).

pub(crate) mod mesh;
pub(crate) mod surface;
