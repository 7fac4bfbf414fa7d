//! Recording to a rosbag2 directory as `ros2 bag record -s mcap` writes it: `NAME/metadata.yaml`
//! (rosbag2 version 8) and `NAME/NAME_0.mcap` (profile `ros2`, one `ros2msg` schema per type
//! with the full definition text, `cdr` channels with `offered_qos_profiles`, zstd chunks,
//! summary and indexes).
//!
//! Messages are serialized (CDR, little endian, with the 4-byte encapsulation header) by the
//! caller and handed to a writer thread through a bounded queue, so the simulation never waits
//! on the disk. When the queue is full the message is not recorded and the loss is counted
//! ([`Recorder::dropped`]); the node reports the count in `/diagnostics`.
//!
//! Log times are simulation time [ns]: the time of the step at which an input took effect, or
//! the stamp of an output. Publish times are the wall clock.

use crate::msgdef::full_definition;
#[cfg(test)]
use crate::topics::NodeTopic;
use crate::topics::Qos;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// The CDR encapsulation header: CDR, little endian, no options.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Name of the metadata record that marks log times as simulation time.
pub const TIMELINE_RECORD: &str = "ductile";

/// Messages the queue holds before recording drops (about 2 s of the default outputs).
pub const QUEUE_CAPACITY: usize = 4096;
/// Bytes the queue holds before recording drops (or, blocking, waits): with a large mesh the
/// message count alone allowed 70 GB behind a writer that fell behind. A message larger than
/// this alone is queued alone.
pub const QUEUE_BYTES: usize = 512 << 20;

/// A chunk is closed and written out at least this often [wall-clock s], so that a killed
/// recording loses at most about this much.
pub const CHUNK_PERIOD_S: f64 = 1.0;

/// `custom_data.ductile_recording` in `metadata.yaml`: written at the start, completed at the end.
pub const RECORDING_IN_PROGRESS: &str = "in progress";
pub const RECORDING_COMPLETE: &str = "complete";

/// A topic to record.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSpec {
    /// Fully qualified name, e.g. `/ductile/mesh`.
    pub name: String,
    /// ROS type name `package/msg/Type`.
    pub type_name: String,
    pub qos: Qos,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{0}: already exists (a recording never overwrites one)")]
    Exists(PathBuf),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("schema of {type_name}: {message}")]
    Schema { type_name: String, message: String },
    #[error("CDR serialization of {topic}: {message}")]
    Serialize { topic: String, message: String },
    #[error("the recording thread stopped: {0}")]
    Thread(String),
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct BagSummary {
    pub dir: PathBuf,
    pub messages: u64,
    /// Messages per topic name.
    pub per_topic: BTreeMap<String, u64>,
    /// Messages that did not fit in the queue and were not recorded.
    pub dropped: u64,
}

