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

/// The node refuses bad command lines and parameters before it starts DDS, naming the problem.
#[cfg(feature = "ros")]
#[test]
fn the_node_refuses_bad_arguments_with_a_reason() {
    let enforce = [("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_STRATEGY", "Enforce")];
    let no_keystore = [
        enforce[0],
        enforce[1],
        ("ROS_SECURITY_KEYSTORE", "/nonexistent/keystore"),
    ];
    // (arguments, environment, expected in the error)
    type Case<'a> = (&'a [&'a str], &'a [(&'a str, &'a str)], &'a str);
    let cases: [Case; 8] = [
        (&["--ros-args", "-p", "material.density:=-5.0"], &[], "material.density"),
        (
            &["--ros-args", "-p", "materials.density:=5.0"],
            &[],
            "did you mean 'material.density'",
        ),
        (
            &["--ros-args", "--security", "/x"],
            &[],
            "unsupported argument '--security'",
        ),
        (
            &["--ros-args", "--enclave", "ductile"],
            &[],
            "enclave 'ductile' is not an absolute ROS name",
        ),
        (&["--ros-args", "-r", "__ns:=/bad//ns"], &[], "namespace"),
        (&[], &[("ROS_DOMAIN_ID", "999")], "ROS_DOMAIN_ID"),
        // SROS2 with ROS_SECURITY_STRATEGY=Enforce refuses to run without its security files.
        (
            &["--ros-args", "--enclave", "/ductile"],
            &enforce,
            "ROS_SECURITY_KEYSTORE is not set",
        ),
        (
            &["--ros-args", "--enclave", "/ductile"],
            &no_keystore,
            "no enclave '/ductile' in the keystore: /nonexistent/keystore/enclaves/ductile is not a directory",
        ),
    ];
    for (args, env, expected) in cases {
        let mut cmd = ductile();
        cmd.args(args).current_dir(env!("CARGO_MANIFEST_DIR"));
        cmd.envs(env.iter().copied());
        let o = cmd.output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: '{stderr}' lacks '{expected}'");
    }
}

/// The node (built-in scene, own namespace and `domain`, with `params`) sent `signal` 1.5 s
/// after it started: its exit status, its log, and the seconds from the signal to the exit.
#[cfg(feature = "ros")]
fn signalled_node(signal: &str, domain: u16, params: &[&str]) -> (std::process::ExitStatus, String, f64) {
    let mut child = ductile()
        .args([
            "--ros-args",
            "-r",
            &format!("__ns:=/t_signal_{domain}_{}", std::process::id()),
        ])
        .args(params.iter().flat_map(|p| ["-p", p]))
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("ROS_DISTRO")
        .env_remove("RUST_LOG_STYLE")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    assert!(child.try_wait().unwrap().is_none(), "the node exited by itself");
    let k = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    let sent = std::time::Instant::now();
    let end = sent + std::time::Duration::from_secs(15);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if std::time::Instant::now() > end {
            let _ = child.kill();
            panic!("no exit within 15 s of {signal}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let took = sent.elapsed().as_secs_f64();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    (status, err, took)
}

/// SIGTERM stops the running node cleanly (exit status 0).
#[cfg(feature = "ros")]
#[test]
fn the_node_stops_cleanly_on_sigterm() {
    let (status, err, _) = signalled_node("-TERM", 75, &[]);
    assert!(status.success(), "exit {status:?}: {err}");
    assert!(err.contains("shutting down"), "{err}");
    assert!(!err.contains("ERROR"), "errors logged on a clean shutdown: {err}");
    // Logs to a pipe (what went wrong: ANSI colour codes, `rosout_raw:` span prefixes, and a
    // ROS_DISTRO warning on every start without ROS): plain lines, one target each.
    assert!(!err.contains('\x1b'), "colour codes in a piped log: {err:?}");
    assert!(!err.contains("rosout_raw") && !err.contains("ROS_DISTRO"), "{err}");
    for line in err.lines() {
        assert_eq!(line.matches(": ").count().min(1), 1, "a line without a target: {line}");
    }
}

/// SIGINT at the slowest pace (a step every 10 s of wall time) ends the node within a second
/// (once it slept the step's whole period, and at 1e-9 slept for years).
#[cfg(feature = "ros")]
#[test]
fn the_node_stops_within_a_second_at_the_slowest_pace() {
    let (status, err, took) = signalled_node("-INT", 78, &["real_time_factor:=0.001", "solver.time_step:=0.01"]);
    assert!(status.success(), "exit {status:?}: {err}");
    assert!(err.contains("shutting down"), "{err}");
    // 1 s is the bound the node keeps (its loop wakes every 50 ms); the rest of the 2 s is
    // shutdown on a busy machine (DDS participant, live view).
    assert!(took < 2.0, "{took:.2} s from SIGINT to exit");
}

/// `ductile replay BAG --fast --out OUT`.
#[cfg(feature = "ros")]
fn replay_fast(bag: &std::path::Path, out: &std::path::Path) -> std::process::Output {
    ductile()
        .arg("replay")
        .arg(bag)
        .args(["--fast", "--out"])
        .arg(out)
        .output()
        .unwrap()
}

/// The node on the built-in scene in its own namespace and domain, at `rtf`, recording to `bag`.
#[cfg(feature = "ros")]
fn recording_node(name: &str, domain: u16, rtf: f64, bag: &std::path::Path) -> Command {
    let mut c = ductile();
    c.args([
        "--ros-args",
        "-r",
        &format!("__ns:=/t_cli_{name}_{}", std::process::id()),
    ])
    .args(["-p", &format!("real_time_factor:={rtf}"), "-p"])
    .arg(format!("record:={}", bag.display()))
    .env("ROS_DOMAIN_ID", domain.to_string());
    c
}

/// `ductile replay` on a bag the node wrote: a summary, a new bag, and a clear error for a
/// directory that is not a bag.
#[cfg(feature = "ros")]
#[test]
fn replay_writes_a_new_bag_and_refuses_a_non_bag() {
    let d = tmp("replay");
    let bag = d.join("session");
    let mut node = recording_node("replay", 76, 0.0, &bag).spawn().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    Command::new("kill")
        .args(["-INT", &node.id().to_string()])
        .status()
        .unwrap();
    assert!(node.wait().unwrap().success());
    let out = d.join("replayed");
    let o = replay_fast(&bag, &out);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("replayed") && stdout.contains("steps/s"), "{stdout}");
    assert!(out.join("metadata.yaml").exists() && out.join("replayed_0.mcap").exists());
    // A replay without a bound: 1.5 s at 1 ns steps (1.5e9 steps), a rate that makes a step's
    // wait overflow. Refused before any output is made.
    for (args, says) in [
        (
            vec!["-p", "solver.time_step:=1e-9", "--fast"],
            "more than 1e8 (as ductile simulate allows)",
        ),
        (vec!["--rate", "1e-300"], "--rate must be a number from 0.001 to 1e6"),
    ] {
        let o = ductile()
            .args(["replay"])
            .arg(&bag)
            .args(&args)
            .args(["--out"])
            .arg(d.join("refused"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(!d.join("refused").exists(), "{args:?} made an output");
    }
    let o = ductile()
        .args(["replay"])
        .arg(&d)
        .args(["--out"])
        .arg(d.join("x"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr.contains("no metadata.yaml"), "{stderr}");
    std::fs::remove_dir_all(d).ok();
}

/// Command-line values without a bound used to panic, abort or stall: `--steps 2^64−1`
/// (capacity overflow), `--every 0` (division by zero), `--threads 100000`, a box of 6·10⁹ tets
/// (a 24 GB allocation). Each is now refused with a message naming it, before any work.
#[test]
fn unbounded_command_line_values_are_refused() {
    let d = tmp("bounds");
    let out = d.join("out");
    for (args, says) in [
        (vec!["simulate", "--steps", "18446744073709551615"], "--steps"),
        (vec!["simulate", "--steps", "10", "--every", "0"], "--every"),
        (vec!["simulate", "--steps", "10", "--threads", "100000"], "--threads"),
        // A frame per step for 10^8 steps: 10^8 .vtu files, and the .pvd rewritten each time.
        (
            vec!["simulate", "--steps", "100000000", "--every", "1"],
            "more than 100000: choose --every 1001 or more",
        ),
        (
            vec!["static", "-p", "solver.newton_tolerance:=1e-16"],
            "out of range [1e-12, 1]",
        ),
        (
            vec!["static", "-p", "mesh.box_cells:=[1000, 1000, 1000]"],
            "more than mesh.max_tets",
        ),
        (
            vec!["static", "-p", "gravity:=[0, 0, -1e300]"],
            "out of range [-10000, 10000]",
        ),
        (
            vec!["static", "-p", "material.youngs_modulus:=1e300"],
            "out of range [0.001, 1e13]",
        ),
    ] {
        let o = ductile()
            .args(&args)
            .arg("--out")
            .arg(&out)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(o.status.code().is_some(), "{args:?} died of a signal: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
    assert!(!out.exists(), "something was written");
    std::fs::remove_dir_all(d).ok();
}

/// A recording killed with SIGKILL replays: `metadata.yaml` is there from the start (saying the
/// recording is in progress), chunks are closed at least once a second, and replay recovers
/// the messages of the complete chunks and says so.
///
/// What went wrong: after SIGKILL 5 s into a recording the directory held `NAME_0.mcap` only;
/// `ductile replay` said "no metadata.yaml" and rosbags could not open it.
#[cfg(feature = "ros")]
#[test]
fn a_killed_recording_replays_its_complete_chunks() {
    let d = tmp("killed");
    let bag = d.join("session");
    let mut node = recording_node("killed", 77, 1.0, &bag)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // 3.5 s of wall time at real time: at least two chunks closed by the 1 s period.
    std::thread::sleep(std::time::Duration::from_millis(3500));
    node.kill().unwrap();
    node.wait().unwrap();
    let meta = std::fs::read_to_string(bag.join("metadata.yaml")).expect("metadata.yaml exists");
    assert!(meta.contains("ductile_recording: \"in progress\""), "{meta}");
    let inputs = ductile::replay::read_inputs(&bag).unwrap();
    let note = inputs
        .truncated
        .as_deref()
        .expect("a note that the recording did not finish");
    assert!(note.contains("did not finish"), "{note}");
    // Killed at ~3.5 s of simulation time (real time, started ~0.3 s after launch): the
    // complete chunks reach at least 1.5 s (at most ~1 s lost, plus start-up).
    assert!(
        inputs.end_time > 1_500_000_000,
        "recovered up to {} s",
        inputs.end_time as f64 * 1e-9
    );
    let out = d.join("replayed");
    let o = replay_fast(&bag, &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("did not finish"), "{stderr}");
    std::fs::remove_dir_all(d).ok();
}

/// What went wrong: file errors printed their cause two or three times
/// ("cannot read x.msh: No such file…: cannot read x.msh: No such file…: No such file…").
#[test]
fn an_error_names_its_cause_once() {
    let o = ductile()
        .args([
            "static",
            "-p",
            "mesh.file:=/nonexistent/bar.msh",
            "--out",
            "/nonexistent/o.vtu",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(stderr.matches("No such file or directory").count(), 1, "{stderr}");
    assert_eq!(stderr.matches("/nonexistent/bar.msh").count(), 1, "{stderr}");
}

/// `ductile render` of a `static` result: a PNG of the requested size; bad values are refused.
#[cfg(feature = "record")]
#[test]
fn render_draws_a_vtu_and_refuses_bad_values() {
    let d = tmp("render");
    let vtu = d.join("beam.vtu");
    assert!(
        ductile()
            .args(["static", "--out"])
            .arg(&vtu)
            .output()
            .unwrap()
            .status
            .success()
    );
    let png = d.join("beam.png");
    let o = ductile()
        .arg("render")
        .arg(&vtu)
        .args(["--out"])
        .arg(&png)
        .args(["--size", "300x200", "--view=-90,0"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&png).unwrap();
    // PNG signature, then the IHDR chunk: width and height, big-endian.
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(
        (&bytes[16..20], &bytes[20..24]),
        (&300u32.to_be_bytes()[..], &200u32.to_be_bytes()[..])
    );
    for (args, wanted) in [
        (vec!["--size", "10x10"], "--size"),
        (vec!["--size", "big"], "--size"),
        (vec!["--view", "0,100"], "elevation"),
        (vec!["--time", "1"], "--time applies to a bag"),
    ] {
        let o = ductile()
            .arg("render")
            .arg(&vtu)
            .arg("--out")
            .arg(d.join("x.png"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(wanted), "{args:?}: {err}");
    }
    let o = ductile()
        .arg("render")
        .arg(d.join("none.vtu"))
        .arg("--out")
        .arg(d.join("x.png"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn static_writes_the_users_surface_beside_the_vtu() {
    // The bunny at 10 cm, its lowest centimetre clamped, sagging under gravity.
    let s = ductile_core::load_surface(std::path::Path::new("data/surfaces/bunny.obj")).unwrap();
    let (lo, _) = s.bounds();
    let top_of_clamp = (lo.z + 0.2) * 0.05;
    let d = tmp("surface");
    let out = d.join("bunny.vtu");
    let o = ductile()
        .args([
            "static",
            "-p",
            "mesh.file:=data/surfaces/bunny.obj",
            "-p",
            "mesh.scale:=0.05",
            "-p",
            "mesh.fixed_box_min:=[-1.0, -1.0, -1.0]",
            "-p",
            &format!("mesh.fixed_box_max:=[1.0, 1.0, {top_of_clamp}]"),
            "--out",
        ])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(stderr.contains("surface: 453 vertices, 902 triangles"), "{stderr}");
    assert!(stdout.contains("bunny_surface.vtu (the surface)"), "{stdout}");
    let vtu = std::fs::read_to_string(d.join("bunny_surface.vtu")).unwrap();
    assert!(vtu.contains("NumberOfPoints=\"453\" NumberOfCells=\"902\""));
    assert!(vtu.matches("5 ").count() >= 902);
    std::fs::remove_dir_all(&d).unwrap();
}
