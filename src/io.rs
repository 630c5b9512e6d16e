//! Image file I/O shared by the loaders, the generator, the CLI and the
//! evaluation: 8-bit colour (PNG/JPEG), 16-bit depth PNG, class-id PNG,
//! f32 EXR, and the semantic palette. Every error names the file.

use crate::img::{Image, LabelMap};
use crate::{Error, Result};
use image::{DynamicImage, ImageBuffer, Luma, Rgb};
use std::path::Path;

/// The largest image any reader here decodes, in pixels (2^27, about
/// 11 600 × 11 600: far beyond any RGB-D sensor). A header claiming more is
/// an error before anything is allocated for the pixels.
pub const MAX_PIXELS: u64 = 1 << 27;

/// Checks a header's claimed size against [`MAX_PIXELS`].
fn check_size(path: &Path, w: u64, h: u64) -> Result<()> {
    if w.saturating_mul(h) > MAX_PIXELS {
        return Err(Error::image(
            path,
            format!("header claims {w}x{h} pixels, more than the {MAX_PIXELS} this reader accepts"),
        ));
    }
    Ok(())
}

fn decode(path: &Path) -> Result<DynamicImage> {
    if !path.exists() {
        return Err(Error::image(path, "file not found"));
    }
    let open = || {
        image::ImageReader::open(path)
            .map_err(|e| Error::io(path, e))?
            .with_guessed_format()
            .map_err(|e| Error::io(path, e))
    };
    // The header first, so a claimed 10^6 × 10^6 image fails before any
    // pixel buffer is allocated (the decoder's own allocation limit, kept
    // as well, would only catch it later).
    let (w, h) = open()?
        .into_dimensions()
        .map_err(|e| Error::image(path, format!("cannot decode: {e}")))?;
    check_size(path, w as u64, h as u64)?;
    open()?
        .decode()
        .map_err(|e| Error::image(path, format!("cannot decode: {e}")))
}

fn ensure_parent(path: &Path) -> Result<()> {
    if let Some(p) = path.parent() {
        if !p.as_os_str().is_empty() {
            std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))?;
        }
    }
    Ok(())
}

/// Reads an 8-bit (or 16-bit) colour image as RGB in [0, 1] (3 channels).
pub fn read_color(path: &Path) -> Result<Image> {
    let img = decode(path)?.to_rgb32f();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut out = Image::zeros(w, h, 3);
    let n = w * h;
    for (i, px) in img.pixels().enumerate() {
        for c in 0..3 {
            out.data[c * n + i] = px.0[c];
        }
    }
    Ok(out)
}

fn to_rgb8(img: &Image) -> Result<Vec<u8>> {
    if img.channels != 3 {
        return Err(Error::invalid(
            "colour image",
            format!("{} channels, expected 3", img.channels),
        ));
    }
    let n = img.plane_len();
    let mut buf = vec![0u8; n * 3];
    for i in 0..n {
        for c in 0..3 {
            buf[3 * i + c] = (img.data[c * n + i].clamp(0.0, 1.0) * 255.0).round() as u8;
        }
    }
    Ok(buf)
}

/// Writes an RGB image in [0, 1] (clamped) as 8-bit PNG.
pub fn write_color_png(path: &Path, img: &Image) -> Result<()> {
    ensure_parent(path)?;
    let buf = to_rgb8(img)?;
    ImageBuffer::<Rgb<u8>, _>::from_raw(img.width as u32, img.height as u32, buf)
        .expect("buffer size matches")
        .save(path)
        .map_err(|e| Error::image(path, format!("cannot write: {e}")))
}

/// Writes an RGB image in [0, 1] (clamped) as JPEG with `quality` in 1..=100.
pub fn write_color_jpeg(path: &Path, img: &Image, quality: u8) -> Result<()> {
    ensure_parent(path)?;
    let buf = to_rgb8(img)?;
    let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut w, quality.clamp(1, 100))
        .encode(
            &buf,
            img.width as u32,
            img.height as u32,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| Error::image(path, format!("cannot write: {e}")))
}

