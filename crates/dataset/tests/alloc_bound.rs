//! Issue 18, item 4: what reading a file allocates, measured with a counting global allocator
//! (its own test binary, so the counting applies to nothing else). Hostile files must be
//! rejected within the `ReadLimits`, quickly, and random bytes, random mutations of a valid
//! file and random sequences of MCAP records (random opcodes, lengths and contents, hostile
//! declared sizes) must never panic nor make the reader allocate beyond a bound.
//!
//! The counters are per thread (tests run in parallel; the reader is single-threaded), and a
//! measurement is the peak of the bytes allocated and not yet freed, above what was allocated
//! when it started.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Instant;

use playsafe_dataset::*;
use proptest::prelude::*;

#[path = "it/common.rs"]
mod common;
#[path = "it/hostile.rs"]
mod hostile;

use hostile::*;

struct Counting;

thread_local! {
    static NOW: Cell<i64> = const { Cell::new(0) };
    static PEAK: Cell<i64> = const { Cell::new(0) };
}

fn count(delta: i64) {
    // `try_with`: nothing is counted while the thread's locals are being torn down.
    let _ = NOW.try_with(|now| {
        let n = now.get() + delta;
        now.set(n);
        let _ = PEAK.try_with(|peak| peak.set(peak.get().max(n)));
    });
}

