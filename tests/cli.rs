//! The headless commands, run as a user would.

use std::process::Command;

fn ductile() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ductile"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ductile_cli_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn static_writes_a_vtu_with_the_required_fields() {
    let d = tmp("static");
    let out = d.join("result.vtu");
    let o = ductile()
        .args(["static", "--params-file", "config/default.yaml", "-p", "solver.model:=linear", "--out"])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("max displacement") && stdout.contains("max von Mises") && stdout.contains("Newton iterations"), "{stdout}");
    let vtu = std::fs::read_to_string(&out).unwrap();
    for field in ["Name=\"displacement\"", "Name=\"von_mises\"", "Name=\"stress\"", "Name=\"principal_stress\"", "NumberOfCells=\"972\""] {
        assert!(vtu.contains(field), "missing {field}");
    }
    assert!(!vtu.contains("NaN") && !vtu.contains("inf"));
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn simulate_writes_a_pvd_series() {
    let d = tmp("sim");
    let o = ductile().args(["simulate", "--steps", "25", "--every", "10", "--out"]).arg(&d).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pvd = std::fs::read_to_string(d.join("ductile.pvd")).unwrap();
    // Frames at steps 0, 10, 20 and the last (25).
    for f in ["frame_000000.vtu", "frame_000010.vtu", "frame_000020.vtu", "frame_000025.vtu"] {
        assert!(pvd.contains(f) && d.join(f).exists(), "missing {f}");
    }
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn bad_parameters_fail_with_the_key_named() {
    let o = ductile().args(["static", "--out", "/tmp/never.vtu", "-p", "material.density:=-3"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("'material.density' = -3 is out of range"), "{e}");
    assert!(!std::path::Path::new("/tmp/never.vtu").exists());
}
