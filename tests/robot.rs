//! The robot around the objects, without DDS: URDF colliders that follow TF, inputs in any
//! frame, the clock. The reference for the physics is the gripper path the node already had:
//! the same fingers moved by `GripperState` waypoints must do what the URDF's fingers moved by
//! TF do.

mod common;

use common::{GRASP_CENTRE, centroid, grasp_plan, grasp_session};
use ductile::input::Input;
use ductile::msgs::{AppliedForce, Header};
use ductile::msgs::{Clock, StringMsg, TFMessage, Time};
use ductile::session::{Applied, ClockMode, Session};
use ductile::tf::{Stamp, stamped};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// A hand with two 2 × 3 × 3 cm box fingers (the fingers of [`common::grasp_gripper`]).
const GRIPPER: &str = r#"<?xml version="1.0"?>
<robot name="test_gripper">
  <link name="hand"/>
  <link name="left_finger"><collision><geometry><box size="0.02 0.03 0.03"/></geometry></collision></link>
  <link name="right_finger"><collision><geometry><box size="0.02 0.03 0.03"/></geometry></collision></link>
  <joint name="l" type="prismatic"><parent link="hand"/><child link="left_finger"/></joint>
  <joint name="r" type="prismatic"><parent link="hand"/><child link="right_finger"/></joint>
</robot>"#;

/// ROS time of simulation time 0 in the wall-clock runs [ns]: a 2026 wall-clock time.
const ORIGIN: Stamp = 1_797_000_000_123_456_789;

/// The transforms of the hand (centre `centre`) and its fingers (inner faces `opening` apart)
/// at `stamp`, as robot_state_publisher would send them.
fn hand_tf(stamp: Stamp, centre: Vector3<f64>, opening: f64) -> TFMessage {
    let side = 0.5 * (opening + 0.02);
    TFMessage {
        transforms: vec![
            stamped(
                "world",
                "hand",
                stamp,
                &Isometry3::translation(centre.x, centre.y, centre.z),
            ),
            stamped("hand", "left_finger", stamp, &Isometry3::translation(-side, 0.0, 0.0)),
            stamped("hand", "right_finger", stamp, &Isometry3::translation(side, 0.0, 0.0)),
        ],
    }
}

/// Where [`grasp_plan`] puts the hand at `t` (after `t0`): opening 5 cm, closing by 0.6 mm
/// over 0.2 s, then rising 5 cm over 0.5 s.
fn plan_at(t: f64, t0: f64) -> (Vector3<f64>, f64) {
    let (closed, s) = (0.05 - 0.0006, t - t0);
    if s <= 0.2 {
        (GRASP_CENTRE, 0.05 - 0.0006 * (s / 0.2).clamp(0.0, 1.0))
    } else {
        (GRASP_CENTRE + Vector3::z() * 0.05 * ((s - 0.2) / 0.5).min(1.0), closed)
    }
}

fn ok(s: &mut Session, input: Input) {
    let r = s.apply(&input);
    assert!(matches!(r, Ok(Applied::Frames | Applied::Clock { .. })), "{r:?}");
}

struct Lift {
    block_rise: f64,
    fingers_fz: f64,
    names: Vec<String>,
}