// SAFETY: every call is forwarded to `System` unchanged; the counting touches only
// const-initialised thread locals without destructors, which never allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc(layout);
        if !p.is_null() {
            count(layout.size() as i64);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc_zeroed(layout);
        if !p.is_null() {
            count(layout.size() as i64);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout);
        count(-(layout.size() as i64));
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = System.realloc(ptr, layout, new_size);
        if !p.is_null() {
            count(new_size as i64 - layout.size() as i64);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// `f()` and the most bytes it had allocated at once (above what was allocated before).
fn peak_of<T>(f: impl FnOnce() -> T) -> (T, u64) {
    let base = NOW.with(Cell::get);
    PEAK.with(|p| p.set(base));
    let out = f();
    let peak = PEAK.with(Cell::get) - base;
    (out, peak.max(0) as u64)
}

const MIB: u64 = 1 << 20;

fn opts(recover: bool, limits: ReadLimits) -> ReadOptions {
    ReadOptions { recover, limits }
}

/// Reads `bytes` every way (collected strict and recovering, streamed strict); the peak.
fn read_every_way(bytes: &[u8], limits: ReadLimits) -> u64 {
    let mut worst = 0;
    for recover in [false, true] {
        let (_, peak) = peak_of(|| read_bytes("p.mcap", bytes, &opts(recover, limits)).map(drop));
        worst = worst.max(peak);
    }
    let (_, peak) = peak_of(|| {
        EpisodeStream::new("p.mcap", bytes, &opts(false, limits)).for_each(drop);
    });
    worst.max(peak)
}

// ---- The hostile files of the issue, with the default limits. ----

/// The memory amplification at full size: episodes with 60 MB `settings` strings, each
/// in its own chunk (the file had 43 in 90 KB and took 2.6 GB; 16 here, a 36 KB file
/// decoding to 960 MB). The collecting reader stops at the file limit with its error, having
/// held less than the limit plus the chunk being read.
#[test]
fn sixty_megabyte_settings_stop_at_the_file_limit() {
    let bytes = big_settings_file(16, 60_000_000);
    let limits = ReadLimits::DEFAULT;
    let started = Instant::now();
    let (result, peak) = peak_of(|| read_bytes("big.mcap", &bytes, &ReadOptions::default()));
    let took = started.elapsed();
    let e = result.unwrap_err();
    eprintln!(
        "60 MB settings ({} bytes, 16 episodes): {e}\n  peak {:.0} MiB in {took:?}",
        bytes.len(),
        peak as f64 / MIB as f64
    );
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
    assert!(e.episode.is_some(), "{e}");
    assert!(e
        .to_string()
        .contains("raise it with PLAYSAFE_MAX_FILE_BYTES=<n>"));
    // Held: under the file limit. Besides: one decompressed chunk, the message's JSON tree
    // (~60 MB each) and the buffers.
    assert!(
        peak < limits.max_file_bytes + 3 * 64 * MIB,
        "peak {peak} bytes"
    );
    assert!(
        peak < 1 << 30,
        "peak {peak} bytes: a reader with the defaults stays under 1 GiB"
    );

    // Streamed, one episode is held at a time: every episode comes through.
    let (n, peak) = peak_of(|| {
        EpisodeStream::new("big.mcap", &bytes[..], &ReadOptions::default())
            .map(Result::unwrap)
            .count()
    });
    assert_eq!(n, 16);
    eprintln!("  streamed: peak {:.0} MiB", peak as f64 / MIB as f64);
    assert!(peak < 4 * 64 * MIB, "peak {peak} bytes");
}

/// The CPU bomb: a 128 KiB chunk of zstd that decompresses to 4 GiB (477 million
/// empty records) and says so. Rejected from its header: nothing near its size is allocated
/// and it takes no time.
#[test]
fn four_gib_chunk_is_rejected_without_decompressing() {
    let bytes = zeros_chunk_file(4 << 30);
    let started = Instant::now();
    let (result, peak) = peak_of(|| read_bytes("bomb.mcap", &bytes, &ReadOptions::default()));
    let took = started.elapsed();
    let e = result.unwrap_err();
    eprintln!(
        "4 GiB chunk ({} bytes): rejected in {took:?}, peak {} KiB: {e}",
        bytes.len(),
        peak >> 10
    );
    assert!(
        e.to_string()
            .contains("declares 4294967296 bytes, over the limit"),
        "{e}"
    );
    assert!(peak < 2 * MIB, "peak {peak} bytes");
    assert!(read_every_way(&bytes, ReadLimits::DEFAULT) < 2 * MIB);
}

/// A Header stating a 4 GiB string in a record of a few bytes: mcap's parser would reserve
/// the 4 GiB before finding that the bytes are not there.
#[test]
fn four_gib_string_is_rejected_without_reserving_it() {
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.extend(record(
        mcap::records::op::HEADER,
        &[string(""), u32::MAX.to_le_bytes().to_vec(), b"lib".to_vec()].concat(),
    ));
    let peak = read_every_way(&bytes, ReadLimits::DEFAULT);
    assert!(peak < MIB, "peak {peak} bytes");
}

/// The bound the reader puts on what decoding a JSON message can allocate (`limits.rs`'s
/// `json_bound`, restated): 3 bytes per byte plus 320 per value or key (one per `[`, `{`, `,`,
/// `:` outside strings, plus one).
fn json_bound(text: &str) -> u64 {
    let (mut values, mut in_string, mut escaped) = (1u64, false, false);
    for b in text.bytes() {
        match (in_string, escaped, b) {
            (true, true, _) => escaped = false,
            (true, false, b'\\') => escaped = true,
            (true, false, b'"') => in_string = false,
            (false, _, b'"') => in_string = true,
            (false, _, b'[' | b'{' | b',' | b':') => values += 1,
            _ => {}
        }
    }
    3 * text.len() as u64 + 320 * values
}

/// Messages that decode into far more than their bytes (`[{"a":0},…]`: a B-tree node per
/// element; `[0,…]`: 32 bytes per number; escaped strings): decoded, they stay within the
/// reader's bound on what decoding a message can allocate; under a limit below that bound they
/// are refused before anything is decoded.
#[test]
fn json_that_amplifies_is_bounded_before_it_is_decoded() {
    // (before, each, after): `before` + `each` × n + `after`.
    let shapes: [(&str, &str, &str); 7] = [
        ("[", "{\"a\":0},", "{}]"),
        ("[", "0,", "0]"),
        ("[", "[],", "[]]"),
        ("[", "\"\",", "\"\"]"),
        ("[", "\"\\u0041\",", "\"\"]"),
        ("\"", "\\n", "\""),
        ("{", "", "\"k\":0}"),
    ];
    for (before, each, after) in shapes {
        for n in [1_000usize, 100_000] {
            let settings = if each.is_empty() {
                // Distinct keys: {"k0":0,"k1":0,...}
                let body: String = (0..n).map(|i| format!("\"k{i}\":0,")).collect();
                format!("{before}{body}{after}")
            } else {
                format!("{before}{}{after}", each.repeat(n))
            };
            let mut m = Mcap::standard();
            let start = start_json(0, &format!("{{\"s\":{settings}}}"));
            let bound = json_bound(&start);
            let records = m.episode_records(0, 1, &format!("{{\"s\":{settings}}}"));
            m.zstd_chunk(&records);
            let bytes = m.finish();
            // The stored and the decompressed chunk, the pieces, the zstd context.
            let buffers = 2 * records.len() as u64 + MIB;

            let (result, peak) = peak_of(|| read_bytes("j.mcap", &bytes, &ReadOptions::default()));
            let ds = result.unwrap_or_else(|e| panic!("{each} × {n}: {e}"));
            assert_eq!(ds.episodes.len(), 1);
            assert!(
                peak < bound + buffers,
                "{each} × {n}: peak {peak} > bound {bound} + {buffers}"
            );
            eprintln!(
                "{before}{each}…{after} × {n}: message {} bytes, peak {peak}, bound {bound}",
                start.len()
            );

            let limits = ReadLimits {
                max_episode_bytes: bound / 2,
                ..ReadLimits::DEFAULT
            };
            let (result, peak) = peak_of(|| read_bytes("j.mcap", &bytes, &opts(false, limits)));
            let e = result.unwrap_err();
            assert!(
                matches!(
                    e.kind,
                    ErrorKind::TooLarge {
                        limit: Limit::Episode,
                        ..
                    }
                ),
                "{each} × {n}: {e}"
            );
            assert!(e.to_string().contains("could take up to"), "{e}");
            assert!(
                peak < buffers,
                "{each} × {n}: refused, but peak {peak} > {buffers}"
            );
        }
    }
}

/// For a valid dataset, what the limits count is what is allocated: read with the smallest
/// file limit that accepts it, the reader allocates no more than that limit plus its buffers.
#[test]
fn the_file_limit_counts_what_a_valid_dataset_takes() {
    let eps: Vec<Episode> = (0..30).map(|i| common::episode(i, 200)).collect();
    let bytes = common::write_bytes(&common::meta(), &eps);
    let reads = |file: u64| {
        let limits = ReadLimits {
            max_file_bytes: file,
            ..ReadLimits::DEFAULT
        };
        read_bytes("v.mcap", &bytes, &opts(false, limits)).is_ok()
    };
    let (mut lo, mut hi) = (1u64, 1 << 30);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if reads(mid) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    let limits = ReadLimits {
        max_file_bytes: lo,
        ..ReadLimits::DEFAULT
    };
    let (ds, peak) = peak_of(|| read_bytes("v.mcap", &bytes, &opts(false, limits)).unwrap());
    let kept = peak_of(|| ds.clone()).1;
    eprintln!(
        "30 × 201 samples ({} bytes): smallest file limit {lo}, peak {peak}, a copy {kept}",
        bytes.len()
    );
    // The buffers: a 64 KiB input piece, mcap's record buffer, one decompressed chunk, the
    // zstd context.
    assert!(peak <= lo + MIB, "peak {peak} > limit {lo} + 1 MiB");
    // And the count is not far above the truth.
    assert!(lo < 2 * kept, "limit {lo}, a copy of the dataset {kept}");
}

// ---- Property tests, with small limits. ----

/// Small limits, within reach of the generated files: the bound on what any input may make the
/// reader allocate is a few of them.
const SMALL: ReadLimits = ReadLimits {
    max_record_bytes: 64 << 10,
    max_episode_bytes: 128 << 10,
    max_file_bytes: 256 << 10,
};

/// What the reader may allocate under [`SMALL`] (1.5 MiB): the file limit (the data held plus
/// what decoding one message can take), a stored and a decompressed chunk, mcap's buffer (a
/// record and two input pieces), the 64 KiB input piece and the zstd context. The highest
/// peaks measured were 0.33 MiB (random records) and 0.1 MiB (random bytes, mutations).
const SMALL_BOUND: u64 = SMALL.max_file_bytes + 4 * SMALL.max_record_bytes + MIB;

fn valid_file() -> Vec<u8> {
    let eps: Vec<Episode> = (0..3).map(|i| common::episode(i, 4 + 3 * i)).collect();
    common::write_bytes(&common::meta(), &eps)
}

/// A length field: small, plausible, or hostile.
fn length() -> impl Strategy<Value = u64> {
    prop_oneof![
        0u64..64,
        0u64..(256 << 10),
        Just(u64::from(u32::MAX)),
        Just(4 << 30),
        Just(u64::MAX),
        any::<u64>(),
    ]
}

/// A JSON-ish message body: valid messages, shapes that amplify, and garbage.
fn json_body() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        (0u64..4, 0u64..3)
            .prop_map(|(id, k)| common::raw_sample(id, k, 2).to_string().into_bytes()),
        (0u64..4).prop_map(|id| start_json(id, "{}").into_bytes()),
        (0u64..4).prop_map(|id| common::raw_end(id, 2).to_string().into_bytes()),
        (0usize..20_000).prop_map(|n| format!("[{}0]", "0,".repeat(n)).into_bytes()),
        (0usize..5_000).prop_map(|n| format!("[{}{{}}]", "{\"a\":[]},".repeat(n)).into_bytes()),
        (0usize..300).prop_map(|n| format!("{}{}", "[".repeat(n), "]".repeat(n)).into_bytes()),
        (0u64..4, 0usize..50_000).prop_map(|(id, n)| start_json(id, &big_settings(n)).into_bytes()),
        prop::collection::vec(any::<u8>(), 0..200),
    ]
}

