//! `ductile render`: a picture of a deformed object. The surface is shaded by a light near the
//! camera and coloured by von Mises stress (viridis), beside a labelled colour bar, with the
//! colliders drawn translucent. Input is a `.vtu` written by `ductile static`/`simulate` or a
//! bag (the mesh at a time, with the colliders of `~/stress_markers` at that time).
//!
//! The camera is orthographic and looks at the object from `azimuth` (about +z, from +x) and
//! `elevation` (above the xy plane); it frames the object, not the colliders. Triangles are drawn
//! back to front at twice the size, then scaled down (smooth edges without seams).

use crate::msgs::{DeformedMesh, Marker, MarkerArray};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, PixmapPaint, Rect, Transform};

/// Image sizes a picture may have [px].
pub const SIZE_RANGE: (u32, u32) = (64, 4096);
/// Room at the right for the colour bar and its labels [px].
const BAR_ROOM: f32 = 120.0;
/// Largest `.vtu` read [bytes] (an ASCII grid of ~10⁷ tets).
pub const MAX_VTU_BYTES: u64 = 2 << 30;
/// Margin around the object, as a fraction of the plot area.
const MARGIN: f64 = 0.08;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
    #[error(transparent)]
    Bag(#[from] crate::replay::ReplayError),
    #[error("{0}")]
    View(String),
    #[error("{path}: {message}")]
    Output { path: PathBuf, message: String },
}

/// A collider as drawn: a shape at a pose, with `scale` as RViz's markers give it (a box's
/// full sizes; a sphere's diameter; a cylinder's diameter, diameter and height along its z;
/// a triangle list's scale of its points).
#[derive(Debug, Clone, PartialEq)]
pub struct Solid {
    pub kind: SolidKind,
    pub pose: Isometry3<f64>,
    pub scale: Vector3<f64>,
    /// The triangles of a [`SolidKind::Triangles`] collider (a URDF capsule or mesh hull), in
    /// its frame; empty for the others.
    pub triangles: Vec<[Vector3<f64>; 3]>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolidKind {
    Box,
    Sphere,
    Cylinder,
    Triangles,
}

/// Most triangles drawn of one collider's triangle list.
const MAX_SOLID_TRIANGLES: usize = 100_000;

/// What a picture shows.
#[derive(Debug, Clone, Default)]
pub struct Picture {
    pub positions: Vec<Vector3<f64>>,
    /// Surface triangles (either orientation).
    pub triangles: Vec<[usize; 3]>,
    /// Per vertex [Pa].
    pub von_mises: Vec<f64>,
    pub colliders: Vec<Solid>,
}

/// How to look at it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// [deg] about +z, from +x.
    pub azimuth: f64,
    /// [deg] above the xy plane, within ±90.
    pub elevation: f64,
    pub width: u32,
    pub height: u32,
    /// Colour-map range [Pa]; `None` = 0 to the largest stress.
    pub range: Option<(f64, f64)>,
}

impl Default for View {
    fn default() -> Self {
        View {
            azimuth: -60.0,
            elevation: 25.0,
            width: 640,
            height: 400,
            range: None,
        }
    }
}

impl View {
    fn check(&self) -> Result<(), RenderError> {
        let (lo, hi) = SIZE_RANGE;
        if !(lo..=hi).contains(&self.width) || !(lo..=hi).contains(&self.height) {
            return Err(RenderError::View(format!(
                "--size {}x{}: each side must be {lo} to {hi} px",
                self.width, self.height
            )));
        }
        if self.width as f32 <= BAR_ROOM + 32.0 {
            return Err(RenderError::View(format!(
                "--size {}x{}: at least {} px wide, for the colour bar",
                self.width,
                self.height,
                BAR_ROOM as u32 + 33
            )));
        }
        if !(self.azimuth.is_finite() && self.elevation.is_finite() && self.elevation.abs() <= 90.0) {
            return Err(RenderError::View(format!(
                "--view {},{}: the azimuth must be finite and the elevation within ±90°",
                self.azimuth, self.elevation
            )));
        }
        if let Some((lo, hi)) = self.range
            && !(lo.is_finite() && hi.is_finite() && hi > lo)
        {
            return Err(RenderError::View(format!(
                "--range {lo},{hi}: two finite stresses, the second larger"
            )));
        }
        Ok(())
    }
}

