//! Depth images: z-depth in metres per pixel, 16-bit PNG and float32 .npy files, pictures.
//!
//! In memory a depth image holds metres with `0.0` meaning "no reading". On disk:
//! - 16-bit greyscale PNG: value x `depth_scale` = z-depth in metres, 0 = no reading;
//! - float32 `.npy` of shape `(height, width)`, metres, NaN or 0 = no reading (float64 is
//!   accepted on reading).

use std::io::Cursor;
use std::path::Path;

use image::{ImageBuffer, Luma, Rgb};
use shapegrasp_geometry::io::atomic_write;
use shapegrasp_geometry::math::Vec3;

use crate::camera::{Camera, MAX_PIXELS};
use crate::error::{Result, SensorError};

/// A z-depth image (row-major, `data[v * width + u]`), metres, `0.0` = no reading.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Depth per pixel, metres; 0 where there is no reading. Never NaN or negative.
    pub data: Vec<f32>,
}

impl DepthImage {
    /// An image with no readings.
    pub fn empty(width: u32, height: u32) -> Self {
        Self { width, height, data: vec![0.0; width as usize * height as usize] }
    }

    /// An image from raw values: NaN, infinite and non-positive values become "no reading".
    /// Fails if the value count is not `width * height`.
    pub fn from_values(width: u32, height: u32, mut data: Vec<f32>, context: &str) -> Result<Self> {
        if data.len() != width as usize * height as usize {
            return Err(SensorError::invalid(
                context,
                format!("{} depth values for a {width}x{height} image", data.len()),
            ));
        }
        for d in &mut data {
            if !d.is_finite() || *d <= 0.0 {
                *d = 0.0;
            }
        }
        Ok(Self { width, height, data })
    }

    /// Depth at column `u`, row `v` (metres, 0 = no reading).
    #[inline]
    pub fn get(&self, u: u32, v: u32) -> f32 {
        self.data[v as usize * self.width as usize + u as usize]
    }

    /// Number of pixels with a reading.
    pub fn valid_count(&self) -> usize {
        self.data.iter().filter(|&&d| d > 0.0).count()
    }

    /// Checks that the image has the camera's size.
    pub fn check_fits(&self, camera: &Camera, context: &str) -> Result<()> {
        if (self.width, self.height) != (camera.width, camera.height) {
            return Err(SensorError::invalid(
                context,
                format!(
                    "depth image is {}x{} but the camera is {}x{}",
                    self.width, self.height, camera.width, camera.height
                ),
            ));
        }
        Ok(())
    }

    /// Loads a depth image by extension: `.png` (16-bit, times `depth_scale`) or `.npy` (metres).
    pub fn load(path: &Path, depth_scale: f32) -> Result<Self> {
        match extension(path).as_str() {
            "png" => Self::load_png(path, depth_scale),
            "npy" => Self::load_npy(path, depth_scale),
            _ => Err(SensorError::format(path, "unsupported depth image format (expected .png or .npy)")),
        }
    }

    /// Saves by extension: `.png` (16-bit, depth / `depth_scale` rounded) or `.npy` (float32).
    pub fn save(&self, path: &Path, depth_scale: f32) -> Result<()> {
        match extension(path).as_str() {
            "png" => self.save_png(path, depth_scale),
            "npy" => self.save_npy(path),
            _ => Err(SensorError::format(path, "unsupported depth image format (expected .png or .npy)")),
        }
    }

