//! Surface file readers: STL (binary and ASCII, by `stl_io`), Wavefront OBJ (by `tobj`, polygons
//! fanned into triangles, every object of the file together) and PLY (ASCII, binary little and
//! big endian: the `vertex` element's `x y z` and the `face` element's index list; other
//! elements and properties are skipped).
//!
//! Every count a file declares is checked against the bytes it has before anything is
//! allocated by it.

use super::mesh::MeshFileError;
use crate::surface::Surface;
use nalgebra::Vector3;
use std::path::Path;

/// Largest surface file read [bytes].
pub const MAX_SURFACE_BYTES: u64 = 1 << 30;

/// True when `path` names a surface format (`.stl`, `.obj`, `.ply`, any case).
pub fn is_surface_file(path: &Path) -> bool {
    matches!(
        path.extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("stl" | "obj" | "ply")
    )
}

/// Loads a `.stl`, `.obj` or `.ply` surface.
pub fn load_surface(path: &Path) -> Result<Surface, MeshFileError> {
    let content = |message: String| MeshFileError::Content {
        path: path.to_path_buf(),
        message,
    };
    let io = |source| MeshFileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(content("not a regular file".into()));
    }
    if meta.len() > MAX_SURFACE_BYTES {
        return Err(content(format!(
            "{} bytes, more than the {MAX_SURFACE_BYTES} read",
            meta.len()
        )));
    }
    let bytes = std::fs::read(path).map_err(io)?;
    parse_surface(&bytes, path)
}

/// Reads the surface in `bytes`, in the format `path`'s extension names (`path` names it in
/// errors).
pub fn parse_surface(bytes: &[u8], path: &Path) -> Result<Surface, MeshFileError> {
    let content = |message: String| MeshFileError::Content {
        path: path.to_path_buf(),
        message,
    };
    if bytes.is_empty() {
        return Err(content("the file is empty".into()));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let (vertices, triangles) = match ext.as_deref() {
        Some("stl") => read_stl(bytes).map_err(content)?,
        Some("obj") => read_obj(bytes).map_err(content)?,
        Some("ply") => read_ply(bytes).map_err(content)?,
        _ => {
            return Err(MeshFileError::UnknownFormat {
                path: path.to_path_buf(),
            });
        }
    };
    Surface::new(vertices, triangles).map_err(|e| content(e.to_string()))
}

type Parsed = (Vec<Vector3<f64>>, Vec<[usize; 3]>);

fn read_stl(bytes: &[u8]) -> Result<Parsed, String> {
    // A binary STL is an 80-byte header, a triangle count and 50 bytes per triangle; some begin
    // with "solid" like an ASCII one, so the size decides.
    let binary = bytes.len() >= 84 && {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        84 + 50 * n == bytes.len() as u64
    };
    if !binary && !bytes.starts_with(b"solid") {
        return Err(format!(
            "not an STL file: {} bytes, neither 84 + 50 per triangle (binary) nor text starting with 'solid'",
            bytes.len()
        ));
    }
    let mesh = if binary {
        // stl_io reads a file starting with "solid " as ASCII: blank that word of the header.
        let mut copy = bytes.to_vec();
        copy[..5].fill(b' ');
        let mut cursor = std::io::Cursor::new(copy.as_slice());
        stl_io::create_stl_reader(&mut cursor)
            .and_then(|mut r| r.as_indexed_triangles())
            .map_err(|e| format!("binary STL: {e}"))?
    } else {
        let mut cursor = std::io::Cursor::new(bytes);
        stl_io::read_stl(&mut cursor).map_err(|e| format!("ASCII STL: {e}"))?
    };
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64))
        .collect();
    let triangles = mesh.faces.iter().map(|f| f.vertices).collect();
    Ok((vertices, triangles))
}

fn read_obj(bytes: &[u8]) -> Result<Parsed, String> {
    let options = tobj::LoadOptions {
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let mut reader = std::io::BufReader::new(bytes);
    // Materials are not needed: every `mtllib` resolves to none.
    // tobj's index arithmetic is unchecked (a panic with overflow checks on, for an index near
    // i64::MIN): a panic is an error like any other.
    let loaded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        tobj::load_obj_buf(&mut reader, &options, |_| Ok(Default::default()))
    }))
    .map_err(|_| "OBJ: an index is out of any range".to_string())?;
    let (models, _) = loaded.map_err(|e| format!("OBJ: {e}"))?;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for m in &models {
        let base = vertices.len();
        let p = &m.mesh.positions;
        vertices.extend(p.chunks_exact(3).map(|c| Vector3::new(c[0], c[1], c[2])));
        for t in m.mesh.indices.chunks_exact(3) {
            triangles.push([base + t[0] as usize, base + t[1] as usize, base + t[2] as usize]);
        }
    }
    if triangles.is_empty() {
        return Err("OBJ: no triangles (no 'f' line with 3 or more vertices)".into());
    }
    Ok((vertices, triangles))
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
}