impl Picture {
    fn check(&self, path: &Path) -> Result<(), RenderError> {
        let err = |message: String| RenderError::Input {
            path: path.to_path_buf(),
            message,
        };
        if self.triangles.is_empty() {
            return Err(err("no surface to draw".into()));
        }
        if self.von_mises.len() != self.positions.len() {
            return Err(err(format!(
                "{} stresses for {} vertices",
                self.von_mises.len(),
                self.positions.len()
            )));
        }
        if let Some(t) = self
            .triangles
            .iter()
            .find(|t| t.iter().any(|&i| i >= self.positions.len()))
        {
            return Err(err(format!(
                "triangle {t:?} names a vertex beyond the {}",
                self.positions.len()
            )));
        }
        if self.positions.iter().any(|p| !p.iter().all(|x| x.is_finite()))
            || self.von_mises.iter().any(|s| !s.is_finite())
        {
            return Err(err("a position or stress is not finite".into()));
        }
        if self.colliders.iter().any(|c| {
            let t = c.pose.translation.vector;
            !(t.iter().chain(c.scale.iter()).all(|x| x.is_finite()) && c.scale.iter().all(|x| *x > 0.0))
        }) {
            return Err(err("a collider's pose or size is not finite and positive".into()));
        }
        Ok(())
    }

    /// The surface of a `.vtu` of `ductile static`/`simulate` (its tets' unshared faces) with
    /// the point field `von_mises`.
    pub fn from_vtu(path: &Path) -> Result<Self, RenderError> {
        let err = |message: String| RenderError::Input {
            path: path.to_path_buf(),
            message,
        };
        let size = std::fs::metadata(path).map_err(|e| err(e.to_string()))?.len();
        if size > MAX_VTU_BYTES {
            return Err(err(format!("{size} bytes; at most {MAX_VTU_BYTES} are read")));
        }
        // Bounded read: a FIFO or device reports no size.
        let mut text = String::new();
        let file = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
        std::io::Read::read_to_string(&mut std::io::Read::take(file, MAX_VTU_BYTES + 1), &mut text)
            .map_err(|e| err(e.to_string()))?;
        if text.len() as u64 > MAX_VTU_BYTES {
            return Err(err(format!("longer than {MAX_VTU_BYTES} bytes")));
        }
        Self::from_vtu_text(&text, path)
    }

