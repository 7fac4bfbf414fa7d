//! The points of a COLLADA (`.dae`) file, for the convex hull of a URDF collision mesh: the
//! `POSITION` sources of its meshes, placed by the visual scene's node transforms wherever a
//! geometry is instanced (as is, where it is not), scaled by `<unit meter>` and turned from
//! `Y_UP` to ROS's z up (+90° about x), as URDF loaders read it. A hull needs no faces, so
//! none are read.
//!
//! Read with `roxmltree` (bounded nodes, no DTD); every count is checked before anything is
//! allocated by it. `mesh-loader`'s reader was not used: on a damaged file it can panic (an
//! index out of range) or abort (a `reserve` of a count the file states).

use nalgebra::{Matrix4, Point3, Rotation3, Unit, Vector3};
use std::collections::HashMap;

/// Most points read from one file.
pub const MAX_POINTS: usize = 3_000_000;
/// Most XML nodes of one file.
const MAX_NODES: u32 = 4_000_000;
/// Deepest node hierarchy followed.
const MAX_DEPTH: usize = 64;

fn floats(text: &str, max: usize, what: &str) -> Result<Vec<f64>, String> {
    let mut out = Vec::new();
    for tok in text.split_ascii_whitespace() {
        if out.len() >= max {
            return Err(format!("{what}: more than {max} numbers"));
        }
        let x: f64 = tok.parse().map_err(|_| format!("{what}: '{tok}' is not a number"))?;
        if !x.is_finite() {
            return Err(format!("{what}: {x} is not finite"));
        }
        out.push(x);
    }
    Ok(out)
}

/// A node's own transform: its `<matrix>`, `<translate>`, `<rotate>` and `<scale>` children
/// in order.
fn node_transform(node: roxmltree::Node) -> Result<Matrix4<f64>, String> {
    let mut m = Matrix4::identity();
    for c in node.children().filter(|c| c.is_element()) {
        let text = c.text().unwrap_or("");
        let v = |n: usize| -> Result<Vec<f64>, String> {
            let v = floats(text, n, &format!("<{}>", c.tag_name().name()))?;
            if v.len() == n {
                Ok(v)
            } else {
                Err(format!("<{}> has {} numbers, not {n}", c.tag_name().name(), v.len()))
            }
        };
        let t = match c.tag_name().name() {
            "matrix" => Matrix4::from_row_slice(&v(16)?),
            "translate" => {
                let v = v(3)?;
                Matrix4::new_translation(&Vector3::new(v[0], v[1], v[2]))
            }
            "rotate" => {
                let v = v(4)?;
                let axis = Unit::try_new(Vector3::new(v[0], v[1], v[2]), 1e-12).ok_or("<rotate> about a zero axis")?;
                Rotation3::from_axis_angle(&axis, v[3].to_radians()).to_homogeneous()
            }
            "scale" => {
                let v = v(3)?;
                Matrix4::new_nonuniform_scaling(&Vector3::new(v[0], v[1], v[2]))
            }
            "lookat" | "skew" => return Err(format!("<{}> node transforms are not read", c.tag_name().name())),
            _ => continue,
        };
        m *= t;
    }
    Ok(m)
}