    /// Loads a 16-bit greyscale PNG; value x `depth_scale` is the depth in metres.
    pub fn load_png(path: &Path, depth_scale: f32) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| SensorError::io(path, e))?;
        Self::from_png_bytes(&bytes, depth_scale, &path.display().to_string(), MAX_PIXELS)
    }

    /// A 16-bit greyscale PNG held in memory (value x `depth_scale` = metres); `context` names
    /// it in errors. An image of more than `max_pixels` pixels is refused from its header,
    /// before anything is decompressed (a small PNG can declare a huge image).
    pub fn from_png_bytes(bytes: &[u8], depth_scale: f32, context: &str, max_pixels: u64) -> Result<Self> {
        let bad = |m: String| SensorError::format(context, m);
        let reader = || image::ImageReader::with_format(Cursor::new(bytes), image::ImageFormat::Png);
        let (w, h) = reader().into_dimensions().map_err(|e| bad(format!("not a readable PNG: {e}")))?;
        check_pixels(w as u64, h as u64, max_pixels, context)?;
        let img = reader().decode().map_err(|e| bad(format!("not a readable PNG: {e}")))?;
        let image::DynamicImage::ImageLuma16(img) = img else {
            return Err(bad(format!("depth PNG must be 16-bit greyscale, found {:?}", img.color())));
        };
        let data = img.into_raw().into_iter().map(|x| x as f32 * depth_scale).collect();
        Self::from_values(w, h, data, context)
    }

    /// The values of a depth `.npy` held in memory, before [`DepthImage::from_values`] drops
    /// unusable ones: `(width, height, values)`. float32/float64 are metres; uint16 is times
    /// `depth_scale` (as a 16-bit PNG). More than `max_pixels` pixels is refused. Callers that
    /// must tell NaN from "no reading" look at the values; others use
    /// [`DepthImage::from_npy_bytes`].
    pub fn npy_values(
        bytes: &[u8],
        depth_scale: f32,
        context: &str,
        max_pixels: u64,
    ) -> Result<(u32, u32, Vec<f32>)> {
        use shapegrasp_geometry::io::npy::{NpyData, parse_npy};
        let arr = parse_npy(bytes, context)?;
        let bad = |m: String| SensorError::format(context, m);
        if arr.shape.len() != 2 || arr.shape.iter().any(|&s| s == 0 || s > 100_000) {
            return Err(bad(format!("depth .npy must have shape (height, width), found {:?}", arr.shape)));
        }
        let (h, w) = (arr.shape[0] as u32, arr.shape[1] as u32);
        check_pixels(w as u64, h as u64, max_pixels, context)?;
        let data: Vec<f32> = match arr.data {
            NpyData::F32(v) => v,
            NpyData::F64(v) => v.into_iter().map(|x| x as f32).collect(),
            NpyData::U16(v) => v.into_iter().map(|x| x as f32 * depth_scale).collect(),
            _ => {
                return Err(bad(format!(
                    "depth .npy must be float32 (metres) or uint16 (depth_scale units), found {}",
                    arr.dtype().name()
                )));
            }
        };
        Ok((w, h, data))
    }

    /// A depth `.npy` held in memory (see [`DepthImage::npy_values`]); NaN, infinite and
    /// non-positive values are no reading.
    pub fn from_npy_bytes(bytes: &[u8], depth_scale: f32, context: &str, max_pixels: u64) -> Result<Self> {
        let (w, h, data) = Self::npy_values(bytes, depth_scale, context, max_pixels)?;
        Self::from_values(w, h, data, context)
    }

    /// A depth file held in memory, its format told by its first bytes ([`DepthFormat::sniff`]):
    /// a 16-bit PNG or a `.npy`.
    pub fn from_bytes(bytes: &[u8], depth_scale: f32, context: &str, max_pixels: u64) -> Result<Self> {
        match DepthFormat::sniff(bytes) {
            Some(DepthFormat::Png) => Self::from_png_bytes(bytes, depth_scale, context, max_pixels),
            Some(DepthFormat::Npy) => Self::from_npy_bytes(bytes, depth_scale, context, max_pixels),
            None => Err(SensorError::format(context, DepthFormat::UNKNOWN)),
        }
    }

    /// Saves as a 16-bit greyscale PNG (depth / `depth_scale`, rounded). Fails when a depth does
    /// not fit 16 bits at this scale.
    pub fn save_png(&self, path: &Path, depth_scale: f32) -> Result<()> {
        let max = u16::MAX as f32 * depth_scale;
        if let Some(d) = self.data.iter().find(|&&d| d > max) {
            return Err(SensorError::invalid(
                path.display().to_string(),
                format!("depth {d} m exceeds the 16-bit PNG range ({max} m at depth_scale {depth_scale})"),
            ));
        }
        let raw: Vec<u16> = self.data.iter().map(|&d| (d / depth_scale).round() as u16).collect();
        let img: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_raw(self.width, self.height, raw).expect("size checked at construction");
        write_png(path, |c| img.write_to(c, image::ImageFormat::Png))
    }

    /// Loads a float32 (or float64) `.npy` of shape `(height, width)` in metres (or uint16
    /// times `depth_scale`).
    pub fn load_npy(path: &Path, depth_scale: f32) -> Result<Self> {
        let bytes = shapegrasp_geometry::io::read_bytes(path)?;
        Self::from_npy_bytes(&bytes, depth_scale, &path.display().to_string(), MAX_PIXELS)
    }

    /// Saves as a float32 `.npy` of shape `(height, width)`, metres, 0 = no reading.
    pub fn save_npy(&self, path: &Path) -> Result<()> {
        shapegrasp_geometry::io::npy::write_npy(
            path,
            &[self.height as usize, self.width as usize],
            &self.data,
        )?;
        Ok(())
    }
}

