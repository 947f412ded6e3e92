//! The in-memory image that every reader returns and every writer takes.

use crate::IoError;

/// A linear floating-point image.
///
/// # Layout
///
/// `data` holds `width * height * channels` values, row-major starting at the **top**
/// row, channel-minor (interleaved):
///
/// ```text
/// data[(y * width + x) * channels + c]    x in 0..width (left to right)
///                                         y in 0..height (top to bottom)
///                                         c in 0..channels
/// ```
///
/// Values are linear (radiance-like), not sRGB-encoded: readers of encoded formats
/// (PNG) decode before returning. Channel meaning by count: 1 = grey, 3 = RGB,
/// 4 = RGBA with straight (not premultiplied) alpha in `[0, 1]`.
///
/// The fields are public; writers check `data.len()` against the shape and return
/// [`IoError::ShapeMismatch`] if they disagree.
///
/// # Examples
///
/// ```
/// use ylm_io::Image;
/// let mut img = Image::new(2, 1, 3);
/// img.pixel_mut(1, 0).copy_from_slice(&[0.25, 0.5, 1.0]);
/// assert_eq!(img.get(1, 0, 2), 1.0);
/// assert_eq!(img.data, [0.0, 0.0, 0.0, 0.25, 0.5, 1.0]);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Number of columns.
    pub width: usize,
    /// Number of rows.
    pub height: usize,
    /// Values per pixel.
    pub channels: usize,
    /// Pixel values, shape `(height, width, channels)`, C order; see [the layout](Image#layout).
    pub data: Vec<f32>,
}

impl Image {
    /// A black (all zero) image of the given shape.
    ///
    /// # Panics
    ///
    /// If `width * height * channels` overflows `usize`.
    pub fn new(width: usize, height: usize, channels: usize) -> Image {
        let len = shape_len(width, height, channels).unwrap_or_else(|| {
            panic!("Image::new: {width} x {height} x {channels} values overflow usize")
        });
        Image {
            width,
            height,
            channels,
            data: vec![0.0; len],
        }
    }

    /// Wrap existing data, laid out as described in [the layout](Image#layout).
    ///
    /// # Errors
    ///
    /// [`IoError::ShapeMismatch`] if `data.len() != width * height * channels`.
    pub fn from_data(
        width: usize,
        height: usize,
        channels: usize,
        data: Vec<f32>,
    ) -> Result<Image, IoError> {
        let img = Image {
            width,
            height,
            channels,
            data,
        };
        img.check_len()?;
        Ok(img)
    }

    /// The value of channel `c` at column `x`, row `y` (0 = top).
    ///
    /// # Panics
    ///
    /// If `x >= width`, `y >= height` or `c >= channels`.
    pub fn get(&self, x: usize, y: usize, c: usize) -> f32 {
        assert!(
            c < self.channels,
            "Image::get: channel {c} out of range 0..{}",
            self.channels
        );
        self.pixel(x, y)[c]
    }

    /// The `channels` values of the pixel at column `x`, row `y` (0 = top).
    ///
    /// # Panics
    ///
    /// If `x >= width` or `y >= height`.
    pub fn pixel(&self, x: usize, y: usize) -> &[f32] {
        let i = self.offset(x, y);
        &self.data[i..i + self.channels]
    }

    /// Mutable access to the pixel at column `x`, row `y` (0 = top).
    ///
    /// # Panics
    ///
    /// If `x >= width` or `y >= height`.
    pub fn pixel_mut(&mut self, x: usize, y: usize) -> &mut [f32] {
        let i = self.offset(x, y);
        let c = self.channels;
        &mut self.data[i..i + c]
    }

    fn offset(&self, x: usize, y: usize) -> usize {
        assert!(
            x < self.width && y < self.height,
            "Image: pixel ({x}, {y}) out of range for a {} x {} image",
            self.width,
            self.height
        );
        (y * self.width + x) * self.channels
    }

    /// `Ok` if `data.len()` matches the shape.
    pub(crate) fn check_len(&self) -> Result<(), IoError> {
        let what = || format!("image {} x {} x {}", self.width, self.height, self.channels);
        match shape_len(self.width, self.height, self.channels) {
            Some(n) if n == self.data.len() => Ok(()),
            Some(n) => Err(IoError::ShapeMismatch {
                what: what(),
                expected: n,
                got: self.data.len(),
            }),
            None => Err(IoError::ShapeMismatch {
                what: what() + " (overflows usize)",
                expected: usize::MAX,
                got: self.data.len(),
            }),
        }
    }
}

fn shape_len(width: usize, height: usize, channels: usize) -> Option<usize> {
    width.checked_mul(height)?.checked_mul(channels)
}
