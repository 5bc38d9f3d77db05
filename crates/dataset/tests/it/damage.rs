//! Damaged files: truncation at every offset, byte corruption, and a writer that dies.
//! Strict mode must reject; recover mode must return exactly the complete episodes; nothing
//! may panic.

use crate::common::*;
use playsafe_dataset::*;

const STRICT: ReadOptions = ReadOptions {
    recover: false,
    limits: ReadLimits::DEFAULT,
};
const RECOVER: ReadOptions = ReadOptions {
    recover: true,
    limits: ReadLimits::DEFAULT,
};

fn sample_episodes() -> Vec<Episode> {
    vec![episode(11, 3), episode(4, 0), episode(7, 9), episode(2, 5)]
}

/// End offsets of the chunks of a finished file (chunk 0 holds the schemas and channels, then
/// one chunk per short episode), and the end of the metadata record.
fn layout(bytes: &[u8]) -> (Vec<usize>, usize) {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let ends = summary
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_start_offset + c.chunk_length) as usize)
        .collect();
    let md = &summary.metadata_indexes[0];
    (ends, (md.offset + md.length) as usize)
}

#[test]
fn truncated_at_every_offset() {
    let eps = sample_episodes();
    let bytes = write_bytes(&meta(), &eps);
    let (chunk_ends, meta_end) = layout(&bytes);
    assert_eq!(chunk_ends.len(), 1 + eps.len());
    for cut in 0..bytes.len() {
        let part = &bytes[..cut];
        let complete = chunk_ends[1..].iter().filter(|&&end| end <= cut).count();

        let err = read_bytes("cut.mcap", part, &STRICT).expect_err("strict rejects a cut file");
        let msg = err.to_string();
        assert!(msg.starts_with("cut.mcap: "), "{msg}");
        if cut < 8 {
            assert!(
                matches!(err.kind, ErrorKind::NotMcap(_)),
                "cut {cut}: {msg}"
            );
        } else {
            match err.kind {
                ErrorKind::Truncated {
                    complete_episodes, ..
                } => assert_eq!(complete_episodes, complete, "cut {cut}: {msg}"),
                _ => panic!("cut {cut}: {msg}"),
            }
            assert!(msg.contains("could be recovered with --recover"), "{msg}");
        }

        match read_bytes("cut.mcap", part, &RECOVER) {
            Ok(ds) => {
                assert!(cut >= meta_end, "cut {cut}: no metadata yet, but read OK");
                assert_eq!(ds.episodes, eps[..complete], "cut {cut}");
                assert_eq!(ds.meta, meta());
                assert!(!ds.warnings.is_empty(), "cut {cut}: a cut file must warn");
            }
            Err(e) => {
                assert!(cut < meta_end, "cut {cut}: recover failed: {e}");
            }
        }
    }
}

#[test]
fn truncated_inside_a_multi_chunk_episode_drops_it_with_a_warning() {
    let eps = vec![episode(1, 5), episode(2, 6000), episode(3, 2)];
    let bytes = write_bytes(&meta(), &eps);
    let (chunk_ends, _) = layout(&bytes);
    assert!(chunk_ends.len() >= 5);
    // Cut after the first chunk of episode 2 (chunk 0: channels, chunk 1: episode 1).
    let cut = chunk_ends[2] + 3;
    let ds = read_bytes("long.mcap", &bytes[..cut], &RECOVER).unwrap();
    assert_eq!(ds.episodes, eps[..1]);
    assert!(
        ds.warnings
            .iter()
            .any(|w| w.starts_with("dropped episode 2: incomplete (")),
        "{:?}",
        ds.warnings
    );
    let err = read_bytes("long.mcap", &bytes[..cut], &STRICT).unwrap_err();
    assert!(err.to_string().contains("truncated"), "{err}");
    assert!(
        err.to_string()
            .ends_with("1 complete episodes could be recovered with --recover"),
        "{err}"
    );
}

/// Every single-byte change is caught by strict mode (CRCs cover everything), and recover mode
/// never returns altered episodes, nor altered metadata without a warning.
#[test]
fn every_single_byte_flip() {
    let eps = sample_episodes();
    let bytes = write_bytes(&meta(), &eps);
    for i in 0..bytes.len() {
        for mask in [0x01u8, 0xff] {
            let mut bad = bytes.clone();
            bad[i] ^= mask;
            let err = read_bytes("flip.mcap", &bad, &STRICT);
            assert!(
                err.is_err(),
                "flipping byte {i} with {mask:#x} went unnoticed"
            );
            assert!(err.unwrap_err().to_string().starts_with("flip.mcap: "));
            if let Ok(ds) = read_bytes("flip.mcap", &bad, &RECOVER) {
                assert!(ds.episodes.len() <= eps.len());
                assert_eq!(ds.episodes, eps[..ds.episodes.len()], "byte {i}");
                assert!(ds.meta == meta() || !ds.warnings.is_empty(), "byte {i}");
            }
        }
    }
}