/// The points of the COLLADA document `text`, in metres, z up.
pub fn points(text: &str) -> Result<Vec<Vector3<f64>>, String> {
    let options = roxmltree::ParsingOptions {
        allow_dtd: false,
        nodes_limit: MAX_NODES,
        ..Default::default()
    };
    let doc =
        roxmltree::Document::parse_with_options(text, options).map_err(|e| format!("not well-formed XML: {e}"))?;
    let root = doc.root_element();
    if root.tag_name().name() != "COLLADA" {
        return Err(format!(
            "the root element is <{}>, not <COLLADA>",
            root.tag_name().name()
        ));
    }
    let asset = root.children().find(|n| n.has_tag_name("asset"));
    let unit = match asset.and_then(|a| a.children().find(|n| n.has_tag_name("unit"))) {
        Some(u) => match u.attribute("meter") {
            Some(m) => m
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|m| m.is_finite() && *m > 0.0 && *m <= 1e4)
                .ok_or_else(|| format!("<unit meter=\"{m}\"> is not a length in (0, 1e4]"))?,
            None => 1.0,
        },
        None => 1.0,
    };
    let up = asset
        .and_then(|a| a.children().find(|n| n.has_tag_name("up_axis")))
        .and_then(|n| n.text())
        .map_or("Y_UP", str::trim);
    let turn = match up {
        "Z_UP" => Matrix4::identity(),
        // ROS's convention for Y_UP files: +90° about x, so their y is z.
        "Y_UP" => Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2).to_homogeneous(),
        other => return Err(format!("<up_axis>{other}</up_axis> is not read (Y_UP and Z_UP are)")),
    };
    // Each geometry's points, by id.
    let by_id: HashMap<&str, roxmltree::Node> = doc
        .descendants()
        .filter_map(|n| n.attribute("id").map(|id| (id, n)))
        .collect();
    let mut geometry_points: Vec<(&str, Vec<Vector3<f64>>)> = Vec::new();
    let mut total = 0usize;
    for g in doc.descendants().filter(|n| n.has_tag_name("geometry")) {
        let id = g.attribute("id").unwrap_or("");
        let mut pts = Vec::new();
        for mesh in g.children().filter(|n| n.has_tag_name("mesh")) {
            let Some(vertices) = mesh.children().find(|n| n.has_tag_name("vertices")) else {
                continue;
            };
            let Some(input) = vertices
                .children()
                .find(|n| n.has_tag_name("input") && n.attribute("semantic") == Some("POSITION"))
            else {
                continue;
            };
            let source_id = input.attribute("source").unwrap_or("").trim_start_matches('#');
            let source = by_id
                .get(source_id)
                .ok_or_else(|| format!("geometry '{id}': no source '{source_id}'"))?;
            let array = source
                .children()
                .find(|n| n.has_tag_name("float_array"))
                .ok_or_else(|| format!("geometry '{id}': source '{source_id}' has no <float_array>"))?;
            let stride = source
                .descendants()
                .find(|n| n.has_tag_name("accessor"))
                .and_then(|a| a.attribute("stride"))
                .map_or(Ok(3), |s| {
                    s.trim()
                        .parse::<usize>()
                        .map_err(|_| format!("geometry '{id}': stride '{s}'"))
                })?;
            if !(3..=16).contains(&stride) {
                return Err(format!(
                    "geometry '{id}': positions of stride {stride} (3 to 16 are read)"
                ));
            }
            let room = 16 * MAX_POINTS.saturating_sub(total);
            let v = floats(array.text().unwrap_or(""), room, &format!("geometry '{id}'"))?;
            let before = pts.len();
            for p in v.chunks_exact(stride) {
                pts.push(Vector3::new(p[0], p[1], p[2]));
            }
            total += pts.len() - before;
            if total > MAX_POINTS {
                return Err(format!("more than {MAX_POINTS} points"));
            }
        }
        if !pts.is_empty() {
            geometry_points.push((id, pts));
        }
    }
    if geometry_points.is_empty() {
        return Err("no mesh positions".into());
    }
    // Where each geometry is instanced in the visual scene: the node transforms down to it.
    let mut placed: HashMap<&str, Vec<Matrix4<f64>>> = HashMap::new();
    for scene in doc.descendants().filter(|n| n.has_tag_name("visual_scene")) {
        let mut stack: Vec<(roxmltree::Node, Matrix4<f64>, usize)> = scene
            .children()
            .filter(|n| n.has_tag_name("node"))
            .map(|n| (n, Matrix4::identity(), 1))
            .collect();
        while let Some((node, parent, depth)) = stack.pop() {
            if depth > MAX_DEPTH {
                return Err(format!("nodes nested more than {MAX_DEPTH} deep"));
            }
            let m = parent * node_transform(node)?;
            for c in node.children().filter(|c| c.is_element()) {
                match c.tag_name().name() {
                    "instance_geometry" => {
                        let url = c.attribute("url").unwrap_or("").trim_start_matches('#');
                        let v = placed.entry(url).or_default();
                        if v.len() < 4096 {
                            v.push(m);
                        }
                    }
                    "node" => stack.push((c, m, depth + 1)),
                    _ => {}
                }
            }
        }
    }
    let mut out = Vec::with_capacity(total);
    let scale = Matrix4::new_scaling(unit);
    for (id, pts) in &geometry_points {
        let at = placed.get(id).cloned().unwrap_or_else(|| vec![Matrix4::identity()]);
        for m in at {
            if out.len() + pts.len() > MAX_POINTS {
                return Err(format!("more than {MAX_POINTS} points placed"));
            }
            let m = turn * scale * m;
            out.extend(pts.iter().map(|p| m.transform_point(&Point3::from(*p)).coords));
        }
    }
    if let Some(p) = out.iter().find(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(format!("a placed point is not finite: {p:?}"));
    }
    Ok(out)
}