struct Item {
    channel: usize,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

/// A running recording.
pub struct Recorder {
    tx: Option<SyncSender<Item>>,
    thread: Option<JoinHandle<Result<BagSummary, RecordError>>>,
    dropped: Arc<AtomicU64>,
    /// Bytes queued and not yet written (the writer subtracts what it takes).
    queued: Arc<AtomicUsize>,
    /// Why the writer stopped (a write error: full disk, I/O error), once it has.
    failure: Arc<Mutex<Option<String>>>,
    topics: Vec<TopicSpec>,
    /// Wait for room in the queue instead of dropping (headless replay: nothing is live).
    blocking: bool,
}

/// CDR bytes of `msg` with the encapsulation header (what DDS carries and rosbag2 stores).
pub fn serialize<T: Serialize>(msg: &T) -> Result<Vec<u8>, String> {
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(msg).map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

impl Recorder {
    /// Creates `dir` (which must not exist) and starts the writer thread. `library` names the
    /// writer in the MCAP header.
    pub fn start(dir: &Path, topics: Vec<TopicSpec>, capacity: usize, library: &str) -> Result<Self, RecordError> {
        if dir.exists() {
            return Err(RecordError::Exists(dir.to_path_buf()));
        }
        let io = |source| RecordError::Io {
            path: dir.to_path_buf(),
            source,
        };
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "bag".into());
        // Schemas first, so that an unknown type fails before anything is created.
        let mut schemas = BTreeMap::new();
        for t in &topics {
            if !schemas.contains_key(&t.type_name) {
                let text = full_definition(&t.type_name).map_err(|message| RecordError::Schema {
                    type_name: t.type_name.clone(),
                    message,
                })?;
                schemas.insert(t.type_name.clone(), text);
            }
        }
        std::fs::create_dir_all(dir).map_err(io)?;
        let file_name = format!("{name}_0.mcap");
        let path = dir.join(&file_name);
        let file = std::fs::File::create(&path).map_err(|source| RecordError::Io {
            path: path.clone(),
            source,
        })?;
        Self::start_on(dir, file_name, topics, schemas, capacity, library, BufWriter::new(file))
    }

    /// [`Recorder::start`] on the open output `out` of the MCAP file `file_name` in `dir`.
    fn start_on<W: Output>(
        dir: &Path,
        file_name: String,
        topics: Vec<TopicSpec>,
        schemas: BTreeMap<String, String>,
        capacity: usize,
        library: &str,
        out: W,
    ) -> Result<Self, RecordError> {
        let io = |source| RecordError::Io {
            path: dir.to_path_buf(),
            source,
        };
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(library)
            .compression(Some(mcap::Compression::Zstd))
            .create(out)?;
        // First in the data section, so that even a truncated recording says what its log
        // times are.
        writer.write_metadata(&mcap::records::Metadata {
            name: TIMELINE_RECORD.into(),
            metadata: BTreeMap::from([("timeline".to_string(), "simulation".to_string())]),
        })?;
        let mut schema_ids = BTreeMap::new();
        for (ty, text) in &schemas {
            schema_ids.insert(ty.clone(), writer.add_schema(ty, "ros2msg", text.as_bytes())?);
        }
        let mut channels = Vec::new();
        for t in &topics {
            let meta = BTreeMap::from([
                ("offered_qos_profiles".to_string(), t.qos.offered_qos_profiles()),
                ("topic_type_hash".to_string(), topic_hash(&t.type_name)),
            ]);
            channels.push(writer.add_channel(schema_ids[&t.type_name], &t.name, "cdr", &meta)?);
        }
        // metadata.yaml from the start (with no counts yet), so that a recording killed before
        // its end is still a bag that tools open; finish() writes the counts.
        write_metadata_file(
            dir,
            &metadata_yaml(&topics, &vec![0; topics.len()], &file_name, 0, 0, false),
        )?;
        let (tx, rx) = sync_channel::<Item>(capacity);
        let dropped = Arc::new(AtomicU64::new(0));
        let queued = Arc::new(AtomicUsize::new(0));
        let q = Arc::clone(&queued);
        let failure = Arc::new(Mutex::new(None));
        let (d, f) = (Arc::clone(&dropped), Arc::clone(&failure));
        let t2 = topics.clone();
        let dir2 = dir.to_path_buf();
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                let path = dir2.join(&file_name);
                let r = write_loop(writer, rx, channels, t2, dir2, file_name, d, q);
                if let Err(e) = &r {
                    // The receiver is gone with this thread: senders see that and stop.
                    let mut why = format!("{}: {e}", path.display());
                    let (mut last, mut cause) = (e.to_string(), std::error::Error::source(e));
                    while let Some(c) = cause {
                        let text = c.to_string();
                        if !last.ends_with(&text) {
                            why.push_str(&format!(": {text}"));
                        }
                        (last, cause) = (text, c.source());
                    }
                    *f.lock().unwrap_or_else(|p| p.into_inner()) = Some(why);
                }
                r
            })
            .map_err(io)?;
        Ok(Recorder {
            tx: Some(tx),
            thread: Some(thread),
            dropped,
            queued,
            failure,
            topics,
            blocking: false,
        })
    }

    /// From now on, wait for room in the queue rather than drop a message.
    pub fn blocking(mut self) -> Self {
        self.blocking = true;
        self
    }

    pub fn topics(&self) -> &[TopicSpec] {
        &self.topics
    }

    /// Index of topic `name` among the recorded ones.
    pub fn channel(&self, name: &str) -> Option<usize> {
        self.topics.iter().position(|t| t.name == name)
    }

    /// Queues already serialized `data` on `channel` at simulation time `log_time` [ns];
    /// `false` (and counted) if the queue is full ([`QUEUE_CAPACITY`] messages or
    /// [`QUEUE_BYTES`]).
    pub fn record_bytes(&self, channel: usize, log_time: u64, data: Vec<u8>) -> bool {
        let Some(tx) = &self.tx else { return false };
        let len = data.len();
        let full = |queued: usize| queued > 0 && queued + len > QUEUE_BYTES;
        if self.blocking {
            // Wait for the writer to take enough (it subtracts as it takes).
            while full(self.queued.load(Ordering::Acquire)) {
                if self.thread.as_ref().is_none_or(|t| t.is_finished()) {
                    return false;
                }
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        } else if full(self.queued.load(Ordering::Acquire)) {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        let item = Item {
            channel,
            log_time,
            publish_time: wall_ns(),
            data,
        };
        // Counted before it is queued: the writer may take it at once.
        self.queued.fetch_add(len, Ordering::AcqRel);
        if self.blocking {
            let sent = tx.send(item).is_ok();
            if !sent {
                self.queued.fetch_sub(len, Ordering::AcqRel);
            }
            return sent;
        }
        match tx.try_send(item) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.queued.fetch_sub(len, Ordering::AcqRel);
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
            // The writer stopped on an error ([`Recorder::failure`]): not a drop.
            Err(TrySendError::Disconnected(_)) => {
                self.queued.fetch_sub(len, Ordering::AcqRel);
                false
            }
        }
    }

    /// Serializes and queues `msg` on `channel` at simulation time `log_time` [ns].
    pub fn record<T: Serialize>(&self, channel: usize, log_time: u64, msg: &T) -> Result<bool, RecordError> {
        let data = serialize(msg).map_err(|message| RecordError::Serialize {
            topic: self.topics[channel].name.clone(),
            message,
        })?;
        Ok(self.record_bytes(channel, log_time, data))
    }

    /// Messages not recorded because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Why the recording stopped, if a write failed (e.g. the disk is full): the file and the
    /// cause. What was written before stays replayable (its complete chunks).
    pub fn failure(&self) -> Option<String> {
        self.failure.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Writes everything queued, finishes the MCAP file (summary, indexes) and writes
    /// `metadata.yaml`.
    pub fn finish(mut self) -> Result<BagSummary, RecordError> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<BagSummary, RecordError> {
        drop(self.tx.take());
        let thread = self
            .thread
            .take()
            .ok_or_else(|| RecordError::Thread("already finished".into()))?;
        thread
            .join()
            .map_err(|_| RecordError::Thread("the recording thread panicked".into()))?
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.finish_inner();
        }
    }
}

