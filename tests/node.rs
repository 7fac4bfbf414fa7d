//! Headless node tests: the node runs in-process and a separate DDS participant talks to it over
//! its topics and services, each test in its own namespace.
#![cfg(feature = "ros")]
#![allow(clippy::needless_range_loop)]

mod common;
#[path = "common/ros.rs"]
mod ros;

use ductile::msgs::*;
use ros::*;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces as rcl;
const T: std::time::Duration = std::time::Duration::from_secs(30);

/// Beam of the default scene: x from 0 (clamped) to 0.3 m, section 0.05 m × 0.05 m centred at
/// y = 0, z = 0.525 m; E = 1 MPa, ν = 0.3.
const TIP: [f64; 3] = [0.3, 0.0, 0.525];

/// Quiet beam for force tests: no gravity (rest is equilibrium), damped close to critical
/// (α = 30 1/s against ω₁ ≈ 17.6 rad/s: ζ ≈ 0.85), as fast as possible.
const QUIET: &[&str] = &[
    "gravity:=[0.0, 0.0, 0.0]",
    "damping.mass:=30.0",
    "real_time_factor:=0.0",
    "publish_rate:=200.0",
];

fn force_msg(id: u32, force: [f64; 3], duration_s: f64) -> AppliedForce {
    AppliedForce {
        header: Header {
            stamp: Time::default(),
            frame_id: "world".into(),
        },
        id,
        vertex: -1,
        point: Point {
            x: TIP[0],
            y: TIP[1],
            z: TIP[2],
        },
        radius: 0.03,
        force: Vector3 {
            x: force[0],
            y: force[1],
            z: force[2],
        },
        duration: secs(duration_s),
        object: String::new(),
    }
}

fn secs(s: f64) -> Duration {
    Duration {
        sec: s.floor() as i32,
        nanosec: ((s - s.floor()) * 1e9).round() as u32,
    }
}

/// Mean displacement of the tip-face vertices (x = 0.3 m) from their rest positions.
fn tip_displacement(rest: &DeformedMesh, m: &DeformedMesh) -> [f64; 3] {
    let mut d = [0.0; 3];
    let mut n = 0;
    for v in 0..rest.positions.len() / 3 {
        if (rest.positions[3 * v] as f64 - 0.3).abs() < 1e-6 {
            for a in 0..3 {
                d[a] += (m.positions[3 * v + a] - rest.positions[3 * v + a]) as f64;
            }
            n += 1;
        }
    }
    d.map(|x| x / n as f64)
}

fn mesh_sub(c: &mut TestClient, fqn: &str) -> ros2_client::Subscription<DeformedMesh> {
    c.subscribe(&format!("{fqn}/mesh"), "ductile_msgs/DeformedMesh", qos(true, false, 1))
}

/// The next mesh whose stamp is later than `after` [s], satisfying `pred`.
fn next_mesh(
    sub: &ros2_client::Subscription<DeformedMesh>,
    what: &str,
    mut pred: impl FnMut(&DeformedMesh) -> bool,
) -> DeformedMesh {
    wait_until(what, T, || drain(sub).into_iter().find(|m| pred(m)))
}

/// Static tip deflection of a cantilever under a transverse tip load: Euler–Bernoulli bending
/// plus Timoshenko shear (κ = 5/6).
fn beam_deflection(force: f64) -> f64 {
    let (l, a, e, nu): (f64, f64, f64, f64) = (0.3, 0.05, 1.0e6, 0.3);
    let i = a.powi(4) / 12.0;
    let g = e / (2.0 * (1.0 + nu));
    force * l.powi(3) / (3.0 * e * i) + force * l / (5.0 / 6.0 * g * a * a)
}

