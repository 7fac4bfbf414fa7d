//! Mesh file readers: Gmsh `.msh` ASCII 2.2 and 4.1, TetGen `.node` / `.ele`.
//!
//! Only linear tets become elements (second-order tets keep their 4 corners); lower-dimensional
//! elements only contribute to physical groups. Nodes used by no tet are dropped, and the
//! remaining nodes are numbered in ascending file-id order.

use crate::mesh::{LoadedMesh, MeshError, TetMesh, signed_volume};
use nalgebra::Vector3;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum MeshFileError {
    #[error("cannot read {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}:{line}: expected {expected}, found {found:?}")]
    Syntax {
        path: PathBuf,
        line: usize,
        expected: String,
        found: String,
    },
    #[error("{path}: {message}")]
    Content { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Mesh { path: PathBuf, source: MeshError },
    #[error("{path}: unsupported mesh file extension (expected .msh or .node)")]
    UnknownFormat { path: PathBuf },
}

/// Loads a `.msh` (Gmsh) or `.node` (TetGen, with its `.ele` beside it) file.
pub fn load_mesh(path: &Path) -> Result<LoadedMesh, MeshFileError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("msh") => {
            let text = read(path)?;
            parse_gmsh(&text, path)
        }
        Some("node") => {
            let ele = path.with_extension("ele");
            parse_tetgen(&read(path)?, path, &read(&ele)?, &ele)
        }
        _ => Err(MeshFileError::UnknownFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// The text of the regular file `path` (a FIFO or device would block or never end).
fn read(path: &Path) -> Result<String, MeshFileError> {
    let io = |source| MeshFileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(MeshFileError::Content {
            path: path.to_path_buf(),
            message: "not a regular file".into(),
        });
    }
    std::fs::read_to_string(path).map_err(io)
}

/// A line cursor that knows its 1-based line number, for error messages.
struct Cursor<'a> {
    path: &'a Path,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    line: usize,
    skip_comments: bool,
}

impl<'a> Cursor<'a> {
    fn new(text: &'a str, path: &'a Path, skip_comments: bool) -> Self {
        Self {
            path,
            lines: text.lines().enumerate(),
            line: 0,
            skip_comments,
        }
    }

    fn err(&self, expected: impl Into<String>, found: impl Into<String>) -> MeshFileError {
        MeshFileError::Syntax {
            path: self.path.to_path_buf(),
            line: self.line,
            expected: expected.into(),
            found: found.into(),
        }
    }

    /// Next non-empty line (comments stripped for TetGen), or an error naming what was expected.
    fn next(&mut self, expected: &str) -> Result<&'a str, MeshFileError> {
        self.next_opt().ok_or_else(|| {
            self.line += 1;
            self.err(expected, "end of file")
        })
    }

    /// Next non-empty line, or `None` at the end of the text.
    fn next_opt(&mut self) -> Option<&'a str> {
        loop {
            let (i, l) = self.lines.next()?;
            self.line = i + 1;
            let l = if self.skip_comments {
                l.split('#').next().unwrap_or("")
            } else {
                l
            };
            let l = l.trim();
            if !l.is_empty() {
                return Some(l);
            }
        }
    }

    /// Parses every whitespace-separated token of `line` as `T`.
    fn numbers<T: std::str::FromStr>(&self, line: &str, expected: &str) -> Result<Vec<T>, MeshFileError> {
        line.split_whitespace()
            .map(|t| t.parse::<T>().map_err(|_| self.err(expected, line)))
            .collect()
    }

    fn numbers_min<T: std::str::FromStr>(&self, line: &str, n: usize, expected: &str) -> Result<Vec<T>, MeshFileError> {
        let v = self.numbers(line, expected)?;
        if v.len() < n {
            return Err(self.err(expected, line));
        }
        Ok(v)
    }

    fn expect(&mut self, tag: &str) -> Result<(), MeshFileError> {
        let l = self.next(tag)?;
        if l != tag {
            return Err(self.err(tag, l));
        }
        Ok(())
    }

    fn count(&mut self, what: &str) -> Result<usize, MeshFileError> {
        let l = self.next(what)?;
        let v: Vec<usize> = self.numbers_min(l, 1, what)?;
        Ok(v[0])
    }
}

