//! `EpisodeStream`: the same episodes, warnings and errors as `read_file`, from any `Read`, in
//! pieces, holding only the episodes not yet complete.

use std::cell::Cell;
use std::io::{self, Read};
use std::path::{Path, PathBuf};
use std::rc::Rc;

use crate::common::*;
use playsafe_dataset::*;
use serde_json::json;

const STRICT: ReadOptions = ReadOptions {
    recover: false,
    limits: ReadLimits::DEFAULT,
};
const RECOVER: ReadOptions = ReadOptions {
    recover: true,
    limits: ReadLimits::DEFAULT,
};

/// A reader that returns short reads of varying sizes and an `Interrupted` error now and then.
struct Trickle<'a> {
    rest: &'a [u8],
    calls: usize,
}

impl Read for Trickle<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.calls += 1;
        if self.calls.is_multiple_of(5) {
            return Err(io::ErrorKind::Interrupted.into());
        }
        let size = [1, 7, 100, 4096, 70_000][self.calls % 5];
        let n = size.min(buf.len()).min(self.rest.len());
        buf[..n].copy_from_slice(&self.rest[..n]);
        self.rest = &self.rest[n..];
        Ok(n)
    }
}

/// Counts the bytes handed out through a shared cell; fails with `fail` after `fail_at` bytes.
struct Counting<'a> {
    rest: &'a [u8],
    count: Rc<Cell<u64>>,
    fail_at: Option<u64>,
}

impl Read for Counting<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let mut n = buf.len().min(self.rest.len());
        if let Some(at) = self.fail_at {
            let left = at.saturating_sub(self.count.get()) as usize;
            if left == 0 {
                return Err(io::Error::other("disk on fire"));
            }
            n = n.min(left);
        }
        buf[..n].copy_from_slice(&self.rest[..n]);
        self.rest = &self.rest[n..];
        self.count.set(self.count.get() + n as u64);
        Ok(n)
    }
}

fn counting(bytes: &[u8]) -> (Counting<'_>, Rc<Cell<u64>>) {
    let count = Rc::new(Cell::new(0));
    let reader = Counting {
        rest: bytes,
        count: Rc::clone(&count),
        fail_at: None,
    };
    (reader, count)
}

/// Everything the stream yields, errors included, until the first `None`; then checks that it
/// stays ended.
fn drain<R: Read>(stream: &mut EpisodeStream<R>) -> Vec<Result<Episode, DatasetError>> {
    let items: Vec<_> = stream.by_ref().collect();
    assert!(stream.next().is_none() && stream.next().is_none(), "ended");
    let errors = items.iter().filter(|i| i.is_err()).count();
    assert!(errors <= 1, "at most one error");
    assert!(
        errors == 0 || items.last().unwrap().is_err(),
        "the error comes last"
    );
    items
}

fn shipped_datasets() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    let mut files = Vec::new();
    let dirs = |p: &Path| -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(p)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        v.sort();
        v
    };
    for scenario in dirs(&root).into_iter().filter(|p| p.is_dir()) {
        for source in dirs(&scenario).into_iter().filter(|p| p.is_dir()) {
            files.extend(
                dirs(&source)
                    .into_iter()
                    .filter(|p| p.extension().is_some_and(|e| e == "mcap")),
            );
        }
    }
    files
}

#[test]
fn shipped_datasets_stream_like_read_file() {
    let files = shipped_datasets();
    assert!(files.len() >= 10, "{files:?}");
    for path in files {
        let ds = read_file(&path).unwrap_or_else(|e| panic!("{e}"));
        assert!(!ds.episodes.is_empty(), "{}", path.display());
        let bytes = std::fs::read(&path).unwrap();

        let mut stream = EpisodeStream::open(&path, &STRICT).unwrap();
        let episodes: Vec<Episode> = stream.by_ref().map(Result::unwrap).collect();
        assert_eq!(stream.meta(), Some(&ds.meta));
        let summary = stream.finish().unwrap();
        assert_eq!(episodes, ds.episodes, "{}", path.display());
        assert_eq!(summary.meta, ds.meta);
        assert_eq!(summary.warnings, ds.warnings);
        assert_eq!(summary.path, path);
        assert_eq!(summary.episodes, ds.episodes.len());
        assert_eq!(summary.bytes, bytes.len() as u64);

        // From any `Read`, in short and interrupted reads.
        let trickle = Trickle {
            rest: &bytes,
            calls: 0,
        };
        let mut stream = EpisodeStream::new(&path, trickle, &STRICT);
        let episodes: Vec<Episode> = stream.by_ref().map(Result::unwrap).collect();
        assert_eq!(episodes.len(), ds.episodes.len());
        for (got, want) in episodes.iter().zip(&ds.episodes) {
            assert_eq!(got, want);
            assert_eq!(float_bits(got), float_bits(want));
        }
        assert_eq!(stream.finish().unwrap(), summary);
    }
}