#[test]
fn a_force_pushes_the_beam_its_way_and_removing_it_lets_it_return() {
    let node = TestNode::start("t_push", QUIET);
    let mut c = TestClient::new("t_push");
    let meshes = mesh_sub(&mut c, &node.fqn);
    let rest = next_mesh(&meshes, "a first mesh", |_| true);
    assert_eq!(rest.header.frame_id, "world");
    assert_eq!(rest.positions.len(), 3 * 304);
    assert_eq!(rest.tets.len(), 4 * 972);
    assert_eq!(rest.von_mises.len(), 304);
    assert!(rest.surface_triangles.len() % 3 == 0 && !rest.surface_triangles.is_empty());
    let forces = c.publisher::<AppliedForce>(
        &format!("{}/applied_force", node.fqn),
        "ductile_msgs/AppliedForce",
        qos(true, false, 100),
    );
    let f = 0.5;
    forces.publish(force_msg(7, [0.0, f, 0.0], 0.0)).unwrap();
    // Settled: the tip moved less than 0.1% of its deflection over 50 ms of simulation.
    let mut last: Option<(f64, f64)> = None;
    let loaded = next_mesh(&meshes, "the loaded beam to settle", |m| {
        let d = tip_displacement(&rest, m)[1];
        let t = m.header.stamp.seconds();
        let settled = d > 1e-3 && last.is_some_and(|(t0, d0)| t - t0 >= 0.05 && (d - d0).abs() < 1e-3 * d);
        if last.is_none_or(|(t0, _)| t - t0 >= 0.05) {
            last = Some((t, d));
        }
        settled
    });
    let d = tip_displacement(&rest, &loaded);
    let expected = beam_deflection(f);
    // Direction: the tip moves along +y; the other components are what the Poisson effect and
    // the mesh's asymmetry give, < 2% of the motion.
    assert!(
        d[0].abs() < 0.02 * d[1] && d[2].abs() < 0.02 * d[1],
        "tip displacement {d:?}"
    );
    // Magnitude: linear tets converge to the beam answer from below (too stiff); on this
    // 18x3x3 mesh the cantilever tests give 60–90% of it; above the answer would be wrong.
    assert!(
        d[1] > 0.5 * expected && d[1] < 1.02 * expected,
        "tip deflection {} m vs beam theory {expected} m",
        d[1]
    );
    forces.publish(force_msg(7, [0.0, 0.0, 0.0], 0.0)).unwrap();
    let back = next_mesh(&meshes, "the beam to return", |m| {
        tip_displacement(&rest, m)[1].abs() < 0.01 * d[1]
    });
    assert!(back.header.stamp.seconds() > loaded.header.stamp.seconds());
    node.stop().unwrap();
}

#[test]
fn a_timed_force_expires() {
    let node = TestNode::start("t_duration", QUIET);
    let mut c = TestClient::new("t_duration");
    let meshes = mesh_sub(&mut c, &node.fqn);
    let rest = next_mesh(&meshes, "a first mesh", |_| true);
    let forces = c.publisher::<AppliedForce>(
        &format!("{}/applied_force", node.fqn),
        "ductile_msgs/AppliedForce",
        qos(true, false, 100),
    );
    let hold = 0.4;
    forces.publish(force_msg(1, [0.0, 0.0, -0.5], hold)).unwrap();
    let on = next_mesh(&meshes, "the force to act", |m| tip_displacement(&rest, m)[2] < -1e-5);
    let t_on = on.header.stamp.seconds();
    let static_d = beam_deflection(0.5);
    // Still acting just before it expires: near-critical damping has the tip past 90% of the
    // static deflection after 0.3 s (4 time constants of ζω ≈ 15 1/s).
    let acting = next_mesh(&meshes, "the force still acting", |m| {
        m.header.stamp.seconds() >= t_on + hold - 0.1
    });
    assert!(
        acting.header.stamp.seconds() < t_on + hold,
        "no mesh while the force acted"
    );
    assert!(-tip_displacement(&rest, &acting)[2] > 0.5 * static_d);
    // Gone: 1.5 s later the beam is back to within 1% of the deflection.
    let later = next_mesh(&meshes, "1.5 s after expiry", |m| {
        m.header.stamp.seconds() >= t_on + hold + 1.5
    });
    let d = tip_displacement(&rest, &later)[2];
    assert!(d.abs() < 0.01 * static_d, "tip still displaced by {d} m");
    node.stop().unwrap();
}

fn collider(name: &str, ty: u8, dims: &[f64]) -> Collider {
    Collider {
        friction: 0.5,
        ..ductile::colliders::collider(name, ty, dims, nalgebra::Vector3::new(0.1, 0.0, 0.6))
    }
}

