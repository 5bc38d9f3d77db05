//! Issue 18, item 4: the sizes a file states and the memory its messages decode into are
//! bounded by `ReadLimits`, checked before the work is done (hostile files of `hostile.rs`).
//! The memory and time actually taken are measured in `tests/alloc_bound.rs`.

use crate::common::*;
use crate::hostile::*;
use playsafe_dataset::*;

const PATH: &str = "hostile.mcap";

fn opts(recover: bool, limits: ReadLimits) -> ReadOptions {
    ReadOptions { recover, limits }
}

fn small(record: u64, episode: u64, file: u64) -> ReadLimits {
    ReadLimits {
        max_record_bytes: record,
        max_episode_bytes: episode,
        max_file_bytes: file,
    }
}

/// The hostile builder's baseline: a correct file reads.
#[test]
fn hostile_builder_makes_valid_files() {
    let ds = read_bytes(PATH, &big_settings_file(3, 10), &ReadOptions::default()).unwrap();
    assert_eq!(ds.episodes.len(), 3);
    assert_eq!(ds.episodes[2].start.settings["note"], "aaaaaaaaaa");
    let streamed: Vec<_> = EpisodeStream::new(
        PATH,
        &big_settings_file(3, 10)[..],
        &opts(false, ReadLimits::DEFAULT),
    )
    .map(Result::unwrap)
    .collect();
    assert_eq!(streamed, ds.episodes);
}

/// The file shape, small: episodes whose settings hold big strings, each in its own
/// chunk under the record limit. The file limit stops the collecting reader at the episode
/// that would pass it (before its start message is decoded: what decoding it could take is
/// over what is left), naming it, the size, the limit and how to raise it.
#[test]
fn big_settings_strings_hit_the_file_limit() {
    // 10 episodes of ~100 kB settings: ~1 MB decoded in a ~1 KB file.
    let bytes = big_settings_file(10, 100_000);
    assert!(bytes.len() < 8_000, "{} bytes", bytes.len());
    let limits = small(1 << 20, 1 << 20, 450_000);
    for recover in [false, true] {
        let e = read_bytes(PATH, &bytes, &opts(recover, limits)).unwrap_err();
        let ErrorKind::TooLarge {
            limit, value, max, ..
        } = e.kind
        else {
            panic!("{e}")
        };
        assert_eq!((limit, max), (Limit::File, 450_000));
        assert!(value > 450_000 && value < 800_000, "{value}");
        // Two to four episodes of ~100 kB fit (decoding the next one could take 3 × its
        // bytes), the next one does not.
        let id = e.episode.expect("the episode is named");
        assert!((2..=4).contains(&id), "{e}");
        assert_eq!(e.step, None);
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!(
                "hostile.mcap: episode {id}: the decoded data held, with a playsafe.EpisodeStart \
                 message (100170 bytes, sequence number {}), could take up to ",
                1 + 5 * id
            )),
            "{msg}"
        );
        assert!(
            msg.ends_with(
                " bytes, over the limit of 450000 bytes of decoded data held per file (raise \
                 it with PLAYSAFE_MAX_FILE_BYTES=<n>)"
            ),
            "{msg}"
        );
    }
    // Raised, it reads; a stream holds one episode at a time, so it reads under the same
    // limit.
    let ds = read_bytes(PATH, &bytes, &opts(false, small(1 << 20, 1 << 20, 2 << 20))).unwrap();
    assert_eq!(ds.episodes.len(), 10);
    let stream = EpisodeStream::new(PATH, &bytes[..], &opts(false, limits));
    assert_eq!(stream.map(Result::unwrap).count(), 10);
}

/// One episode's settings over the episode limit: rejected before the message is decoded,
/// naming the episode and the message.
#[test]
fn big_settings_strings_hit_the_episode_limit() {
    let bytes = big_settings_file(2, 200_000);
    for recover in [false, true] {
        let o = opts(recover, small(1 << 20, 150_000, 1 << 30));
        let e = read_bytes(PATH, &bytes, &o).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(
                e.kind,
                ErrorKind::TooLarge {
                    limit: Limit::Episode,
                    max: 150_000,
                    ..
                }
            ),
            "{msg}"
        );
        assert!(
            msg.starts_with(
                "hostile.mcap: episode 0: a playsafe.EpisodeStart message (200170 bytes, \
                 sequence number 1) could take up to "
            ),
            "{msg}"
        );
        assert!(
            msg.ends_with(
                "bytes, over the limit of 150000 bytes per episode (raise it with \
                 PLAYSAFE_MAX_EPISODE_BYTES=<n>)"
            ),
            "{msg}"
        );
    }
}