/// One record of a random file.
#[derive(Debug, Clone)]
enum Rec {
    /// The `playsafe` metadata, schemas and channels of [`Mcap::standard`].
    Standard,
    /// A valid episode whose settings hold a string of `settings` bytes, as top-level
    /// records, or in chunks of about 16 KiB.
    Episode {
        id: u64,
        steps: u64,
        settings: usize,
        chunked: bool,
    },
    /// A message on channel 1–3 (or another).
    Message(u16, Vec<u8>),
    /// Any opcode, any body, any stated length.
    Raw(u8, Option<u64>, Vec<u8>),
    /// A chunk of these records (or of zeros), stating a size, a CRC and a compression.
    Chunk {
        inner: Vec<Rec>,
        zeros: Option<u64>,
        declared: Option<u64>,
        crc: Option<u32>,
        compression: &'static str,
    },
    DataEndAndFooter,
}

fn rec() -> impl Strategy<Value = Rec> {
    let leaf = prop_oneof![
        1 => Just(Rec::Standard),
        4 => (0u64..6, prop_oneof![0u64..5, 0u64..800], prop_oneof![0usize..100, 0usize..60_000], any::<bool>())
            .prop_map(|(id, steps, settings, chunked)| Rec::Episode { id, steps, settings, chunked }),
        3 => (prop_oneof![1u16..4, any::<u16>()], json_body()).prop_map(|(c, b)| Rec::Message(c, b)),
        1 => (
            any::<u8>(),
            prop::option::of(length()),
            prop::collection::vec(any::<u8>(), 0..64)
        )
            .prop_map(|(op, len, body)| Rec::Raw(op, len, body)),
        1 => Just(Rec::DataEndAndFooter),
    ];
    // Chunks mostly state their true size and CRC (`None`), sometimes hostile ones.
    leaf.prop_recursive(2, 24, 8, |inner| {
        (
            prop::collection::vec(inner, 0..8),
            prop::option::weighted(0.2, prop_oneof![0u64..1000, 0u64..(1 << 20), Just(4 << 30)]),
            prop::option::weighted(0.2, length()),
            prop::option::weighted(0.2, any::<u32>()),
            prop_oneof![6 => Just("zstd"), 3 => Just(""), 2 => Just("lz4"), 1 => Just("lz3"), 1 => Just("zstd\0")],
        )
            .prop_map(|(inner, zeros, declared, crc, compression)| Rec::Chunk {
                inner,
                zeros,
                declared,
                crc,
                compression,
            })
    })
}