fn gripper(colliders: Vec<Collider>) -> GripperState {
    ductile::colliders::gripper_state(0.0, colliders)
}

#[test]
fn bad_inputs_are_rejected_counted_and_change_nothing() {
    let node = TestNode::start("t_bad", QUIET);
    let mut c = TestClient::new("t_bad");
    let meshes = mesh_sub(&mut c, &node.fqn);
    let diags = c.subscribe::<DiagnosticArray>("/diagnostics", "diagnostic_msgs/DiagnosticArray", qos(true, false, 10));
    let rest = next_mesh(&meshes, "a first mesh", |_| true);
    let (forces, grippers) = c.input_publishers(&node.fqn);
    let good = force_msg(3, [0.0, 0.0, 1.0], 0.0);
    let mut bad_forces = Vec::new();
    let mut b = good.clone();
    b.force.x = f64::NAN;
    bad_forces.push(b);
    let mut b = good.clone();
    b.force.z = f64::INFINITY;
    bad_forces.push(b);
    let mut b = good.clone();
    b.force.z = 1e9; // above input.max_force
    bad_forces.push(b);
    let mut b = good.clone();
    b.vertex = 304; // one past the last vertex
    bad_forces.push(b);
    let mut b = good.clone();
    b.vertex = -2;
    bad_forces.push(b);
    let mut b = good.clone();
    b.vertex = 0; // fixed (clamped end)
    bad_forces.push(b);
    let mut b = good.clone();
    b.header.frame_id = "base_link".into();
    bad_forces.push(b);
    let mut b = good.clone();
    b.radius = -0.01;
    bad_forces.push(b);
    let mut b = good.clone();
    b.point.y = 5.0; // no surface vertex within the radius
    bad_forces.push(b);
    let mut b = good.clone();
    b.duration.sec = -1;
    bad_forces.push(b);
    let mut b = good.clone();
    b.duration.nanosec = 2_000_000_000;
    bad_forces.push(b);
    let mut b = good.clone();
    b.force = Vector3::default(); // removes slot 3, which holds nothing
    bad_forces.push(b);
    for f in &bad_forces {
        forces.publish(f.clone()).unwrap();
    }
    let ok = collider("finger", SolidPrimitive::BOX, &[0.02, 0.02, 0.05]);
    let mut bad_grippers = Vec::new();
    let mut g = ok.clone();
    g.shape.r#type = SolidPrimitive::CONE;
    g.shape.dimensions = vec![0.1, 0.02];
    bad_grippers.push(gripper(vec![g]));
    let mut g = ok.clone();
    g.shape.dimensions[1] = -0.02;
    bad_grippers.push(gripper(vec![g]));
    let mut g = ok.clone();
    g.shape.dimensions.pop();
    bad_grippers.push(gripper(vec![g]));
    let mut g = ok.clone();
    g.pose.position.x = f64::NAN;
    bad_grippers.push(gripper(vec![g]));
    let mut g = ok.clone();
    g.pose.orientation.w = 0.5;
    bad_grippers.push(gripper(vec![g]));
    let mut g = ok.clone();
    g.friction = f64::NAN;
    bad_grippers.push(gripper(vec![g]));
    bad_grippers.push(gripper(vec![ok.clone(), ok.clone()])); // duplicate names
    bad_grippers.push(gripper(
        (0..65).map(|i| collider(&format!("c{i}"), 2, &[0.01])).collect(),
    ));
    let mut g = gripper(vec![ok.clone()]);
    g.header.frame_id = "map".into();
    bad_grippers.push(g);
    for g in &bad_grippers {
        grippers.publish(g.clone()).unwrap();
    }
    // Counted, and the node kept stepping: two reports with the full counts and a later time.
    let mut seen: Vec<f64> = Vec::new();
    let values = wait_until("diagnostics with every rejection", T, || {
        for d in drain(&diags) {
            let Some((_, v)) = diagnostics_of(&d, &node.fqn) else {
                continue;
            };
            let n_force: usize = v["rejected_applied_force"].parse().unwrap();
            let n_grip: usize = v["rejected_gripper"].parse().unwrap();
            if n_force == bad_forces.len() && n_grip == bad_grippers.len() {
                seen.push(v["sim_time_s"].parse().unwrap());
                if seen.len() == 2 {
                    return Some(v);
                }
            }
        }
        None
    });
    assert!(seen[1] > seen[0], "the simulation did not advance: {seen:?}");
    assert_eq!(values["force_slots"], "0");
    assert_eq!(values["colliders"], "0");
    assert!(
        values["last_rejection"].starts_with("gripper: header.frame_id"),
        "{}",
        values["last_rejection"]
    );
    // Nothing moved: with no load and no gravity the beam stays exactly at rest.
    let m = next_mesh(&meshes, "a mesh after the rejections", |m| {
        m.header.stamp.seconds() > seen[1]
    });
    assert_eq!(m.positions, rest.positions);
    // A good gripper is accepted next to the bad ones.
    grippers.publish(gripper(vec![ok])).unwrap();
    wait_until("the collider to be accepted", T, || {
        drain(&diags)
            .iter()
            .filter_map(|d| diagnostics_of(d, &node.fqn))
            .find(|(_, v)| v["colliders"] == "1")
    });
    node.stop().unwrap();
}

