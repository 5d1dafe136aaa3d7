//! Network input: RGB images to normalised `[batch, 3, S, S]` tensors.
//!
//! Pixels are scaled to `[0, 1]` and normalised per channel with the ImageNet mean and
//! standard deviation (what torchvision's pretrained ResNets expect). An image that is not
//! `S x S` is resized first (aspect ratio ignored, as the original code does).

use burn::prelude::*;
use image::RgbImage;
use image::imageops::FilterType;

/// ImageNet channel means (RGB, on `[0, 1]`).
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet channel standard deviations.
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// Resizes `image` to `size x size` when needed.
pub fn resize_to(image: &RgbImage, size: u32) -> std::borrow::Cow<'_, RgbImage> {
    if image.width() == size && image.height() == size {
        std::borrow::Cow::Borrowed(image)
    } else {
        std::borrow::Cow::Owned(image::imageops::resize(
            image,
            size,
            size,
            FilterType::Triangle,
        ))
    }
}

/// The normalised planes (CHW order) of `n` images, `image(i)` for `i < n`, one after
/// another, `[n, 3, size, size]`. Images are resized and normalised in parallel, each on
/// its own, so the values do not depend on the threads.
pub fn chw_planes<'a>(
    n: usize,
    size: u32,
    image: impl Fn(usize) -> &'a RgbImage + Sync,
) -> Vec<f32> {
    let plane = (size * size) as usize;
    let mut data = vec![0f32; n * 3 * plane];
    garm_kernels::par::for_each_part([&mut data[..]], [3 * plane], |i, [dst]| {
        write_chw(image(i), size, dst)
    });
    data
}

/// Writes one image's normalised planes (CHW order) into `dst`, `3·size·size` floats.
fn write_chw(image: &RgbImage, size: u32, dst: &mut [f32]) {
    let image = resize_to(image, size);
    let plane = (size * size) as usize;
    assert_eq!(dst.len(), 3 * plane, "image planes: destination length");
    for (i, px) in image.pixels().enumerate() {
        for c in 0..3 {
            dst[c * plane + i] = (px.0[c] as f32 / 255.0 - IMAGENET_MEAN[c]) / IMAGENET_STD[c];
        }
    }
}

/// Stacks images into a `[batch, 3, size, size]` tensor ([`chw_planes`]).
pub fn images_to_tensor(images: &[&RgbImage], size: u32, device: &Device) -> Tensor<4> {
    let s = size as usize;
    let data = chw_planes(images.len(), size, |i| images[i]);
    Tensor::from_data(TensorData::new(data, [images.len(), 3, s, s]), device)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalises_in_chw_order() {
        // A 1x1 image resized to 2x2 stays uniform; red channel 255 -> (1 - 0.485) / 0.229.
        let img = RgbImage::from_pixel(2, 2, image::Rgb([255, 0, 0]));
        let v = chw_planes(1, 2, |_| &img);
        assert_eq!(v.len(), 12);
        assert!((v[0] - (1.0 - 0.485) / 0.229).abs() < 1e-5);
        assert!((v[4] - (0.0 - 0.456) / 0.224).abs() < 1e-5);
        assert!((v[11] - (0.0 - 0.406) / 0.225).abs() < 1e-5);
    }
}