    /// As [`Picture::from_vtu`], from the file's text (`path` names it in errors).
    pub fn from_vtu_text(text: &str, path: &Path) -> Result<Self, RenderError> {
        let err = |message: String| RenderError::Input {
            path: path.to_path_buf(),
            message,
        };
        let doc = roxmltree::Document::parse(text).map_err(|e| err(format!("not XML: {e}")))?;
        let array = |parent: &str, name: Option<&str>| -> Result<Vec<f64>, RenderError> {
            let node = doc
                .descendants()
                .filter(|n| n.has_tag_name("DataArray"))
                .find(|n| {
                    n.parent().is_some_and(|p| p.has_tag_name(parent))
                        && name.is_none_or(|w| n.attribute("Name") == Some(w))
                })
                .ok_or_else(|| err(format!("no {parent} DataArray {}", name.unwrap_or(""))))?;
            node.text()
                .unwrap_or("")
                .split_ascii_whitespace()
                .map(|v| v.parse::<f64>().map_err(|_| err(format!("'{v}' is not a number"))))
                .collect()
        };
        let points = array("Points", None)?;
        if points.len() % 3 != 0 {
            return Err(err(format!("{} point coordinates (not triples)", points.len())));
        }
        let positions: Vec<Vector3<f64>> = points.chunks_exact(3).map(|c| Vector3::new(c[0], c[1], c[2])).collect();
        let connectivity = array("Cells", Some("connectivity"))?;
        let types = array("Cells", Some("types"))?;
        if connectivity.iter().any(|i| !(*i >= 0.0 && i.fract() == 0.0)) {
            return Err(err("a connectivity entry is not a point index".into()));
        }
        // A user's surface (`result_surface.vtu`): triangles, drawn as they are.
        if !types.is_empty() && types.iter().all(|&t| t == 5.0) && connectivity.len() == 3 * types.len() {
            if connectivity.iter().any(|&i| i as usize >= positions.len()) {
                return Err(err(format!("a triangle names a point beyond the {}", positions.len())));
            }
            let triangles = connectivity
                .chunks_exact(3)
                .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
                .collect();
            let p = Picture {
                positions,
                triangles,
                von_mises: array("PointData", Some("von_mises"))?,
                colliders: vec![],
            };
            p.check(path)?;
            return Ok(p);
        }
        if types.iter().any(|&t| t != 10.0) || connectivity.len() != 4 * types.len() {
            return Err(err(
                "cells other than tetrahedra (VTK type 10) or triangles (type 5)".into()
            ));
        }
        let mut faces: std::collections::BTreeMap<[usize; 3], ([usize; 3], u32)> = Default::default();
        for tet in connectivity.chunks_exact(4) {
            let v: Vec<usize> = tet.iter().map(|&i| i as usize).collect();
            if v.iter().any(|&i| i >= positions.len()) {
                return Err(err(format!("a tet names a point beyond the {}", positions.len())));
            }
            for f in [
                [v[1], v[2], v[3]],
                [v[0], v[3], v[2]],
                [v[0], v[1], v[3]],
                [v[0], v[2], v[1]],
            ] {
                let mut key = f;
                key.sort_unstable();
                faces.entry(key).or_insert((f, 0)).1 += 1;
            }
        }
        let triangles = faces.into_values().filter(|(_, n)| *n == 1).map(|(f, _)| f).collect();
        let von_mises = array("PointData", Some("von_mises"))?;
        let p = Picture {
            positions,
            triangles,
            von_mises,
            colliders: vec![],
        };
        p.check(path)?;
        Ok(p)
    }

    /// The last `~/mesh` of a bag at or before `time` [s] (default: the last one), with the
    /// colliders of the `~/stress_markers` recorded at the same time.
    pub fn from_bag(dir: &Path, time: Option<f64>) -> Result<Self, RenderError> {
        let (mesh, markers) = crate::replay::read_mesh(dir, time)?;
        let p = Picture::from_messages(&mesh, markers.as_ref());
        p.check(dir)?;
        Ok(p)
    }

    /// A picture of a `~/mesh` message and the colliders of a `~/stress_markers` one.
    pub fn from_messages(mesh: &DeformedMesh, markers: Option<&MarkerArray>) -> Self {
        let positions = mesh
            .positions
            .chunks_exact(3)
            .map(|c| Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64))
            .collect();
        let triangles = mesh
            .surface_triangles
            .chunks_exact(3)
            .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
            .collect();
        let colliders = markers
            .map(|m| m.markers.iter().filter_map(solid_of).collect())
            .unwrap_or_default();
        Picture {
            positions,
            triangles,
            von_mises: mesh.von_mises.iter().map(|&s| s as f64).collect(),
            colliders,
        }
    }
}

fn solid_of(m: &Marker) -> Option<Solid> {
    let kind = match (m.ns.as_str(), m.action, m.r#type) {
        ("colliders", Marker::ADD, Marker::CUBE) => SolidKind::Box,
        ("colliders", Marker::ADD, Marker::SPHERE) => SolidKind::Sphere,
        ("colliders", Marker::ADD, Marker::CYLINDER) => SolidKind::Cylinder,
        ("colliders", Marker::ADD, Marker::TRIANGLE_LIST) => SolidKind::Triangles,
        _ => return None,
    };
    let v = |p: &crate::msgs::Point| Vector3::new(p.x, p.y, p.z);
    let triangles: Vec<[Vector3<f64>; 3]> = m
        .points
        .chunks_exact(3)
        .take(MAX_SOLID_TRIANGLES)
        .map(|t| [v(&t[0]), v(&t[1]), v(&t[2])])
        .collect();
    if kind == SolidKind::Triangles
        && (triangles.is_empty()
            || !triangles
                .iter()
                .flatten()
                .all(|p| p.iter().all(|x| x.is_finite() && x.abs() <= 1e4)))
    {
        return None;
    }
    let (p, q) = (&m.pose.position, &m.pose.orientation);
    let rotation = UnitQuaternion::try_new(Quaternion::new(q.w, q.x, q.y, q.z), 1e-9)?;
    let scale = Vector3::new(m.scale.x, m.scale.y, m.scale.z);
    let placed = [p.x, p.y, p.z].iter().all(|x| x.is_finite());
    (placed && scale.iter().all(|s| s.is_finite() && *s > 0.0)).then_some(Solid {
        kind,
        pose: Isometry3::from_parts(Translation3::new(p.x, p.y, p.z), rotation),
        scale,
        triangles,
    })
}

