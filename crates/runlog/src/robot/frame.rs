//! Camera frames in robot logs: which channels carry images, and their messages parsed
//! into pixels or an encoded picture (no image decoding here; the model crate does it).
//!
//! | schema (encoding) | message encoding | parsed as |
//! |---|---|---|
//! | `sensor_msgs/msg/Image` (`ros2msg`) | `cdr` | [`Pixels::Raw`]: `rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8` |
//! | `sensor_msgs/msg/CompressedImage` (`ros2msg`) | `cdr` | [`Pixels::Encoded`]: `format` naming jpeg or png |
//! | `foxglove.CompressedImage` (`jsonschema`) | `json` | [`Pixels::Encoded`]: `format` `jpeg` or `png` (our run logs' `/val/image`) |

use super::cdr::{CdrError, CdrReader};
use crate::foxglove::{CompressedImage, Time};
use crate::reader::ChannelInfo;

/// The image message kinds this crate parses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageSchema {
    /// ROS 2 `sensor_msgs/msg/Image`, CDR.
    RosImage,
    /// ROS 2 `sensor_msgs/msg/CompressedImage`, CDR.
    RosCompressedImage,
    /// `foxglove.CompressedImage`, JSON.
    FoxgloveCompressedImage,
}

/// A channel's schema name and message encoding, for messages.
pub fn describe_channel(channel: &ChannelInfo) -> String {
    format!(
        "schema {}, message encoding {}",
        channel
            .schema
            .as_ref()
            .map_or("(none)", |s| s.name.as_str()),
        channel.message_encoding
    )
}

impl ImageSchema {
    /// The kind of `channel`, if this crate parses it.
    pub fn of(channel: &ChannelInfo) -> Option<ImageSchema> {
        Self::classify(channel).ok()
    }

    /// The kind of `channel`, or why this crate does not parse it (a short reason, without
    /// [`describe_channel`]'s text): an unknown schema or
    /// message encoding, or a schema encoding that contradicts the message encoding (a
    /// `ros2msg` schema for `json` messages, a `jsonschema` one for `cdr`).
    pub fn classify(channel: &ChannelInfo) -> Result<ImageSchema, String> {
        let Some(schema) = channel.schema.as_ref() else {
            return Err("no schema".to_string());
        };
        let kind = match (schema.name.as_str(), channel.message_encoding.as_str()) {
            ("sensor_msgs/msg/Image", "cdr") => ImageSchema::RosImage,
            ("sensor_msgs/msg/CompressedImage", "cdr") => ImageSchema::RosCompressedImage,
            ("foxglove.CompressedImage", "json") => ImageSchema::FoxgloveCompressedImage,
            _ => return Err("unsupported schema".to_string()),
        };
        // What each message encoding's schemas are written in (the MCAP well-known
        // encodings); an empty schema encoding is the writer's omission, not a contradiction.
        let fits = match kind {
            ImageSchema::RosImage | ImageSchema::RosCompressedImage => {
                matches!(schema.encoding.as_str(), "ros2msg" | "ros2idl" | "")
            }
            ImageSchema::FoxgloveCompressedImage => {
                matches!(schema.encoding.as_str(), "jsonschema" | "")
            }
        };
        if !fits {
            return Err(format!(
                "schema encoding {} contradicts message encoding {}",
                schema.encoding, channel.message_encoding
            ));
        }
        Ok(kind)
    }

    /// Whether `channel`'s schema is an image of any kind (what `--topic` defaults to),
    /// parsed or not: `sensor_msgs/msg/Image`, `foxglove.RawImage`, ... but not
    /// `foxglove.ImageAnnotations`.
    pub fn looks_like_image(channel: &ChannelInfo) -> bool {
        channel
            .schema
            .as_ref()
            .is_some_and(|s| s.name.ends_with("Image"))
    }
}

/// Pixel layouts of `sensor_msgs/msg/Image` this crate converts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawEncoding {
    /// Red, green, blue; 8 bits each.
    Rgb8,
    /// Blue, green, red.
    Bgr8,
    /// Red, green, blue, alpha.
    Rgba8,
    /// Blue, green, red, alpha.
    Bgra8,
    /// One grey channel.
    Mono8,
}

impl RawEncoding {
    /// Parses a ROS `encoding` string.
    pub fn parse(name: &str) -> Option<RawEncoding> {
        Some(match name {
            "rgb8" => RawEncoding::Rgb8,
            "bgr8" => RawEncoding::Bgr8,
            "rgba8" => RawEncoding::Rgba8,
            "bgra8" => RawEncoding::Bgra8,
            "mono8" => RawEncoding::Mono8,
            _ => return None,
        })
    }