fn write_loop<W: Output>(
    mut writer: mcap::Writer<W>,
    rx: Receiver<Item>,
    channels: Vec<u16>,
    topics: Vec<TopicSpec>,
    dir: PathBuf,
    file_name: String,
    dropped: Arc<AtomicU64>,
    queued: Arc<AtomicUsize>,
) -> Result<BagSummary, RecordError> {
    let mut counts = vec![0u64; topics.len()];
    let mut sequence = vec![0u32; topics.len()];
    let (mut first, mut last) = (u64::MAX, 0u64);
    let period = std::time::Duration::from_secs_f64(CHUNK_PERIOD_S);
    let mut chunk_started = std::time::Instant::now();
    let mut pending = false;
    loop {
        let item = match rx.recv_timeout(period.saturating_sub(chunk_started.elapsed())) {
            Ok(item) => item,
            Err(RecvTimeoutError::Timeout) => {
                if pending {
                    writer.flush()?;
                    pending = false;
                }
                chunk_started = std::time::Instant::now();
                continue;
            }
            Err(RecvTimeoutError::Disconnected) => break,
        };
        queued.fetch_sub(item.data.len(), Ordering::AcqRel);
        if !pending {
            chunk_started = std::time::Instant::now();
        }
        sequence[item.channel] = sequence[item.channel].wrapping_add(1);
        writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channels[item.channel],
                sequence: sequence[item.channel],
                log_time: item.log_time,
                publish_time: item.publish_time,
            },
            &item.data,
        )?;
        counts[item.channel] += 1;
        first = first.min(item.log_time);
        last = last.max(item.log_time);
        pending = true;
        if chunk_started.elapsed() >= period {
            writer.flush()?;
            pending = false;
        }
    }
    let total: u64 = counts.iter().sum();
    if total == 0 {
        first = 0;
    }
    let metadata = metadata_yaml(&topics, &counts, &file_name, first, last.saturating_sub(first), true);
    writer.write_metadata(&mcap::records::Metadata {
        name: "rosbag2".into(),
        metadata: BTreeMap::from([("serialized_metadata".to_string(), metadata.clone())]),
    })?;
    writer.write_metadata(&mcap::records::Metadata {
        name: "ductile".into(),
        metadata: BTreeMap::from([
            ("timeline".to_string(), "simulation".to_string()),
            (
                "dropped_messages".to_string(),
                dropped.load(Ordering::Relaxed).to_string(),
            ),
        ]),
    })?;
    writer.finish()?;
    writer.into_inner().sync().map_err(|source| RecordError::Io {
        path: dir.join(&file_name),
        source,
    })?;
    write_metadata_file(&dir, &metadata)?;
    Ok(BagSummary {
        dir,
        messages: total,
        per_topic: topics.iter().map(|t| t.name.clone()).zip(counts).collect(),
        dropped: dropped.load(Ordering::Relaxed),
    })
}