/// The depth file formats, as told by their first bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DepthFormat {
    /// PNG (`\x89PNG\r\n\x1a\n`).
    Png,
    /// NumPy `.npy` (`\x93NUMPY`).
    Npy,
}

impl DepthFormat {
    /// The message for bytes of neither format.
    pub const UNKNOWN: &'static str = "neither a PNG nor a .npy file (unknown magic bytes)";

    /// The format of a file from its first bytes; `None` for anything else.
    pub fn sniff(bytes: &[u8]) -> Option<Self> {
        if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
            Some(Self::Png)
        } else if bytes.starts_with(b"\x93NUMPY") {
            Some(Self::Npy)
        } else {
            None
        }
    }
}

/// Refuses a `w` x `h` image of more than `max_pixels` pixels.
fn check_pixels(w: u64, h: u64, max_pixels: u64, context: &str) -> Result<()> {
    if w * h > max_pixels {
        return Err(SensorError::invalid(
            context,
            format!("the depth image is {w}x{h} = {} pixels, more than the limit of {max_pixels}", w * h),
        ));
    }
    Ok(())
}

fn extension(path: &Path) -> String {
    path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase()
}

fn write_png<F>(path: &Path, encode: F) -> Result<()>
where
    F: FnOnce(&mut Cursor<Vec<u8>>) -> image::ImageResult<()>,
{
    let mut buf = Cursor::new(Vec::new());
    encode(&mut buf).map_err(|e| SensorError::format(path, format!("cannot encode PNG: {e}")))?;
    atomic_write(path, |w| w.write_all(buf.get_ref()))?;
    Ok(())
}

/// Saves camera-frame unit normals as an RGB PNG: channel = (n + 1) / 2 x 255, black where the
/// normal is zero (no surface).
pub fn save_normals_png(path: &Path, width: u32, height: u32, normals: &[Vec3]) -> Result<()> {
    if normals.len() != width as usize * height as usize {
        return Err(SensorError::invalid(
            path.display().to_string(),
            "normal count does not match the image size",
        ));
    }
    let mut raw = Vec::with_capacity(normals.len() * 3);
    for n in normals {
        if *n == Vec3::ZERO {
            raw.extend_from_slice(&[0, 0, 0]);
        } else {
            raw.extend(n.to_array().map(|c| ((c + 1.0) * 127.5).round().clamp(0.0, 255.0) as u8));
        }
    }
    let img: ImageBuffer<Rgb<u8>, Vec<u8>> = ImageBuffer::from_raw(width, height, raw).expect("size checked");
    write_png(path, |c| img.write_to(c, image::ImageFormat::Png))
}

/// Key colours of the depth colour map, near (dark blue) to far (yellow): a perceptually ordered
/// ramp chosen by hand (blue, teal, green, yellow).
const RAMP: [[f32; 3]; 5] = [
    [48.0, 18.0, 100.0],
    [40.0, 80.0, 160.0],
    [30.0, 150.0, 140.0],
    [120.0, 200.0, 70.0],
    [250.0, 230.0, 40.0],
];

