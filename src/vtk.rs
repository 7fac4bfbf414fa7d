//! VTK XML unstructured grids (`.vtu`) and ParaView collections (`.pvd`) of a simulation state,
//! and of a user's surface carried by it.
//!
//! Point fields: `displacement` [m], `velocity` [m/s], `von_mises` [Pa] (volume-weighted vertex
//! average), `fixed` (0/1). Cell fields: `stress` (9 components, row-major) [Pa], `strain` (9),
//! `von_mises` [Pa], `principal_stress` (descending) [Pa], `max_principal_direction`.

use ductile_core::{Simulation, TetStress};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

fn data_array(out: &mut String, name: &str, components: usize, values: impl Iterator<Item = f64>) {
    let _ = write!(
        out,
        "        <DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"ascii\">\n          "
    );
    for (i, v) in values.enumerate() {
        if i > 0 {
            out.push(if i % (3 * components.max(1)) == 0 { '\n' } else { ' ' });
        }
        let _ = write!(out, "{v:e}");
    }
    out.push_str("\n        </DataArray>\n");
}

/// Opens a `.vtu` document of one piece: its points `x`, its cells (each of `N` point indices,
/// VTK cell type `kind`), and its point data, starting with `displacement` (`x − x0`).
fn open_piece<const N: usize>(
    s: &mut String,
    x: &[nalgebra::Vector3<f64>],
    x0: &[nalgebra::Vector3<f64>],
    cells: &[[usize; N]],
    kind: u8,
) {
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        x.len(),
        cells.len()
    );
    s.push_str("      <Points>\n");
    data_array(s, "Points", 3, x.iter().flat_map(|p| [p.x, p.y, p.z]));
    s.push_str("      </Points>\n      <Cells>\n");
    s.push_str("        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for c in cells {
        s.push_str("         ");
        for i in c {
            let _ = write!(s, " {i}");
        }
        s.push('\n');
    }
    s.push_str(
        "        </DataArray>\n        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n          ",
    );
    for i in 0..cells.len() {
        let _ = write!(s, "{} ", N * (i + 1));
    }
    s.push_str(
        "\n        </DataArray>\n        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n          ",
    );
    for _ in 0..cells.len() {
        let _ = write!(s, "{kind} ");
    }
    s.push_str("\n        </DataArray>\n      </Cells>\n");
    s.push_str("      <PointData Vectors=\"displacement\" Scalars=\"von_mises\">\n");
    data_array(
        s,
        "displacement",
        3,
        x.iter().zip(x0).flat_map(|(p, q)| {
            let d = p - q;
            [d.x, d.y, d.z]
        }),
    );
}

/// Renders the current state of `sim` as a `.vtu` document.
pub fn render_vtu(sim: &mut Simulation) -> String {
    sim.update_rotations();
    let stresses: Vec<TetStress> = sim.tet_stresses();
    let vm_vertex = sim.vertex_von_mises(&stresses);
    let sim: &Simulation = sim;
    let mesh = sim.mesh();
    let x = sim.positions();
    let x0 = mesh.vertices();
    let mut s = String::with_capacity(256 * x.len() + 512 * mesh.num_tets());
    open_piece(&mut s, x, x0, mesh.tets(), 10);
    data_array(
        &mut s,
        "velocity",
        3,
        sim.velocities().iter().flat_map(|v| [v.x, v.y, v.z]),
    );
    data_array(&mut s, "von_mises", 1, vm_vertex.iter().copied());
    data_array(&mut s, "fixed", 1, sim.fixed().iter().map(|&f| f as u8 as f64));
    s.push_str("      </PointData>\n      <CellData Tensors=\"stress\" Scalars=\"von_mises\">\n");
    data_array(
        &mut s,
        "stress",
        9,
        stresses
            .iter()
            .flat_map(|t| (0..9).map(move |k| t.stress[(k / 3, k % 3)])),
    );
    data_array(
        &mut s,
        "strain",
        9,
        stresses
            .iter()
            .flat_map(|t| (0..9).map(move |k| t.strain[(k / 3, k % 3)])),
    );
    data_array(&mut s, "von_mises", 1, stresses.iter().map(|t| t.von_mises));
    data_array(&mut s, "principal_stress", 3, stresses.iter().flat_map(|t| t.principal));
    data_array(
        &mut s,
        "max_principal_direction",
        3,
        stresses
            .iter()
            .flat_map(|t| [t.directions[0].x, t.directions[0].y, t.directions[0].z]),
    );
    s.push_str("      </CellData>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
    s
}

/// Renders a user's surface as the body of `sim` carries it, as a `.vtu` of triangles with the
/// point fields `displacement` [m] (from where the user placed it) and `von_mises` [Pa]
/// (interpolated from the body's vertex average).
pub fn render_surface_vtu(sim: &mut Simulation, surface: &crate::config::EmbeddedSurface) -> String {
    sim.update_rotations();
    let stresses: Vec<TetStress> = sim.tet_stresses();
    let vm_vertex = sim.vertex_von_mises(&stresses);
    let (x, vm) = surface.carried(sim.mesh(), sim.positions(), &vm_vertex);
    let x0 = surface.surface.vertices();
    let tris = surface.surface.triangles();
    let mut s = String::with_capacity(128 * x.len() + 64 * tris.len());
    open_piece(&mut s, &x, x0, tris, 5);
    data_array(&mut s, "von_mises", 1, vm.iter().copied());
    s.push_str("      </PointData>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
    s
}

/// Writes `text` to `path`.
fn write_text(text: &str, path: &Path) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    f.write_all(text.as_bytes())?;
    f.flush()
}

/// Writes a user's surface as `sim` carries it to `path` (`.vtu`, see [`render_surface_vtu`]).
pub fn write_surface_vtu(
    sim: &mut Simulation,
    surface: &crate::config::EmbeddedSurface,
    path: &Path,
) -> std::io::Result<()> {
    write_text(&render_surface_vtu(sim, surface), path)
}

/// Writes the current state of `sim` to `path` (`.vtu`).
pub fn write_vtu(sim: &mut Simulation, path: &Path) -> std::io::Result<()> {
    write_text(&render_vtu(sim), path)
}

/// Writes a ParaView collection listing `(time [s], file name)` entries.
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> std::io::Result<()> {
    let mut s =
        String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n");
    for (t, file) in entries {
        let _ = writeln!(s, "    <DataSet timestep=\"{t:e}\" part=\"0\" file=\"{file}\"/>");
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    std::fs::write(path, s)
}