/// Settles the block 0.5 s, then grasps and lifts it: by `GripperState` waypoints
/// (`by_tf` false), or by TF at 100 Hz under `mode` (the URDF fingers).
fn lift(by_tf: bool, mode: ClockMode) -> Lift {
    let mut s = grasp_session();
    for _ in 0..500 {
        s.step().unwrap();
    }
    let (t0, c0) = (s.time(), centroid(&s));
    if by_tf {
        s.set_clock_mode(mode);
        if mode != ClockMode::Sim {
            let now = ORIGIN + (t0 * 1e9).round() as Stamp;
            let clock = Clock {
                clock: Time {
                    sec: (now / 1_000_000_000) as i32,
                    nanosec: (now % 1_000_000_000) as u32,
                },
            };
            ok(&mut s, Input::Clock(clock));
        }
        ok(&mut s, Input::RobotDescription(StringMsg { data: GRIPPER.into() }));
    } else {
        for g in grasp_plan(t0, 0.8) {
            s.apply_gripper(&g).unwrap();
        }
    }
    // TF of the robot's own clock under `sim` (another timeline), ROS time otherwise.
    let stamp_of = |t: f64| match mode {
        ClockMode::Sim => 5_000_000_000 + (t * 1e9).round() as Stamp,
        _ => ORIGIN + (t * 1e9).round() as Stamp,
    };
    let mut next_tf = t0;
    for _ in 0..1500 {
        if by_tf {
            // Published ahead of the step under the wall clock (the buffer has the step's end),
            // at the time it is for under the node's own clock (the latest one is used).
            let ahead = if mode == ClockMode::Sim { 0.0 } else { 0.01 };
            while next_tf <= s.time() + ahead + 1e-9 {
                let (c, o) = plan_at(next_tf, t0);
                ok(&mut s, Input::Tf(hand_tf(stamp_of(next_tf), c, o)));
                next_tf += 0.01;
            }
        }
        s.step().unwrap();
    }
    let loads = s.sim().collider_loads();
    let names: Vec<String> = s.sim().collider_names().map(String::from).collect();
    Lift {
        block_rise: centroid(&s).z - c0.z,
        fingers_fz: loads[..2].iter().map(|l| l.force.z).sum(),
        names,
    }
}

/// The URDF's fingers moved by TF on the wall clock lift the block as the same fingers moved
/// by `GripperState` waypoints: the poses at each step's end are the same piecewise-linear
/// path (TF samples every 10 ms, at the plan's corners), so the runs agree to round-off.
#[test]
fn urdf_fingers_following_tf_lift_the_block_as_the_gripper_does() {
    let reference = lift(false, ClockMode::Sim);
    // The reference lifts: the block rose with the fingers (5 cm) but for its slip (the
    // gripper test bounds it at 5 mm), and the fingers carry its weight.
    assert!(reference.block_rise > 0.045, "{}", reference.block_rise);
    let wall = lift(true, ClockMode::Wall);
    assert_eq!(wall.names, ["left_finger", "right_finger", "table"]);
    // 1e-9 m: the two paths compose the same poses in a different order (hand × finger vs one
    // pose), a few ulps of 0.05 m, and 1500 steps of CG at tolerance 1e-6 carry that.
    assert!(
        (wall.block_rise - reference.block_rise).abs() < 1e-6,
        "TF {} vs gripper {}",
        wall.block_rise,
        reference.block_rise
    );
    assert!((wall.fingers_fz - reference.fingers_fz).abs() < 1e-3 * reference.fingers_fz.abs().max(1e-3));
    // Under the node's own clock the latest transform is used, each reached over the 10 ms
    // to the next: the path lags by up to one TF interval, so the block ends within 1 mm.
    let own = lift(true, ClockMode::Sim);
    assert!(
        (own.block_rise - reference.block_rise).abs() < 1e-3,
        "{}",
        own.block_rise
    );
}