/// Colour for a value in 0..1 on the depth ramp.
pub fn ramp_colour(t: f32) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0) * (RAMP.len() - 1) as f32;
    let i = (t.floor() as usize).min(RAMP.len() - 2);
    let f = t - i as f32;
    let (a, b) = (RAMP[i], RAMP[i + 1]);
    [0, 1, 2].map(|c| (a[c] + f * (b[c] - a[c])).round() as u8)
}

/// Saves a colour-mapped picture of a depth image (near = dark blue, far = yellow, no reading =
/// black). `range` is `(near, far)` in metres; `None` takes the 1st and 99th percentile of the
/// valid depths.
pub fn save_depth_preview(path: &Path, depth: &DepthImage, range: Option<(f32, f32)>) -> Result<()> {
    let (near, far) = match range {
        Some(r) => r,
        None => {
            let mut v: Vec<f32> = depth.data.iter().copied().filter(|&d| d > 0.0).collect();
            if v.is_empty() {
                (0.0, 1.0)
            } else {
                v.sort_by(f32::total_cmp);
                (v[v.len() / 100], v[(v.len() * 99 / 100).min(v.len() - 1)])
            }
        }
    };
    let span = (far - near).max(1e-6);
    let mut raw = Vec::with_capacity(depth.data.len() * 3);
    for &d in &depth.data {
        if d > 0.0 {
            raw.extend(ramp_colour((d - near) / span));
        } else {
            raw.extend_from_slice(&[0, 0, 0]);
        }
    }
    let img: ImageBuffer<Rgb<u8>, Vec<u8>> =
        ImageBuffer::from_raw(depth.width, depth.height, raw).expect("size");
    write_png(path, |c| img.write_to(c, image::ImageFormat::Png))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_and_npy_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let mut img = DepthImage::empty(5, 3);
        img.data[1] = 0.5;
        img.data[7] = 1.2345;
        img.data[14] = 3.9;
        let png = dir.path().join("d.png");
        img.save(&png, 0.001).unwrap();
        let back = DepthImage::load(&png, 0.001).unwrap();
        assert_eq!((back.width, back.height), (5, 3));
        for (a, b) in img.data.iter().zip(&back.data) {
            assert!((a - b).abs() <= 0.0005 + 1e-6, "{a} {b}");
        }
        assert_eq!(back.valid_count(), 3);
        let npy = dir.path().join("d.npy");
        img.save(&npy, 0.001).unwrap();
        assert_eq!(DepthImage::load(&npy, 0.001).unwrap(), img);
        // A depth that does not fit 16 bits is an error, and nothing is written.
        img.data[0] = 70.0;
        let far = dir.path().join("far.png");
        assert!(img.save(&far, 0.001).unwrap_err().to_string().contains("exceeds"));
        assert!(!far.exists());
    }

    #[test]
    fn broken_files_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.png");
        std::fs::write(&p, b"not a png").unwrap();
        assert!(DepthImage::load(&p, 0.001).unwrap_err().to_string().contains("x.png"));
        let n = dir.path().join("x.npy");
        std::fs::write(&n, b"\x93NUMPY garbage").unwrap();
        assert!(DepthImage::load(&n, 0.001).unwrap_err().to_string().contains("x.npy"));
        // An 8-bit PNG is not a depth image.
        let rgb = dir.path().join("rgb.png");
        save_depth_preview(&rgb, &DepthImage::empty(2, 2), None).unwrap();
        assert!(DepthImage::load(&rgb, 0.001).unwrap_err().to_string().contains("16-bit"));
        assert!(DepthImage::load(&dir.path().join("missing.png"), 0.001).is_err());
        // NaN and negative values read as "no reading".
        let d = DepthImage::from_values(2, 1, vec![f32::NAN, -1.0], "t").unwrap();
        assert_eq!(d.valid_count(), 0);
    }
}
