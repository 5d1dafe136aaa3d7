//! The geometry of one 2-D convolution and the sizes that follow from it.

/// Geometry of one 2-D convolution (groups 1, dilation 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ConvShape {
    /// Batch size.
    pub n: usize,
    /// Input channels.
    pub ci: usize,
    /// Input height (px).
    pub h: usize,
    /// Input width (px).
    pub w: usize,
    /// Output channels.
    pub co: usize,
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Stride `[vertical, horizontal]`.
    pub stride: [usize; 2],
    /// Zero padding `[top, bottom, left, right]`.
    pub pad: [usize; 4],
}

impl ConvShape {
    /// A square `k x k` convolution of a square `hw x hw` input, stride `stride` both ways,
    /// with "same"-style padding `k / 2` on every side (none for a 1x1 kernel).
    pub fn square(n: usize, ci: usize, hw: usize, co: usize, k: usize, stride: usize) -> Self {
        ConvShape {
            n,
            ci,
            h: hw,
            w: hw,
            co,
            kh: k,
            kw: k,
            stride: [stride, stride],
            pad: [k / 2; 4],
        }
    }

    /// Output height.
    pub fn oh(&self) -> usize {
        (self.h + self.pad[0] + self.pad[1] - self.kh) / self.stride[0] + 1
    }

    /// Output width.
    pub fn ow(&self) -> usize {
        (self.w + self.pad[2] + self.pad[3] - self.kw) / self.stride[1] + 1
    }

    /// Rows of the im2col matrix: `ci·kh·kw`.
    pub fn k(&self) -> usize {
        self.ci * self.kh * self.kw
    }

    /// Output pixels per channel: `oh·ow`.
    pub fn p(&self) -> usize {
        self.oh() * self.ow()
    }

    /// Whether `col(x[n])` is `x[n]` itself (1x1, stride 1, no padding).
    pub fn is_pointwise(&self) -> bool {
        self.kh == 1 && self.kw == 1 && self.stride == [1, 1] && self.pad == [0; 4]
    }

    /// Whether the geometry is valid (non-empty, kernel fits the padded input).
    pub fn is_valid(&self) -> bool {
        self.n > 0
            && self.ci > 0
            && self.co > 0
            && self.kh > 0
            && self.kw > 0
            && self.stride[0] > 0
            && self.stride[1] > 0
            && self.h + self.pad[0] + self.pad[1] >= self.kh
            && self.w + self.pad[2] + self.pad[3] >= self.kw
    }

    /// Floating-point operations of one pass (each pass is one `co x K x P` product per
    /// image, 2 operations per multiply-add).
    pub fn flops(&self) -> u64 {
        2 * (self.n * self.co * self.k() * self.p()) as u64
    }

    /// Length of one image's im2col matrix `[K, P]` (none for a 1x1 stride-1 convolution,
    /// which multiplies the input itself).
    pub fn col_len(&self) -> usize {
        if self.is_pointwise() {
            0
        } else {
            self.k() * self.p()
        }
    }

    pub(super) fn x_len(&self) -> usize {
        self.ci * self.h * self.w
    }

    pub(super) fn y_len(&self) -> usize {
        self.co * self.p()
    }
}