/// Under the node's own clock the robot's stamps are on another timeline: the colliders
/// follow its path as the transforms give it, interpolated at a time that trails by how late
/// they come (here every 10 steps, 1 cm apart). After the first interval, in which the finger
/// waits at the first transform, it climbs at the path's speed, 1 mm a step, never jumping.
#[test]
fn a_tf_stream_moves_a_collider_smoothly() {
    let mut s = grasp_session();
    ok(&mut s, Input::RobotDescription(StringMsg { data: GRIPPER.into() }));
    let mut z = Vec::new();
    for k in 0..60 {
        if k % 10 == 0 {
            let t = 5_000_000_000 + k as Stamp * 1_000_000;
            let centre = GRASP_CENTRE + Vector3::z() * (0.01 * (k / 10) as f64 + 0.1);
            ok(&mut s, Input::Tf(hand_tf(t, centre, 0.1)));
        }
        s.step().unwrap();
        z.push(
            s.sim()
                .collider_pose("left_finger", s.time())
                .unwrap()
                .translation
                .vector
                .z,
        );
    }
    assert!(
        z[..10].iter().all(|&x| (x - 0.12).abs() < 1e-12),
        "waits at the first transform"
    );
    // From then on 1 mm a step, within the delay's give: it shrinks by 1% of a step per step
    // (the finger runs 1% fast) until it lands on the newest transform again (one step 9%
    // short, every 10).
    let dz: Vec<f64> = z.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(dz[9..].iter().all(|&d| (0.9e-3..=1.02e-3).contains(&d)), "{dz:?}");
    assert!((z[59] - 0.17).abs() < 1e-12, "it ends on the last transform: {}", z[59]);
}

fn force_in(frame: &str, stamp: Stamp) -> AppliedForce {
    let mut f = common::tip_push([1.0, 0.0, 0.0], 0.02, 0.0);
    f.header = Header {
        stamp: Time {
            sec: (stamp / 1_000_000_000) as i32,
            nanosec: (stamp % 1_000_000_000) as u32,
        },
        frame_id: frame.into(),
    };
    f
}

/// A force given in a tool frame turned 90° about z acts along the world's y, on the
/// vertices its point names in that frame; one in a frame not there yet is held and applied
/// when its transform comes; one whose frame never comes is refused after `tf.wait`, saying so.
#[test]
fn forces_in_any_frame_are_transformed_held_or_refused() {
    let mut s = common::scene_session("config/default.yaml");
    let tool = Isometry3::from_parts(
        nalgebra::Translation3::new(0.3, 0.0, 0.525),
        UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    );
    // The tip's point in the tool frame is its origin.
    let mut f = force_in("tool0", 0);
    f.point = ductile::msgs::Point::default();
    let r = s.apply(&Input::Force(f.clone()));
    assert_eq!(r, Ok(Applied::Held));
    assert_eq!(s.held(), 1);
    ok(
        &mut s,
        Input::TfStatic(TFMessage {
            transforms: vec![stamped("world", "tool0", 0, &tool)],
        }),
    );
    let tick = s.tick([], (0.0, 0.0));
    assert_eq!(tick.held.len(), 1);
    assert!(matches!(tick.held[0].1, Ok(Applied::Force(_))), "{:?}", tick.held[0].1);
    let slot = &s.slots()[&1];
    let world = common::tip_push([0.0, 1.0, 0.0], 0.02, 0.0);
    let mut w = common::scene_session("config/default.yaml");
    w.apply(&Input::Force(world)).unwrap();
    let expected = &w.slots()[&1];
    assert_eq!(slot.vertices, expected.vertices);
    assert!(
        (slot.per_vertex - expected.per_vertex).norm() < 1e-15,
        "{:?}",
        slot.per_vertex
    );
    // A frame that never comes: refused once tf.wait (0.1 s) has passed, and not before.
    assert_eq!(s.apply(&Input::Force(force_in("nowhere", 0))), Ok(Applied::Held));
    let mut refused = None;
    for k in 0..200 {
        let tick = s.tick([], (0.0, 0.0));
        if let Some((_, r)) = tick.held.into_iter().next() {
            refused = Some((k, r));
            break;
        }
    }
    let (k, r) = refused.expect("refused in the end");
    assert!((99..=101).contains(&k), "refused after {k} steps");
    let e = r.unwrap_err().to_string();
    assert!(e.contains("'nowhere'") && e.contains("tf.wait"), "{e}");
}

