//! Recording and headless replay: a live session replays to the same output bytes, replays
//! are repeatable, and bad bags get a clear error (or, truncated, a warning and what is left).
#![cfg(feature = "ros")]

#[path = "common/ros.rs"]
#[allow(dead_code)]
mod ros;

mod common;

use ductile::config::Params;
use ductile::msgs::*;
use ductile::replay::{Pace, ReplayError, read_inputs, replay};
use ros::*;
use std::path::{Path, PathBuf};

const T: std::time::Duration = std::time::Duration::from_secs(30);

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ductile_replay_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `(topic, log time, bytes)` of the messages on topics ending with one of `suffixes`.
fn messages(bag: &Path, suffixes: &[&str]) -> Vec<(String, u64, Vec<u8>)> {
    let name = bag.file_name().unwrap().to_string_lossy().into_owned();
    let buf = std::fs::read(bag.join(format!("{name}_0.mcap"))).unwrap();
    mcap::MessageStream::new(&buf)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| suffixes.iter().any(|s| m.channel.topic.ends_with(s)))
        .map(|m| (m.channel.topic.clone(), m.log_time, m.data.into_owned()))
        .collect()
}

fn params(overrides: &[&str]) -> Params {
    let mut p = Params::defaults();
    for o in overrides {
        p.apply_override(o).unwrap();
    }
    p
}

fn push(id: u32, fz: f64, ns: u32) -> AppliedForce {
    // Vertex 300 is on the free end of the default beam (vertices are numbered along x).
    AppliedForce {
        id,
        vertex: 300,
        force: Vector3 { x: 0.0, y: 0.0, z: fz },
        duration: Duration { sec: 0, nanosec: ns },
        ..Default::default()
    }
}

#[test]
fn a_live_session_replays_to_the_same_output_bytes() {
    let dir = tmp("live");
    let live = dir.join("live");
    let scene = ["real_time_factor:=0.0", "publish_rate:=50.0", "damping.mass:=5.0"];
    let mut p = params(&scene);
    p.apply_override(&format!("record:={}", live.display())).unwrap();
    let node = TestNode::start_with("t_replay_live", p);
    let mut c = TestClient::new("t_replay_live");
    let meshes = c.subscribe::<DeformedMesh>(
        &format!("{}/mesh", node.fqn),
        "ductile_msgs/DeformedMesh",
        qos(true, false, 1),
    );
    wait_until("a first mesh", T, || drain(&meshes).pop());
    let (forces, grippers) = c.input_publishers(&node.fqn);
    // A held push, a timed one, a rejected one (NaN), a removal and a gripper state, spread
    // over the session at whatever steps they happen to arrive.
    forces.publish(push(1, -1.0, 0)).unwrap();
    wait_until("t > 0.2 s", T, || {
        drain(&meshes).into_iter().find(|m| m.header.stamp.seconds() > 0.2)
    });
    forces.publish(push(2, 2.0, 300_000_000)).unwrap();
    let mut nan = push(3, 1.0, 0);
    nan.force.x = f64::NAN;
    forces.publish(nan).unwrap();
    grippers
        .publish(GripperState {
            header: Header::default(),
            colliders: vec![],
        })
        .unwrap();
    wait_until("t > 0.6 s", T, || {
        drain(&meshes).into_iter().find(|m| m.header.stamp.seconds() > 0.6)
    });
    forces.publish(push(1, 0.0, 0)).unwrap();
    wait_until("t > 1.0 s", T, || {
        drain(&meshes).into_iter().find(|m| m.header.stamp.seconds() > 1.0)
    });
    drop(c);
    node.stop().unwrap();

    let bag = read_inputs(&live).unwrap();
    assert!(bag.simulation_timeline && bag.truncated.is_none());
    assert_eq!(bag.inputs.len(), 5, "{:?}", bag.inputs);
    let out = dir.join("replayed");
    let s = replay(&bag, &params(&scene), None, &out, Pace::Fast, |_, _| {}).unwrap();
    assert_eq!((s.forces, s.grippers, s.rejected), (4, 1, 1));
    let outputs = ["/mesh", "/stress_markers"];
    let a = messages(&live, &outputs);
    let b = messages(&out, &outputs);
    let end = b.last().unwrap().1;
    let a: Vec<_> = a.into_iter().filter(|m| m.1 <= end).collect();
    assert!(a.len() > 100, "{} live outputs", a.len());
    assert_eq!(a.len(), b.len(), "output counts differ");
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((&x.0, x.1), (&y.0, y.1), "different output sequence");
        assert!(x.2 == y.2, "{} at {} ns: bytes differ", x.0, x.1);
    }
    // The replay's bag holds its inputs too: replaying it again gives the same bytes.
    let again = dir.join("again");
    replay(
        &read_inputs(&out).unwrap(),
        &params(&scene),
        None,
        &again,
        Pace::Fast,
        |_, _| {},
    )
    .unwrap();
    assert!(messages(&again, &outputs) == b, "a second replay differs");
    std::fs::remove_dir_all(dir).ok();
}