#[test]
fn first_episode_comes_early_and_one_episode_is_held() {
    let eps: Vec<Episode> = (0..60).map(|i| episode(100 + i, 300)).collect();
    let bytes = write_bytes(&meta(), &eps);
    let (reader, count) = counting(&bytes);
    let mut stream = EpisodeStream::new("big.mcap", reader, &STRICT);
    assert_eq!(count.get(), 0, "nothing is read before the first next()");
    let first = stream.next().unwrap().unwrap();
    assert_eq!(first, eps[0]);
    assert_eq!(stream.bytes_read(), count.get());
    assert!(
        count.get() * 5 < bytes.len() as u64,
        "first episode after {} of {} bytes",
        count.get(),
        bytes.len()
    );
    assert_eq!(stream.meta(), Some(&meta()));
    let mut got = vec![first];
    while let Some(item) = stream.next() {
        assert!(stream.held() <= 1);
        got.push(item.unwrap());
    }
    assert_eq!(got, eps);
    assert_eq!(stream.held_peak(), 1, "never more than one episode held");
    assert_eq!(stream.held(), 0);
    let summary = stream.finish().unwrap();
    assert_eq!(summary.episodes, 60);
    assert_eq!(summary.bytes, bytes.len() as u64);
    assert_eq!(count.get(), bytes.len() as u64, "every byte read once");
    assert!(summary.warnings.is_empty());
}

/// Five episodes, cut inside the fourth one's chunk.
fn cut_file() -> (Vec<Episode>, Vec<u8>) {
    let eps: Vec<Episode> = (0..5).map(|i| episode(i, 20 + i)).collect();
    let bytes = write_bytes(&meta(), &eps);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    // Chunk 0 holds the schemas and channels, chunk 1 + i episode i.
    let c = &summary.chunk_indexes[4];
    let cut = (c.chunk_start_offset + c.chunk_length / 2) as usize;
    (eps, bytes[..cut].to_vec())
}

#[test]
fn recover_mode_on_a_cut_file_yields_the_complete_episodes_then_ends() {
    let (eps, cut) = cut_file();
    let want = read_bytes("cut.mcap", &cut, &RECOVER).unwrap();
    let mut stream = EpisodeStream::new("cut.mcap", &cut[..], &RECOVER);
    let items = drain(&mut stream);
    let got: Vec<Episode> = items.into_iter().map(Result::unwrap).collect();
    assert_eq!(got, eps[..3]);
    let summary = stream.finish().unwrap();
    assert_eq!(summary.warnings, want.warnings);
    assert!(
        summary.warnings[0].starts_with("stopped reading at damaged or missing data"),
        "{:?}",
        summary.warnings
    );
    assert_eq!(summary.episodes, 3);
    assert_eq!(summary.meta, meta());
}

#[test]
fn strict_mode_on_a_cut_file_yields_the_complete_episodes_then_one_error() {
    let (eps, cut) = cut_file();
    let want = read_bytes("cut.mcap", &cut, &STRICT).unwrap_err();
    assert_eq!(
        want.to_string(),
        "cut.mcap: truncated (MCAP file ended in the middle of a record): 3 complete episodes \
         could be recovered with --recover"
    );
    let mut stream = EpisodeStream::new("cut.mcap", &cut[..], &STRICT);
    let mut items = drain(&mut stream);
    let err = items.pop().unwrap().unwrap_err();
    assert_eq!(err.to_string(), want.to_string());
    assert!(matches!(
        err.kind,
        ErrorKind::Truncated {
            complete_episodes: 3,
            ..
        }
    ));
    let got: Vec<Episode> = items.into_iter().map(Result::unwrap).collect();
    assert_eq!(got, eps[..3]);
    // finish repeats the error.
    assert_eq!(stream.finish().unwrap_err().to_string(), want.to_string());
}