fn set(
    c: &ros2_client::Client<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    name: &str,
    v: raw::ParameterValue,
) -> raw::SetParametersResult {
    let mut r = call(
        c,
        rcl::SetParametersRequest {
            parameter: vec![raw::Parameter {
                name: name.into(),
                value: v,
            }],
        },
    );
    r.results.remove(0)
}

fn double(x: f64) -> raw::ParameterValue {
    raw::ParameterValue::from(ros2_client::ParameterValue::Double(x))
}

#[test]
fn parameters_are_served_set_between_steps_and_bad_values_refused() {
    let node = TestNode::start("t_params", QUIET);
    let mut c = TestClient::new("t_params");
    let get = c.service::<rcl::GetParametersRequest, rcl::GetParametersResponse>(
        &format!("{}/get_parameters", node.fqn),
        "rcl_interfaces/GetParameters",
    );
    let setp = c.service::<rcl::SetParametersRequest, rcl::SetParametersResponse>(
        &format!("{}/set_parameters", node.fqn),
        "rcl_interfaces/SetParameters",
    );
    let describe = c.service::<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>(
        &format!("{}/describe_parameters", node.fqn),
        "rcl_interfaces/DescribeParameters",
    );
    let list = c.service::<rcl::ListParametersRequest, rcl::ListParametersResponse>(
        &format!("{}/list_parameters", node.fqn),
        "rcl_interfaces/ListParameters",
    );
    let value = |name: &str| {
        let r = call(
            &get,
            rcl::GetParametersRequest {
                names: vec![name.into()],
            },
        );
        ros2_client::ParameterValue::from(r.values[0].clone())
    };
    assert_eq!(
        value("material.youngs_modulus"),
        ros2_client::ParameterValue::Double(1.0e6)
    );
    assert_eq!(
        value("solver.model"),
        ros2_client::ParameterValue::String("corotated".into())
    );

    let r = set(&setp, "material.youngs_modulus", double(2.5e6));
    assert!(r.successful, "{}", r.reason);
    assert_eq!(
        value("material.youngs_modulus"),
        ros2_client::ParameterValue::Double(2.5e6)
    );
    // An integer for a double parameter (what `ros2 param set … 3000000` sends) is accepted.
    let r = set(
        &setp,
        "material.youngs_modulus",
        raw::ParameterValue::from(ros2_client::ParameterValue::Integer(3_000_000)),
    );
    assert!(r.successful, "{}", r.reason);
    assert_eq!(
        value("material.youngs_modulus"),
        ros2_client::ParameterValue::Double(3.0e6)
    );

    let refused = [
        ("material.youngs_modulus", double(-1.0), "out of range"),
        ("material.poisson_ratio", double(0.5), "out of range"),
        ("damping.mass", double(f64::NAN), "finite"),
        // A factor that would make a step period of 1e297 s (it killed the node once) or wait
        // for hours: the slowest is a thousandth of real time.
        ("real_time_factor", double(1e-300), "out of range [0.001, 1e6] (or 0)"),
        ("real_time_factor", double(1e-4), "out of range"),
        ("solver.time_step", double(0.002), "cannot change while the node runs"),
        (
            "mesh.file",
            raw::ParameterValue::from(ros2_client::ParameterValue::String("x.msh".into())),
            "cannot change",
        ),
        (
            "solver.model",
            raw::ParameterValue::from(ros2_client::ParameterValue::String("linear".into())),
            "cannot change",
        ),
        (
            "material.density",
            raw::ParameterValue::from(ros2_client::ParameterValue::String("heavy".into())),
            "must be of type double",
        ),
        ("materials.density", double(900.0), "unknown parameter"),
        (
            "use_sim_time",
            raw::ParameterValue::from(ros2_client::ParameterValue::Boolean(true)),
            "cannot change while the node runs",
        ),
    ];
    for (name, v, why) in refused {
        let r = set(&setp, name, v);
        assert!(!r.successful, "{name} accepted");
        assert!(r.reason.contains(why), "{name}: reason '{}' lacks '{why}'", r.reason);
    }
    // Refused values changed nothing.
    assert_eq!(
        value("material.youngs_modulus"),
        ros2_client::ParameterValue::Double(3.0e6)
    );
    assert_eq!(value("solver.time_step"), ros2_client::ParameterValue::Double(0.001));

    let d = call(
        &describe,
        rcl::DescribeParametersRequest {
            names: vec!["material.poisson_ratio".into(), "mesh.file".into()],
        },
    );
    assert!(d.values[0].description.contains("Poisson"));
    assert!(!d.values[0].read_only);
    assert_eq!(d.values[0].floating_point_range.len(), 1);
    assert!(d.values[0].floating_point_range[0].to_value < 0.5);
    assert!(d.values[1].read_only);
    let l = call(
        &list,
        rcl::ListParametersRequest {
            prefixes: vec!["material".into()],
            depth: 0,
        },
    );
    assert_eq!(
        l.result.names,
        vec!["material.youngs_modulus", "material.poisson_ratio", "material.density"]
    );
    node.stop().unwrap();
}