/// Raw contents before compaction: node id → position, tets as node ids, groups of node ids.
#[derive(Default)]
struct RawMesh {
    nodes: HashMap<u64, Vector3<f64>>,
    tets: Vec<[u64; 4]>,
    groups: BTreeMap<String, BTreeSet<u64>>,
}

impl RawMesh {
    /// Adds node `id` read at the cursor's line; an id given twice is an error there (it
    /// would silently move the first node).
    fn add_node(&mut self, c: &Cursor, id: u64, p: Vector3<f64>, what: &str) -> Result<(), MeshFileError> {
        if self.nodes.insert(id, p).is_some() {
            return Err(c.err(format!("a {what} id not used before"), format!("{what} {id} again")));
        }
        Ok(())
    }

    fn into_loaded(self, path: &Path) -> Result<LoadedMesh, MeshFileError> {
        let content = |message: String| MeshFileError::Content {
            path: path.to_path_buf(),
            message,
        };
        if self.tets.is_empty() {
            return Err(content("no tetrahedra in the file".into()));
        }
        let mut used: Vec<u64> = self.tets.iter().flatten().copied().collect();
        used.sort_unstable();
        used.dedup();
        let mut index = HashMap::with_capacity(used.len());
        let mut vertices = Vec::with_capacity(used.len());
        for (i, id) in used.iter().enumerate() {
            let p = self
                .nodes
                .get(id)
                .ok_or_else(|| content(format!("a tet refers to node {id}, which is not in the node list")))?;
            index.insert(*id, i);
            vertices.push(*p);
        }
        let tets = self.tets.iter().map(|t| t.map(|id| index[&id])).collect();
        let mesh = TetMesh::new(vertices, tets).map_err(|source| MeshFileError::Mesh {
            path: path.to_path_buf(),
            source,
        })?;
        let groups = self
            .groups
            .into_iter()
            .map(|(name, ids)| {
                (
                    name,
                    ids.iter().filter_map(|id| index.get(id).copied()).collect::<Vec<_>>(),
                )
            })
            .map(|(name, mut v)| {
                v.sort_unstable();
                (name, v)
            })
            .collect();
        Ok(LoadedMesh { mesh, groups })
    }
}