#[derive(Debug)]
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

#[derive(Clone, Copy, PartialEq)]
enum Format {
    Ascii,
    Little,
    Big,
}

/// Reads values of a PLY body, ASCII or binary, bounds-checked.
struct Body<'a> {
    bytes: &'a [u8],
    at: usize,
    format: Format,
    /// ASCII: the current line's remaining tokens and the line number.
    tokens: std::vec::IntoIter<&'a str>,
    line: usize,
}

impl<'a> Body<'a> {
    fn value(&mut self, ty: Scalar) -> Result<f64, String> {
        if self.format == Format::Ascii {
            loop {
                if let Some(t) = self.tokens.next() {
                    return t
                        .parse::<f64>()
                        .map_err(|_| format!("PLY line {}: '{t}' is not a number", self.line));
                }
                if self.at >= self.bytes.len() {
                    return Err("PLY: the body ends before every element was read".into());
                }
                let end = self.bytes[self.at..]
                    .iter()
                    .position(|&b| b == b'\n')
                    .map_or(self.bytes.len(), |p| self.at + p);
                let text = std::str::from_utf8(&self.bytes[self.at..end])
                    .map_err(|_| format!("PLY line {}: not text", self.line + 1))?;
                self.tokens = text.split_whitespace().collect::<Vec<_>>().into_iter();
                self.at = end + 1;
                self.line += 1;
            }
        }
        let n = ty.size();
        let b = self
            .bytes
            .get(self.at..self.at + n)
            .ok_or("PLY: the body ends before every element was read")?;
        self.at += n;
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(b);
        if self.format == Format::Big {
            a[..n].reverse();
        }
        Ok(match ty {
            Scalar::I8 => a[0] as i8 as f64,
            Scalar::U8 => a[0] as f64,
            Scalar::I16 => i16::from_le_bytes([a[0], a[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([a[0], a[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(a),
        })
    }

    fn index(&mut self, ty: Scalar) -> Result<usize, String> {
        let v = self.value(ty)?;
        if v.fract() != 0.0 || v < 0.0 || v > u32::MAX as f64 {
            return Err(format!("PLY: face index {v} is not a vertex index"));
        }
        Ok(v as usize)
    }
}

/// Most vertices in one PLY face (a polygon is fanned into triangles).
const MAX_FACE_VERTICES: usize = 1024;

fn read_ply(bytes: &[u8]) -> Result<Parsed, String> {
    let end = b"end_header";
    let header_end = bytes
        .windows(end.len())
        .position(|w| w == end)
        .ok_or("not a PLY file: no 'end_header'")?;
    let header = std::str::from_utf8(&bytes[..header_end]).map_err(|_| "PLY: the header is not text")?;
    let mut body_at = header_end + end.len();
    // The body starts after the header's line end (\n or \r\n).
    if bytes.get(body_at) == Some(&b'\r') {
        body_at += 1;
    }
    if bytes.get(body_at) == Some(&b'\n') {
        body_at += 1;
    }
    let mut lines = header.lines().map(str::trim).enumerate();
    if lines.next().map(|(_, l)| l) != Some("ply") {
        return Err("not a PLY file: it does not start with 'ply'".into());
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for (n, line) in lines {
        let line_no = n + 1;
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, "1.0"] => {
                format = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::Little,
                    "binary_big_endian" => Format::Big,
                    other => return Err(format!("PLY line {line_no}: unknown format '{other}'")),
                })
            }
            ["element", name, count] => {
                let count: usize = count
                    .parse()
                    .map_err(|_| format!("PLY line {line_no}: element count '{count}' is not a count"))?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            ["property", "list", count_ty, item_ty, name] => {
                let e = elements
                    .last_mut()
                    .ok_or(format!("PLY line {line_no}: a property before any element"))?;
                let (c, i) = (Scalar::parse(count_ty), Scalar::parse(item_ty));
                match (c, i) {
                    (Some(c), Some(i)) => e.properties.push(Property::List(name.to_string(), c, i)),
                    _ => return Err(format!("PLY line {line_no}: unknown list type in '{line}'")),
                }
            }
            ["property", ty, name] => {
                let e = elements
                    .last_mut()
                    .ok_or(format!("PLY line {line_no}: a property before any element"))?;
                let ty = Scalar::parse(ty).ok_or(format!("PLY line {line_no}: unknown type '{ty}'"))?;
                e.properties.push(Property::Scalar(name.to_string(), ty));
            }
            _ => return Err(format!("PLY line {line_no}: cannot read '{line}'")),
        }
    }
    let format = format.ok_or("PLY: no 'format' line")?;
    let remaining = bytes.len() - body_at;
    // Each element takes at least one byte per property (binary) or two (ASCII: a digit and a
    // separator), so a count larger than the body allows is refused before allocating.
    for e in &elements {
        let min = e.properties.len().max(1) * if format == Format::Ascii { 2 } else { 1 };
        if e.count.saturating_mul(min) > remaining {
            return Err(format!(
                "PLY: {} {} elements do not fit in the {remaining} bytes of the body",
                e.count, e.name
            ));
        }
    }
    let mut body = Body {
        bytes,
        at: body_at,
        format,
        tokens: Vec::new().into_iter(),
        line: header.lines().count() + 1,
    };
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for e in &elements {
        let is_vertex = e.name == "vertex";
        let is_face = e.name == "face";
        let xyz: Vec<Option<usize>> = e
            .properties
            .iter()
            .map(|p| match p {
                Property::Scalar(n, _) if is_vertex => ["x", "y", "z"].iter().position(|a| a == n),
                _ => None,
            })
            .collect();
        if is_vertex && (0..3).any(|a| !xyz.contains(&Some(a))) {
            return Err("PLY: the vertex element lacks x, y or z".into());
        }
        for _ in 0..e.count {
            let mut p = Vector3::zeros();
            for (k, prop) in e.properties.iter().enumerate() {
                match prop {
                    Property::Scalar(_, ty) => {
                        let v = body.value(*ty)?;
                        if let Some(a) = xyz[k] {
                            p[a] = v;
                        }
                    }
                    Property::List(name, count_ty, item_ty) => {
                        let count = body.index(*count_ty)?;
                        let indices = is_face && (name == "vertex_indices" || name == "vertex_index");
                        if indices && !(3..=MAX_FACE_VERTICES).contains(&count) {
                            return Err(format!(
                                "PLY: a face of {count} vertices (3 to {MAX_FACE_VERTICES} read)"
                            ));
                        }
                        let mut face = Vec::with_capacity(if indices { count } else { 0 });
                        for _ in 0..count {
                            if indices {
                                face.push(body.index(*item_ty)?);
                            } else {
                                body.value(*item_ty)?;
                            }
                        }
                        for k in 1..face.len().saturating_sub(1) {
                            triangles.push([face[0], face[k], face[k + 1]]);
                        }
                    }
                }
            }
            if is_vertex {
                vertices.push(p);
            }
        }
    }
    Ok((vertices, triangles))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_and_binary_ply_give_the_same_triangle() {
        let ascii = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        let (v, t) = read_ply(ascii).unwrap();
        let mut binary = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\n\
property double z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n"
            .to_vec();
        for p in &v {
            for c in p.iter() {
                binary.extend(c.to_be_bytes());
            }
        }
        binary.push(3);
        for i in [0u32, 1, 2] {
            binary.extend(i.to_be_bytes());
        }
        assert_eq!(read_ply(&binary).unwrap(), (v.clone(), t.clone()));
        assert_eq!(t, vec![[0, 1, 2]]);
        assert_eq!(v[1], Vector3::x());
    }

    #[test]
    fn bad_ply_files_are_refused_with_a_reason() {
        for (bytes, expect) in [
            (&b"ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\nend_header\n1\n"[..], "do not fit"),
            (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n", "lacks x, y or z"),
            (b"ply\nformat ascii 2.0\nend_header\n", "cannot read"),
            (b"solid\n", "no 'end_header'"),
            (
                b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2\n\n\n\n",
                "ends before",
            ),
            (
                b"ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n2 0 1\n",
                "a face of 2 vertices",
            ),
        ] {
            let e = read_ply(bytes).unwrap_err();
            assert!(e.contains(expect), "{e}");
        }
    }
}