/// Reads a 16-bit single-channel depth PNG as metres (`value / depth_scale`,
/// 0 stays 0 = invalid). 8-bit or colour PNGs are rejected: they are almost
/// always the wrong file.
pub fn read_depth_png(path: &Path, depth_scale: f64) -> Result<Image> {
    let img = decode(path)?;
    let DynamicImage::ImageLuma16(buf) = img else {
        return Err(Error::image(
            path,
            format!(
                "depth must be a 16-bit single-channel PNG, found {:?}",
                img.color()
            ),
        ));
    };
    let (w, h) = (buf.width() as usize, buf.height() as usize);
    let inv = 1.0 / depth_scale;
    let data = buf
        .into_raw()
        .into_iter()
        .map(|v| (v as f64 * inv) as f32)
        .collect();
    Image::from_vec(w, h, 1, data)
}

/// Writes depth in metres as a 16-bit PNG (`round(d * depth_scale)`, clamped
/// to 65535; non-positive or non-finite depth is written as 0).
pub fn write_depth_png(path: &Path, depth: &Image, depth_scale: f64) -> Result<()> {
    ensure_parent(path)?;
    let data: Vec<u16> = depth
        .plane(0)
        .iter()
        .map(|&d| {
            if d.is_finite() && d > 0.0 {
                (d as f64 * depth_scale).round().clamp(0.0, 65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    ImageBuffer::<Luma<u16>, _>::from_raw(depth.width as u32, depth.height as u32, data)
        .expect("buffer size matches")
        .save(path)
        .map_err(|e| Error::image(path, format!("cannot write: {e}")))
}

/// Reads a class-id PNG (8- or 16-bit single channel, values are ids).
pub fn read_labels_png(path: &Path) -> Result<LabelMap> {
    let img = decode(path)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let data: Vec<u16> = match img {
        DynamicImage::ImageLuma8(b) => b.into_raw().into_iter().map(u16::from).collect(),
        DynamicImage::ImageLuma16(b) => b.into_raw(),
        other => {
            return Err(Error::image(
                path,
                format!(
                    "labels must be a single-channel class-id PNG, found {:?}",
                    other.color()
                ),
            ));
        }
    };
    LabelMap::from_vec(w, h, data)
}

/// Writes class ids as a 16-bit single-channel PNG.
pub fn write_labels_png(path: &Path, labels: &LabelMap) -> Result<()> {
    ensure_parent(path)?;
    ImageBuffer::<Luma<u16>, _>::from_raw(
        labels.width as u32,
        labels.height as u32,
        labels.data.clone(),
    )
    .expect("buffer size matches")
    .save(path)
    .map_err(|e| Error::image(path, format!("cannot write: {e}")))
}

/// A fixed, well-spread colour for class id `k` (0 = black).
pub fn palette(k: u16) -> [u8; 3] {
    if k == 0 {
        return [0, 0, 0];
    }
    // Golden-ratio hue steps give distinct neighbouring colours.
    let h = (k as f32 * 0.618_034).fract() * 6.0;
    let (s, v) = (
        0.65 + 0.35 * ((k / 7) % 2) as f32,
        0.95 - 0.3 * ((k / 3) % 2) as f32,
    );
    let c = v * s;
    let x = c * (1.0 - ((h % 2.0) - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m].map(|t| (t * 255.0).round() as u8)
}

/// Writes a label map in palette colours as an 8-bit RGB PNG (for viewing).
pub fn write_palette_png(path: &Path, labels: &LabelMap) -> Result<()> {
    let buf: Vec<u8> = labels.data.iter().flat_map(|&k| palette(k)).collect();
    write_rgb8_png(path, labels.width, labels.height, buf)
}

/// Writes interleaved 8-bit RGB (`3 · width · height` bytes, row-major) as PNG.
pub fn write_rgb8_png(path: &Path, width: usize, height: usize, rgb: Vec<u8>) -> Result<()> {
    ensure_parent(path)?;
    if rgb.len() != 3 * width * height {
        return Err(Error::image(
            path,
            format!("{} bytes for a {width}x{height} RGB image", rgb.len()),
        ));
    }
    ImageBuffer::<Rgb<u8>, _>::from_raw(width as u32, height as u32, rgb)
        .expect("buffer size checked")
        .save(path)
        .map_err(|e| Error::image(path, format!("cannot write: {e}")))
}

/// Writes one channel of `img` as a single-channel f32 EXR (channel "Y").
pub fn write_exr(path: &Path, img: &Image, channel: usize) -> Result<()> {
    use exr::prelude::{SpecificChannels, Vec2, WritableImage};
    ensure_parent(path)?;
    let w = img.width;
    let plane = img.plane(channel);
    let pixels = SpecificChannels::build()
        .with_channel("Y")
        .with_pixel_fn(|p: Vec2<usize>| (plane[p.1 * w + p.0],));
    // Serial compression: the parallel writer stores blocks in the order
    // they finish, so the same image gave different bytes run to run.
    exr::prelude::Image::from_channels((img.width, img.height), pixels)
        .write()
        .non_parallel()
        .to_file(path)
        .map_err(|e| Error::image(path, format!("cannot write EXR: {e}")))
}

/// Reads the first channel of an EXR file as a 1-channel f32 image.
pub fn read_exr(path: &Path) -> Result<Image> {
    use exr::prelude::ReadChannels;
    use exr::prelude::ReadLayers;
    if !path.exists() {
        return Err(Error::image(path, "file not found"));
    }
    // The header first: a claimed size over MAX_PIXELS fails before the
    // decoder allocates the pixels.
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| Error::image(path, format!("cannot read EXR: {e}")))?;
    for h in meta.headers.iter() {
        let (w, hh) = (h.layer_size.0 as u64, h.layer_size.1 as u64);
        check_size(
            path,
            w,
            hh.saturating_mul(h.channels.list.len().max(1) as u64),
        )?;
    }
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| Error::image(path, format!("cannot read EXR: {e}")))?;
    let layer = &image.layer_data;
    let (w, h) = (layer.size.0, layer.size.1);
    let ch = layer
        .channel_data
        .list
        .first()
        .ok_or_else(|| Error::image(path, "EXR has no channels"))?;
    let data: Vec<f32> = ch.sample_data.values_as_f32().collect();
    Image::from_vec(w, h, 1, data).map_err(|e| Error::image(path, e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roundtrips() {
        let dir = std::env::temp_dir().join(format!("vcs_io_{}", std::process::id()));
        let mut d = Image::zeros(5, 3, 1);
        for (i, v) in d.data.iter_mut().enumerate() {
            *v = i as f32 * 0.37;
        }
        d.data[2] = 0.0;
        write_depth_png(&dir.join("d.png"), &d, 6553.5).unwrap();
        let back = read_depth_png(&dir.join("d.png"), 6553.5).unwrap();
        for (a, b) in d.data.iter().zip(&back.data) {
            assert!((a - b).abs() < 1.0 / 6553.5);
        }
        write_exr(&dir.join("d.exr"), &d, 0).unwrap();
        assert_eq!(read_exr(&dir.join("d.exr")).unwrap(), d);
        let l = LabelMap::from_vec(2, 2, vec![0, 3, 300, 7]).unwrap();
        write_labels_png(&dir.join("l.png"), &l).unwrap();
        assert_eq!(read_labels_png(&dir.join("l.png")).unwrap(), l);
        assert!(
            read_depth_png(&dir.join("missing.png"), 1.0)
                .unwrap_err()
                .to_string()
                .contains("missing.png")
        );
        std::fs::write(dir.join("bad.png"), b"not a png").unwrap();
        assert!(read_color(&dir.join("bad.png")).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The same image gives the same EXR bytes every time (a 320×240
    /// image is many compressed blocks; the parallel writer ordered them
    /// by completion).
    #[test]
    fn exr_bytes_are_deterministic() {
        let dir = std::env::temp_dir().join(format!("vcs_io_exr_{}", std::process::id()));
        let mut d = Image::zeros(320, 240, 1);
        let mut x = 1u32;
        for v in d.data.iter_mut() {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            *v = (x >> 8) as f32 / (1 << 24) as f32;
        }
        let first = {
            write_exr(&dir.join("a.exr"), &d, 0).unwrap();
            std::fs::read(dir.join("a.exr")).unwrap()
        };
        for _ in 0..5 {
            write_exr(&dir.join("b.exr"), &d, 0).unwrap();
            assert!(std::fs::read(dir.join("b.exr")).unwrap() == first);
        }
        assert_eq!(read_exr(&dir.join("b.exr")).unwrap(), d);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