/// Parses a Gmsh ASCII mesh, version 2.2 or 4.1 (read from `$MeshFormat`).
pub fn parse_gmsh(text: &str, path: &Path) -> Result<LoadedMesh, MeshFileError> {
    let mut c = Cursor::new(text, path, false);
    let mut version = None;
    let mut names: HashMap<(i32, i32), String> = HashMap::new();
    let mut entity_phys: HashMap<(i32, i32), Vec<i32>> = HashMap::new();
    let mut raw = RawMesh::default();
    // Elements as (physical keys (dim, tag), node ids), resolved after all sections are read.
    type Grouped = Vec<(Vec<(i32, i32)>, Vec<u64>)>;
    let mut grouped: Grouped = Vec::new();
    while let Some(l) = c.next_opt() {
        match l {
            "$MeshFormat" => {
                let l = c.next("version line \"<version> <file-type> <data-size>\"")?;
                let t: Vec<&str> = l.split_whitespace().collect();
                if t.len() < 3 {
                    return Err(c.err("version line \"<version> <file-type> <data-size>\"", l));
                }
                if t[1] != "0" {
                    return Err(c.err(
                        "file-type 0 (ASCII); binary .msh is not supported, save the mesh as ASCII",
                        l,
                    ));
                }
                version = Some(match t[0] {
                    "2.2" | "2.1" | "2" => 2,
                    "4.1" => 4,
                    _ => return Err(c.err("format version 2.2 or 4.1", t[0])),
                });
                c.expect("$EndMeshFormat")?;
            }
            "$PhysicalNames" => {
                let n = c.count("number of physical names")?;
                for _ in 0..n {
                    let l = c.next("physical name \"<dim> <tag> \\\"name\\\"\"")?;
                    let (head, name) = l
                        .split_once('"')
                        .ok_or_else(|| c.err("physical name in double quotes", l))?;
                    let name = name
                        .trim_end()
                        .strip_suffix('"')
                        .ok_or_else(|| c.err("closing double quote", l))?;
                    let nums: Vec<i32> = c.numbers_min(head, 2, "<dim> <tag> before the name")?;
                    names.insert((nums[0], nums[1]), name.to_string());
                }
                c.expect("$EndPhysicalNames")?;
            }
            "$Entities" => {
                let l = c.next("entity counts")?;
                let counts: Vec<usize> = c.numbers_min(l, 4, "4 entity counts (points curves surfaces volumes)")?;
                for (dim, &n) in counts.iter().take(4).enumerate() {
                    for _ in 0..n {
                        let l = c.next("entity line")?;
                        let v: Vec<f64> = c.numbers(l, "numeric entity line")?;
                        let first_phys = if dim == 0 { 4 } else { 7 };
                        if v.len() <= first_phys {
                            return Err(c.err("entity tag, coordinates/bounding box and physical tag count", l));
                        }
                        let np = v[first_phys] as usize;
                        if v.len() < first_phys + 1 + np {
                            return Err(c.err(format!("{np} physical tags"), l));
                        }
                        let phys = v[first_phys + 1..first_phys + 1 + np]
                            .iter()
                            .map(|&p| p as i32)
                            .collect();
                        entity_phys.insert((dim as i32, v[0] as i32), phys);
                    }
                }
                c.expect("$EndEntities")?;
            }
            "$Nodes" => match version {
                Some(2) => {
                    let n = c.count("number of nodes")?;
                    for _ in 0..n {
                        let l = c.next("node line \"<id> <x> <y> <z>\"")?;
                        let v: Vec<f64> = c.numbers_min(l, 4, "node line \"<id> <x> <y> <z>\"")?;
                        raw.add_node(&c, v[0] as u64, Vector3::new(v[1], v[2], v[3]), "node")?;
                    }
                    c.expect("$EndNodes")?;
                }
                Some(_) => {
                    let l = c.next("node section header")?;
                    let h: Vec<usize> = c.numbers_min(l, 4, "\"<numEntityBlocks> <numNodes> <minTag> <maxTag>\"")?;
                    for _ in 0..h[0] {
                        let l = c.next("node block header")?;
                        let b: Vec<i64> = c.numbers_min(l, 4, "\"<entityDim> <entityTag> <parametric> <numNodes>\"")?;
                        let count = b[3] as usize;
                        // The count is the file's word: reserve no more than a file could hold.
                        let mut tags = Vec::with_capacity(count.min(1 << 20));
                        for _ in 0..count {
                            let l = c.next("node tag")?;
                            tags.push(c.numbers_min::<u64>(l, 1, "node tag")?[0]);
                        }
                        for tag in tags {
                            let l = c.next("node coordinates \"<x> <y> <z>\"")?;
                            let v: Vec<f64> = c.numbers_min(l, 3, "node coordinates \"<x> <y> <z>\"")?;
                            raw.add_node(&c, tag, Vector3::new(v[0], v[1], v[2]), "node")?;
                        }
                    }
                    c.expect("$EndNodes")?;
                }
                None => return Err(c.err("$MeshFormat before $Nodes", l)),
            },
            "$Elements" => match version {
                Some(2) => {
                    let n = c.count("number of elements")?;
                    for _ in 0..n {
                        let l = c.next("element line \"<id> <type> <ntags> <tags…> <nodes…>\"")?;
                        let v: Vec<i64> =
                            c.numbers_min(l, 4, "element line \"<id> <type> <ntags> <tags…> <nodes…>\"")?;
                        let (ty, ntags) = (v[1], v[2] as usize);
                        if v.len() < 3 + ntags + 1 {
                            return Err(c.err(format!("{ntags} tags and the element's nodes"), l));
                        }
                        let nodes: Vec<u64> = v[3 + ntags..].iter().map(|&x| x as u64).collect();
                        let dim = push_element(&c, l, ty, &nodes, &mut raw)?;
                        if ntags >= 1 && v[3] != 0 {
                            grouped.push((vec![(dim, v[3] as i32)], nodes));
                        }
                    }
                    c.expect("$EndElements")?;
                }
                Some(_) => {
                    let l = c.next("element section header")?;
                    let h: Vec<usize> = c.numbers_min(l, 4, "\"<numEntityBlocks> <numElements> <minTag> <maxTag>\"")?;
                    for _ in 0..h[0] {
                        let l = c.next("element block header")?;
                        let b: Vec<i64> =
                            c.numbers_min(l, 4, "\"<entityDim> <entityTag> <elementType> <numElements>\"")?;
                        let (dim, etag, ty) = (b[0] as i32, b[1] as i32, b[2]);
                        let phys: Vec<(i32, i32)> = entity_phys
                            .get(&(dim, etag))
                            .map(|p| p.iter().map(|&t| (dim, t.abs())).collect())
                            .unwrap_or_default();
                        for _ in 0..b[3] {
                            let l = c.next("element line \"<tag> <nodes…>\"")?;
                            let v: Vec<u64> = c.numbers_min(l, 2, "element line \"<tag> <nodes…>\"")?;
                            push_element(&c, l, ty, &v[1..], &mut raw)?;
                            if !phys.is_empty() {
                                grouped.push((phys.clone(), v[1..].to_vec()));
                            }
                        }
                    }
                    c.expect("$EndElements")?;
                }
                None => return Err(c.err("$MeshFormat before $Elements", l)),
            },
            s if s.starts_with("$End") => return Err(c.err("a section start", s)),
            s if s.starts_with('$') => {
                // Sections we do not use ($Periodic, $NodeData, …): skip to their end.
                let end = format!("$End{}", &s[1..]);
                loop {
                    let l = c.next(&end)?;
                    if l == end {
                        break;
                    }
                }
            }
            other => return Err(c.err("a section start such as $Nodes", other)),
        }
    }
    if version.is_none() {
        return Err(MeshFileError::Content {
            path: path.to_path_buf(),
            message: "no $MeshFormat section: not a Gmsh mesh".into(),
        });
    }
    for (keys, nodes) in grouped {
        for key in keys {
            let name = names.get(&key).cloned().unwrap_or_else(|| key.1.to_string());
            raw.groups.entry(name).or_default().extend(nodes.iter().copied());
        }
    }
    raw.into_loaded(path)
}

