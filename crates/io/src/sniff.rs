//! Image formats recognised by their first bytes, not by the file name.

use std::io::Read;
use std::path::Path;

use crate::error::IoError;

/// The image formats the garm binaries decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    Png,
    Jpeg,
}

/// PNG signature (PNG spec, section 5.2).
const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";
/// JPEG: SOI marker `FF D8` followed by the next marker's `FF`.
const JPEG_MAGIC: &[u8] = &[0xFF, 0xD8, 0xFF];

impl ImageFormat {
    /// The format of `bytes` (at least the first 8), or `None`.
    pub fn sniff(bytes: &[u8]) -> Option<ImageFormat> {
        if bytes.starts_with(PNG_MAGIC) {
            Some(ImageFormat::Png)
        } else if bytes.starts_with(JPEG_MAGIC) {
            Some(ImageFormat::Jpeg)
        } else {
            None
        }
    }

    /// Reads the first bytes of `path` and returns its format, or an
    /// [`IoError::UnsupportedImage`] that says what the file looks like.
    pub fn of_file(path: &Path) -> Result<ImageFormat, IoError> {
        let mut head = [0u8; 16];
        let mut file = std::fs::File::open(path).map_err(|e| IoError::io("open", path, e))?;
        let mut filled = 0;
        while filled < head.len() {
            match file.read(&mut head[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(IoError::io("read", path, e)),
            }
        }
        ImageFormat::sniff(&head[..filled]).ok_or_else(|| IoError::UnsupportedImage {
            found: describe(&head[..filled]).to_string(),
            path: path.to_path_buf(),
        })
    }

    /// The lower-case name used in messages.
    pub fn name(self) -> &'static str {
        match self {
            ImageFormat::Png => "png",
            ImageFormat::Jpeg => "jpeg",
        }
    }
}

/// What a file that is neither PNG nor JPEG looks like, for error messages.
pub fn describe(head: &[u8]) -> &'static str {
    match head {
        [] => "an empty file",
        [b'G', b'I', b'F', b'8', ..] => "a GIF image",
        [b'B', b'M', ..] => "a BMP image",
        [
            b'R',
            b'I',
            b'F',
            b'F',
            _,
            _,
            _,
            _,
            b'W',
            b'E',
            b'B',
            b'P',
            ..,
        ] => "a WebP image",
        [b'I', b'I', 42, 0, ..] | [b'M', b'M', 0, 42, ..] => "a TIFF image",
        _ if PNG_MAGIC.starts_with(head) || JPEG_MAGIC.starts_with(head) => {
            "a file cut short inside its signature"
        }
        _ if head
            .iter()
            .all(|b| b.is_ascii_graphic() || b.is_ascii_whitespace()) =>
        {
            "text"
        }
        _ => "unknown bytes",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_come_from_the_bytes() {
        assert_eq!(
            ImageFormat::sniff(b"\x89PNG\r\n\x1a\n\0\0"),
            Some(ImageFormat::Png)
        );
        assert_eq!(
            ImageFormat::sniff(&[0xFF, 0xD8, 0xFF, 0xE0]),
            Some(ImageFormat::Jpeg)
        );
        assert_eq!(ImageFormat::sniff(b"GIF89a"), None);
        assert_eq!(describe(b"GIF89a"), "a GIF image");
        assert_eq!(describe(b"\x89PN"), "a file cut short inside its signature");
        assert_eq!(describe(b"id: 1\n"), "text");
        assert_eq!(describe(&[]), "an empty file");
    }

    #[test]
    fn a_png_named_jpg_is_a_png_and_text_named_png_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("photo.jpg");
        std::fs::write(&png, b"\x89PNG\r\n\x1a\nrest").unwrap();
        assert_eq!(ImageFormat::of_file(&png).unwrap(), ImageFormat::Png);
        let text = dir.path().join("notes.png");
        std::fs::write(&text, "hello\n").unwrap();
        let err = ImageFormat::of_file(&text).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!("not a PNG or JPEG image (text) {}", text.display())
        );
    }
}
