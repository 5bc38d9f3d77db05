//! Hostile MCAP files assembled byte by byte (no writer would produce them): chunks that state
//! sizes they do not have, messages that decode into far more than they take in the file.
//! Shared by the integration tests (`limits.rs`) and the allocation-bound tests
//! (`tests/alloc_bound.rs`, which includes this file by path).
#![allow(dead_code)]

use mcap::records::op;

/// Channel ids of [`Mcap::standard`]: start, sample, end.
pub const CHANNELS: [u16; 3] = [1, 2, 3];

/// An MCAP file being assembled record by record.
pub struct Mcap {
    pub bytes: Vec<u8>,
    seq: u32,
}

/// A length-prefixed MCAP string.
pub fn string(s: &str) -> Vec<u8> {
    let mut v = (s.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(s.as_bytes());
    v
}

/// An MCAP string map.
pub fn string_map(pairs: &[(&str, &str)]) -> Vec<u8> {
    let body: Vec<u8> = pairs
        .iter()
        .flat_map(|(k, v)| [string(k), string(v)].concat())
        .collect();
    [(body.len() as u32).to_le_bytes().to_vec(), body].concat()
}

/// A record: opcode, length, body.
pub fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut v = vec![opcode];
    v.extend((body.len() as u64).to_le_bytes());
    v.extend_from_slice(body);
    v
}

/// A Message record on `channel`.
pub fn message(channel: u16, seq: u32, json: &str) -> Vec<u8> {
    let mut body = channel.to_le_bytes().to_vec();
    body.extend(seq.to_le_bytes());
    body.extend(u64::from(seq).to_le_bytes());
    body.extend(u64::from(seq).to_le_bytes());
    body.extend_from_slice(json.as_bytes());
    record(op::MESSAGE, &body)
}

/// The body of a Chunk record stating `uncompressed_size` and `crc`.
pub fn chunk_body(uncompressed_size: u64, crc: u32, compression: &str, data: &[u8]) -> Vec<u8> {
    let mut v = Vec::new();
    v.extend(0u64.to_le_bytes()); // message start time
    v.extend(u64::MAX.to_le_bytes()); // message end time
    v.extend(uncompressed_size.to_le_bytes());
    v.extend(crc.to_le_bytes());
    v.extend(string(compression));
    v.extend((data.len() as u64).to_le_bytes());
    v.extend_from_slice(data);
    v
}

impl Mcap {
    /// The magic and a Header (not the playsafe writer's: sequence numbers are free).
    pub fn new() -> Self {
        let mut bytes = mcap::MAGIC.to_vec();
        bytes.extend(record(
            op::HEADER,
            &[string(""), string("hostile")].concat(),
        ));
        Mcap { bytes, seq: 0 }
    }

    /// The `playsafe` metadata (scenario `point-mass`) and the three schemas and channels,
    /// outside chunks.
    pub fn standard() -> Self {
        let mut m = Mcap::new();
        m.raw(&record(
            op::METADATA,
            &[
                string("playsafe"),
                string_map(&[
                    ("format", "playsafe-dataset/1"),
                    ("program", "hostile"),
                    ("scenario", "point-mass"),
                    ("scenario_toml", "[plant]\nkind = \"point-mass\"\n"),
                    ("version", "0"),
                ]),
            ]
            .concat(),
        ));
        let kinds = [
            ("/playsafe/episode/start", "playsafe.EpisodeStart"),
            ("/playsafe/sample", "playsafe.Sample"),
            ("/playsafe/episode/end", "playsafe.EpisodeEnd"),
        ];
        for (id, (topic, schema)) in CHANNELS.into_iter().zip(kinds) {
            let data = b"{\"type\":\"object\"}";
            let mut body = id.to_le_bytes().to_vec();
            body.extend(string(schema));
            body.extend(string("jsonschema"));
            body.extend((data.len() as u32).to_le_bytes());
            body.extend(data);
            m.raw(&record(op::SCHEMA, &body));
            let mut body = id.to_le_bytes().to_vec();
            body.extend(id.to_le_bytes());
            body.extend(string(topic));
            body.extend(string("json"));
            body.extend(string_map(&[]));
            m.raw(&record(op::CHANNEL, &body));
        }
        m
    }

    /// Appends bytes as they are.
    pub fn raw(&mut self, bytes: &[u8]) {
        self.bytes.extend_from_slice(bytes);
    }

    /// A Message record on `channel` with the next sequence number.
    pub fn message(&mut self, channel: u16, json: &str) -> Vec<u8> {
        self.seq += 1;
        message(channel, self.seq, json)
    }

    /// The records of a valid point-mass episode (as in `common::raw_*`) whose start message's
    /// `settings` is `settings` (JSON text).
    pub fn episode_records(&mut self, id: u64, k_steps: u64, settings: &str) -> Vec<u8> {
        let mut v = self.message(CHANNELS[0], &start_json(id, settings));
        for k in 0..=k_steps {
            let sample = crate::common::raw_sample(id, k, k_steps).to_string();
            v.extend(self.message(CHANNELS[1], &sample));
        }
        let end = crate::common::raw_end(id, k_steps).to_string();
        v.extend(self.message(CHANNELS[2], &end));
        v
    }

    /// A Chunk record stating `uncompressed_size` and `crc` whatever `data` holds.
    pub fn chunk(&mut self, uncompressed_size: u64, crc: u32, compression: &str, data: &[u8]) {
        self.raw(&record(
            op::CHUNK,
            &chunk_body(uncompressed_size, crc, compression, data),
        ));
    }