/// A Gmsh element type: its dimension, its number of nodes and its name (the types of the
/// Gmsh file format reference, `MSH` 2.2 and 4.1).
fn gmsh_element(ty: i64) -> Option<(i32, usize, &'static str)> {
    Some(match ty {
        15 => (0, 1, "point"),
        1 => (1, 2, "2-node line"),
        8 => (1, 3, "3-node line"),
        26 => (1, 4, "4-node line"),
        27 => (1, 5, "5-node line"),
        28 => (1, 6, "6-node line"),
        2 => (2, 3, "3-node triangle"),
        9 => (2, 6, "6-node triangle"),
        20 => (2, 9, "9-node triangle"),
        21 => (2, 10, "10-node triangle"),
        22 => (2, 12, "12-node triangle"),
        23 => (2, 15, "15-node triangle"),
        24 => (2, 15, "15-node incomplete triangle"),
        25 => (2, 21, "21-node triangle"),
        3 => (2, 4, "4-node quadrangle"),
        10 => (2, 9, "9-node quadrangle"),
        16 => (2, 8, "8-node quadrangle"),
        4 => (3, 4, "4-node tetrahedron"),
        11 => (3, 10, "10-node tetrahedron"),
        29 => (3, 20, "20-node tetrahedron"),
        30 => (3, 35, "35-node tetrahedron"),
        31 => (3, 56, "56-node tetrahedron"),
        5 => (3, 8, "8-node hexahedron"),
        12 => (3, 27, "27-node hexahedron"),
        17 => (3, 20, "20-node hexahedron"),
        92 => (3, 64, "64-node hexahedron"),
        93 => (3, 125, "125-node hexahedron"),
        6 => (3, 6, "6-node prism"),
        13 => (3, 18, "18-node prism"),
        18 => (3, 15, "15-node prism"),
        7 => (3, 5, "5-node pyramid"),
        14 => (3, 14, "14-node pyramid"),
        19 => (3, 13, "13-node pyramid"),
        _ => return None,
    })
}

