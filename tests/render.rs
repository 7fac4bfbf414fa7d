//! `ductile render`: a known scene drawn and checked pixel by pixel.
#![cfg(feature = "record")]

use ductile::render::{Picture, Solid, SolidKind, View, render};
use nalgebra::{Isometry3, Vector3};

/// The unit cube's surface, outward ([`ductile_core::surface::Surface::cuboid`]), with every
/// vertex at `stress`.
fn cube(stress: f64) -> Picture {
    let s = ductile_core::surface::Surface::cuboid(Vector3::zeros(), Vector3::repeat(1.0));
    Picture {
        positions: s.vertices().to_vec(),
        triangles: s.triangles().to_vec(),
        von_mises: vec![stress; 8],
        colliders: vec![],
    }
}

/// From +x (azimuth 0, elevation 0), 520 × 400 px, stresses 0 to 1 Pa.
fn face_on() -> View {
    View {
        azimuth: 0.0,
        elevation: 0.0,
        width: 520,
        height: 400,
        range: Some((0.0, 1.0)),
    }
}

fn rgb(img: &tiny_skia::Pixmap, x: u32, y: u32) -> [f64; 3] {
    let p = img.pixel(x, y).unwrap().demultiply();
    [p.red() as f64, p.green() as f64, p.blue() as f64]
}