    /// A correct zstd chunk (true size, CRC) of `records`.
    pub fn zstd_chunk(&mut self, records: &[u8]) {
        let data = zstd::bulk::compress(records, 1).expect("zstd");
        self.chunk(
            records.len() as u64,
            crc32fast::hash(records),
            "zstd",
            &data,
        );
    }

    /// Data End and Footer (CRCs 0: not checked) and the end magic.
    pub fn finish(mut self) -> Vec<u8> {
        self.raw(&record(op::DATA_END, &0u32.to_le_bytes()));
        self.raw(&record(op::FOOTER, &[0u8; 20]));
        self.raw(mcap::MAGIC);
        self.bytes
    }
}

impl Default for Mcap {
    fn default() -> Self {
        Mcap::new()
    }
}

/// A point-mass start message (as `common::raw_start`) with the given `settings` JSON text.
pub fn start_json(id: u64, settings: &str) -> String {
    format!(
        r#"{{"episode":{id},"scenario":"point-mass","source":"external","source_name":"raw","settings":{settings},"h":0.5,"dims":{{"n":2,"nq":2,"m":1}},"x0":[0.0,0.0],"init_offset":null}}"#
    )
}

/// `{"note":"aaa…"}` with `len` letters.
pub fn big_settings(len: usize) -> String {
    format!(r#"{{"note":"{}"}}"#, "a".repeat(len))
}

/// A file of `episodes` episodes (ids 0, 1, ...) of 2 steps, each in its own correct zstd
/// chunk (true size and CRC), whose settings hold `settings_len`-byte strings of `a`: a few
/// kilobytes whatever the length (the issue's 90 KB file with 60 MB settings). The string is
/// never held: each chunk is three zstd frames, the records before it, [`zstd_rle`] of it,
/// and the records after it.
pub fn big_settings_file(episodes: u64, settings_len: usize) -> Vec<u8> {
    let mut m = Mcap::standard();
    for id in 0..episodes {
        // The records with a one-letter string, cut around the letter.
        let records = m.episode_records(id, 2, &big_settings(1));
        let marker = br#""note":"a""#;
        let at = records
            .windows(marker.len())
            .position(|w| w == marker)
            .expect("the settings")
            + marker.len()
            - 2;
        let (head, tail) = (&records[..at], &records[at + 1..]);
        let mut head = head.to_vec();
        // The start message is the first record: its length grows by the string's.
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap()) + settings_len as u64 - 1;
        head[1..9].copy_from_slice(&len.to_le_bytes());
        let mut crc = crc32fast::Hasher::new();
        crc.update(&head);
        let piece = [b'a'; 1 << 16];
        let mut left = settings_len;
        while left > 0 {
            let n = left.min(piece.len());
            crc.update(&piece[..n]);
            left -= n;
        }
        crc.update(tail);
        let data = [
            zstd::bulk::compress(&head, 1).expect("zstd"),
            zstd_rle(b'a', settings_len as u64),
            zstd::bulk::compress(tail, 1).expect("zstd"),
        ]
        .concat();
        let total = (head.len() + settings_len + tail.len()) as u64;
        m.chunk(total, crc.finalize(), "zstd", &data);
    }
    m.finish()
}

/// A zstd frame decompressing to `n` bytes `byte`, made of RLE blocks (4 bytes per 128 KiB),
/// without ever holding them: a few hundred kilobytes for gigabytes.
pub fn zstd_rle(byte: u8, n: u64) -> Vec<u8> {
    const BLOCK: u64 = 128 << 10;
    // Magic; frame header descriptor 0 (no content size, one window descriptor byte, no
    // checksum); window descriptor: 2^(10 + 7) = 128 KiB.
    let mut v = vec![0x28, 0xB5, 0x2F, 0xFD, 0x00, 7 << 3];
    let mut left = n;
    loop {
        let size = left.min(BLOCK);
        left -= size;
        let last = u32::from(left == 0);
        // Block header: last-block bit, type 1 (RLE), size; then the byte repeated.
        let header = last | (1 << 1) | ((size as u32) << 3);
        v.extend(&header.to_le_bytes()[..3]);
        v.push(byte);
        if left == 0 {
            return v;
        }
    }
}

/// [`zstd_rle`] of zero bytes.
pub fn zstd_zeros(n: u64) -> Vec<u8> {
    zstd_rle(0, n)
}

/// The issue's CPU bomb: one chunk of zstd data decompressing to `n` zero bytes (477 million
/// empty records of opcode 0 for 4 GiB), declaring exactly that size, CRC 0.
pub fn zeros_chunk_file(n: u64) -> Vec<u8> {
    let mut m = Mcap::standard();
    m.chunk(n, 0, "zstd", &zstd_zeros(n));
    m.finish()
}

/// A file whose only episode is in a chunk declaring 0 bytes uncompressed (CRC 0, which means
/// "not checked"), compressed with `compression` ("zstd" or "").
pub fn zero_declared_file(compression: &str) -> Vec<u8> {
    let mut m = Mcap::standard();
    let records = m.episode_records(0, 2, "{}");
    let data = match compression {
        "zstd" => zstd::bulk::compress(&records, 1).expect("zstd"),
        _ => records,
    };
    m.chunk(0, 0, compression, &data);
    m.finish()
}