/// Checks one element and keeps it if it is a tetrahedron (its 4 corners; higher-order nodes are
/// dropped). Points, lines and surface elements are kept only for their physical groups; another
/// volume element or an unknown type is an error, as is a node count the type does not have.
/// Returns the element's dimension.
fn push_element(c: &Cursor, line: &str, ty: i64, nodes: &[u64], raw: &mut RawMesh) -> Result<i32, MeshFileError> {
    let Some((dim, count, name)) = gmsh_element(ty) else {
        return Err(c.err(
            "a Gmsh element type (1-31, 92 or 93)",
            format!("element type {ty}: {line}"),
        ));
    };
    if nodes.len() != count {
        return Err(c.err(
            format!("{count} nodes for a {name} (element type {ty})"),
            format!("{} nodes: {line}", nodes.len()),
        ));
    }
    if dim == 3 {
        if !name.ends_with("tetrahedron") {
            return Err(c.err(
                "tetrahedra only (mesh the volume with tetrahedra, e.g. `gmsh -3` with its default algorithm)",
                format!("a {name} (element type {ty})"),
            ));
        }
        raw.tets.push([nodes[0], nodes[1], nodes[2], nodes[3]]);
    }
    Ok(dim)
}

/// Parses TetGen `.node` and `.ele` text. TetGen lists tets in either orientation depending on
/// its version and switches; if most tets have negative volume in ductile's convention, every
/// tet is flipped (mixed orientation is still reported as an inverted tet).
pub fn parse_tetgen(
    node_text: &str,
    node_path: &Path,
    ele_text: &str,
    ele_path: &Path,
) -> Result<LoadedMesh, MeshFileError> {
    let mut c = Cursor::new(node_text, node_path, true);
    let l = c.next("header \"<#points> <dim> <#attributes> <boundary markers 0/1>\"")?;
    let h: Vec<usize> = c.numbers_min(l, 2, "header \"<#points> <dim> <#attributes> <boundary markers 0/1>\"")?;
    if h[1] != 3 {
        return Err(c.err("dimension 3", h[1].to_string()));
    }
    let mut raw = RawMesh::default();
    for _ in 0..h[0] {
        let l = c.next("point line \"<index> <x> <y> <z>\"")?;
        let v: Vec<f64> = c.numbers_min(l, 4, "point line \"<index> <x> <y> <z>\"")?;
        if v[0] < 0.0 || v[0].fract() != 0.0 {
            return Err(c.err("a non-negative integer point index", l));
        }
        raw.add_node(&c, v[0] as u64, Vector3::new(v[1], v[2], v[3]), "point")?;
    }
    let mut c = Cursor::new(ele_text, ele_path, true);
    let l = c.next("header \"<#tets> <nodes per tet> <#attributes>\"")?;
    let h: Vec<usize> = c.numbers_min(l, 2, "header \"<#tets> <nodes per tet> <#attributes>\"")?;
    if h[1] != 4 && h[1] != 10 {
        return Err(c.err("4 or 10 nodes per tet", h[1].to_string()));
    }
    for _ in 0..h[0] {
        let l = c.next("tet line \"<index> <n1> <n2> <n3> <n4>\"")?;
        let v: Vec<f64> = c.numbers_min(
            l,
            1 + h[1],
            &format!("tet line with an index and {} node indices", h[1]),
        )?;
        if v[1..5].iter().any(|x| *x < 0.0 || x.fract() != 0.0) {
            return Err(c.err("non-negative integer node indices", l));
        }
        raw.tets.push([v[1] as u64, v[2] as u64, v[3] as u64, v[4] as u64]);
    }
    let negative = raw
        .tets
        .iter()
        .filter(|t| {
            let p: Vec<Vector3<f64>> = t.iter().filter_map(|id| raw.nodes.get(id).copied()).collect();
            p.len() == 4 && signed_volume(&p[0], &p[1], &p[2], &p[3]) < 0.0
        })
        .count();
    if 2 * negative > raw.tets.len() {
        for t in &mut raw.tets {
            t.swap(1, 2);
        }
    }
    raw.into_loaded(node_path)
}