/// A URDF that cannot be used is refused whole, naming the element, and the robot's colliders
/// stay those of the last good one.
#[test]
fn a_bad_urdf_is_refused_and_the_old_colliders_stay() {
    let mut s = grasp_session();
    ok(&mut s, Input::RobotDescription(StringMsg { data: GRIPPER.into() }));
    ok(&mut s, Input::Tf(hand_tf(1, GRASP_CENTRE + Vector3::z() * 0.2, 0.05)));
    s.step().unwrap();
    let before: Vec<String> = s.sim().collider_names().map(String::from).collect();
    let bad = GRIPPER.replace(
        r#"<box size="0.02 0.03 0.03"/>"#,
        r#"<mesh filename="package://no_such_pkg/finger.stl"/>"#,
    );
    let e = s.apply(&Input::RobotDescription(StringMsg { data: bad })).unwrap_err();
    assert!(
        e.to_string().contains("link 'left_finger' collision 0") && e.to_string().contains("no_such_pkg"),
        "{e}"
    );
    s.step().unwrap();
    let after: Vec<String> = s.sim().collider_names().map(String::from).collect();
    assert_eq!(before, after);
    assert_eq!(after, ["left_finger", "right_finger", "table"]);
}

/// Under `clock: wall` the first clock input anchors simulation time to ROS time: outputs are
/// stamped origin + simulation time, and a gripper state stamped in ROS time 0.5 s ahead is a
/// waypoint 0.5 s ahead (not 57 years).
#[test]
fn the_wall_clock_anchors_the_stamps() {
    let mut s = grasp_session();
    s.set_clock_mode(ClockMode::Wall);
    let clock = Clock {
        clock: Time {
            sec: (ORIGIN / 1_000_000_000) as i32,
            nanosec: (ORIGIN % 1_000_000_000) as u32,
        },
    };
    ok(&mut s, Input::Clock(clock.clone()));
    for _ in 0..10 {
        s.step().unwrap();
    }
    let out = s.outputs(None).unwrap();
    let stamp = out.mesh().header.stamp.clone();
    assert_eq!(
        stamp.sec as Stamp * 1_000_000_000 + stamp.nanosec as Stamp,
        ORIGIN + 10_000_000
    );
    let ahead = ORIGIN + 10_000_000 + 500_000_000;
    let g = common::grasp_gripper(0.8);
    s.apply(&Input::Gripper(g.state(0.0, GRASP_CENTRE + Vector3::z() * 0.2, 0.05)))
        .unwrap();
    let mut state = g.state(0.0, GRASP_CENTRE + Vector3::z() * 0.1, 0.05);
    state.header.stamp = Time {
        sec: (ahead / 1_000_000_000) as i32,
        nanosec: (ahead % 1_000_000_000) as u32,
    };
    assert!(matches!(s.apply(&Input::Gripper(state)), Ok(Applied::Gripper)));
    let z = |t: f64| s.sim().collider_pose("left_finger", t).unwrap().translation.vector.z;
    assert!(
        (z(s.time() + 0.5) - (GRASP_CENTRE.z + 0.1)).abs() < 1e-9,
        "{}",
        z(s.time() + 0.5)
    );
    assert!(
        (z(s.time() + 0.25) - (GRASP_CENTRE.z + 0.15)).abs() < 1e-9,
        "halfway: {}",
        z(s.time() + 0.25)
    );
    // A clock 2 s ahead (the node was paused) re-anchors; one 0.1 s off does not.
    let mut later = clock;
    later.clock.sec += 2;
    ok(&mut s, Input::Clock(later));
    assert_eq!(s.frames().origin, Some(ORIGIN + 2_000_000_000 - 10_000_000));
}