fn near(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn a_cube_seen_face_on_fills_its_square_in_the_colour_of_its_stress() {
    // Seen from +x (azimuth 0, elevation 0) the cube is a unit square. The plot area is the image
    // less 120 px for the bar: 400 × 400 px here, of which the object takes 84% of a side.
    let view = face_on();
    let img = render(&cube(0.0), &view).unwrap();
    let covered = (0..400u32)
        .flat_map(|y| (0..400u32).map(move |x| (x, y)))
        .filter(|&(x, y)| rgb(&img, x, y).iter().any(|&c| c < 250.0))
        .count() as f64;
    let side = 400.0 * (1.0 - 2.0 * 0.08);
    // The edges are smoothed over about a pixel: ±1 px on each side of the square is 2%.
    assert!(
        (covered / (side * side) - 1.0).abs() < 0.02,
        "{covered} px vs {}",
        side * side
    );
    // The face towards the camera, at stress 0: viridis(0) = (68, 1, 84), shaded by the light
    // (towards the camera + 0.5 up − 0.3 right): 0.35 + 0.65 / |(1, −0.3, 0.5)| = 0.9115.
    let s = 0.35 + 0.65 / (1.0f64 + 0.09 + 0.25).sqrt();
    let want = [68.0 * s, 1.0 * s, 84.0 * s];
    // ±2 of 255: rounding of the colour map, the shade and the 8-bit pixels.
    assert!(
        near(rgb(&img, 200, 200), want, 2.0),
        "{:?} vs {want:?}",
        rgb(&img, 200, 200)
    );
    // At stress 1 (the top of the range) the same face is viridis(1) = (253, 231, 37), shaded.
    let hot = render(&cube(1.0), &view).unwrap();
    let want = [253.0 * s, 231.0 * s, 37.0 * s];
    assert!(
        near(rgb(&hot, 200, 200), want, 2.0),
        "{:?} vs {want:?}",
        rgb(&hot, 200, 200)
    );
    // The colour bar (from 12% to 88% of the height, 14 px right of the plot, 18 px wide):
    // viridis(1) at its top, viridis(0) at its bottom (each within one of its 128 steps).
    assert!(
        near(rgb(&img, 423, 50), [253.0, 231.0, 37.0], 8.0),
        "{:?}",
        rgb(&img, 423, 50)
    );
    assert!(
        near(rgb(&img, 423, 350), [68.0, 1.0, 84.0], 8.0),
        "{:?}",
        rgb(&img, 423, 350)
    );
    // Its labels: dark text right of the bar.
    let text = (40..360u32)
        .flat_map(|y| (442..520u32).map(move |x| (x, y)))
        .filter(|&(x, y)| rgb(&img, x, y).iter().all(|&c| c < 100.0))
        .count();
    assert!(text > 50, "{text} label pixels");
}

/// A vertex no triangle uses (a stray point 1 km away) is not drawn, and does not frame the
/// picture: it is the cube's alone, pixel for pixel (it was once framed on the stray point,
/// and the cube shrank to nothing).
#[test]
fn a_stray_vertex_does_not_frame_the_picture() {
    let mut stray = cube(0.5);
    stray.positions.push(Vector3::new(0.0, 1000.0, 1000.0));
    stray.von_mises.push(0.5);
    let (a, b) = (
        render(&cube(0.5), &face_on()).unwrap(),
        render(&stray, &face_on()).unwrap(),
    );
    assert!(a.data() == b.data());
}

#[test]
fn colliders_are_drawn_translucent_over_the_object() {
    let view = face_on();
    let bare = render(&cube(0.0), &view).unwrap();
    let mut p = cube(0.0);
    // A plate in front of the cube (nearer the camera, at x = 1.5), covering its middle.
    p.colliders.push(Solid {
        kind: SolidKind::Box,
        pose: Isometry3::translation(1.5, 0.5, 0.5),
        scale: Vector3::new(0.1, 0.5, 0.5),
        triangles: vec![],
    });
    let with = render(&p, &view).unwrap();
    let (a, b) = (rgb(&bare, 200, 200), rgb(&with, 200, 200));
    // Translucent: the object shows through, changed but not hidden.
    assert!(
        a != b && b.iter().zip(&a).all(|(x, y)| (x - y).abs() < 60.0),
        "{a:?} → {b:?}"
    );
    assert_eq!(
        rgb(&bare, 20, 200),
        rgb(&with, 20, 200),
        "outside the plate nothing changes"
    );
}

#[test]
fn bad_views_are_refused_with_the_reason() {
    let p = cube(0.0);
    for (v, wanted) in [
        (
            View {
                width: 10,
                ..View::default()
            },
            "--size",
        ),
        (
            View {
                elevation: 120.0,
                ..View::default()
            },
            "elevation",
        ),
        (
            View {
                azimuth: f64::NAN,
                ..View::default()
            },
            "azimuth",
        ),
        (
            View {
                range: Some((1.0, 1.0)),
                ..View::default()
            },
            "--range",
        ),
    ] {
        let e = render(&p, &v).unwrap_err().to_string();
        assert!(e.contains(wanted), "{e}");
    }
}

#[test]
fn a_surface_vtu_is_drawn_as_its_triangles() {
    // The unit cube's 12 triangles written as a `result_surface.vtu` (VTK type 5) read back as
    // exactly those triangles; a file mixing tets and triangles is refused.
    let c = cube(1.0);
    let points: String = c
        .positions
        .iter()
        .map(|p| format!("{} {} {} ", p.x, p.y, p.z))
        .collect();
    let conn: String = c.triangles.iter().flatten().map(|i| format!("{i} ")).collect();
    let offsets: String = (1..=c.triangles.len()).map(|i| format!("{} ", 3 * i)).collect();
    let vtu = |types: String| {
        format!(
            "<?xml version=\"1.0\"?><VTKFile type=\"UnstructuredGrid\"><UnstructuredGrid><Piece>\
             <Points><DataArray>{points}</DataArray></Points><Cells>\
             <DataArray Name=\"connectivity\">{conn}</DataArray><DataArray Name=\"offsets\">{offsets}</DataArray>\
             <DataArray Name=\"types\">{types}</DataArray></Cells>\
             <PointData><DataArray Name=\"von_mises\">{}</DataArray></PointData></Piece></UnstructuredGrid></VTKFile>",
            "1 ".repeat(8)
        )
    };
    let path = std::path::Path::new("cube_surface.vtu");
    let p = Picture::from_vtu_text(&vtu("5 ".repeat(12)), path).unwrap();
    assert_eq!(p.triangles, c.triangles);
    assert_eq!(p.positions, c.positions);
    let mixed = format!("10 {}", "5 ".repeat(11));
    let e = Picture::from_vtu_text(&vtu(mixed), path).unwrap_err().to_string();
    assert!(e.contains("other than tetrahedra"), "{e}");
}