/// At the slowest pace (a step every 10 s of wall time: h = 10 ms at a thousandth of real
/// time) the node still answers services within its longest wait, and stops when asked.
#[test]
fn the_slowest_pace_still_serves_and_stops_at_once() {
    let node = TestNode::start(
        "t_slowest",
        &[
            "real_time_factor:=0.001",
            "solver.time_step:=0.01",
            "gravity:=[0.0, 0.0, 0.0]",
        ],
    );
    let mut c = TestClient::new("t_slowest");
    let meshes = mesh_sub(&mut c, &node.fqn);
    let get = c.service::<rcl::GetParametersRequest, rcl::GetParametersResponse>(
        &format!("{}/get_parameters", node.fqn),
        "rcl_interfaces/GetParameters",
    );
    next_mesh(&meshes, "a first mesh", |_| true);
    // The first reply also waits for discovery; the next ones only for the loop.
    let ask = || {
        let t = std::time::Instant::now();
        let r = call(
            &get,
            rcl::GetParametersRequest {
                names: vec!["real_time_factor".into()],
            },
        );
        assert_eq!(
            ros2_client::ParameterValue::from(r.values[0].clone()),
            ros2_client::ParameterValue::Double(0.001)
        );
        t.elapsed().as_secs_f64()
    };
    ask();
    // Replies within 2 s while a step takes 10 s: the loop wakes every 50 ms (2 s leaves
    // room for a busy machine; waiting out the step, as before, took up to 10 s).
    for _ in 0..3 {
        let took = ask();
        assert!(took < 2.0, "a reply took {took:.2} s at the slowest pace");
    }
    let t = std::time::Instant::now();
    node.stop().unwrap();
    let took = t.elapsed().as_secs_f64();
    assert!(took < 2.0, "stopping took {took:.2} s at the slowest pace");
}