/// The triangles of a collider's surface, in world coordinates.
fn tessellate(s: &Solid) -> Vec<[Vector3<f64>; 3]> {
    let h = s.scale * 0.5;
    let world = |v: Vector3<f64>| (s.pose * Point3::from(v)).coords;
    let mut out = Vec::new();
    match s.kind {
        SolidKind::Box => {
            let c = |i: usize| {
                world(Vector3::new(
                    if i & 1 == 0 { -h.x } else { h.x },
                    if i & 2 == 0 { -h.y } else { h.y },
                    if i & 4 == 0 { -h.z } else { h.z },
                ))
            };
            for [a, b, cc, d] in [
                [0, 1, 3, 2],
                [4, 5, 7, 6],
                [0, 1, 5, 4],
                [2, 3, 7, 6],
                [0, 2, 6, 4],
                [1, 3, 7, 5],
            ] {
                out.push([c(a), c(b), c(cc)]);
                out.push([c(a), c(cc), c(d)]);
            }
        }
        SolidKind::Triangles => {
            for t in &s.triangles {
                out.push(t.map(|p| world(p.component_mul(&s.scale))));
            }
        }
        SolidKind::Sphere | SolidKind::Cylinder => {
            let n = 24;
            let ring = |k: usize, z: f64, r: f64| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                world(Vector3::new(r * a.cos() * h.x, r * a.sin() * h.y, z))
            };
            let layers: Vec<(f64, f64)> = if s.kind == SolidKind::Sphere {
                (0..=12)
                    .map(|i| {
                        let t = std::f64::consts::PI * i as f64 / 12.0;
                        (-h.z * t.cos(), t.sin())
                    })
                    .collect()
            } else {
                vec![(-h.z, 0.0), (-h.z, 1.0), (h.z, 1.0), (h.z, 0.0)]
            };
            for w in layers.windows(2) {
                let ((z0, r0), (z1, r1)) = (w[0], w[1]);
                for k in 0..n {
                    let (a, b) = (ring(k, z0, r0), ring(k + 1, z0, r0));
                    let (c, d) = (ring(k, z1, r1), ring(k + 1, z1, r1));
                    out.push([a, b, d]);
                    out.push([a, d, c]);
                }
            }
        }
    }
    out
}

/// Viridis at `t` in [0, 1] (clamped).
fn viridis(t: f64) -> [f32; 3] {
    let c = colorous::VIRIDIS.eval_continuous(if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 });
    [c.r as f32 / 255.0, c.g as f32 / 255.0, c.b as f32 / 255.0]
}

/// The shade of a face with normal `n` lit from `light` (both unit): 0.35 ambient + 0.65
/// diffuse, two-sided.
fn shade(n: &Vector3<f64>, light: &Vector3<f64>) -> f32 {
    (0.35 + 0.65 * n.dot(light).abs()) as f32
}