/// Where the MCAP file is written: flushed and synced to its storage at the end.
trait Output: Write + Seek + Send + 'static {
    fn sync(&mut self) -> std::io::Result<()>;
}

impl Output for BufWriter<std::fs::File> {
    fn sync(&mut self) -> std::io::Result<()> {
        self.flush()?;
        self.get_ref().sync_all()
    }
}

/// Writes `dir/metadata.yaml` with the body `metadata` (replaced whole: written beside, then
/// renamed, so that a kill never leaves half a file).
/// The RIHS01 hash of a recorded type (its schema was built from the same definitions, so the
/// hash exists for every type a recording accepted).
fn topic_hash(type_name: &str) -> String {
    crate::msgdef::type_hash(type_name).unwrap_or_default()
}

fn write_metadata_file(dir: &Path, metadata: &str) -> Result<(), RecordError> {
    let (path, part) = (dir.join("metadata.yaml"), dir.join(".metadata.yaml.part"));
    let io = |source| RecordError::Io {
        path: path.clone(),
        source,
    };
    std::fs::write(&part, format!("rosbag2_bagfile_information:\n{}", indent(metadata))).map_err(io)?;
    std::fs::rename(&part, &path).map_err(io)
}

fn indent(s: &str) -> String {
    s.lines().map(|l| format!("  {l}\n")).collect()
}

