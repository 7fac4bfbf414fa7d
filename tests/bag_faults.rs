//! Corrupt bags never abort `ductile replay`: every damaged file gets a clear error (or, cut
//! short, a note and what is left), and never an allocation by a corrupted length.
//!
//! What went wrong: one or two flipped bytes in an MCAP chunk made the reader reserve memory by
//! a corrupted length (`memory allocation of 6148891097549504521 bytes failed`, SIGABRT), and a
//! flipped log time turned a 5 s bag into a 102,498 s replay.
#![cfg(feature = "record")]

use ductile::replay::{InputBag, ReplayError, read_inputs};
use std::path::{Path, PathBuf};

const BAG: &str = "tests/data/grasp_demo";
const FILE: &str = "grasp_demo_0.mcap";
/// The committed bag's stated duration and message count (its metadata.yaml).
const DURATION_NS: u64 = 5_533_000_000;
const MESSAGES: usize = 174;

/// A scratch copy of the committed bag whose file is `mcap` and metadata `meta`.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("ductile_bag_faults_{}_{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(Path::new(BAG).join("metadata.yaml"), dir.join("metadata.yaml")).unwrap();
        Scratch(dir)
    }
    fn read(&self, mcap: &[u8]) -> Result<InputBag, ReplayError> {
        std::fs::write(self.0.join(FILE), mcap).unwrap();
        read_inputs(&self.0)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn original() -> Vec<u8> {
    std::fs::read(Path::new(BAG).join(FILE)).unwrap()
}

/// Deterministic pseudo-random numbers (xorshift64).
fn xorshift(h: &mut u64) -> u64 {
    *h ^= *h << 13;
    *h ^= *h >> 7;
    *h ^= *h << 17;
    *h
}

/// What a read of a damaged bag may give: an error, or inputs that stay within what the bag
/// states (its duration, its message count).
fn bounded(r: &Result<InputBag, ReplayError>, what: &str) {
    if let Ok(bag) = r {
        assert!(
            bag.end_time <= DURATION_NS + 1_000_000_000,
            "{what}: the timeline grew to {} s",
            bag.end_time as f64 * 1e-9
        );
        assert!(bag.inputs.len() <= MESSAGES, "{what}: {} inputs", bag.inputs.len());
    }
}

#[test]
fn the_flip_that_aborted_the_reader_is_an_error() {
    // Bit 6 of byte 14,681 (inside a zstd chunk): the decompressor was asked for a record of a
    // corrupted length and the process aborted. The chunk's CRC is now checked before any of
    // its records is read, and record lengths are bounded.
    let s = Scratch::new("abort");
    let mut b = original();
    b[14_681] ^= 1 << 6;
    let e = s.read(&b).expect_err("a corrupt chunk");
    let text = e.to_string();
    assert!(text.contains(FILE), "{text}");
}

#[test]
fn single_bit_flips_anywhere_never_abort() {
    // 4,000 flips at seeded positions over the 27,613-byte file (every region: header,
    // schemas, channels, chunks, indexes, summary, footer).
    let s = Scratch::new("flips");
    let base = original();
    let mut h = 0x9e37_79b9_7f4a_7c15;
    let (mut errors, mut ok) = (0, 0);
    for _ in 0..4000 {
        let r = xorshift(&mut h);
        let (pos, bit) = ((r % base.len() as u64) as usize, (r >> 40) % 8);
        let mut b = base.clone();
        b[pos] ^= 1 << bit;
        let out = s.read(&b);
        bounded(&out, &format!("byte {pos} bit {bit}"));
        if out.is_ok() { ok += 1 } else { errors += 1 }
    }
    // Most flips land in compressed chunk data and are caught by its CRC.
    assert!(errors > 1000, "{errors} errors, {ok} reads");
}

#[test]
fn cut_files_keep_their_complete_chunks_or_fail_clearly() {
    let s = Scratch::new("cut");
    let base = original();
    for len in (0..base.len()).step_by(97) {
        let out = s.read(&base[..len]);
        bounded(&out, &format!("cut at {len}"));
        if let Ok(bag) = &out {
            assert!(bag.truncated.is_some() || len == base.len(), "cut at {len} unnoticed");
        }
    }
}

#[test]
fn a_timeline_beyond_the_stated_duration_is_an_error() {
    // The bag says it lasts 1 s, its messages span 5.5 s: a corrupted time, not a long replay.
    let s = Scratch::new("duration");
    let meta = std::fs::read_to_string(s.0.join("metadata.yaml")).unwrap();
    std::fs::write(
        s.0.join("metadata.yaml"),
        meta.replace("nanoseconds: 5533000000", "nanoseconds: 1000000000"),
    )
    .unwrap();
    let e = s.read(&original()).expect_err("a timeline beyond the duration");
    assert!(e.to_string().contains("more than the bag's duration"), "{e}");
}