    /// Bytes per pixel.
    pub fn channels(self) -> usize {
        match self {
            RawEncoding::Rgb8 | RawEncoding::Bgr8 => 3,
            RawEncoding::Rgba8 | RawEncoding::Bgra8 => 4,
            RawEncoding::Mono8 => 1,
        }
    }
}

/// Encoded picture formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodedFormat {
    /// JPEG.
    Jpeg,
    /// PNG.
    Png,
}

/// The pixels of one frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Pixels {
    /// Uncompressed rows of `step` bytes (`width * channels` of them used).
    Raw {
        /// Columns.
        width: u32,
        /// Rows.
        height: u32,
        /// Layout of a pixel.
        encoding: RawEncoding,
        /// Bytes per row.
        step: u32,
        /// `height * step` bytes at least.
        data: Vec<u8>,
    },
    /// A JPEG or PNG file's bytes.
    Encoded {
        /// Which format.
        format: EncodedFormat,
        /// The bytes.
        data: Vec<u8>,
    },
}

/// One camera frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// The image's own timestamp (ROS `header.stamp`, Foxglove `timestamp`): what a viewer
    /// matches annotations against.
    pub stamp: Time,
    /// The camera frame id (ROS `header.frame_id`, Foxglove `frame_id`).
    pub frame_id: String,
    /// The picture.
    pub pixels: Pixels,
}

/// Why a message could not be parsed as a frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The CDR payload is malformed.
    #[error(transparent)]
    Cdr(#[from] CdrError),
    /// The JSON payload is malformed.
    #[error("malformed json image message: {0}")]
    Json(String),
    /// A pixel encoding or compressed format this crate does not convert.
    #[error("unsupported image encoding `{0}`")]
    Encoding(String),
    /// A raw image whose data does not hold its rows.
    #[error(
        "raw image of {width} x {height} px, step {step} B, has {len} B of data (needs {needed})"
    )]
    RawSize {
        /// Columns.
        width: u32,
        /// Rows.
        height: u32,
        /// Bytes per row.
        step: u32,
        /// Bytes present.
        len: usize,
        /// Bytes needed.
        needed: u64,
    },
}

fn header(r: &mut CdrReader<'_>) -> Result<(Time, String), CdrError> {
    let sec = r.i32("header.stamp.sec")?;
    let nsec = r.u32("header.stamp.nanosec")?;
    let frame_id = r.string("header.frame_id")?;
    Ok((
        Time {
            sec: sec.max(0) as u32,
            nsec,
        },
        frame_id,
    ))
}

/// The format of a compressed image from its `format` string (ROS image_transport writes
/// `jpeg`, `png` or `rgb8; jpeg compressed bgr8`), checked against the bytes' signature.
fn encoded_format(format: &str, data: &[u8]) -> Result<EncodedFormat, FrameError> {
    let lower = format.to_ascii_lowercase();
    let named = if lower.contains("png") {
        EncodedFormat::Png
    } else if lower.contains("jpeg") || lower.contains("jpg") {
        EncodedFormat::Jpeg
    } else {
        return Err(FrameError::Encoding(format.to_string()));
    };
    let actual = if data.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some(EncodedFormat::Png)
    } else if data.starts_with(&[0xFF, 0xD8, 0xFF]) {
        Some(EncodedFormat::Jpeg)
    } else {
        None
    };
    match actual {
        Some(a) if a == named => Ok(a),
        _ => Err(FrameError::Encoding(format!(
            "{format} (the data does not start like a {} file)",
            if named == EncodedFormat::Png {
                "PNG"
            } else {
                "JPEG"
            }
        ))),
    }
}