#[test]
fn pause_stops_time_and_reset_returns_to_rest() {
    let node = TestNode::start("t_pause", QUIET);
    let mut c = TestClient::new("t_pause");
    let meshes = mesh_sub(&mut c, &node.fqn);
    let markers = c.subscribe::<MarkerArray>(
        &format!("{}/stress_markers", node.fqn),
        "visualization_msgs/MarkerArray",
        qos(true, false, 1),
    );
    let pause = c.service::<SetBoolRequest, SetBoolResponse>(&format!("{}/pause", node.fqn), "std_srvs/SetBool");
    let reset = c.service::<TriggerRequest, TriggerResponse>(&format!("{}/reset", node.fqn), "std_srvs/Trigger");
    let rest = next_mesh(&meshes, "a first mesh", |_| true);
    let forces = c.publisher::<AppliedForce>(
        &format!("{}/applied_force", node.fqn),
        "ductile_msgs/AppliedForce",
        qos(true, false, 100),
    );
    forces.publish(force_msg(0, [0.0, 0.3, 0.0], 0.0)).unwrap();
    next_mesh(&meshes, "the push", |m| tip_displacement(&rest, m)[1] > 1e-3);

    let r = call(&pause, SetBoolRequest { data: true });
    assert!(r.success, "{}", r.message);
    // Paused: meshes are still republished for late joiners, with one frozen state and time.
    drain(&meshes);
    let a = next_mesh(&meshes, "a paused mesh", |_| true);
    let b = next_mesh(&meshes, "another paused mesh", |_| true);
    assert_eq!(a.header.stamp, b.header.stamp);
    assert_eq!(a.positions, b.positions);

    let r = call(&pause, SetBoolRequest { data: false });
    assert!(r.success);
    let t_resume = a.header.stamp.seconds();
    next_mesh(&meshes, "time to run again", |m| {
        m.header.stamp.seconds() > t_resume + 0.1
    });

    let r = call(&reset, TriggerRequest::default());
    assert!(r.success, "{}", r.message);
    // Reset: rest shape, forces cleared (so it stays there), time still increasing.
    let after = next_mesh(&meshes, "the reset mesh", |m| m.positions == rest.positions);
    assert!(after.header.stamp.seconds() > t_resume);
    let later = next_mesh(&meshes, "a mesh 0.2 s after reset", |m| {
        m.header.stamp.seconds() > after.header.stamp.seconds() + 0.2
    });
    assert_eq!(later.positions, rest.positions, "a force survived the reset");

    // The markers: one opaque TRIANGLE_LIST of the surface in the world frame.
    let ma = wait_until("markers", T, || drain(&markers).pop());
    let m = &ma.markers[0];
    assert_eq!(
        (m.r#type, m.action, m.header.frame_id.as_str()),
        (Marker::TRIANGLE_LIST, Marker::ADD, "world")
    );
    assert_eq!(m.points.len(), rest.surface_triangles.len());
    assert_eq!(m.colors.len(), m.points.len());
    assert!(
        m.colors
            .iter()
            .all(|c| c.a == 1.0 && [c.r, c.g, c.b].iter().all(|x| (0.0..=1.0).contains(x)))
    );
    assert!(
        m.points
            .iter()
            .all(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
    );
    node.stop().unwrap();
}

#[test]
fn topics_can_be_remapped_and_clock_published() {
    let mut params = ductile::config::Params::defaults();
    for o in QUIET.iter().chain(&["publish_clock:=true"]) {
        params.apply_override(o).unwrap();
    }
    let node = TestNode::start_remapped(
        "t_remap",
        params,
        vec![("~/mesh".into(), "/t_remap/viz/deformed".into())],
    );
    let mut c = TestClient::new("t_remap");
    let meshes = c.subscribe::<DeformedMesh>(
        "/t_remap/viz/deformed",
        "ductile_msgs/DeformedMesh",
        qos(true, false, 1),
    );
    let clock = c.subscribe::<Clock>("/clock", "rosgraph_msgs/Clock", qos(false, false, 100));
    let m = wait_until("a mesh on the remapped topic", T, || drain(&meshes).pop());
    // /clock is published every step: consecutive ticks one time step (1 ms) apart.
    let ticks = wait_until("clock ticks", T, || {
        let t: Vec<f64> = drain(&clock).iter().map(|c| c.clock.seconds()).collect();
        (t.len() >= 3).then_some(t)
    });
    for w in ticks.windows(2) {
        let dt = w[1] - w[0];
        // Best effort may drop ticks: a multiple of the step, never backwards.
        assert!(
            dt > 0.0 && ((dt / 1e-3) - (dt / 1e-3).round()).abs() < 1e-6,
            "tick step {dt}"
        );
    }
    assert!(ticks[0] >= m.header.stamp.seconds() - 1.0);
    node.stop().unwrap();
}

/// The scene of a parameter file, run as fast as possible.
fn fast_scene(file: &str) -> ductile::config::Params {
    let mut params = ductile::config::Params::defaults()
        .with_file(std::path::Path::new(file), "ductile")
        .unwrap();
    params.apply_override("real_time_factor:=0.0").unwrap();
    params
}

#[test]
fn fracture_events_are_published_and_the_mesh_follows() {
    // The default beam, brittle at 10 kPa, without gravity, pulled along its length.
    let scene = common::brittle_beam(&["real_time_factor:=0.0"]);
    let node = TestNode::start_with("t_fracture", scene);
    let mut c = TestClient::new("t_fracture");
    let meshes = mesh_sub(&mut c, &node.fqn);
    let events = c.subscribe::<FractureEvent>(
        &format!("{}/fracture", node.fqn),
        "ductile_msgs/FractureEvent",
        qos(true, true, 100),
    );
    let rest = next_mesh(&meshes, "a first mesh", |_| true);
    assert_eq!(rest.topology_version, 0);
    let forces = c.publisher::<AppliedForce>(
        &format!("{}/applied_force", node.fqn),
        "ductile_msgs/AppliedForce",
        qos(true, false, 100),
    );
    let mut pull = force_msg(1, [50.0, 0.0, 0.0], 0.2);
    pull.radius = 0.04;
    forces.publish(pull).unwrap();
    let first = wait_until("a fracture event", T, || drain(&events).into_iter().next());
    assert_eq!(first.topology_version, 1);
    assert_eq!(first.header.frame_id, "world");
    assert!(first.principal_stress > 1e4 && first.new_vertex >= 304);
    let broken = next_mesh(&meshes, "a mesh after the split", |m| m.topology_version >= 1);
    assert!(broken.positions.len() > rest.positions.len());
    assert_eq!(broken.von_mises.len() * 3, broken.positions.len());
    assert!(broken.tets.iter().all(|&v| (v as usize) < broken.positions.len() / 3));
    node.stop().unwrap();
}

#[test]
fn a_grasp_over_dds_reports_the_contact_wrenches() {
    let node = TestNode::start_with("t_grasp", fast_scene("config/grasp_demo.yaml"));
    let mut c = TestClient::new("t_grasp");
    let meshes = mesh_sub(&mut c, &node.fqn);
    let contacts = c.subscribe::<ContactState>(
        &format!("{}/contacts", node.fqn),
        "ductile_msgs/ContactState",
        qos(true, false, 10),
    );
    // Only the static table at first: it carries the 80 g block (5 × 4 × 4 cm, 1000 kg/m³).
    let weight = 0.05 * 0.04 * 0.04 * 1000.0 * 9.81;
    let on_table = wait_until("the block settled on the table", T, || {
        drain(&contacts).into_iter().find(|m| m.header.stamp.seconds() > 0.5)
    });
    assert_eq!(on_table.colliders.len(), 1);
    assert_eq!(on_table.colliders[0].name, "table");
    assert!((-on_table.colliders[0].wrench.force.z - weight).abs() < 0.01 * weight);
    let t0 = next_mesh(&meshes, "a mesh", |_| true).header.stamp.seconds() + 0.05;
    let (_, grippers) = c.input_publishers(&node.fqn);
    for g in common::grasp_plan(t0, -1.0) {
        grippers.publish(g).unwrap();
    }
    let held = wait_until("the block held up", T, || {
        drain(&contacts)
            .into_iter()
            .find(|m| m.header.stamp.seconds() > t0 + 1.2)
    });
    let names: Vec<&str> = held.colliders.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["left_finger", "right_finger", "table"]);
    let fingers = held.colliders[0].wrench.force.z + held.colliders[1].wrench.force.z;
    assert!((-fingers - weight).abs() < 0.01 * weight, "fingers {fingers} N");
    assert_eq!(held.colliders[2].contact_count, 0);
    assert_eq!(held.header.frame_id, "world");
    for k in &held.colliders[..2] {
        assert!(k.contact_count > 0 && k.max_penetration > 0.0 && k.max_penetration < 1e-3);
        // Torque about the finger's origin: every contact point lies within the finger (half
        // diagonal 2.35 cm) and the contact forces point nearly the same way (squeeze plus a
        // little friction), so |τ| < 3 cm × |F|.
        let (f, t) = (&k.wrench.force, &k.wrench.torque);
        let fnorm = (f.x * f.x + f.y * f.y + f.z * f.z).sqrt();
        assert!((t.x * t.x + t.y * t.y + t.z * t.z).sqrt() < fnorm * 0.03);
    }
    node.stop().unwrap();
}

/// What went wrong: 20,000 forces in one second lost 17% at the node's reader with nothing
/// counting them. Now every message a publisher sent is accounted for on /diagnostics: received
/// (then applied or rejected), dropped over `input.max_rate`, or lost before the node read it
/// (a gap in the publisher's sequence numbers): the three add up to what was sent.
#[test]
fn a_flood_of_inputs_is_accounted_for_message_by_message() {
    use ros2_client::qos::{History, Reliability, WhenFull};
    let node = TestNode::start("t_flood", &[QUIET[0], "input.max_rate:=2000.0"]);
    let mut c = TestClient::new("t_flood");
    let diags = c.subscribe::<DiagnosticArray>("/diagnostics", "diagnostic_msgs/DiagnosticArray", qos(true, false, 10));
    // A KEEP_ALL writer that blocks rather than refuse: it sends everything as fast as the
    // node's reader acknowledges.
    let keep_all = ros2_client::QosProfile {
        history: History::KeepAll,
        reliability: Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        },
        ..qos(true, false, 100)
    };
    let forces: ros2_client::Publisher<AppliedForce> = c.publisher(
        &format!("{}/applied_force", node.fqn),
        "ductile_msgs/AppliedForce",
        keep_all,
    );
    const SENT: u64 = 20_000;
    let t0 = std::time::Instant::now();
    for i in 0..SENT {
        // Micro-newton forces held on slots 1..=8: each one a valid input. A full writer
        // queue refuses the message (it was not sent): send it again.
        let msg = force_msg(1 + (i % 8) as u32, [0.0, 0.0, 1e-6], 0.0);
        while forces.publish(msg.clone()).is_err() {
            std::thread::yield_now();
        }
    }
    let sending = t0.elapsed().as_secs_f64();
    let count = |v: &std::collections::BTreeMap<String, String>, k: &str| -> u64 { v[k].parse().unwrap() };
    let v = wait_until("diagnostics accounting for every message sent", T, || {
        drain(&diags).into_iter().rev().find_map(|d| {
            let (_, v) = diagnostics_of(&d, &node.fqn)?;
            let total = count(&v, "received_applied_force")
                + count(&v, "dropped_applied_force")
                + count(&v, "lost_applied_force");
            (total >= SENT).then_some(v)
        })
    });
    let (received, dropped, lost) = (
        count(&v, "received_applied_force"),
        count(&v, "dropped_applied_force"),
        count(&v, "lost_applied_force"),
    );
    println!("sent {SENT} in {sending:.2} s: received {received}, dropped {dropped}, lost {lost}");
    // Every message once: no message counted twice, none missing.
    assert_eq!(received + dropped + lost, SENT);
    // The rate limit: at most 2000/s over the time it took, plus one 0.1 s burst.
    let elapsed = t0.elapsed().as_secs_f64();
    assert!(
        received as f64 <= 2000.0 * elapsed + 200.0 + 1.0,
        "{received} in {elapsed:.2} s"
    );
    assert!(
        dropped > 0,
        "20,000 messages faster than 2000/s must be dropped in part"
    );
    // Received ones are valid: none rejected.
    assert_eq!(v["rejected_applied_force"], "0");
}
