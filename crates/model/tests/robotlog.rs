//! `garm predict --mcap` on a ROS 2-style recording written here from synthetic samples:
//! real `ros2msg` schema text, CDR bytes laid out per the spec by the encoder below (not
//! the crate's reader), raw and compressed images, a topic that is not an image, an
//! unsupported encoding and a file cut short.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use garm_runlog::RunLog;
use image::RgbImage;

use crate::common::tiny_bundle;

const IMAGE_MSG: &str = "\
# This message contains an uncompressed image
std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data

================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id

================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

const COMPRESSED_MSG: &str = "\
std_msgs/Header header
string format
uint8[] data

================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id

================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

/// CDR_LE per the OMG CDR rules ROS 2 uses: a 4-byte encapsulation header `00 01 00 00`,
/// then each primitive aligned to its size counted from the end of the header; strings are
/// a u32 length including the NUL, then the bytes and the NUL; `uint8[]` a u32 count and
/// the bytes.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Self {
        Cdr(vec![0, 1, 0, 0])
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
        self
    }
    fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.u32(b.len() as u32);
        self.0.extend_from_slice(b);
        self
    }
    fn header(&mut self, sec: i32, nsec: u32, frame: &str) -> &mut Self {
        self.u32(sec as u32).u32(nsec).string(frame)
    }
}

fn raw_image(stamp: (i32, u32), img: &RgbImage, encoding: &str) -> Vec<u8> {
    let (w, h) = img.dimensions();
    let (channels, pixels): (u32, Vec<u8>) = match encoding {
        "rgb8" => (3, img.as_raw().clone()),
        "bgr8" => (3, img.pixels().flat_map(|p| [p[2], p[1], p[0]]).collect()),
        "mono8" => (1, img.pixels().map(|p| p[0]).collect()),
        "16UC1" => (2, vec![0; (w * h * 2) as usize]),
        other => panic!("{other}"),
    };
    // Rows padded to a step of width * channels + 2 bytes, as some drivers do.
    let step = w * channels + 2;
    let mut data = Vec::new();
    for row in pixels.chunks((w * channels) as usize) {
        data.extend_from_slice(row);
        data.extend_from_slice(&[0xEE, 0xEE]);
    }
    let mut c = Cdr::new();
    c.header(stamp.0, stamp.1, "camera")
        .u32(h)
        .u32(w)
        .string(encoding)
        .u8(0)
        .u32(step)
        .bytes(&data);
    c.0
}

fn compressed_image(stamp: (i32, u32), format: &str, bytes: &[u8]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(stamp.0, stamp.1, "camera")
        .string(format)
        .bytes(bytes);
    c.0
}

struct Recording {
    path: PathBuf,
    /// (topic, log time) -> message bytes.
    messages: BTreeMap<(String, u64), Vec<u8>>,
    /// (topic, log time) -> the frame as a file `garm predict` reads.
    frames: BTreeMap<(String, u64), PathBuf>,
    /// (topic, log time) -> header stamp in ns.
    stamps: BTreeMap<(String, u64), u64>,
}

/// Writes `in.mcap`: `/camera/raw` (rgb8, bgr8, mono8), `/camera/compressed` (png,
/// jpeg), `/tf` (not an image), and with `depth` a `/camera/depth` topic in 16UC1.
fn record(dir: &Path, bundle: &Path, depth: bool) -> Recording {
    record_with(dir, bundle, depth, true)
}

