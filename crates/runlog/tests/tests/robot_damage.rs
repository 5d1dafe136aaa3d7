//! The robot-log reader on damaged recordings: no message from a chunk whose CRC fails,
//! a cut told apart from damage, and every kind of damage named.

use std::collections::BTreeMap;
use std::path::Path;

use garm_runlog::robot::{InputEnd, RobotLogReader};

/// Top-level MCAP records: (opcode, offset of the opcode byte, offset of the data, data
/// length). A record is `opcode u8, length u64 le, data`; the file opens with 8 magic bytes.
fn records(bytes: &[u8]) -> Vec<(u8, usize, usize, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((bytes[pos], pos, pos + 9, len));
        pos += 9 + len;
    }
    out
}

/// The offset of a chunk record's `records` bytes within its data and their length: a
/// chunk is `start u64, end u64, uncompressed_size u64, uncompressed_crc u32,
/// compression (u32 length + bytes), records (u64 length + bytes)`.
fn chunk_records(bytes: &[u8], data: usize) -> (usize, usize) {
    let compression_len = u32::from_le_bytes(bytes[data + 28..data + 32].try_into().unwrap());
    let at = data + 32 + compression_len as usize;
    let len = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
    (at + 8, len)
}

/// Messages (opcode 0x05) among the records of an uncompressed chunk.
fn messages_in_chunk(bytes: &[u8], data: usize) -> usize {
    let (start, len) = chunk_records(bytes, data);
    let mut pos = start;
    let mut n = 0;
    while pos < start + len {
        let l = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        n += usize::from(bytes[pos] == 0x05);
        pos += 9 + l;
    }
    n
}

/// Six 1000-byte frames on `/camera` in chunks of about two frames each.
fn recording(path: &Path, compression: Option<mcap::Compression>) -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .compression(compression)
        .chunk_size(Some(1500))
        .create(std::io::BufWriter::new(
            std::fs::File::create(path).unwrap(),
        ))
        .unwrap();
    let schema = w
        .add_schema("sensor_msgs/msg/CompressedImage", "ros2msg", b"")
        .unwrap();
    let channel = w
        .add_channel(schema, "/camera", "cdr", &BTreeMap::new())
        .unwrap();
    for k in 0..6u64 {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: k as u32,
            log_time: k + 1,
            publish_time: k + 1,
        };
        w.write_to_known_channel(&header, &[k as u8; 1000]).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    std::fs::read(path).unwrap()
}

/// Every message the reader returns (their log times) and how reading ended.
fn read_all(path: &Path) -> (Vec<u64>, InputEnd) {
    let mut reader = RobotLogReader::open(path).unwrap();
    let mut times = Vec::new();
    while let Some(m) = reader.next_message().unwrap() {
        times.push(m.log_time_ns);
    }
    (times, reader.end().clone())
}

fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    records(bytes)
        .into_iter()
        .filter(|r| r.0 == 0x06)
        .map(|(_, op, data, _)| (op, data))
        .collect()
}

#[test]
fn an_intact_recording_is_read_whole() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("in.mcap");
    let bytes = recording(&path, None);
    assert!(chunks(&bytes).len() >= 3, "the test needs several chunks");
    let (times, end) = read_all(&path);
    assert_eq!(times, vec![1, 2, 3, 4, 5, 6]);
    assert!(!end.truncated && end.damage.is_none(), "{end:?}");
}

#[test]
fn no_message_of_a_chunk_whose_crc_fails_is_returned() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("in.mcap");
    let mut bytes = recording(&path, None);
    let chunks = chunks(&bytes);
    let before = messages_in_chunk(&bytes, chunks[0].1);
    assert!(before >= 1);
    // One byte flipped in the last message of the second chunk: its payload is the
    // chunk's last bytes, so the chunk still parses and only the CRC can tell.
    let (start, len) = chunk_records(&bytes, chunks[1].1);
    bytes[start + len - 1] ^= 0xFF;
    std::fs::write(&path, &bytes).unwrap();
    let (times, end) = read_all(&path);
    // Only the first chunk's messages: the second chunk's first message, intact itself,
    // is withheld with the rest of its chunk.
    assert_eq!(times, (1..=before as u64).collect::<Vec<_>>());
    let damage = end.damage.as_deref().expect("named as damage");
    assert!(damage.contains("crc does not match"), "{damage}");
    assert!(end.truncated);
    assert!(
        end.position().contains(&format!(
            "after {before} messages (the last at log time {before} ns)"
        )),
        "{}",
        end.position()
    );
}

#[test]
fn a_cut_inside_the_first_chunk_is_a_cut_not_damage() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("in.mcap");
    let bytes = recording(&path, Some(mcap::Compression::Zstd));
    let (op, data) = chunks(&bytes)[0];
    std::fs::write(&path, &bytes[..data + 40]).unwrap();
    let (times, end) = read_all(&path);
    assert!(times.is_empty());
    assert!(end.truncated && end.damage.is_none(), "{end:?}");
    assert_eq!(end.messages, 0);
    assert!(end.bytes_read as usize >= op, "{end:?}");
}

#[test]
fn each_kind_of_damage_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("in.mcap");
    let clean = recording(&path, Some(mcap::Compression::Zstd));
    let (op, data) = chunks(&clean)[0];
    let put_u64 = |b: &mut Vec<u8>, at: usize, v: u64| {
        b[at..at + 8].copy_from_slice(&v.to_le_bytes());
    };
    let tib = 1u64 << 40;
    type Damage = Box<dyn Fn(&mut Vec<u8>)>;
    let cases: Vec<(&str, Damage, &str)> = vec![
        (
            "an unknown compression",
            // The compression string `zstd` at data + 32, renamed to a codec of the same
            // length that no build reads.
            Box::new(move |b: &mut Vec<u8>| b[data + 32..data + 36].copy_from_slice(b"brot")),
            "compressed with `brot`",
        ),
        (
            "a chunk declaring 1 TiB uncompressed",
            Box::new(move |b: &mut Vec<u8>| put_u64(b, data + 16, tib)),
            "a chunk declares 1099511627776 bytes",
        ),
        (
            "an absurd record length",
            // The header record (opcode 0x01) right after the magic.
            Box::new(move |b: &mut Vec<u8>| put_u64(b, 9, tib)),
            "a record of opcode 0x01 declares 1099511627776 bytes",
        ),
        (
            "a chunk record length past the limit",
            Box::new(move |b: &mut Vec<u8>| put_u64(b, op + 1, tib)),
            "1099511627776 bytes, over the limit",
        ),
    ];
    for (name, damage, expected) in cases {
        let mut bytes = clean.clone();
        damage(&mut bytes);
        std::fs::write(&path, &bytes).unwrap();
        let (times, end) = read_all(&path);
        assert!(times.is_empty(), "{name}: {times:?}");
        let what = end
            .damage
            .as_deref()
            .unwrap_or_else(|| panic!("{name}: not named as damage: {end:?}"));
        assert!(what.contains(expected), "{name}: {what}");
    }
}
