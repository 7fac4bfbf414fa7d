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
        .args([
            "static",
            "--params-file",
            "config/default.yaml",
            "-p",
            "solver.model:=linear",
            "--out",
        ])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("max displacement") && stdout.contains("max von Mises") && stdout.contains("Newton iterations"),
        "{stdout}"
    );
    let vtu = std::fs::read_to_string(&out).unwrap();
    for field in [
        "Name=\"displacement\"",
        "Name=\"von_mises\"",
        "Name=\"stress\"",
        "Name=\"principal_stress\"",
        "NumberOfCells=\"972\"",
    ] {
        assert!(vtu.contains(field), "missing {field}");
    }
    assert!(!vtu.contains("NaN") && !vtu.contains("inf"));
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn simulate_writes_a_pvd_series() {
    let d = tmp("sim");
    let o = ductile()
        .args(["simulate", "--steps", "25", "--every", "10", "--out"])
        .arg(&d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pvd = std::fs::read_to_string(d.join("ductile.pvd")).unwrap();
    // Frames at steps 0, 10, 20 and the last (25).
    for f in [
        "frame_000000.vtu",
        "frame_000010.vtu",
        "frame_000020.vtu",
        "frame_000025.vtu",
    ] {
        assert!(pvd.contains(f) && d.join(f).exists(), "missing {f}");
    }
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn bad_parameters_fail_with_the_key_named() {
    let o = ductile()
        .args(["static", "--out", "/tmp/never.vtu", "-p", "material.density:=-3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("'material.density' = -3 is out of range"), "{e}");
    assert!(!std::path::Path::new("/tmp/never.vtu").exists());
}

#[test]
fn unstable_explicit_run_stops_with_the_reason_and_keeps_its_frames() {
    let d = tmp("unstable");
    let o = ductile()
        .args([
            "simulate",
            "--steps",
            "400",
            "--every",
            "5",
            "-p",
            "solver.integrator:=explicit_euler",
            "-p",
            "solver.time_step:=0.001",
            "--out",
        ])
        .arg(&d)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("explicit integration is unstable") && e.contains("estimated stable step"),
        "{e}"
    );
    let pvd = std::fs::read_to_string(d.join("ductile.pvd")).unwrap();
    assert!(pvd.contains("frame_000000.vtu"));
    // No frame holds a non-finite value.
    for entry in std::fs::read_dir(&d).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|x| x == "vtu") {
            let t = std::fs::read_to_string(&p).unwrap();
            assert!(!t.contains("NaN") && !t.contains("inf"), "{}", p.display());
        }
    }
    std::fs::remove_dir_all(d).ok();
}
