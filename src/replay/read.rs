//! Reading a bag: its input topics (found by type), checked against the schemas they were
//! recorded with, on the simulation timeline; and the last mesh (`ductile render`).

use super::*;

/// The inputs of a bag, on the simulation timeline.
#[derive(Debug, Clone)]
pub struct InputBag {
    /// `(time [ns], input)` in bag order.
    pub inputs: Vec<(u64, Input)>,
    /// Last log time of any message [ns]: replay runs until then.
    pub end_time: u64,
    /// Topic of the forces (their node's outputs are named beside it).
    pub force_topic: Option<String>,
    pub gripper_topic: Option<String>,
    /// Set when the file was cut short: what was read and what was lost.
    pub truncated: Option<String>,
    /// Whether log times were simulation time (a ductile recording).
    pub simulation_timeline: bool,
}

fn mcap_err(path: &Path, e: mcap::McapError) -> ReplayError {
    match e {
        mcap::McapError::BadChunkCrc { .. }
        | mcap::McapError::BadDataCrc { .. }
        | mcap::McapError::BadSummaryCrc { .. } => ReplayError::Corrupt {
            path: path.into(),
            message: e.to_string(),
        },
        e => ReplayError::Mcap {
            path: path.into(),
            message: e.to_string(),
        },
    }
}

/// The largest record a bag may hold, compressed or not [bytes]: a length beyond it (a
/// corrupted length field) is an error, not an allocation.
pub const MAX_RECORD_BYTES: usize = 256 << 20;

/// A bag channel: its topic, message encoding and schema (name, encoding, text).
struct BagChannel {
    topic: String,
    message_encoding: String,
    schema: Option<(String, String, Vec<u8>)>,
}

/// One message of a bag.
struct BagMessage<'a> {
    channel_id: u16,
    channel: &'a BagChannel,
    log_time: u64,
    data: &'a [u8],
}

/// Why reading the messages of a bag stopped early.
enum ReadStop {
    Mcap(mcap::McapError),
    Replay(ReplayError),
}

/// Reads the messages of the MCAP file `buf` in order, calling `on_message` for each. Every
/// record length is bounded by [`MAX_RECORD_BYTES`] and by what the file holds, and each chunk's
/// CRC is checked before any of its records is read, so a corrupted file gives an error, never
/// an allocation by a corrupted length or a message from a damaged chunk.
fn read_messages(
    buf: &[u8],
    channels: &mut std::collections::BTreeMap<u16, BagChannel>,
    mut on_message: impl FnMut(BagMessage) -> Result<(), ReplayError>,
) -> Result<(), ReadStop> {
    use mcap::records::Record;
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(MAX_RECORD_BYTES),
    );
    let mut schemas: std::collections::BTreeMap<u16, (String, String, Vec<u8>)> = Default::default();
    let mut at = 0usize;
    while let Some(event) = reader.next_event() {
        match event.map_err(ReadStop::Mcap)? {
            LinearReadEvent::ReadRequest(n) => {
                let n = n.min(buf.len() - at);
                reader.insert(n).copy_from_slice(&buf[at..at + n]);
                reader.notify_read(n);
                at += n;
            }
            LinearReadEvent::Record { data, opcode } => {
                match mcap::parse_record(opcode, data).map_err(ReadStop::Mcap)? {
                    Record::Schema { header, data } => {
                        schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
                    }
                    Record::Channel(c) => {
                        let schema = schemas.get(&c.schema_id).cloned();
                        channels.insert(
                            c.id,
                            BagChannel {
                                topic: c.topic,
                                message_encoding: c.message_encoding,
                                schema,
                            },
                        );
                    }
                    Record::Message { header, data } => {
                        let channel =
                            channels
                                .get(&header.channel_id)
                                .ok_or(ReadStop::Mcap(mcap::McapError::UnknownChannel(
                                    header.sequence,
                                    header.channel_id,
                                )))?;
                        on_message(BagMessage {
                            channel_id: header.channel_id,
                            channel,
                            log_time: header.log_time,
                            data: &data,
                        })
                        .map_err(ReadStop::Replay)?;
                    }
                    _ => {}
                }
            }
        }
    }
    Ok(())
}

/// `(field name, type)` in order.
type Layout = Vec<(String, String)>;