/// A bag of forces on `/ductile/applied_force` at their times [ns], `end_time` [ns] long.
fn forces_bag(forces: Vec<(u64, AppliedForce)>, end_time: u64) -> ductile::replay::InputBag {
    ductile::replay::InputBag {
        inputs: forces
            .into_iter()
            .map(|(t, f)| (t, ductile::input::Input::Force(f)))
            .collect(),
        end_time,
        force_topic: Some("/ductile/applied_force".into()),
        gripper_topic: None,
        truncated: None,
        simulation_timeline: true,
    }
}

/// A small ductile bag: a held force and its removal, recorded headless.
fn small_bag(dir: &Path) -> PathBuf {
    let src = dir.join("src");
    // 2 s: ~200 outputs, several chunks (the inputs are in the first).
    let inputs = forces_bag(
        vec![(0, push(1, -1.0, 0)), (50_000_000, push(1, 0.0, 0))],
        2_000_000_000,
    );
    replay(&inputs, &params(&[]), None, &src, Pace::Fast, |_, _| {}).unwrap();
    src
}

#[test]
fn bad_bags_get_a_clear_error() {
    let dir = tmp("bad");
    let src = small_bag(&dir);
    let mcap_of = |d: &Path| d.join(format!("{}_0.mcap", d.file_name().unwrap().to_string_lossy()));
    let copy = |name: &str| {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        let meta = std::fs::read_to_string(src.join("metadata.yaml")).unwrap();
        std::fs::write(
            d.join("metadata.yaml"),
            meta.replace("src_0.mcap", &format!("{name}_0.mcap")),
        )
        .unwrap();
        std::fs::copy(mcap_of(&src), mcap_of(&d)).unwrap();
        d
    };
    let err = |d: &Path| read_inputs(d).unwrap_err().to_string();

    // Missing metadata.yaml (a recording killed before its end, from an older build): the one
    // MCAP file is read, with a note; with no MCAP file either, an error.
    let d = copy("nometa");
    std::fs::remove_file(d.join("metadata.yaml")).unwrap();
    let bag = read_inputs(&d).unwrap();
    assert_eq!(bag.inputs.len(), 2);
    let note = bag.truncated.unwrap();
    assert!(
        note.contains("no metadata.yaml") && note.contains("127 messages"),
        "{note}"
    );
    std::fs::remove_file(mcap_of(&d)).unwrap();
    assert!(err(&d).contains("no metadata.yaml"), "{}", err(&d));

    // Another storage plugin.
    let d = copy("sqlite");
    let m = std::fs::read_to_string(d.join("metadata.yaml")).unwrap();
    std::fs::write(
        d.join("metadata.yaml"),
        m.replace("storage_identifier: mcap", "storage_identifier: sqlite3"),
    )
    .unwrap();
    assert!(err(&d).contains("storage 'sqlite3' is not supported"), "{}", err(&d));

    // Not an MCAP file at all.
    let d = copy("garbage");
    std::fs::write(mcap_of(&d), b"this is not an mcap file").unwrap();
    assert!(err(&d).contains("not a readable MCAP file"), "{}", err(&d));

    // A flipped byte inside a chunk: the chunk CRC (or its decompression) fails.
    let d = copy("corrupt");
    let mut bytes = std::fs::read(mcap_of(&d)).unwrap();
    let mid = bytes.len() / 3;
    bytes[mid] ^= 0x5a;
    std::fs::write(mcap_of(&d), &bytes).unwrap();
    let e = read_inputs(&d).unwrap_err();
    assert!(
        matches!(e, ReplayError::Corrupt { .. } | ReplayError::Mcap { .. }),
        "{e}"
    );

    // Truncated: the complete chunks are replayed, with a warning saying what was lost.
    let d = copy("truncated");
    let bytes = std::fs::read(mcap_of(&d)).unwrap();
    std::fs::write(mcap_of(&d), &bytes[..bytes.len() * 3 / 5]).unwrap();
    let bag = read_inputs(&d).unwrap();
    let t = bag.truncated.expect("the truncation is reported");
    assert!(t.contains("ends inside a record") && t.contains("lost"), "{t}");
    assert_eq!(bag.inputs.len(), 2, "the inputs of the complete first chunk are kept");
    assert!(bag.end_time < 2_000_000_000, "later chunks are gone");
    eprintln!("{t}");

    // No input topic: only types replay does not take.
    let d = dir.join("noinputs");
    {
        let rec = ductile::record::Recorder::start(
            &d,
            vec![ductile::record::TopicSpec {
                name: "/diagnostics".into(),
                type_name: "diagnostic_msgs/msg/DiagnosticArray".into(),
                qos: ductile::topics::Qos {
                    reliable: true,
                    transient_local: false,
                    depth: 10,
                },
            }],
            16,
            "test",
        )
        .unwrap();
        rec.record(0, 5, &DiagnosticArray::default()).unwrap();
        rec.finish().unwrap();
    }
    let e = err(&d);
    assert!(
        e.contains("no input topic") && e.contains("/diagnostics (diagnostic_msgs/msg/DiagnosticArray)"),
        "{e}"
    );

    // An AppliedForce schema with another layout (radius as float32).
    let d = dir.join("layout");
    let text = ductile::msgdef::full_definition("ductile_msgs/AppliedForce")
        .unwrap()
        .replacen("float64 radius", "float32 radius", 1);
    forces_bag_file(&d, &text, &[(0, ductile::record::serialize(&push(1, 1.0, 0)).unwrap())]);
    let e = err(&d);
    assert!(e.contains("float32 radius") && e.contains("float64 radius"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}

/// With fracture on, replays of the same bag give the same cracks, byte for byte.
#[test]
fn replays_with_fracture_are_identical() {
    let dir = tmp("fracture");
    // The default beam, brittle at 10 kPa, without gravity, pulled along its length.
    let p = common::brittle_beam(&[]);
    let mut pull = push(1, 0.0, 200_000_000);
    pull.force = Vector3 {
        x: 50.0,
        y: 0.0,
        z: 0.0,
    };
    let bag = forces_bag(vec![(0, pull)], 600_000_000);
    let (a, b) = (dir.join("a"), dir.join("b"));
    replay(&bag, &p, None, &a, Pace::Fast, |_, _| {}).unwrap();
    replay(&bag, &p, None, &b, Pace::Fast, |_, _| {}).unwrap();
    let topics = ["/mesh", "/stress_markers", "/fracture"];
    let (ma, mb) = (messages(&a, &topics), messages(&b, &topics));
    let cracks = ma.iter().filter(|m| m.0.ends_with("/fracture")).count();
    assert!(cracks > 0, "nothing broke");
    assert!(ma == mb, "replays differ");
    std::fs::remove_dir_all(dir).ok();
}

/// What went wrong: a replay on a scene that rejected every input of the recording (73 of 73,
/// none live) exited 0 saying "(73 rejected, as live)". A replay that applies none of the
/// recording's inputs is now an error naming the first rejection; one that applies some is not.
#[test]
fn a_replay_that_rejects_every_input_is_an_error() {
    use ductile::record::{Recorder, TopicSpec};
    use ductile::topics::NodeTopic;
    let dir = tmp("all_rejected");
    let write = |name: &str, vertices: &[i32]| -> PathBuf {
        let bag = dir.join(name);
        let topic = TopicSpec {
            name: "/ductile/applied_force".into(),
            type_name: NodeTopic::Force.type_name().into(),
            qos: NodeTopic::Force.qos(),
        };
        let rec = Recorder::start(&bag, vec![topic], 16, "test").unwrap().blocking();
        for (i, &v) in vertices.iter().enumerate() {
            let mut f = push(i as u32 + 1, 1.0, 0);
            f.vertex = v;
            rec.record(0, i as u64 * 10_000_000, &f).unwrap();
        }
        rec.finish().unwrap();
        bag
    };
    // The default beam has 304 vertices: 100,000 is none of them.
    let bag = write("none", &[100_000, 100_000, 100_000]);
    let e = replay(
        &read_inputs(&bag).unwrap(),
        &params(&[]),
        None,
        &dir.join("none_out"),
        Pace::Fast,
        |_, _| {},
    )
    .unwrap_err();
    match &e {
        ReplayError::AllRejected { inputs: 3, first, .. } => assert!(first.contains("100000"), "{e}"),
        other => panic!("expected AllRejected, got {other}"),
    }
    let bag = write("some", &[100_000, 300]);
    let s = replay(
        &read_inputs(&bag).unwrap(),
        &params(&[]),
        None,
        &dir.join("some_out"),
        Pace::Fast,
        |_, _| {},
    )
    .unwrap();
    assert_eq!((s.forces, s.rejected), (2, 1));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_users_surface_is_replayed_on_its_topic() {
    let dir = tmp("surface");
    let p = params(&[
        "mesh.file:=data/surfaces/bunny.ply",
        "mesh.scale:=0.05",
        "mesh.fixed_box_min:=[]",
        "mesh.fixed_box_max:=[]",
        "gravity:=[0.0, 0.0, 0.0]",
        "publish_rate:=50.0",
    ]);
    let bag = forces_bag(vec![(0, push(1, -0.5, 100_000_000))], 200_000_000);
    let (a, b) = (dir.join("a"), dir.join("b"));
    replay(&bag, &p, None, &a, Pace::Fast, |_, _| {}).unwrap();
    replay(&bag, &p, None, &b, Pace::Fast, |_, _| {}).unwrap();
    let (ma, mb) = (messages(&a, &["/surface"]), messages(&b, &["/surface"]));
    // One ~/surface per ~/mesh (50 Hz over 0.2 s, and after the step the push took effect).
    let meshes = messages(&a, &["/mesh"]).len();
    assert!(
        ma.len() >= 10 && ma.len() == meshes,
        "{} surfaces, {meshes} meshes",
        ma.len()
    );
    assert!(ma == mb, "replays differ");
    let first: DeformedMesh = ductile::replay::decode(&ma[0].2).unwrap();
    assert_eq!(
        (first.positions.len(), first.surface_triangles.len()),
        (3 * 453, 3 * 902)
    );
    assert!(first.tets.is_empty());
    // `ductile render` of the bag draws the user's surface, not the grid's boundary.
    let (drawn, _) = ductile::replay::read_mesh(&a, None).unwrap();
    assert_eq!(drawn.surface_triangles.len(), 3 * 902);
    std::fs::remove_dir_all(dir).ok();
}

/// Writes a one-file rosbag2 directory `d` with `messages` (log time [ns], CDR bytes) on
/// `/ductile/applied_force`, whose `ros2msg` schema is `schema`.
fn forces_bag_file(d: &Path, schema: &str, messages: &[(u64, Vec<u8>)]) {
    std::fs::create_dir_all(d).unwrap();
    let name = d.file_name().unwrap().to_string_lossy().into_owned();
    let file = std::fs::File::create(d.join(format!("{name}_0.mcap"))).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(file))
        .unwrap();
    let sid = w
        .add_schema("ductile_msgs/msg/AppliedForce", "ros2msg", schema.as_bytes())
        .unwrap();
    let ch = w
        .add_channel(sid, "/ductile/applied_force", "cdr", &Default::default())
        .unwrap();
    for (seq, (t, data)) in messages.iter().enumerate() {
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: seq as u32 + 1,
            log_time: *t,
            publish_time: *t,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
    std::fs::write(
        d.join("metadata.yaml"),
        format!(
            "rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n  relative_file_paths:\n    - {name}_0.mcap\n"
        ),
    )
    .unwrap();
}

/// Writes `forces` (at their times [ns]) as a bag of the `AppliedForce` layout before `object`
/// existed: its schema is today's full definition without the last field, and its messages are
/// serialized in that layout.
fn v1_forces_bag(d: &Path, forces: &[(u64, AppliedForceV1)]) {
    let text = ductile::msgdef::full_definition("ductile_msgs/AppliedForce").unwrap();
    // The root definition comes first, up to the first separator of a dependency.
    let (root, deps) = text.split_at(text.find("\n=====").unwrap());
    let old: Vec<&str> = root
        .lines()
        .filter(|l| {
            l.trim() != "string object"
                && !l.contains("empty = the first object")
                && !l.contains("indices of its ~/NAME/mesh")
        })
        .collect();
    assert_eq!(
        old.len() + 3,
        root.lines().count(),
        "the field and its two comment lines"
    );
    let text = format!("{}{deps}", old.join("\n"));
    assert!(!text.contains("string object"));
    let messages: Vec<(u64, Vec<u8>)> = forces
        .iter()
        .map(|(t, f)| (*t, ductile::record::serialize(f).unwrap()))
        .collect();
    forces_bag_file(d, &text, &messages);
}

/// A bag recorded before `AppliedForce` had its `object` field replays, its forces on the
/// first object: the same output bytes as the same forces in today's layout.
#[test]
fn a_bag_from_before_applied_force_object_replays_on_the_first_object() {
    let dir = tmp("v1");
    let v1 = |f: AppliedForce| AppliedForceV1 {
        header: f.header,
        id: f.id,
        vertex: f.vertex,
        point: f.point,
        radius: f.radius,
        force: f.force,
        duration: f.duration,
    };
    let forces = [(0, push(1, -1.0, 0)), (100_000_000, push(1, 0.0, 0))];
    let old = dir.join("old");
    v1_forces_bag(&old, &forces.clone().map(|(t, f)| (t, v1(f))));
    // The old layout is 4 bytes shorter (an empty string is a 4-byte length and a NUL, padded).
    let (a, b) = (
        ductile::record::serialize(&v1(push(1, 1.0, 0))).unwrap().len(),
        ductile::record::serialize(&push(1, 1.0, 0)).unwrap().len(),
    );
    assert!(a < b, "{a} vs {b} bytes");

    let bag = read_inputs(&old).unwrap();
    let read: Vec<(u64, AppliedForce)> = bag
        .inputs
        .iter()
        .map(|(t, i)| match i {
            ductile::input::Input::Force(f) => (*t, f.clone()),
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(
        read,
        forces.to_vec(),
        "decoded as today's AppliedForce on the first object"
    );

    let p = params(&["publish_rate:=50.0"]);
    let (from_old, from_new) = (dir.join("from_old"), dir.join("from_new"));
    let s = replay(&bag, &p, None, &from_old, Pace::Fast, |_, _| {}).unwrap();
    assert_eq!((s.forces, s.rejected), (2, 0));
    let today = forces_bag(forces.to_vec(), bag.end_time);
    replay(&today, &p, None, &from_new, Pace::Fast, |_, _| {}).unwrap();
    let (ma, mb) = (messages(&from_old, &["/mesh"]), messages(&from_new, &["/mesh"]));
    assert!(ma.len() >= 5, "{} meshes", ma.len());
    assert!(ma == mb, "the old bag's replay differs from today's layout's");
    // The forces were applied, not dropped: the meshes differ from a replay without them.
    let none = dir.join("none");
    replay(
        &forces_bag(vec![], bag.end_time),
        &p,
        None,
        &none,
        Pace::Fast,
        |_, _| {},
    )
    .unwrap();
    assert!(
        messages(&none, &["/mesh"]) != ma,
        "the old bag's forces changed nothing"
    );
    // In a scene of named objects, the old bag's force acts on the first object: the same as
    // naming it.
    let two = Params::defaults()
        .with_file(Path::new("config/two_objects_demo.yaml"), "ductile")
        .unwrap();
    let mut f = push(1, 0.5, 100_000_000);
    f.vertex = 10;
    let old_named = dir.join("old_named");
    v1_forces_bag(&old_named, &[(0, v1(f.clone()))]);
    let bag = read_inputs(&old_named).unwrap();
    let (a, b) = (dir.join("named_a"), dir.join("named_b"));
    let s = replay(&bag, &two, None, &a, Pace::Fast, |_, _| {}).unwrap();
    assert_eq!((s.forces, s.rejected), (1, 0));
    f.object = "soft".into();
    replay(
        &forces_bag(vec![(0, f)], bag.end_time),
        &two,
        None,
        &b,
        Pace::Fast,
        |_, _| {},
    )
    .unwrap();
    let outputs = ["/mesh", "/contacts"];
    assert!(
        messages(&a, &outputs) == messages(&b, &outputs),
        "not the same as a force on `soft`"
    );
    std::fs::remove_dir_all(dir).ok();
}

/// A scene of named objects records and replays on each object's topics, the same bytes twice,
/// with a force on the second object by name moving that object only.
#[test]
fn a_scene_of_named_objects_replays_on_its_topics() {
    let dir = tmp("objects");
    let p = Params::defaults()
        .with_file(Path::new("config/two_objects_demo.yaml"), "ductile")
        .unwrap();
    // Vertex 10 of `firm` (its own index), pushed up for 0.1 s.
    let mut f = push(1, 0.5, 100_000_000);
    f.vertex = 10;
    f.object = "firm".into();
    let bag = forces_bag(vec![(0, f)], 300_000_000);
    let (a, b) = (dir.join("a"), dir.join("b"));
    let s = replay(&bag, &p, None, &a, Pace::Fast, |_, _| {}).unwrap();
    assert_eq!((s.forces, s.rejected), (1, 0));
    replay(&bag, &p, None, &b, Pace::Fast, |_, _| {}).unwrap();
    let topics = |d: &Path| {
        let mut t: Vec<String> = messages(d, &[""]).into_iter().map(|m| m.0).collect();
        t.sort();
        t.dedup();
        t
    };
    assert_eq!(
        topics(&a),
        [
            "/ductile/applied_force",
            "/ductile/contacts",
            "/ductile/firm/mesh",
            "/ductile/soft/mesh",
            "/ductile/stress_markers",
        ]
    );
    let outputs = ["/mesh", "/contacts", "/stress_markers"];
    assert!(messages(&a, &outputs) == messages(&b, &outputs), "replays differ");
    // Each object's mesh is its own (150 vertices each). Against the same scene unpushed, `firm`
    // moved and `soft` did not: they are 4 cm apart, so `soft` differs only by the solves'
    // tolerance. Each solve is exact to 1e-6 of its whole right-hand side, so a step's error in
    // soft's velocity is at most 1e-6 of the largest change, firm's; summed over the steps that
    // is at most 1e-6 of firm's path (some 7 cm): under 0.1 µm, and 1 µm is the bound.
    let c = dir.join("unpushed");
    replay(&forces_bag(vec![], 300_000_000), &p, None, &c, Pace::Fast, |_, _| {}).unwrap();
    let moved = |topic: &str| {
        let (x, y) = (messages(&a, &[topic]), messages(&c, &[topic]));
        assert_eq!(x.len(), y.len());
        let last = |m: &[(String, u64, Vec<u8>)]| -> Vec<f64> {
            let d: DeformedMesh = ductile::replay::decode(&m.last().unwrap().2).unwrap();
            assert_eq!(d.positions.len(), 3 * 150);
            d.positions.iter().map(|&p| p as f64).collect()
        };
        last(&x)
            .iter()
            .zip(last(&y))
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
    };
    let (soft, firm) = (moved("/soft/mesh"), moved("/firm/mesh"));
    eprintln!("against the unpushed replay: firm moved {firm:.3e} m, soft {soft:.3e} m");
    // 0.5 N up against firm's 0.39 N weight for 0.1 s: it lifts by millimetres.
    assert!(firm > 1e-3, "firm moved {firm} m");
    assert!(soft < 1e-6, "soft moved {soft} m");
    std::fs::remove_dir_all(dir).ok();
}
