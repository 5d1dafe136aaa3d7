//! The bundle's single files: images (format from the content), PNG, JSON.

use std::fs::File;
use std::path::Path;

use image::RgbImage;
use serde::{Deserialize, Serialize};

use crate::error::DataError;

pub use garm_io::space::png_size_bound;

/// Opens an image for decoding with the format its first bytes show (PNG or
/// JPEG, whatever the file name says); anything else is an
/// [`garm_io::IoError::UnsupportedImage`] naming what the file looks like.
pub fn open_image(path: &Path) -> Result<image::ImageReader<std::io::BufReader<File>>, DataError> {
    let format = match garm_io::ImageFormat::of_file(path)? {
        garm_io::ImageFormat::Png => image::ImageFormat::Png,
        garm_io::ImageFormat::Jpeg => image::ImageFormat::Jpeg,
    };
    let mut reader = image::ImageReader::open(path).map_err(|e| DataError::io("open", path, e))?;
    reader.set_format(format);
    Ok(reader)
}

/// Decodes a PNG or JPEG file as 8-bit RGB (the format comes from the content,
/// [`open_image`]).
pub fn load_rgb(path: &Path) -> Result<RgbImage, DataError> {
    let reader = open_image(path)?;
    let img = reader.decode().map_err(|source| DataError::Image {
        action: "decode",
        path: path.to_path_buf(),
        source,
    })?;
    Ok(img.into_rgb8())
}

/// Encodes an RGB image as PNG.
pub fn save_png(img: &RgbImage, path: &Path) -> Result<(), DataError> {
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|source| DataError::Image {
            action: "encode",
            path: path.to_path_buf(),
            source,
        })
}

/// Writes a value as pretty JSON with a trailing newline.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), DataError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|source| DataError::Json {
        action: "serialise",
        path: path.to_path_buf(),
        source,
    })?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| DataError::io("write", path, e))
}

/// Writes a value as pretty JSON through a temporary file renamed into place
/// (replacing an existing file; removed on error and on Ctrl-C).
pub fn write_json_atomic<T: Serialize>(path: &Path, value: &T) -> Result<(), DataError> {
    let staged = garm_io::Staged::file(path, true, &[])?;
    write_json(staged.path(), value)?;
    staged.commit()?;
    Ok(())
}

/// Reads a JSON file.
pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, DataError> {
    let text = garm_io::read::read_metadata(path).map_err(|e| DataError::io("read", path, e))?;
    serde_json::from_str(&text).map_err(|source| DataError::Json {
        action: "parse",
        path: path.to_path_buf(),
        source,
    })
}