/// Samples add up: the episode limit names the step that passes it.
#[test]
fn long_episode_hits_the_episode_limit_at_a_step() {
    let bytes = write_bytes(&meta(), &[episode(7, 400)]);
    let ds = read_bytes(PATH, &bytes, &ReadOptions::default()).unwrap();
    assert_eq!(ds.episodes[0].samples.len(), 401);
    let e = read_bytes(PATH, &bytes, &opts(false, small(1 << 20, 50_000, 1 << 30))).unwrap_err();
    assert!(
        matches!(
            e.kind,
            ErrorKind::TooLarge {
                limit: Limit::Episode,
                max: 50_000,
                ..
            }
        ),
        "{e}"
    );
    let (episode, step) = (e.episode, e.step.expect("a step"));
    assert_eq!(episode, Some(7));
    assert!((50..300).contains(&step), "{e}");
    assert!(
        e.to_string().starts_with(&format!(
            "hostile.mcap: episode 7, step {step}: the episode's decoded messages would take "
        )),
        "{e}"
    );
}

/// The CPU bomb: a chunk declaring 4 GiB. It is damage, found from the chunk header
/// alone (the data, 128 KiB of zstd that really does decompress to 4 GiB, is never touched),
/// with the size, the limit and how to raise it in the message.
#[test]
fn chunk_declaring_4_gib_is_damage_before_decompressing() {
    let bytes = zeros_chunk_file(4 << 30);
    assert!(bytes.len() < 200_000, "{}", bytes.len());
    let started = std::time::Instant::now();
    let e = read_bytes(PATH, &bytes, &ReadOptions::default()).unwrap_err();
    let took = started.elapsed();
    let ErrorKind::Corrupt {
        detail,
        recoverable: Some(0),
    } = &e.kind
    else {
        panic!("{e}")
    };
    assert!(
        detail.ends_with(
            "declares 4294967296 bytes, over the limit of 67108864 bytes per record or chunk \
             (raise it with PLAYSAFE_MAX_RECORD_BYTES=<n>)"
        ),
        "{e}"
    );
    assert!(detail.starts_with("the chunk at byte "), "{e}");
    eprintln!("4 GiB chunk rejected in {took:?}");

    // Recover mode stops there, with the same explanation.
    let e = read_bytes(PATH, &bytes, &opts(true, ReadLimits::DEFAULT)).unwrap();
    assert!(e.episodes.is_empty());
    assert!(
        e.warnings[0].contains("declares 4294967296 bytes, over the limit"),
        "{:?}",
        e.warnings
    );

    // Under a raised limit such a chunk is read: 900,000 zero bytes are 100,000 empty
    // records of an unknown opcode, skipped.
    let bytes = zeros_chunk_file(900_000);
    let e = read_bytes(PATH, &bytes, &opts(false, small(1 << 19, 1 << 20, 1 << 20))).unwrap_err();
    assert!(
        e.to_string()
            .contains("declares 900000 bytes, over the limit of 524288"),
        "{e}"
    );
    let ds = read_bytes(PATH, &bytes, &ReadOptions::default()).unwrap();
    assert!(ds.episodes.is_empty());
}

/// A chunk declaring 0 bytes with an episode inside was read as empty (a valid file of no
/// episodes): it is damage, compressed or not.
#[test]
fn chunk_declaring_0_bytes_with_data_is_damage() {
    for compression in ["zstd", ""] {
        let bytes = zero_declared_file(compression);
        let e = read_bytes(PATH, &bytes, &ReadOptions::default()).unwrap_err();
        let ErrorKind::Corrupt { detail, .. } = &e.kind else {
            panic!("{compression:?}: {e}")
        };
        let want = match compression {
            "zstd" => "does not decompress to the 0 bytes it declares",
            _ => "is not compressed but holds",
        };
        assert!(detail.contains(want), "{compression:?}: {e}");
        let ds = read_bytes(PATH, &bytes, &opts(true, ReadLimits::DEFAULT)).unwrap();
        assert!(ds.episodes.is_empty());
        assert!(ds.warnings[0].contains(want), "{:?}", ds.warnings);
    }
}