/// A small COLLADA file (for tests and the fault suite): a unit cube in millimetres, Y_UP,
/// instanced by a node moved 2 m along x.
pub const EXAMPLE_CUBE: &str = r##"<?xml version="1.0"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="millimeter" meter="0.001"/><up_axis>Y_UP</up_axis></asset>
  <library_geometries><geometry id="cube"><mesh>
    <source id="cube-pos"><float_array id="cube-pos-array" count="24">
      0 0 0  1000 0 0  0 1000 0  1000 1000 0  0 0 1000  1000 0 1000  0 1000 1000  1000 1000 1000
    </float_array><technique_common><accessor source="#cube-pos-array" count="8" stride="3"/></technique_common></source>
    <vertices id="cube-v"><input semantic="POSITION" source="#cube-pos"/></vertices>
    <triangles count="0"><input semantic="VERTEX" source="#cube-v" offset="0"/><p></p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="s"><node><translate>2000 0 0</translate>
    <instance_geometry url="#cube"/></node></visual_scene></library_visual_scenes>
</COLLADA>"##;

#[cfg(test)]
mod tests {
    use super::*;
    const CUBE: &str = EXAMPLE_CUBE;

    #[test]
    fn units_up_axis_and_node_transforms_are_applied() {
        let p = points(CUBE).unwrap();
        assert_eq!(p.len(), 8);
        let (lo, hi) = p.iter().fold(
            (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        // 1 m cube from x = 2 m; its y (up) is z now, and its z is −y.
        assert!((lo - Vector3::new(2.0, -1.0, 0.0)).norm() < 1e-12, "{lo}");
        assert!((hi - Vector3::new(3.0, 0.0, 1.0)).norm() < 1e-12, "{hi}");
    }

    #[test]
    fn bad_files_are_refused() {
        for (text, expected) in [
            ("<COLLADA", "not well-formed"),
            ("<x/>", "not <COLLADA>"),
            (&CUBE.replace("1000 1000 1000\n", "1000 nan 1000\n")[..], "not finite"),
            (&CUBE.replace("meter=\"0.001\"", "meter=\"-1\"")[..], "unit meter"),
            (&CUBE.replace("Y_UP", "X_UP")[..], "X_UP"),
            (
                &CUBE.replace("#cube-pos\"/>", "#nothing\"/>")[..],
                "no source 'nothing'",
            ),
            (
                &CUBE.replace("<translate>2000 0 0</translate>", "<rotate>0 0 0 90</rotate>")[..],
                "zero axis",
            ),
        ] {
            let e = points(text).unwrap_err();
            assert!(e.contains(expected), "{expected}: {e}");
        }
    }
}