/// Field layouts of each section of a full ros2msg definition, by type name.
fn layouts(text: &str, root: &str) -> Result<Vec<(String, Layout)>, String> {
    let sep = format!("{}\n", "=".repeat(80));
    let mut out = Vec::new();
    for (i, part) in text.split(sep.as_str()).enumerate() {
        let (name, body) = if i == 0 {
            (root.replacen("/msg/", "/", 1), part)
        } else {
            let (head, body) = part.split_once('\n').unwrap_or((part, ""));
            let name = head
                .strip_prefix("MSG: ")
                .ok_or_else(|| format!("section {i} does not start with 'MSG: '"))?;
            (name.replacen("/msg/", "/", 1), body)
        };
        let pkg = name.split('/').next().unwrap_or_default().to_string();
        let def = parse_msg(body).map_err(|e| format!("{name}: {e}"))?;
        let fields = def
            .fields()
            .map(|(ty, n)| {
                let mut ty = ty.clone();
                if !ty.is_primitive() && ty.package.is_none() {
                    ty.package = Some(pkg.clone());
                }
                (n.to_string(), ty.to_string().replacen("/msg/", "/", 1))
            })
            .collect();
        out.push((name, fields));
    }
    Ok(out)
}

/// Checks that the bag's schema for `type_name` has this build's field layout (comments and
/// constants may differ).
fn check_schema(type_name: &str, encoding: &str, data: &[u8]) -> Result<(), String> {
    if encoding != "ros2msg" {
        return Err(format!("schema encoding '{encoding}', expected 'ros2msg'"));
    }
    let text = std::str::from_utf8(data).map_err(|_| "schema text is not UTF-8".to_string())?;
    let theirs = layouts(text, type_name)?;
    let ours = layouts(&full_definition(type_name)?, type_name)?;
    for (name, fields) in &ours {
        let Some((_, got)) = theirs.iter().find(|(n, _)| n == name) else {
            return Err(format!("the schema lacks the definition of {name}"));
        };
        if got != fields {
            let show =
                |f: &[(String, String)]| f.iter().map(|(n, t)| format!("{t} {n}")).collect::<Vec<_>>().join(", ");
            return Err(format!(
                "{name} has fields [{}] where this build has [{}]",
                show(got),
                show(fields)
            ));
        }
    }
    Ok(())
}

/// The field the bags of earlier versions lack in `AppliedForce` (its last).
const FORCE_OBJECT_FIELD: &str = "object";

/// Checks the bag's `AppliedForce` schema: this build's layout (`Ok(false)`), or the layout
/// before `object` was added (`Ok(true)`: the messages decode as [`AppliedForceV1`] and act on
/// the first object).
fn check_force_schema(encoding: &str, data: &[u8]) -> Result<bool, String> {
    let current = match check_schema(FORCE_TYPE, encoding, data) {
        Ok(()) => return Ok(false),
        Err(e) => e,
    };
    let legacy = || -> Result<(), String> {
        let text = std::str::from_utf8(data).map_err(|_| String::new())?;
        let theirs = layouts(text, FORCE_TYPE)?;
        let ours = layouts(&full_definition(FORCE_TYPE)?, FORCE_TYPE)?;
        let root = FORCE_TYPE.replacen("/msg/", "/", 1);
        for (name, mut fields) in ours {
            if name == root {
                if fields.last().map(|(n, _)| n.as_str()) != Some(FORCE_OBJECT_FIELD) {
                    return Err(String::new());
                }
                fields.pop();
            }
            match theirs.iter().find(|(n, _)| *n == name) {
                Some((_, got)) if *got == fields => {}
                _ => return Err(String::new()),
            }
        }
        Ok(())
    };
    match legacy() {
        Ok(()) => Ok(true),
        Err(_) => Err(current),
    }
}