/// The picture as an image.
pub fn render(p: &Picture, view: &View) -> Result<Pixmap, RenderError> {
    view.check()?;
    p.check(Path::new("the picture"))?;
    let (az, el) = (view.azimuth.to_radians(), view.elevation.to_radians());
    // Towards the camera; the screen's right and up.
    let towards = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
    let reference = if el.abs() > 89f64.to_radians() {
        Vector3::new(-az.cos(), -az.sin(), 0.0)
    } else {
        Vector3::z()
    };
    let right = reference.cross(&towards).normalize();
    let up = towards.cross(&right);
    let light = (towards + 0.5 * up - 0.3 * right).normalize();

    let ss = 2.0f32; // drawn at twice the size, then scaled down
    let (w, h) = (view.width as f32, view.height as f32);
    let plot_w = w - BAR_ROOM;
    // Framed on the object's triangles: a vertex no triangle uses (a stray point) is not drawn.
    let (lo_x, hi_x, lo_y, hi_y) = p.triangles.iter().flatten().map(|&i| &p.positions[i]).fold(
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY),
        |(a, b, c, d), v| {
            let (x, y) = (v.dot(&right), v.dot(&up));
            (a.min(x), b.max(x), c.min(y), d.max(y))
        },
    );
    let scale = (plot_w as f64 * (1.0 - 2.0 * MARGIN) / (hi_x - lo_x).max(1e-12))
        .min(h as f64 * (1.0 - 2.0 * MARGIN) / (hi_y - lo_y).max(1e-12));
    let (cx, cy) = ((lo_x + hi_x) / 2.0, (lo_y + hi_y) / 2.0);
    let screen = |v: &Vector3<f64>| -> (f32, f32) {
        let x = (v.dot(&right) - cx) * scale + plot_w as f64 / 2.0;
        let y = h as f64 / 2.0 - (v.dot(&up) - cy) * scale;
        (x as f32 * ss, y as f32 * ss)
    };

    let (lo, hi) = view.range.unwrap_or_else(|| {
        let max = p.von_mises.iter().copied().fold(0.0, f64::max);
        (0.0, if max > 0.0 { max } else { 1.0 })
    });
    // (depth, corners, colour with alpha) of every face.
    let mut faces: Vec<(f64, [Vector3<f64>; 3], [f32; 4])> = Vec::with_capacity(p.triangles.len());
    for t in &p.triangles {
        let c = t.map(|i| p.positions[i]);
        let n = (c[1] - c[0]).cross(&(c[2] - c[0]));
        let Some(n) = n.try_normalize(1e-300) else { continue };
        let stress = t.iter().map(|&i| p.von_mises[i]).sum::<f64>() / 3.0;
        let [r, g, b] = viridis((stress - lo) / (hi - lo));
        let s = shade(&n, &light);
        let depth = (c[0] + c[1] + c[2]).dot(&towards) / 3.0;
        faces.push((depth, c, [r * s, g * s, b * s, 1.0]));
    }
    for solid in &p.colliders {
        for c in tessellate(solid) {
            let n = (c[1] - c[0]).cross(&(c[2] - c[0]));
            let Some(n) = n.try_normalize(1e-300) else { continue };
            let s = shade(&n, &light);
            let depth = (c[0] + c[1] + c[2]).dot(&towards) / 3.0;
            faces.push((depth, c, [0.45 * s, 0.55 * s, 0.75 * s, 0.18]));
        }
    }
    faces.sort_by(|a, b| a.0.total_cmp(&b.0));

    let mut big = Pixmap::new((w * ss) as u32, (h * ss) as u32).ok_or_else(|| RenderError::View("no pixmap".into()))?;
    let mut paint = Paint {
        anti_alias: false,
        ..Default::default()
    };
    for (_, c, [r, g, b, a]) in &faces {
        let pts = c.map(|v| screen(&v));
        let mut pb = PathBuilder::new();
        pb.move_to(pts[0].0, pts[0].1);
        pb.line_to(pts[1].0, pts[1].1);
        pb.line_to(pts[2].0, pts[2].1);
        pb.close();
        let Some(path) = pb.finish() else { continue };
        paint.set_color(Color::from_rgba(*r, *g, *b, *a).unwrap_or(Color::BLACK));
        big.fill_path(&path, &paint, FillRule::Winding, Transform::identity(), None);
    }

    let mut out = Pixmap::new(view.width, view.height).ok_or_else(|| RenderError::View("no pixmap".into()))?;
    out.fill(Color::WHITE);
    out.draw_pixmap(
        0,
        0,
        big.as_ref(),
        &PixmapPaint {
            quality: tiny_skia::FilterQuality::Bicubic,
            ..Default::default()
        },
        Transform::from_scale(1.0 / ss, 1.0 / ss),
        None,
    );
    colour_bar(&mut out, plot_w, h, lo, hi);
    Ok(out)
}