#[test]
fn io_error_midway_names_the_path() {
    let eps: Vec<Episode> = (0..10).map(|i| episode(i, 200)).collect();
    let bytes = write_bytes(&meta(), &eps);
    let (mut reader, _count) = counting(&bytes);
    reader.fail_at = Some(bytes.len() as u64 / 2);
    let mut stream = EpisodeStream::new("broken/disk.mcap", reader, &RECOVER);
    let mut items = drain(&mut stream);
    let err = items.pop().unwrap().unwrap_err();
    assert_eq!(err.to_string(), "broken/disk.mcap: I/O error: disk on fire");
    assert!(matches!(err.kind, ErrorKind::Io(_)));
    assert!(
        !items.is_empty() && items.len() < eps.len(),
        "{}",
        items.len()
    );
    for (got, want) in items.into_iter().zip(&eps) {
        assert_eq!(&got.unwrap(), want);
    }
    let again = stream.finish().unwrap_err();
    assert_eq!(again.to_string(), err.to_string());

    let err = EpisodeStream::open("/nonexistent/dir/a.mcap", &STRICT)
        .err()
        .unwrap();
    assert!(
        err.to_string()
            .starts_with("/nonexistent/dir/a.mcap: I/O error"),
        "{err}"
    );
}

#[test]
fn interleaved_episodes_come_in_start_order() {
    let (mut r, ids) = Raw::standard();
    r.value(ids[0], &raw_start(9));
    r.value(ids[0], &raw_start(4));
    for k in 0..=2 {
        r.value(ids[1], &raw_sample(4, k, 2));
        r.value(ids[1], &raw_sample(9, k, 3));
    }
    r.value(ids[2], &raw_end(4, 2));
    r.value(ids[1], &raw_sample(9, 3, 3));
    r.value(ids[2], &raw_end(9, 3));
    r.episode(ids, 5, 1);
    let bytes = r.finish();
    let mut stream = EpisodeStream::new("inter.mcap", &bytes[..], &STRICT);
    let order: Vec<u64> = drain(&mut stream)
        .into_iter()
        .map(|e| e.unwrap().id())
        .collect();
    assert_eq!(order, [9, 4, 5]);
    assert_eq!(stream.held_peak(), 2, "both open episodes were held");
    let want = read_bytes("inter.mcap", &bytes, &STRICT).unwrap();
    assert_eq!(want.episodes.len(), 3);
    assert_eq!(stream.finish().unwrap().episodes, 3);
}

/// A foreign file may put its metadata after the episodes: they are held until it comes.
#[test]
fn episodes_before_the_metadata_are_held_until_it_comes() {
    let mut r = Raw::empty();
    let ids = [
        r.channel(START, SCHEMA_START, "jsonschema", "json"),
        r.channel(SAMPLE, SCHEMA_SAMPLE, "jsonschema", "json"),
        r.channel(END, SCHEMA_END, "jsonschema", "json"),
    ];
    r.episode(ids, 0, 2);
    r.episode(ids, 1, 3);
    let without_meta = {
        let mut r = Raw::empty();
        let ids = [
            r.channel(START, SCHEMA_START, "jsonschema", "json"),
            r.channel(SAMPLE, SCHEMA_SAMPLE, "jsonschema", "json"),
            r.channel(END, SCHEMA_END, "jsonschema", "json"),
        ];
        r.episode(ids, 0, 2);
        r.finish()
    };
    r.metadata(&standard_metadata());
    let bytes = r.finish();
    let want = read_bytes("late.mcap", &bytes, &STRICT).unwrap();
    let mut stream = EpisodeStream::new("late.mcap", &bytes[..], &STRICT);
    let got: Vec<Episode> = drain(&mut stream).into_iter().map(Result::unwrap).collect();
    assert_eq!(got, want.episodes);
    assert_eq!(got.len(), 2);
    assert_eq!(stream.held_peak(), 2);

    let want = read_bytes("none.mcap", &without_meta, &STRICT).unwrap_err();
    let mut stream = EpisodeStream::new("none.mcap", &without_meta[..], &STRICT);
    let items = drain(&mut stream);
    assert_eq!(items.len(), 1, "no episode without metadata");
    let err = items.into_iter().next().unwrap().unwrap_err();
    assert_eq!(err.to_string(), want.to_string());
    assert!(
        err.to_string().contains("no metadata record named"),
        "{err}"
    );
}