impl Frame {
    /// Parses one message of a channel of kind `schema`.
    pub fn parse(schema: ImageSchema, data: &[u8]) -> Result<Frame, FrameError> {
        match schema {
            ImageSchema::RosImage => {
                let mut r = CdrReader::new(data)?;
                let (stamp, frame_id) = header(&mut r)?;
                let height = r.u32("height")?;
                let width = r.u32("width")?;
                let encoding_name = r.string("encoding")?;
                let _is_bigendian = r.u8("is_bigendian")?;
                let step = r.u32("step")?;
                let pixels = r.bytes("data")?;
                let encoding = RawEncoding::parse(&encoding_name)
                    .ok_or_else(|| FrameError::Encoding(encoding_name.clone()))?;
                let needed = u64::from(step) * u64::from(height);
                let row = u64::from(width) * encoding.channels() as u64;
                if (pixels.len() as u64) < needed
                    || u64::from(step) < row
                    || width == 0
                    || height == 0
                {
                    return Err(FrameError::RawSize {
                        width,
                        height,
                        step,
                        len: pixels.len(),
                        needed: needed.max(row * u64::from(height)),
                    });
                }
                Ok(Frame {
                    stamp,
                    frame_id,
                    pixels: Pixels::Raw {
                        width,
                        height,
                        encoding,
                        step,
                        data: pixels.to_vec(),
                    },
                })
            }
            ImageSchema::RosCompressedImage => {
                let mut r = CdrReader::new(data)?;
                let (stamp, frame_id) = header(&mut r)?;
                let format = r.string("format")?;
                let bytes = r.bytes("data")?;
                Ok(Frame {
                    stamp,
                    frame_id,
                    pixels: Pixels::Encoded {
                        format: encoded_format(&format, bytes)?,
                        data: bytes.to_vec(),
                    },
                })
            }
            ImageSchema::FoxgloveCompressedImage => {
                let image: CompressedImage =
                    serde_json::from_slice(data).map_err(|e| FrameError::Json(e.to_string()))?;
                Ok(Frame {
                    stamp: image.timestamp,
                    frame_id: image.frame_id,
                    pixels: Pixels::Encoded {
                        format: encoded_format(&image.format, &image.data)?,
                        data: image.data,
                    },
                })
            }
        }
    }

    /// The frame as 8-bit RGB rows (`width * height * 3` bytes), for raw frames; `None`
    /// for encoded ones.
    pub fn raw_rgb(&self) -> Option<(u32, u32, Vec<u8>)> {
        let Pixels::Raw {
            width,
            height,
            encoding,
            step,
            data,
        } = &self.pixels
        else {
            return None;
        };
        let (w, h, c) = (*width as usize, *height as usize, encoding.channels());
        let mut rgb = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            let row = &data[y * *step as usize..][..w * c];
            for px in row.chunks_exact(c) {
                let [r, g, b] = match encoding {
                    RawEncoding::Rgb8 | RawEncoding::Rgba8 => [px[0], px[1], px[2]],
                    RawEncoding::Bgr8 | RawEncoding::Bgra8 => [px[2], px[1], px[0]],
                    RawEncoding::Mono8 => [px[0]; 3],
                };
                rgb.extend_from_slice(&[r, g, b]);
            }
        }
        Some((*width, *height, rgb))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `sensor_msgs/msg/Image` in CDR_LE, written field by field: the 4-byte
    /// encapsulation header, then each field aligned to its size from the header's end.
    fn ros_image(width: u32, height: u32, encoding: &str, step: u32, data: &[u8]) -> Vec<u8> {
        let mut b = vec![0, 1, 0, 0];
        let u32 = |b: &mut Vec<u8>, v: u32| {
            while !(b.len() - 4).is_multiple_of(4) {
                b.push(0);
            }
            b.extend_from_slice(&v.to_le_bytes());
        };
        u32(&mut b, 7); // header.stamp.sec
        u32(&mut b, 9); // header.stamp.nanosec
        u32(&mut b, 4); // header.frame_id: "cam" + NUL
        b.extend_from_slice(b"cam\0");
        u32(&mut b, height);
        u32(&mut b, width);
        u32(&mut b, encoding.len() as u32 + 1);
        b.extend_from_slice(encoding.as_bytes());
        b.push(0);
        b.push(0); // is_bigendian
        u32(&mut b, step);
        u32(&mut b, data.len() as u32);
        b.extend_from_slice(data);
        b
    }

    fn channel(schema: &str, schema_encoding: &str, message_encoding: &str) -> ChannelInfo {
        ChannelInfo {
            topic: "/camera".into(),
            message_encoding: message_encoding.into(),
            metadata: Default::default(),
            schema: Some(crate::reader::SchemaInfo {
                name: schema.into(),
                encoding: schema_encoding.into(),
                data: Vec::new(),
            }),
        }
    }

    #[test]
    fn a_schema_encoding_that_contradicts_the_messages_is_named() {
        let ros = "sensor_msgs/msg/CompressedImage";
        assert_eq!(
            ImageSchema::classify(&channel(ros, "ros2msg", "cdr")),
            Ok(ImageSchema::RosCompressedImage)
        );
        assert_eq!(
            ImageSchema::classify(&channel(ros, "ros2idl", "cdr")),
            Ok(ImageSchema::RosCompressedImage)
        );
        assert_eq!(
            ImageSchema::classify(&channel(ros, "jsonschema", "cdr")),
            Err("schema encoding jsonschema contradicts message encoding cdr".into())
        );
        let fox = "foxglove.CompressedImage";
        assert_eq!(
            ImageSchema::classify(&channel(fox, "ros2msg", "json")),
            Err("schema encoding ros2msg contradicts message encoding json".into())
        );
        assert_eq!(ImageSchema::of(&channel(fox, "ros2msg", "json")), None);
        assert_eq!(
            ImageSchema::classify(&channel(fox, "jsonschema", "cdr")),
            Err("unsupported schema".into())
        );
    }