/// The colour bar at the right of the plot area, with five labelled ticks and the unit.
fn colour_bar(img: &mut Pixmap, x0: f32, h: f32, lo: f64, hi: f64) {
    let (top, bottom) = (h * 0.12, h * 0.88);
    let (left, width) = (x0 + 14.0, 18.0);
    let steps = 128;
    let mut paint = Paint {
        anti_alias: false,
        ..Default::default()
    };
    // The bar's room is white, whatever the colliders behind it.
    paint.set_color(Color::WHITE);
    if let Some(room) = Rect::from_xywh(x0, 0.0, img.width() as f32 - x0, h) {
        img.fill_rect(room, &paint, Transform::identity(), None);
    }
    for i in 0..steps {
        let t = (i as f32 + 0.5) / steps as f32;
        let [r, g, b] = viridis(t as f64);
        paint.set_color(Color::from_rgba(r, g, b, 1.0).unwrap_or(Color::BLACK));
        let y = bottom - (bottom - top) * (i + 1) as f32 / steps as f32;
        if let Some(rect) = Rect::from_xywh(left, y, width, (bottom - top) / steps as f32 + 0.5) {
            img.fill_rect(rect, &paint, Transform::identity(), None);
        }
    }
    let (unit, div) = match hi.abs().max(lo.abs()) {
        m if m >= 1e9 => ("GPa", 1e9),
        m if m >= 1e6 => ("MPa", 1e6),
        m if m >= 1e3 => ("kPa", 1e3),
        _ => ("Pa", 1.0),
    };
    let size = (h / 28.0).clamp(10.0, 18.0);
    for k in 0..=4 {
        let t = k as f64 / 4.0;
        let y = bottom - (bottom - top) * t as f32;
        let v = (lo + (hi - lo) * t) / div;
        draw_text(img, &format_tick(v), left + width + 6.0, y + size * 0.35, size);
    }
    draw_text(img, &format!("von Mises [{unit}]"), x0 + 4.0, top - size * 0.9, size);
}

fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 0.01 {
        format!("{v:.2}")
    } else {
        format!("{v:.1e}")
    }
}

/// Black text with its baseline starting at `(x, y)` [px], `size` px high, in DejaVu Sans.
fn draw_text(img: &mut Pixmap, text: &str, x: f32, y: f32, size: f32) {
    use ab_glyph::{Font, FontRef, ScaleFont, point};
    static FONT: &[u8] = include_bytes!("../data/fonts/DejaVuSans.ttf");
    let Ok(font) = FontRef::try_from_slice(FONT) else {
        return;
    };
    let scaled = font.as_scaled(size);
    let (w, h) = (img.width() as i32, img.height() as i32);
    let data = img.data_mut();
    let mut pen = x;
    for ch in text.chars() {
        let id = font.glyph_id(ch);
        let glyph = id.with_scale_and_position(size, point(pen, y));
        pen += scaled.h_advance(id);
        let Some(outline) = font.outline_glyph(glyph) else {
            continue;
        };
        let b = outline.px_bounds();
        outline.draw(|gx, gy, coverage| {
            let (px, py) = (b.min.x as i32 + gx as i32, b.min.y as i32 + gy as i32);
            if px < 0 || py < 0 || px >= w || py >= h {
                return;
            }
            let i = 4 * (py * w + px) as usize;
            let keep = 1.0 - coverage.clamp(0.0, 1.0);
            for c in &mut data[i..i + 3] {
                *c = (*c as f32 * keep).round() as u8;
            }
            data[i + 3] = (255.0 - (255.0 - data[i + 3] as f32) * keep).round() as u8;
        });
    }
}

/// Writes the picture as a PNG.
pub fn save_png(img: &Pixmap, path: &Path) -> Result<(), RenderError> {
    img.save_png(path).map_err(|e| RenderError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