/// `data` as an LZ4 frame.
fn lz4(data: &[u8]) -> Vec<u8> {
    let mut w = lz4_flex::frame::FrameEncoder::new(Vec::new());
    std::io::Write::write_all(&mut w, data).unwrap();
    w.finish().unwrap()
}

fn assemble(r: &Rec, seq: &mut u32, out: &mut Vec<u8>) {
    match r {
        Rec::Standard => {
            let m = Mcap::standard();
            // Without its magic and Header.
            out.extend_from_slice(&m.bytes[Mcap::new().bytes.len()..]);
        }
        Rec::Episode {
            id,
            steps,
            settings,
            chunked,
        } => {
            let mut m = Mcap::new();
            *seq += 2 + *steps as u32;
            let records = m.episode_records(*id, *steps, &big_settings(*settings));
            if !*chunked {
                out.extend(records);
                return;
            }
            // Whole records, about 16 KiB per chunk.
            let mut rest = &records[..];
            while !rest.is_empty() {
                let mut take = 0;
                while take < rest.len() && (take == 0 || take < 16 << 10) {
                    let len = u64::from_le_bytes(rest[take + 1..take + 9].try_into().unwrap());
                    take += 9 + len as usize;
                }
                let (part, tail) = rest.split_at(take);
                let data = zstd::bulk::compress(part, 1).unwrap();
                out.extend(record(
                    mcap::records::op::CHUNK,
                    &chunk_body(part.len() as u64, crc32fast::hash(part), "zstd", &data),
                ));
                rest = tail;
            }
        }
        Rec::Message(channel, body) => {
            *seq += 1;
            out.extend(message(*channel, *seq, &String::from_utf8_lossy(body)));
        }
        Rec::Raw(op, len, body) => {
            out.push(*op);
            out.extend(len.unwrap_or(body.len() as u64).to_le_bytes());
            out.extend_from_slice(body);
        }
        Rec::Chunk {
            inner,
            zeros,
            declared,
            crc,
            compression,
        } => {
            let mut records = Vec::new();
            for r in inner {
                assemble(r, seq, &mut records);
            }
            let data = match (zeros, *compression) {
                (Some(n), "zstd") => zstd_zeros(*n),
                (_, "zstd") => zstd::bulk::compress(&records, 1).unwrap(),
                // An lz4 frame of up to 1 MiB of zeros (a bomb when the chunk declares less),
                // or of the records.
                (Some(n), "lz4") if *n <= 1 << 20 => lz4(&vec![0; *n as usize]),
                (_, "lz4") => lz4(&records),
                _ => records.clone(),
            };
            let declared = declared.unwrap_or(match zeros {
                Some(n) => *n,
                None => records.len() as u64,
            });
            let crc = crc.unwrap_or_else(|| crc32fast::hash(&records));
            out.extend(record(
                mcap::records::op::CHUNK,
                &chunk_body(declared, crc, compression, &data),
            ));
        }
        Rec::DataEndAndFooter => {
            out.extend(record(mcap::records::op::DATA_END, &0u32.to_le_bytes()));
            out.extend(record(mcap::records::op::FOOTER, &[0u8; 20]));
            out.extend_from_slice(mcap::MAGIC);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 200,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Random bytes, with or without the MCAP magic and a Header before them.
    #[test]
    fn random_bytes_are_bounded(
        prefix in 0usize..3,
        tail in prop::collection::vec(any::<u8>(), 0..4096),
    ) {
        let mut bytes = match prefix {
            0 => Vec::new(),
            1 => mcap::MAGIC.to_vec(),
            _ => Mcap::new().bytes,
        };
        bytes.extend(tail);
        let peak = read_every_way(&bytes, SMALL);
        prop_assert!(peak < SMALL_BOUND, "peak {}", peak);
    }

    /// A valid file with bytes flipped, 8-byte lengths overwritten with hostile values, or
    /// pieces cut out or repeated.
    #[test]
    fn mutated_files_are_bounded(
        edits in prop::collection::vec(
            (any::<prop::sample::Index>(), 0u8..4, any::<u8>(), length()),
            1..6,
        ),
    ) {
        let mut bytes = valid_file();
        for (at, kind, byte, len) in edits {
            let i = at.index(bytes.len());
            match kind {
                0 => bytes[i] ^= byte | 1,
                1 => {
                    let end = (i + 8).min(bytes.len());
                    let n = end - i;
                    bytes[i..end].copy_from_slice(&len.to_le_bytes()[..n]);
                }
                2 => {
                    let end = (i + usize::from(byte)).min(bytes.len());
                    bytes.drain(i..end);
                }
                _ => {
                    let end = (i + usize::from(byte)).min(bytes.len());
                    let piece = bytes[i..end].to_vec();
                    bytes.splice(i..i, piece);
                }
            }
            if bytes.is_empty() {
                break;
            }
        }
        let peak = read_every_way(&bytes, SMALL);
        prop_assert!(peak < SMALL_BOUND, "peak {}", peak);
    }

    /// Random sequences of records: the standard ones, valid episodes (in chunks or not,
    /// with settings of any size), messages of any shape, any opcode with any stated length,
    /// chunks stating any size, CRC and compression (some of them zstd that really
    /// decompresses to up to 4 GiB, some lz4 frames of up to 1 MiB). Most start like a dataset, so that they get far.
    #[test]
    fn random_record_sequences_are_bounded(
        start in prop_oneof![1 => Just(0), 1 => Just(1), 8 => Just(2)],
        recs in prop::collection::vec(rec(), 0..12),
    ) {
        let mut bytes = match start {
            0 => mcap::MAGIC.to_vec(),
            1 => Mcap::new().bytes,
            _ => Mcap::standard().bytes,
        };
        let mut seq = 0;
        for r in &recs {
            assemble(r, &mut seq, &mut bytes);
        }
        let peak = read_every_way(&bytes, SMALL);
        prop_assert!(peak < SMALL_BOUND, "peak {}", peak);
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 64,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Valid datasets of random shape (episodes in chunks or not, long ones, big settings)
    /// under random small limits: read, or refused with a limit error (the file or episode
    /// limit, or a chunk over the record limit: damage), always within the bound the limits
    /// give.
    #[test]
    fn valid_datasets_under_random_limits_are_bounded(
        episodes in prop::collection::vec(
            (prop_oneof![0u64..5, 0u64..2000], prop_oneof![0usize..100, 0usize..100_000], any::<bool>()),
            1..8,
        ),
        record in (16u64 << 10)..(256 << 10),
        episode in (16u64 << 10)..(1 << 20),
        file in (64u64 << 10)..(2 << 20),
    ) {
        let limits = ReadLimits { max_record_bytes: record, max_episode_bytes: episode, max_file_bytes: file };
        let mut bytes = Mcap::standard().bytes;
        let mut seq = 0;
        for (id, (steps, settings, chunked)) in episodes.iter().enumerate() {
            let r = Rec::Episode { id: id as u64, steps: *steps, settings: *settings, chunked: *chunked };
            assemble(&r, &mut seq, &mut bytes);
        }
        assemble(&Rec::DataEndAndFooter, &mut seq, &mut bytes);
        let (result, peak) = peak_of(|| read_bytes("v.mcap", &bytes, &opts(false, limits)));
        match &result {
            Ok(ds) => prop_assert_eq!(ds.episodes.len(), episodes.len()),
            Err(e) => prop_assert!(
                matches!(e.kind, ErrorKind::TooLarge { .. })
                    || e.to_string().contains("over the limit of"),
                "{}", e
            ),
        }
        let bound = file + 4 * record + MIB;
        prop_assert!(peak < bound, "peak {} > {}: {:?}", peak, bound, result.map(|d| d.episodes.len()));
        let peak = read_every_way(&bytes, limits);
        prop_assert!(peak < bound, "peak {} > {}", peak, bound);
    }
}