/// [`record`], chunked (as ROS 2 bags are) or not (each message its own record).
fn record_with(dir: &Path, bundle: &Path, depth: bool, chunked: bool) -> Recording {
    let mut images: Vec<PathBuf> = std::fs::read_dir(bundle.join("images"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    images.sort();
    let frames_dir = dir.join("frames");
    std::fs::create_dir_all(&frames_dir).unwrap();
    let path = dir.join(format!("in-{depth}-{chunked}.mcap"));
    let mut w = mcap::WriteOptions::new()
        .use_chunks(chunked)
        .create(std::io::BufWriter::new(
            std::fs::File::create(&path).unwrap(),
        ))
        .unwrap();
    let raw_schema = w
        .add_schema("sensor_msgs/msg/Image", "ros2msg", IMAGE_MSG.as_bytes())
        .unwrap();
    let comp_schema = w
        .add_schema(
            "sensor_msgs/msg/CompressedImage",
            "ros2msg",
            COMPRESSED_MSG.as_bytes(),
        )
        .unwrap();
    let tf_schema = w
        .add_schema(
            "tf2_msgs/msg/TFMessage",
            "ros2msg",
            b"geometry_msgs/TransformStamped[] transforms\n",
        )
        .unwrap();
    let none = BTreeMap::new();
    let raw = w
        .add_channel(raw_schema, "/camera/raw", "cdr", &none)
        .unwrap();
    let comp = w
        .add_channel(comp_schema, "/camera/compressed", "cdr", &none)
        .unwrap();
    let tf = w.add_channel(tf_schema, "/tf", "cdr", &none).unwrap();
    let depth_channel = depth.then(|| {
        w.add_channel(raw_schema, "/camera/depth", "cdr", &none)
            .unwrap()
    });
    let mut rec = Recording {
        path: path.clone(),
        messages: BTreeMap::new(),
        frames: BTreeMap::new(),
        stamps: BTreeMap::new(),
    };
    type Writer = mcap::Writer<std::io::BufWriter<std::fs::File>>;
    let put = |w: &mut Writer,
               messages: &mut BTreeMap<(String, u64), Vec<u8>>,
               channel: u16,
               topic: &str,
               t: u64,
               data: Vec<u8>| {
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: t as u32,
                log_time: t,
                publish_time: t,
            },
            &data,
        )
        .unwrap();
        messages.insert((topic.to_string(), t), data);
    };
    for (k, file) in images.iter().take(5).enumerate() {
        let img = image::open(file).unwrap().to_rgb8();
        let t = 1_000_000_000 * (k as u64 + 1);
        // The header stamp differs from the log time: annotations must carry the stamp.
        let stamp = (100 + k as i32, 5_000 * k as u32);
        let stamp_ns = (100 + k as u64) * 1_000_000_000 + 5_000 * k as u64;
        let (topic, channel, data, frame): (&str, u16, Vec<u8>, PathBuf) = match k {
            0..=2 => {
                let encoding = ["rgb8", "bgr8", "mono8"][k];
                let as_file = frames_dir.join(format!("raw{k}.png"));
                let file_img = if encoding == "mono8" {
                    RgbImage::from_fn(img.width(), img.height(), |x, y| {
                        let v = img.get_pixel(x, y)[0];
                        image::Rgb([v, v, v])
                    })
                } else {
                    img.clone()
                };
                file_img.save(&as_file).unwrap();
                (
                    "/camera/raw",
                    raw,
                    raw_image(stamp, &img, encoding),
                    as_file,
                )
            }
            3 => {
                let png = std::fs::read(file).unwrap();
                let as_file = frames_dir.join("comp3.png");
                std::fs::write(&as_file, &png).unwrap();
                (
                    "/camera/compressed",
                    comp,
                    compressed_image(stamp, "png", &png),
                    as_file,
                )
            }
            _ => {
                let mut jpeg = Vec::new();
                img.write_to(
                    &mut std::io::Cursor::new(&mut jpeg),
                    image::ImageFormat::Jpeg,
                )
                .unwrap();
                let as_file = frames_dir.join("comp4.jpg");
                std::fs::write(&as_file, &jpeg).unwrap();
                (
                    "/camera/compressed",
                    comp,
                    compressed_image(stamp, "rgb8; jpeg compressed bgr8", &jpeg),
                    as_file,
                )
            }
        };
        put(&mut w, &mut rec.messages, channel, topic, t, data);
        rec.frames.insert((topic.to_string(), t), frame);
        rec.stamps.insert((topic.to_string(), t), stamp_ns);
        put(
            &mut w,
            &mut rec.messages,
            tf,
            "/tf",
            t + 1,
            vec![0, 1, 0, 0, 0, 0, 0, 0],
        );
        if let Some(d) = depth_channel {
            let img = RgbImage::new(8, 8);
            let data = raw_image(stamp, &img, "16UC1");
            put(&mut w, &mut rec.messages, d, "/camera/depth", t + 2, data);
        }
    }
    w.finish().unwrap();
    rec
}