/// `s` as a YAML double-quoted scalar (one line, whatever it contains).
fn yaml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// The body of `rosbag2_bagfile_information` (rosbag2 version 8).
/// `complete`: the recording has finished (else the counts are not known yet).
fn metadata_yaml(
    topics: &[TopicSpec],
    counts: &[u64],
    file: &str,
    start: u64,
    duration: u64,
    complete: bool,
) -> String {
    let total: u64 = counts.iter().sum();
    let mut y = String::new();
    y.push_str("version: 8\nstorage_identifier: mcap\n");
    y.push_str(&format!("duration:\n  nanoseconds: {duration}\n"));
    y.push_str(&format!("starting_time:\n  nanoseconds_since_epoch: {start}\n"));
    y.push_str(&format!("message_count: {total}\ntopics_with_message_count:\n"));
    for (t, c) in topics.iter().zip(counts) {
        y.push_str(&format!(
            "  - topic_metadata:\n      name: {}\n      type: {}\n      serialization_format: cdr\n      offered_qos_profiles: {}\n      type_description_hash: {}\n    message_count: {c}\n",
            yaml_string(&t.name),
            yaml_string(&t.type_name),
            yaml_string(&t.qos.offered_qos_profiles()),
            yaml_string(&topic_hash(&t.type_name)),
        ));
    }
    y.push_str("compression_format: \"\"\ncompression_mode: \"\"\n");
    y.push_str(&format!("relative_file_paths:\n  - {}\n", yaml_string(file)));
    y.push_str(&format!(
        "files:\n  - path: {}\n    starting_time:\n      nanoseconds_since_epoch: {start}\n    duration:\n      nanoseconds: {duration}\n    message_count: {total}\n",
        yaml_string(file)
    ));
    let state = if complete {
        RECORDING_COMPLETE
    } else {
        RECORDING_IN_PROGRESS
    };
    y.push_str(&format!(
        "custom_data:\n  ductile_recording: {}\nros_distro: jazzy\n",
        yaml_string(state)
    ));
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disk that fills up after `room` bytes: every later write fails as `write(2)` does on
    /// a full file system.
    struct FullDisk {
        data: std::io::Cursor<Vec<u8>>,
        room: usize,
    }

    impl Write for FullDisk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            let pos = self.data.position() as usize;
            if pos + buf.len() > self.room {
                return Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
            }
            self.data.write(buf)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Seek for FullDisk {
        fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
            self.data.seek(to)
        }
    }

    impl Output for FullDisk {
        fn sync(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// What went wrong: on a full disk the node said for 12 s that "the recorder fell behind",
    /// and the real error came only at shutdown. Now the writer stops at the first failed write
    /// (within a chunk period), says why and where, and counts nothing as dropped.
    #[test]
    fn a_full_disk_stops_the_recording_with_its_cause() {
        let dir = std::env::temp_dir().join(format!("ductile_full_disk_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let topics = vec![TopicSpec {
            name: "/ductile/mesh".into(),
            type_name: NodeTopic::Mesh.type_name().into(),
            qos: NodeTopic::Mesh.qos(),
        }];
        let schemas = BTreeMap::from([(
            NodeTopic::Mesh.type_name().to_string(),
            full_definition(NodeTopic::Mesh.type_name()).unwrap(),
        )]);
        let disk = FullDisk {
            data: std::io::Cursor::new(Vec::new()),
            room: 64 * 1024,
        };
        let r = Recorder::start_on(&dir, "bag_0.mcap".into(), topics, schemas, 64, "test", disk).unwrap();
        // Incompressible payloads of 4 kB at 1 kHz: the 64 kB fill within the first chunk
        // period; the writer must have stopped within two periods.
        let mut h = 1u64;
        let start = std::time::Instant::now();
        while r.failure().is_none() {
            assert!(
                start.elapsed().as_secs_f64() < 3.0 * CHUNK_PERIOD_S,
                "no failure reported"
            );
            let data: Vec<u8> = (0..4096)
                .map(|_| {
                    h ^= h << 13;
                    h ^= h >> 7;
                    h ^= h << 17;
                    h as u8
                })
                .collect();
            r.record_bytes(0, 0, data);
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        let failure = r.failure().unwrap();
        assert!(failure.contains("bag_0.mcap"), "{failure}");
        assert!(failure.to_lowercase().contains("no space"), "{failure}");
        assert!(!r.record_bytes(0, 0, vec![0; 8]), "accepted after the failure");
        assert_eq!(r.dropped(), 0, "the failure was counted as drops");
        assert!(r.finish().is_err());
        std::fs::remove_dir_all(dir).ok();
    }
}