    #[test]
    fn four_channel_rows_drop_alpha_and_padding_in_rgb_order() {
        // 2 x 2 px, rows padded to a step of 10 B (8 used). Pixel (x, y) holds the bytes
        // [10y + 4x + 1, ..+2, ..+3, 255] in wire order, so in RGB order rgba8 keeps them
        // as they are and bgra8 swaps the first and third.
        let mut data = Vec::new();
        for y in 0..2u8 {
            for x in 0..2u8 {
                let base = 10 * y + 4 * x;
                data.extend_from_slice(&[base + 1, base + 2, base + 3, 255]);
            }
            data.extend_from_slice(&[0xEE, 0xEE]);
        }
        let rgba =
            Frame::parse(ImageSchema::RosImage, &ros_image(2, 2, "rgba8", 10, &data)).unwrap();
        assert_eq!(rgba.stamp, Time { sec: 7, nsec: 9 });
        assert_eq!(rgba.frame_id, "cam");
        let (w, h, rgb) = rgba.raw_rgb().unwrap();
        assert_eq!((w, h), (2, 2));
        assert_eq!(rgb, [1, 2, 3, 5, 6, 7, 11, 12, 13, 15, 16, 17]);
        let bgra =
            Frame::parse(ImageSchema::RosImage, &ros_image(2, 2, "bgra8", 10, &data)).unwrap();
        assert_eq!(
            bgra.raw_rgb().unwrap().2,
            [3, 2, 1, 7, 6, 5, 13, 12, 11, 17, 16, 15]
        );
    }

    #[test]
    fn a_raw_image_shorter_than_its_rows_is_refused_with_its_sizes() {
        // 2 x 2 rgb8 at step 6 needs 12 B; 11 are present.
        let err =
            Frame::parse(ImageSchema::RosImage, &ros_image(2, 2, "rgb8", 6, &[0; 11])).unwrap_err();
        assert_eq!(
            err.to_string(),
            "raw image of 2 x 2 px, step 6 B, has 11 B of data (needs 12)"
        );
        // A step narrower than a row is refused even when the data would be long enough.
        assert!(matches!(
            Frame::parse(ImageSchema::RosImage, &ros_image(2, 2, "rgb8", 5, &[0; 12])),
            Err(FrameError::RawSize { step: 5, .. })
        ));
        assert_eq!(
            Frame::parse(ImageSchema::RosImage, &ros_image(1, 1, "16UC1", 2, &[0; 2])).unwrap_err(),
            FrameError::Encoding("16UC1".into())
        );
    }

    #[test]
    fn foxglove_json_images_keep_their_stamp_and_are_checked_against_their_bytes() {
        let png = b"\x89PNG\r\n\x1a\nrest".to_vec();
        let message = |format: &str, data: &[u8]| {
            serde_json::to_vec(&CompressedImage {
                timestamp: Time { sec: 3, nsec: 4 },
                frame_id: "cloA00001".into(),
                data: data.to_vec(),
                format: format.into(),
            })
            .unwrap()
        };
        let frame =
            Frame::parse(ImageSchema::FoxgloveCompressedImage, &message("png", &png)).unwrap();
        assert_eq!(frame.stamp, Time { sec: 3, nsec: 4 });
        assert_eq!(frame.frame_id, "cloA00001");
        assert_eq!(
            frame.pixels,
            Pixels::Encoded {
                format: EncodedFormat::Png,
                data: png.clone()
            }
        );
        assert_eq!(frame.raw_rgb(), None);
        // Named jpeg, but the bytes are a PNG's.
        let err =
            Frame::parse(ImageSchema::FoxgloveCompressedImage, &message("jpeg", &png)).unwrap_err();
        assert_eq!(
            err.to_string(),
            "unsupported image encoding `jpeg (the data does not start like a JPEG file)`"
        );
        assert!(matches!(
            Frame::parse(ImageSchema::FoxgloveCompressedImage, b"{\"timestamp\":"),
            Err(FrameError::Json(_))
        ));
    }
}