/// A small deterministic PRNG (xorshift64*), so the test needs no extra dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[test]
fn random_corruption_never_panics() {
    let eps = sample_episodes();
    let bytes = write_bytes(&meta(), &eps);
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for round in 0..3000 {
        let mut bad = bytes.clone();
        for _ in 0..1 + rng.below(8) {
            let i = rng.below(bad.len());
            bad[i] = rng.next() as u8;
        }
        match rng.below(4) {
            0 => bad.truncate(rng.below(bad.len() + 1)),
            1 => {
                // Overwrite a run with garbage (lengths, opcodes...).
                let at = rng.below(bad.len());
                for b in bad.iter_mut().skip(at).take(1 + rng.below(32)) {
                    *b = rng.next() as u8;
                }
            }
            _ => {}
        }
        let _ = read_bytes("fuzz.mcap", &bad, &STRICT);
        if let Ok(ds) = read_bytes("fuzz.mcap", &bad, &RECOVER) {
            assert!(ds.episodes.len() <= eps.len(), "round {round}");
            assert_eq!(ds.episodes, eps[..ds.episodes.len()], "round {round}");
        }
    }
}

#[test]
fn garbage_after_the_end_magic_is_rejected_in_strict_mode() {
    let mut bytes = write_bytes(&meta(), &sample_episodes());
    bytes.extend_from_slice(b"extra");
    let err = read_bytes("tail.mcap", &bytes, &STRICT).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::Corrupt { .. }), "{err}");
    assert!(
        err.to_string().contains("more bytes after end magic"),
        "{err}"
    );
    let ds = read_bytes("tail.mcap", &bytes, &RECOVER).unwrap();
    assert_eq!(ds.episodes, sample_episodes());
    assert!(!ds.warnings.is_empty());
}

/// The crash case: the writer is still open (or the process died) after 3 episodes; a copy of
/// the file holds exactly those 3 episodes.
#[test]
fn crash_after_three_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let eps = vec![episode(1, 4), episode(2, 0), episode(3, 400)];
    let mut w = DatasetWriter::create_new(&path, &meta()).unwrap();
    for e in &eps {
        w.write_episode(e).unwrap();
    }
    let copy = std::fs::read(&path).unwrap();

    let err = read_bytes(&path, &copy, &STRICT).unwrap_err();
    assert_eq!(
        err.to_string(),
        format!(
            "{}: truncated (MCAP file ended in the middle of a record): 3 complete episodes \
             could be recovered with --recover",
            path.display()
        )
    );
    let ds = read_bytes(&path, &copy, &RECOVER).unwrap();
    assert_eq!(ds.episodes, eps);
    for (got, want) in ds.episodes.iter().zip(&eps) {
        assert_eq!(float_bits(got), float_bits(want));
    }
    assert_eq!(ds.meta, meta());
    assert_eq!(ds.warnings.len(), 1, "{:?}", ds.warnings);

    // The process dies: the writer is never finished nor dropped.
    w.write_episode(&episode(4, 2)).unwrap();
    std::mem::forget(w);
    let ds = read_file_with(&path, &RECOVER).unwrap();
    assert_eq!(ds.episodes.len(), 4);
    assert_eq!(ds.episodes[..3], eps[..]);
    assert!(read_file(&path).is_err());
}

/// Dropping the writer without `finish` still finishes the file.
#[test]
fn dropped_writer_finishes_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dropped.mcap");
    {
        let mut w = DatasetWriter::create_new(&path, &meta()).unwrap();
        w.write_episode(&episode(1, 2)).unwrap();
    }
    let ds = read_file(&path).unwrap();
    assert_eq!(ds.episodes, [episode(1, 2)]);
}

/// A crash before the first episode leaves a readable, empty dataset.
#[test]
fn crash_before_any_episode() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("early.mcap");
    let w = DatasetWriter::create_new(&path, &meta()).unwrap();
    let copy = std::fs::read(&path).unwrap();
    let ds = read_bytes(&path, &copy, &RECOVER).unwrap();
    assert!(ds.episodes.is_empty());
    assert_eq!(ds.meta, meta());
    let err = read_bytes(&path, &copy, &STRICT).unwrap_err();
    assert!(
        err.to_string()
            .ends_with("0 complete episodes could be recovered with --recover"),
        "{err}"
    );
    drop(w);
}

/// A chunk whose opcode byte is damaged looks like an unknown record and would be skipped; the
/// gap in sequence numbers stops recovery there, so only the episodes before it come back.
#[test]
fn skipped_chunk_stops_recovery() {
    let eps = sample_episodes();
    let mut bytes = write_bytes(&meta(), &eps);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    // Chunk 0 holds the channels; chunk 2 holds the second episode.
    let at = summary.chunk_indexes[2].chunk_start_offset as usize;
    assert_eq!(bytes[at], 0x06, "chunk opcode");
    bytes[at] = 0xF9;
    let ds = read_bytes("skip.mcap", &bytes, &RECOVER).unwrap();
    assert_eq!(ds.episodes, eps[..1]);
    assert!(
        ds.warnings.iter().any(|w| w.contains("sequence number")),
        "{:?}",
        ds.warnings
    );
    let err = read_bytes("skip.mcap", &bytes, &STRICT).unwrap_err();
    assert!(
        matches!(
            err.kind,
            ErrorKind::Corrupt {
                recoverable: Some(1),
                ..
            }
        ),
        "{err}"
    );
}
