//! Writes a ROS 2-style MCAP recording of image files as `sensor_msgs/msg/CompressedImage`
//! (CDR) on `/camera/image/compressed`, one frame every 1/30 s: a stand-in for a robot's
//! camera bag, for trying and benchmarking `garm predict --mcap`.
//!
//! ```sh
//! cargo run --release -p garm-runlog --example ros_bag -- OUT.mcap IMAGE.png...
//! ```

use std::collections::BTreeMap;

const SCHEMA: &str = "\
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

/// CDR_LE: the 4-byte encapsulation header, then each u32 aligned to 4 from its end.
fn cdr_message(sec: i32, nanosec: u32, format: &str, data: &[u8]) -> Vec<u8> {
    let mut b = vec![0u8, 1, 0, 0];
    let u32_at = |b: &mut Vec<u8>, v: u32| {
        while !(b.len() - 4).is_multiple_of(4) {
            b.push(0);
        }
        b.extend_from_slice(&v.to_le_bytes());
    };
    u32_at(&mut b, sec as u32);
    u32_at(&mut b, nanosec);
    for text in ["camera", format] {
        u32_at(&mut b, text.len() as u32 + 1);
        b.extend_from_slice(text.as_bytes());
        b.push(0);
    }
    u32_at(&mut b, data.len() as u32);
    b.extend_from_slice(data);
    b
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = args.next().ok_or("usage: ros_bag OUT.mcap IMAGE...")?;
    let images: Vec<String> = args.collect();
    if images.is_empty() {
        return Err("usage: ros_bag OUT.mcap IMAGE...".into());
    }
    if std::path::Path::new(&out).exists() {
        return Err(format!("refusing to overwrite {out}").into());
    }
    let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&out)?))?;
    let schema = w.add_schema(
        "sensor_msgs/msg/CompressedImage",
        "ros2msg",
        SCHEMA.as_bytes(),
    )?;
    let channel = w.add_channel(schema, "/camera/image/compressed", "cdr", &BTreeMap::new())?;
    for (i, path) in images.iter().enumerate() {
        let data = std::fs::read(path).map_err(|e| format!("cannot read {path}: {e}"))?;
        let format = if data.starts_with(b"\x89PNG") {
            "png"
        } else if data.starts_with(&[0xFF, 0xD8, 0xFF]) {
            "jpeg"
        } else {
            return Err(format!("not a PNG or JPEG image {path}").into());
        };
        let t_ns = 1_700_000_000_000_000_000u64 + i as u64 * 33_333_333;
        let (sec, nsec) = ((t_ns / 1_000_000_000) as i32, (t_ns % 1_000_000_000) as u32);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i as u32,
            log_time: t_ns,
            publish_time: t_ns,
        };
        w.write_to_known_channel(&header, &cdr_message(sec, nsec, format, &data))?;
    }
    w.finish()?;
    println!("{} frames -> {out}", images.len());
    Ok(())
}