/// Decodes a CDR message with its 4-byte encapsulation header (either byte order).
pub fn decode<T: DeserializeOwned>(data: &[u8]) -> Result<T, String> {
    if data.len() < 4 {
        return Err(format!("{} bytes: shorter than the CDR header", data.len()));
    }
    let r = match (data[0], data[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(&data[4..]),
        (0x00, 0x00) => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(&data[4..]),
        (a, b) => return Err(format!("encapsulation {a:02x} {b:02x} is not plain CDR")),
    };
    r.map(|(v, _)| v).map_err(|e| e.to_string())
}

/// What `metadata.yaml` says of a bag: its one MCAP file, and the message count and duration
/// when the recording finished.
struct BagInfo {
    file: String,
    declared: Option<u64>,
    duration: Option<u64>,
    /// Why the counts are not known (no metadata.yaml, or a recording that did not finish).
    unfinished: Option<String>,
}

fn bag_info(dir: &Path) -> Result<BagInfo, ReplayError> {
    let meta_path = dir.join("metadata.yaml");
    if !meta_path.exists() {
        // A recording killed before it wrote its metadata: its one MCAP file, if it has one.
        let mcaps: Vec<String> = std::fs::read_dir(dir)
            .map_err(|source| ReplayError::Io {
                path: dir.into(),
                source,
            })?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".mcap"))
            .collect();
        let [file] = &mcaps[..] else {
            return Err(ReplayError::NoMetadata(dir.into()));
        };
        return Ok(BagInfo {
            file: file.clone(),
            declared: None,
            duration: None,
            unfinished: Some("the bag has no metadata.yaml".into()),
        });
    }
    let meta_err = |message: String| ReplayError::Metadata {
        path: meta_path.clone(),
        message,
    };
    let text = std::fs::read_to_string(&meta_path).map_err(|source| ReplayError::Io {
        path: meta_path.clone(),
        source,
    })?;
    let meta = crate::yaml::parse(&text).map_err(meta_err)?;
    let info = meta
        .get("rosbag2_bagfile_information")
        .ok_or_else(|| meta_err("no rosbag2_bagfile_information".into()))?;
    let storage = info.get("storage_identifier").and_then(|v| v.as_str()).unwrap_or("");
    if storage != "mcap" {
        return Err(meta_err(format!("storage '{storage}' is not supported (only mcap)")));
    }
    let files: Vec<String> = info
        .get("relative_file_paths")
        .and_then(|v| v.as_array())
        .map(|s| s.iter().filter_map(|f| f.as_str().map(str::to_string)).collect())
        .unwrap_or_default();
    let [file] = &files[..] else {
        return Err(meta_err(format!(
            "expected one file in relative_file_paths, found {files:?}"
        )));
    };
    let in_progress = info
        .get("custom_data")
        .and_then(|c| c.get("ductile_recording"))
        .and_then(|v| v.as_str())
        == Some(crate::record::RECORDING_IN_PROGRESS);
    if in_progress {
        return Ok(BagInfo {
            file: file.clone(),
            declared: None,
            duration: None,
            unfinished: Some("the recording did not finish (metadata.yaml says it is in progress)".into()),
        });
    }
    Ok(BagInfo {
        file: file.clone(),
        declared: info.get("message_count").and_then(|v| v.as_u64()),
        duration: info
            .get("duration")
            .and_then(|d| d.get("nanoseconds"))
            .and_then(|v| v.as_u64()),
        unfinished: None,
    })
}