/// A chunk whose data is shorter, or longer, than it declares is damage; so is one whose
/// records run past its end.
#[test]
fn chunk_sizes_must_match_the_data() {
    let mut m = Mcap::standard();
    let records = m.episode_records(0, 2, "{}");
    let z = zstd::bulk::compress(&records, 1).unwrap();
    let n = records.len() as u64;
    let cases: [(u64, &str, &[u8], &str); 5] = [
        (n + 1, "zstd", &z, "decompresses to"),
        (n - 1, "zstd", &z, "does not decompress to the"),
        (
            n - 1,
            "",
            &records[..records.len() - 1],
            "runs past its end",
        ),
        // zstd bytes are not an lz4 frame; "lz3" is no compression at all.
        (n, "lz4", &z, "does not decompress (lz4)"),
        (n, "lz3", &z, "has compression \"lz3\""),
    ];
    for (declared, compression, data, want) in cases {
        let mut m = Mcap::standard();
        m.chunk(declared, 0, compression, data);
        let bytes = m.finish();
        let e = read_bytes(PATH, &bytes, &ReadOptions::default()).unwrap_err();
        assert!(
            matches!(e.kind, ErrorKind::Corrupt { .. }) && e.to_string().contains(want),
            "{declared} {compression:?}: {e}"
        );
    }
}

/// A record stating a length over the record limit is damage naming the limit, found before
/// it is read in (the file is far shorter than the length).
#[test]
fn record_over_the_record_limit_is_damage() {
    let mut m = Mcap::standard();
    m.raw(&[0x80]);
    m.raw(&(100u64 << 20).to_le_bytes());
    m.raw(b"short");
    let bytes = m.bytes;
    for recover in [false, true] {
        let e = read_bytes(PATH, &bytes, &opts(recover, ReadLimits::DEFAULT));
        let text = match e {
            Ok(ds) => ds.warnings.join("; "),
            Err(e) => e.to_string(),
        };
        assert!(
            text.contains(
                "states a length of 104857600 bytes, over the limit of 67108864 bytes per record \
                 or chunk (raise it with PLAYSAFE_MAX_RECORD_BYTES=<n>)"
            ),
            "{text}"
        );
    }
}

/// mcap's parser reserves a string's stated length before reading it: a 30-byte Header
/// stating a 4 GiB `library` is damage found before that happens (`tests/alloc_bound.rs`
/// measures it).
#[test]
fn strings_longer_than_their_record_are_damage() {
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.extend(record(
        mcap::records::op::HEADER,
        &[string(""), u32::MAX.to_le_bytes().to_vec(), b"lib".to_vec()].concat(),
    ));
    let e = read_bytes(PATH, &bytes, &ReadOptions::default()).unwrap_err();
    assert!(
        e.to_string()
            .contains("has a string longer than the 11 bytes of the record"),
        "{e}"
    );
}

/// Limits on a stream: what it holds is bounded, what its caller keeps is not counted.
#[test]
fn a_stream_counts_what_it_holds() {
    let eps: Vec<Episode> = (0..20).map(|i| episode(i, 50)).collect();
    let bytes = write_bytes(&meta(), &eps);
    let limits = small(1 << 20, 1 << 20, 60_000);
    let e = read_bytes(PATH, &bytes, &opts(false, limits)).unwrap_err();
    assert!(
        matches!(
            e.kind,
            ErrorKind::TooLarge {
                limit: Limit::File,
                ..
            }
        ),
        "{e}"
    );
    let got: Vec<Episode> = EpisodeStream::new(PATH, &bytes[..], &opts(false, limits))
        .map(Result::unwrap)
        .collect();
    assert_eq!(got, eps);
}

/// `ReadOptions::default()` reads with the default limits.
#[test]
fn default_options_have_the_default_limits() {
    assert_eq!(ReadOptions::default().limits, ReadLimits::DEFAULT);
    assert_eq!(
        ReadLimits::DEFAULT,
        small(64 << 20, 256 << 20, 768 << 20),
        "the defaults FORMAT.md states"
    );
    assert_eq!(Limit::Episode.env_var(), "PLAYSAFE_MAX_EPISODE_BYTES");
}
