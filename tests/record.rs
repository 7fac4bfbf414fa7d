//! The recorder: a rosbag2 directory readable by the MCAP reader, and a writer that falls
//! behind drops and counts, never blocks the caller or loses count.
#![cfg(feature = "record")]

use ductile::msgs::{DeformedMesh, Header, Time};
use ductile::record::{Recorder, TopicSpec};
use ductile::topics::NodeTopic;

fn mesh(i: u32, n: usize) -> DeformedMesh {
    DeformedMesh {
        header: Header {
            stamp: Time { sec: 0, nanosec: i },
            frame_id: "world".into(),
        },
        positions: (0..n).map(|k| (k as f32) * 1e-3 + i as f32).collect(),
        ..Default::default()
    }
}

fn spec() -> Vec<TopicSpec> {
    vec![TopicSpec {
        name: "/ductile/mesh".into(),
        type_name: NodeTopic::Mesh.type_name().into(),
        qos: NodeTopic::Mesh.qos(),
    }]
}

fn read_back(dir: &std::path::Path) -> Vec<(u64, Vec<u8>)> {
    let name = dir.file_name().unwrap().to_string_lossy().into_owned();
    let buf = std::fs::read(dir.join(format!("{name}_0.mcap"))).unwrap();
    let summary = mcap::Summary::read(&buf).unwrap().expect("a summary section");
    assert_eq!(summary.schemas.len(), 1);
    let schema = summary.schemas.values().next().unwrap();
    assert_eq!(
        (schema.name.as_str(), schema.encoding.as_str()),
        ("ductile_msgs/msg/DeformedMesh", "ros2msg")
    );
    let ch = summary.channels.values().next().unwrap();
    assert_eq!(ch.message_encoding, "cdr");
    assert!(ch.metadata["offered_qos_profiles"].contains("reliability: 1"));
    let options = mcap::read::Options::ValidateChunkCrcs.into();
    mcap::MessageStream::new_with_options(&buf, options)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.log_time, m.data.into_owned())
        })
        .collect()
}

#[test]
fn recorded_messages_read_back_byte_for_byte() {
    let dir = std::env::temp_dir().join(format!("ductile_record_{}_ok", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let rec = Recorder::start(&dir, spec(), 64, "test").unwrap();
    let mut sent = Vec::new();
    for i in 0..50 {
        let m = mesh(i, 300);
        sent.push((u64::from(i) * 1_000_000, ductile::record::serialize(&m).unwrap()));
        assert!(rec.record(0, u64::from(i) * 1_000_000, &m).unwrap());
        std::thread::sleep(std::time::Duration::from_micros(200));
    }
    let s = rec.finish().unwrap();
    assert_eq!((s.messages, s.dropped), (50, 0));
    assert_eq!(read_back(&dir), sent);
    // The 4-byte CDR header, then the message.
    assert_eq!(&sent[0].1[..4], &[0, 1, 0, 0]);
    let meta = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert!(
        meta.contains("version: 8") && meta.contains("message_count: 50"),
        "{meta}"
    );
    // A recording never overwrites one.
    assert!(Recorder::start(&dir, spec(), 64, "test").is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_recorder_that_falls_behind_counts_what_it_drops() {
    let dir = std::env::temp_dir().join(format!("ductile_record_{}_behind", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // A queue of 2 and 2,000 large messages as fast as the caller can serialize them: the
    // writer (zstd on another thread) cannot keep up.
    let rec = Recorder::start(&dir, spec(), 2, "test").unwrap();
    let m = mesh(0, 30_000);
    let data = ductile::record::serialize(&m).unwrap();
    let mut accepted = 0u64;
    for i in 0..2000u64 {
        if rec.record_bytes(0, i, data.clone()) {
            accepted += 1;
        }
    }
    let dropped = rec.dropped();
    assert!(dropped > 0, "nothing dropped: the test did not overload the writer");
    assert_eq!(accepted + dropped, 2000);
    let s = rec.finish().unwrap();
    assert_eq!((s.messages, s.dropped), (accepted, dropped));
    // What was accepted is all there, in order, and the file is valid.
    let back = read_back(&dir);
    assert_eq!(back.len() as u64, accepted);
    assert!(back.windows(2).all(|w| w[0].0 < w[1].0));
    std::fs::remove_dir_all(&dir).ok();
}