/// Reads the inputs of the bag directory `dir`. A recording that did not finish (killed: no
/// metadata.yaml, or one that says it is in progress, or a file cut inside a record) gives the
/// messages of its complete chunks, with a note of how many were recovered.
pub fn read_inputs(dir: &Path) -> Result<InputBag, ReplayError> {
    let BagInfo {
        file,
        declared,
        duration,
        unfinished,
    } = bag_info(dir)?;
    let files = [file];
    let path = dir.join(&files[0]);
    let buf = std::fs::read(&path).map_err(|source| ReplayError::Io {
        path: path.clone(),
        source,
    })?;

    // The timeline record is at the start of the data section.
    let mut simulation_timeline = false;
    if let Ok(records) = mcap::read::LinearReader::new_with_options(&buf, mcap::read::Options::IgnoreEndMagic.into()) {
        for r in records.take(64) {
            match r {
                Ok(mcap::records::Record::Metadata(m)) if m.name == TIMELINE_RECORD => {
                    simulation_timeline = m.metadata.get("timeline").is_some_and(|t| t == "simulation");
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }

    let mut raw: Vec<(u64, Input)> = Vec::new();
    let (mut first, mut last) = (u64::MAX, 0u64);
    let mut read = 0usize;
    // Channels whose schema was checked, and whether each holds the earlier AppliedForce.
    let mut checked: Vec<(u16, bool)> = Vec::new();
    let (mut force_topic, mut gripper_topic) = (None, None);
    let mut others = std::collections::BTreeSet::new();
    let mut channels = Default::default();
    let stopped = read_messages(&buf, &mut channels, |m| {
        read += 1;
        first = first.min(m.log_time);
        last = last.max(m.log_time);
        let Some((ty, schema_encoding, schema_data)) = m.channel.schema.as_ref() else {
            others.insert(format!("{} (no schema)", m.channel.topic));
            return Ok(());
        };
        let ty = ty.as_str();
        let is_force = ty == FORCE_TYPE || ty == "ductile_msgs/AppliedForce";
        let is_gripper = ty == GRIPPER_TYPE || ty == "ductile_msgs/GripperState";
        let frames = FRAMES_TYPES
            .iter()
            .find(|(t, _)| *t == ty || t.replace("/msg/", "/") == ty);
        if !is_force && !is_gripper && frames.is_none() {
            others.insert(format!("{} ({ty})", m.channel.topic));
            return Ok(());
        }
        let canonical = match frames {
            Some((t, _)) => t,
            None if is_force => FORCE_TYPE,
            None => GRIPPER_TYPE,
        };
        let schema_err = |message: String| ReplayError::Schema {
            path: path.clone(),
            topic: m.channel.topic.clone(),
            message,
        };
        let legacy = match checked.iter().find(|(c, _)| *c == m.channel_id) {
            Some(&(_, legacy)) => legacy,
            None => {
                if m.channel.message_encoding != "cdr" {
                    return Err(schema_err(format!(
                        "message encoding '{}', expected 'cdr'",
                        m.channel.message_encoding
                    )));
                }
                let legacy = if is_force {
                    check_force_schema(schema_encoding, schema_data).map_err(schema_err)?
                } else {
                    check_schema(canonical, schema_encoding, schema_data).map_err(schema_err)?;
                    false
                };
                checked.push((m.channel_id, legacy));
                legacy
            }
        };
        let decode_err = |message: String| ReplayError::Decode {
            path: path.clone(),
            topic: m.channel.topic.clone(),
            index: read,
            log_time: m.log_time,
            message,
        };
        let input = if let Some((_, kind)) = frames {
            match kind {
                NodeTopic::Tf if m.channel.topic.ends_with("tf_static") => {
                    Input::TfStatic(decode(m.data).map_err(decode_err)?)
                }
                NodeTopic::Tf => Input::Tf(decode(m.data).map_err(decode_err)?),
                NodeTopic::RobotDescription if m.channel.topic.ends_with("/detach") => {
                    Input::Detach(decode(m.data).map_err(decode_err)?)
                }
                NodeTopic::RobotDescription => Input::RobotDescription(decode(m.data).map_err(decode_err)?),
                NodeTopic::Attach => Input::Attach(decode(m.data).map_err(decode_err)?),
                _ => Input::Clock(decode(m.data).map_err(decode_err)?),
            }
        } else if is_force {
            force_topic.get_or_insert_with(|| m.channel.topic.clone());
            if legacy {
                Input::Force(decode::<AppliedForceV1>(m.data).map_err(decode_err)?.into())
            } else {
                Input::Force(decode(m.data).map_err(decode_err)?)
            }
        } else {
            gripper_topic.get_or_insert_with(|| m.channel.topic.clone());
            Input::Gripper(decode(m.data).map_err(decode_err)?)
        };
        raw.push((m.log_time, input));
        Ok(())
    });
    let truncated = match stopped {
        Ok(()) => unfinished.map(|why| {
            format!(
                "{why}: replaying the {read} messages recovered from the complete chunks of {}",
                path.display()
            )
        }),
        Err(ReadStop::Mcap(mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc)) => {
            let lost = declared.map(|d| format!("{} of {d} messages", d.saturating_sub(read as u64)));
            Some(format!(
                "{}{} ends inside a record ({} bytes): replaying the {read} messages recovered from its complete chunks; lost: {}",
                unfinished.map(|why| format!("{why}; ")).unwrap_or_default(),
                path.display(),
                buf.len(),
                lost.unwrap_or_else(|| "the rest of the file".into())
            ))
        }
        Err(ReadStop::Mcap(e)) => return Err(mcap_err(&path, e)),
        Err(ReadStop::Replay(e)) => return Err(e),
    };
    // A corrupted log time (in a chunk whose CRC is 0, i.e. not recorded) must not make replay
    // run for days: the messages span at most the stated duration (1 s of slack for rounding),
    // and there are at most the stated number of them.
    let span = last.saturating_sub(if simulation_timeline { 0 } else { first.min(last) });
    if let Some(d) = duration
        && read > 0
        && span > d.saturating_add(1_000_000_000)
    {
        return Err(ReplayError::Corrupt {
            path,
            message: format!(
                "messages span {:.3} s, more than the bag's duration of {:.3} s (metadata.yaml)",
                span as f64 * 1e-9,
                d as f64 * 1e-9
            ),
        });
    }
    if let Some(d) = declared
        && read as u64 > d
    {
        return Err(ReplayError::Corrupt {
            path,
            message: format!("{read} messages, more than the {d} of metadata.yaml"),
        });
    }
    if force_topic.is_none() && gripper_topic.is_none() {
        // A session in which nobody sent anything still has the input channels.
        for ch in channels.values() {
            let Some((name, encoding, data)) = ch.schema.as_ref() else {
                continue;
            };
            let topic = if name == FORCE_TYPE {
                &mut force_topic
            } else if name == GRIPPER_TYPE {
                &mut gripper_topic
            } else {
                continue;
            };
            let checked = if name == FORCE_TYPE {
                check_force_schema(encoding, data).map(|_| ())
            } else {
                check_schema(name, encoding, data)
            };
            checked.map_err(|message| ReplayError::Schema {
                path: path.clone(),
                topic: ch.topic.clone(),
                message,
            })?;
            topic.get_or_insert_with(|| ch.topic.clone());
        }
    }
    if force_topic.is_none() && gripper_topic.is_none() {
        return Err(ReplayError::NoInputs {
            path,
            found: if others.is_empty() {
                "no messages".into()
            } else {
                others.into_iter().collect::<Vec<_>>().join(", ")
            },
        });
    }
    let offset = if simulation_timeline || first == u64::MAX {
        0
    } else {
        first
    };
    Ok(InputBag {
        inputs: raw.into_iter().map(|(t, i)| (t - offset, i)).collect(),
        end_time: last.saturating_sub(offset),
        force_topic,
        gripper_topic,
        truncated,
        simulation_timeline,
    })
}

/// The last `ductile_msgs/msg/DeformedMesh` of the bag `dir` logged at or before `time` [s]
/// (default: the last one; `~/surface` when one was logged with it), and the
/// `visualization_msgs/msg/MarkerArray` logged with it, if any (what `ductile render` draws). An unfinished recording gives what its complete chunks hold.
pub fn read_mesh(dir: &Path, time: Option<f64>) -> Result<(DeformedMesh, Option<MarkerArray>), ReplayError> {
    let BagInfo { file, .. } = bag_info(dir)?;
    let path = dir.join(&file);
    let buf = std::fs::read(&path).map_err(|source| ReplayError::Io {
        path: path.clone(),
        source,
    })?;
    let until = time.map(|t| (t.max(0.0) * 1e9).round() as u64).unwrap_or(u64::MAX);
    // The latest (log time, bytes) of each.
    type Latest = Option<(u64, Vec<u8>)>;
    let (mut mesh, mut surface, mut markers): (Latest, Latest, Latest) = (None, None, None);
    let mut channels = Default::default();
    let stopped = read_messages(&buf, &mut channels, |m| {
        let Some((ty, ..)) = m.channel.schema.as_ref() else {
            return Ok(());
        };
        if m.log_time <= until && m.channel.message_encoding == "cdr" {
            let slot = match ty.as_str() {
                "ductile_msgs/msg/DeformedMesh" if m.channel.topic.ends_with("/surface") => &mut surface,
                "ductile_msgs/msg/DeformedMesh" => &mut mesh,
                "visualization_msgs/msg/MarkerArray" => &mut markers,
                _ => return Ok(()),
            };
            if slot.as_ref().is_none_or(|(t, _)| m.log_time >= *t) {
                *slot = Some((m.log_time, m.data.to_vec()));
            }
        }
        Ok(())
    });
    match stopped {
        Ok(()) | Err(ReadStop::Mcap(mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc)) => {}
        Err(ReadStop::Mcap(e)) => return Err(mcap_err(&path, e)),
        Err(ReadStop::Replay(e)) => return Err(e),
    }
    let when = time.map(|t| format!(" at or before {t} s")).unwrap_or_default();
    let (t, data) = mesh.ok_or_else(|| ReplayError::Missing {
        path: path.clone(),
        what: format!("ductile_msgs/msg/DeformedMesh message{when}"),
    })?;
    let decode_err = |topic: &str, message: String| ReplayError::Decode {
        path: path.clone(),
        topic: topic.into(),
        index: 0,
        log_time: t,
        message,
    };
    // A user's surface published with the mesh is what the object looks like.
    let (data, topic) = match surface.filter(|(st, _)| *st == t) {
        Some((_, d)) => (d, "~/surface"),
        None => (data, "~/mesh"),
    };
    let mesh: DeformedMesh = decode(&data).map_err(|e| decode_err(topic, e))?;
    let markers = match markers.filter(|(mt, _)| *mt == t) {
        Some((_, d)) => Some(decode::<MarkerArray>(&d).map_err(|e| decode_err("~/stress_markers", e))?),
        None => None,
    };
    Ok((mesh, markers))
}