fn garm(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_garm"))
        .args(["--threads", "1"])
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn train_tiny(dir: &Path) -> (PathBuf, PathBuf) {
    let bundle = tiny_bundle(dir, 16);
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tiny.json");
    let run = dir.join("run");
    let out = garm(&[
        "train",
        "--data",
        s(&bundle),
        "--ablation",
        "base",
        "--config",
        s(&config),
        "--out",
        s(&run),
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (bundle, run)
}

#[test]
fn predict_over_a_ros2_recording_annotates_every_image_at_its_timestamp() {
    let dir = tempfile::tempdir().unwrap();
    let (bundle, run) = train_tiny(dir.path());
    let rec = record(dir.path(), &bundle, false);
    let out = dir.path().join("out.mcap");
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--mcap",
        s(&rec.path),
        "--out",
        s(&out),
        "--quiet",
    ]);
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(
        stdout.contains("/camera/raw: 3 frames annotated"),
        "{stdout}"
    );
    assert!(
        stdout.contains("/camera/compressed: 2 frames annotated"),
        "{stdout}"
    );
    assert!(stdout.contains("frames/s"), "{stdout}");

    let log = RunLog::read(&out).unwrap();
    assert!(!log.truncated, "{:?}", log.stop_reason);
    let mut by_topic: BTreeMap<&str, Vec<&garm_runlog::RawMessage>> = BTreeMap::new();
    for m in &log.messages {
        by_topic
            .entry(m.channel.topic.as_str())
            .or_default()
            .push(m);
    }
    // Only the image topics and their two outputs; `/tf` is not copied.
    let topics: Vec<&str> = by_topic.keys().copied().collect();
    assert_eq!(
        topics,
        [
            "/camera/compressed",
            "/camera/compressed/garmnet/annotations",
            "/camera/compressed/garmnet/prediction",
            "/camera/raw",
            "/camera/raw/garmnet/annotations",
            "/camera/raw/garmnet/prediction",
        ]
    );
    // The copied images: same channel encodings and schema, byte-identical messages.
    for topic in ["/camera/raw", "/camera/compressed"] {
        for m in &by_topic[topic] {
            assert_eq!(m.channel.message_encoding, "cdr");
            assert_eq!(
                m.channel.schema.as_ref().unwrap().encoding,
                "ros2msg",
                "schema of {topic} changed"
            );
            assert_eq!(
                &m.data,
                &rec.messages[&(topic.to_string(), m.log_time_ns)],
                "{topic} at {} was altered",
                m.log_time_ns
            );
        }
        // One annotation and one prediction per image, at its log time, stamped with its
        // header stamp.
        let anns = &by_topic[format!("{topic}/garmnet/annotations").as_str()];
        let preds = &by_topic[format!("{topic}/garmnet/prediction").as_str()];
        assert_eq!(anns.len(), by_topic[topic].len());
        assert_eq!(preds.len(), by_topic[topic].len());
        for ((img, ann), pred) in by_topic[topic].iter().zip(anns).zip(preds) {
            assert_eq!(ann.log_time_ns, img.log_time_ns);
            assert_eq!(pred.log_time_ns, img.log_time_ns);
            let stamp = rec.stamps[&(topic.to_string(), img.log_time_ns)];
            let a: garm_runlog::ImageAnnotations = serde_json::from_slice(&ann.data).unwrap();
            assert!(!a.points.is_empty());
            assert!(a.points.iter().all(|p| p.timestamp.to_unix_ns() == stamp));
            assert!(a.texts.iter().all(|t| t.timestamp.to_unix_ns() == stamp));
            let p: serde_json::Value = serde_json::from_slice(&pred.data).unwrap();
            assert_eq!(
                p["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000
                    + p["timestamp"]["nsec"].as_u64().unwrap(),
                stamp
            );
            assert_eq!(p["frame_id"], "camera");

            // The same frame as a file through `garm predict` gives the same prediction
            // (batched and single forward passes agree to float rounding).
            let file = &rec.frames[&(topic.to_string(), img.log_time_ns)];
            let single = garm(&["predict", "--run", s(&run), s(file)]);
            assert!(single.status.success());
            let set: serde_json::Value = serde_json::from_slice(&single.stdout).unwrap();
            let want = &set["images"][0];
            let got = &p["prediction"];
            assert_eq!(got["class"], want["garment"]["class"], "{}", file.display());
            let close = |a: &serde_json::Value, b: &serde_json::Value, tol: f64| {
                (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() <= tol
            };
            assert!(close(&got["score"], &want["garment"]["score"], 1e-4));
            let boxes = ["x_min", "y_min", "x_max", "y_max"];
            for (i, k) in boxes.iter().enumerate() {
                assert!(
                    close(&got["box_px"][k], &want["garment"]["box"][i], 1e-2),
                    "{k}"
                );
            }
            let (gl, wl) = (
                got["landmarks"].as_array().unwrap(),
                want["landmarks"].as_array().unwrap(),
            );
            assert_eq!(gl.len(), wl.len(), "{}", file.display());
            for (g, w) in gl.iter().zip(wl) {
                assert_eq!(g["class"], w["class"]);
                assert!(close(&g["x_px"], &w["x"], 1e-2) && close(&g["y_px"], &w["y"], 1e-2));
            }
        }
    }
    let input = log.metadata("garmnet.input").unwrap();
    assert_eq!(input["truncated"], "false");
    assert_eq!(input["frames"], "5");
}

#[test]
fn unsupported_encodings_are_named_or_skipped_and_a_cut_file_is_read_to_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    let (bundle, run) = train_tiny(dir.path());
    let rec = record(dir.path(), &bundle, true);
    let out = dir.path().join("out.mcap");
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--mcap",
        s(&rec.path),
        "--out",
        s(&out),
    ]);
    let err = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(
        err.contains("topic /camera/depth (schema sensor_msgs/msg/Image, message encoding cdr)")
            && err.contains("encoding 16UC1"),
        "{err}"
    );
    assert!(!out.exists(), "a failed command left its output");
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--mcap",
        s(&rec.path),
        "--out",
        s(&out),
        "--skip-unsupported",
        "--quiet",
    ]);
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(
        stdout.contains("skipped 5 messages on /camera/depth (encoding 16UC1)"),
        "{stdout}"
    );

    // A topic that is not in the file.
    let other = dir.path().join("other.mcap");
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--mcap",
        s(&rec.path),
        "--out",
        s(&other),
        "--topic",
        "/front/image",
    ]);
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(err.contains("no message on topic /front/image (image topics found: /camera/compressed, /camera/depth, /camera/raw)"), "{err}");

    // Cut short inside the last frames of an unchunked recording: every complete message
    // before the cut is annotated and the output says where the input ended.
    let plain = record_with(dir.path(), &bundle, false, false);
    let bytes = std::fs::read(&plain.path).unwrap();
    // Unchunked and uncompressed, the last frame's CDR payload appears verbatim: cut in
    // its middle.
    let last = &plain.messages[&("/camera/compressed".to_string(), 5_000_000_000)];
    let at = bytes
        .windows(last.len())
        .position(|w| w == &last[..])
        .expect("the last frame in the file");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..at + last.len() / 2]).unwrap();
    let cut_out = dir.path().join("cut-out.mcap");
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--mcap",
        s(&cut),
        "--out",
        s(&cut_out),
        "--quiet",
    ]);
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(stdout.contains("input ended early after"), "{stdout}");
    let log = RunLog::read(&cut_out).unwrap();
    let input = log.metadata("garmnet.input").unwrap();
    assert_eq!(input["truncated"], "true");
    assert_eq!(input["frames"], "4", "the four frames before the cut");

    // Damage is not a cut: a byte flipped inside the chunked recording's only chunk (its
    // records end with the last frame's payload, so the chunk still decompresses into
    // records, or fails to; either way it is damage) is refused by name, and no output is
    // written from it.
    let chunked = std::fs::read(&rec.path).unwrap();
    // Top-level records after the 8 magic bytes: opcode u8, length u64 le, data; the
    // first chunk is opcode 0x06.
    let mut chunk_at = 8;
    let chunk_len = loop {
        let len = u64::from_le_bytes(chunked[chunk_at + 1..chunk_at + 9].try_into().unwrap());
        if chunked[chunk_at] == 0x06 {
            break len as usize;
        }
        chunk_at += 9 + len as usize;
    };
    let mut damaged = chunked.clone();
    damaged[chunk_at + 9 + chunk_len / 2] ^= 0x5A;
    let bad = dir.path().join("damaged.mcap");
    std::fs::write(&bad, &damaged).unwrap();
    let bad_out = dir.path().join("damaged-out.mcap");
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--mcap",
        s(&bad),
        "--out",
        s(&bad_out),
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the input is damaged in the first")
            && err.contains("the 0 frames before it are sound")
            && err.contains("damaged.mcap"),
        "{err}"
    );
    assert!(!bad_out.exists(), "an annotated copy of a damaged log");

    // Cut inside its only chunk, a chunked recording has no complete message: the error
    // says the file is cut short, not only that no image topic was found.
    std::fs::write(&bad, &chunked[..chunk_at + 100]).unwrap();
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--mcap",
        s(&bad),
        "--out",
        s(&bad_out),
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(
        err.contains(
            "no image topic (image topics found: none), before the file ends in the first"
        ) && err.contains("a recording cut short"),
        "{err}"
    );
}