/// An episode of another scenario stops the episodes at once, but the error reported is the
/// one `read_bytes` reports: a later invalid record or (strict) damage comes first.
#[test]
fn scenario_mismatch_keeps_read_bytes_precedence() {
    let build = |tail: &dyn Fn(&mut Raw, [u16; 3])| {
        let (mut r, ids) = Raw::standard();
        r.episode(ids, 0, 2);
        let mut s = raw_start(1);
        s["scenario"] = json!("quadrotor-2d");
        r.value(ids[0], &s);
        r.value(ids[1], &raw_sample(1, 0, 0));
        r.value(ids[2], &raw_end(1, 0));
        r.episode(ids, 2, 1);
        tail(&mut r, ids);
        r.finish()
    };
    let check = |name: &str, bytes: &[u8], opts: &ReadOptions, want_start: &str| {
        let want = read_bytes(name, bytes, opts).unwrap_err();
        assert!(
            want.to_string().starts_with(want_start),
            "{want} / {want_start}"
        );
        let mut stream = EpisodeStream::new(name, bytes, opts);
        let mut items = drain(&mut stream);
        let err = items.pop().unwrap().unwrap_err();
        assert_eq!(err.to_string(), want.to_string());
        let ids: Vec<u64> = items.into_iter().map(|e| e.unwrap().id()).collect();
        assert_eq!(ids, [0], "{name}: nothing after the mismatched episode");
    };
    let plain = build(&|_, _| {});
    let mismatch = "m.mcap: episode 1: field scenario = \"quadrotor-2d\" but the file's metadata";
    check("m.mcap", &plain, &STRICT, mismatch);
    check("m.mcap", &plain, &RECOVER, mismatch);

    let invalid = build(&|r, ids| r.value(ids[1], &raw_sample(7, 0, 1)));
    let order = "m.mcap: episode 7, step 0: sample for an episode that has not started";
    check("m.mcap", &invalid, &STRICT, order);
    check("m.mcap", &invalid, &RECOVER, order);

    // Cut after the data: strict reports the truncation, recover the mismatch.
    let summary = mcap::Summary::read(&plain).unwrap().unwrap();
    let c = summary.chunk_indexes.last().unwrap();
    let cut = &plain[..(c.chunk_start_offset + c.chunk_length) as usize + 3];
    check("m.mcap", cut, &STRICT, "m.mcap: truncated");
    check("m.mcap", cut, &RECOVER, mismatch);
}

#[test]
fn finish_early_reads_the_rest() {
    let eps: Vec<Episode> = (0..4).map(|i| episode(i, 3)).collect();
    let bytes = write_bytes(&meta(), &eps);
    let mut stream = EpisodeStream::new("early.mcap", &bytes[..], &STRICT);
    assert_eq!(stream.next().unwrap().unwrap(), eps[0]);
    let summary = stream.finish().unwrap();
    assert_eq!(summary.episodes, 4);
    assert_eq!(summary.bytes, bytes.len() as u64);
    assert_eq!(summary.path, Path::new("early.mcap"));

    // An invalid file fails in finish too.
    let (cut_eps, cut) = cut_file();
    let stream = EpisodeStream::new("cut.mcap", &cut[..], &STRICT);
    let err = stream.finish().unwrap_err();
    assert!(matches!(err.kind, ErrorKind::Truncated { .. }), "{err}");
    assert_eq!(cut_eps.len(), 5);
}

#[test]
fn not_mcap_streams_are_rejected_once() {
    for (bytes, want) in [
        (&b""[..], "s: not an MCAP file (empty file)"),
        (
            &b"\x89MC"[..],
            "s: not an MCAP file (3 bytes, shorter than the 8-byte MCAP magic)",
        ),
        (&b"hello, world"[..], "s: not an MCAP file (bad magic)"),
    ] {
        let mut stream = EpisodeStream::new("s", bytes, &RECOVER);
        let items = drain(&mut stream);
        assert_eq!(items.len(), 1);
        assert_eq!(items[0].as_ref().unwrap_err().to_string(), want);
        assert_eq!(
            read_bytes("s", bytes, &RECOVER).unwrap_err().to_string(),
            want
        );
    }
}