/// A step is no clock jump, however long: with h = 0.5 s (in range) a clock 0.4 s ahead of
/// simulation time (use_sim_time: the stack's clock leads while the node waits to step) keeps
/// the anchor. Against the fixed 0.25 s it re-anchored at every clock message, and a
/// use_sim_time node never stepped.
#[test]
fn a_long_time_step_is_no_clock_jump() {
    let mut p = ductile::config::Params::defaults();
    p.apply_override("solver.time_step:=0.5").unwrap();
    let mut s = Session::from_scene(&ductile::config::Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
    s.set_clock_mode(ClockMode::External);
    let clock = |ns: Stamp| Clock {
        clock: Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        },
    };
    assert!(matches!(
        s.apply(&Input::Clock(clock(ORIGIN))),
        Ok(Applied::Clock { anchored: true })
    ));
    s.step().unwrap();
    let r = s.apply(&Input::Clock(clock(ORIGIN + 900_000_000)));
    assert!(matches!(r, Ok(Applied::Clock { anchored: false })), "{r:?}");
    assert_eq!(s.frames().origin, Some(ORIGIN));
    // Beyond a step and 0.25 s it is a jump.
    let r = s.apply(&Input::Clock(clock(ORIGIN + 1_300_000_000)));
    assert!(matches!(r, Ok(Applied::Clock { anchored: true })), "{r:?}");
}

/// The robot demo, headless: `config/robot_demo.yaml`, the URDF of `data/robots/` (a box
/// finger and a mesh finger's hull) and its joints on TF at 100 Hz in wall-clock time, as
/// `cargo run --example robot` sends them. The block rises and travels with the hand, and
/// the two finger links carry its weight.
#[test]
fn the_robot_demo_grasps_lifts_and_carries_the_block() {
    use ductile::config::{Params, Scene};
    use ductile::robot::demo;
    let p = Params::defaults()
        .with_file(std::path::Path::new("config/robot_demo.yaml"), "/ductile")
        .unwrap();
    let mut s = Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
    s.configure_frames(&p, Some(std::path::Path::new("config"))).unwrap();
    assert_eq!(s.frames().mode, ClockMode::Wall);
    let clock = |ns: Stamp| Clock {
        clock: Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        },
    };
    ok(&mut s, Input::Clock(clock(ORIGIN)));
    ok(
        &mut s,
        Input::RobotDescription(StringMsg {
            data: demo::URDF.into(),
        }),
    );
    ok(
        &mut s,
        Input::TfStatic(TFMessage {
            transforms: vec![stamped("hand", "palm", 0, &demo::palm())],
        }),
    );
    let c0 = centroid(&s);
    let mut next_tf = 0.0;
    for _ in 0..5000 {
        while next_tf <= s.time() + 0.01 + 1e-9 {
            let stamp = ORIGIN + (next_tf * 1e9).round() as Stamp;
            let transforms = demo::joints_at(next_tf)
                .iter()
                .map(|(a, b, p)| stamped(a, b, stamp, p))
                .collect();
            ok(&mut s, Input::Tf(TFMessage { transforms }));
            next_tf += 0.01;
        }
        s.step().unwrap();
    }
    let names: Vec<&str> = s.sim().collider_names().collect();
    assert_eq!(names, ["palm", "left_finger", "right_finger", "table"]);
    let moved = centroid(&s) - c0;
    // The hand rose 5 cm and went 5 cm along y: the block follows but for its slip and the
    // sag of a hanging soft block (the gripper test's bar: 2 mm).
    assert!((moved.z - 0.05).abs() < 2e-3, "rise {}", moved.z);
    assert!((moved.y - 0.05).abs() < 2e-3, "carry {}", moved.y);
    // Held still at the end: the fingers carry the weight (1%, as the gripper test), the
    // table nothing, and each finger reports its own wrench.
    let loads = s.sim().collider_loads();
    let w = common::weight(&s);
    assert!(
        (-(loads[1].force.z + loads[2].force.z) - w).abs() < 0.01 * w,
        "{:?} vs {w}",
        loads
    );
    assert!(loads[1].count > 0 && loads[2].count > 0);
    assert_eq!(loads[3].count, 0);
    let contacts = s.contact_message().unwrap();
    assert_eq!(contacts.colliders[2].name, "right_finger");
    assert!(
        contacts.colliders[2].wrench.force.x > 0.0,
        "the mesh finger is pushed outward"
    );
}
