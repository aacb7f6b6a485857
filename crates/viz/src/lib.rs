//! # navmem-viz
//!
//! Pictures of navmem worlds: rendered frames as images, depth and instance views, and
//! bird's-eye maps of a room (reachable positions, furniture, labelled objects, a path),
//! in the style of the paper's Fig. 4. PNG files are written atomically.

#![warn(missing_docs)]

pub mod map;
pub mod plot;

pub use map::{
    birdview, draw_graph, positions_birdview, BirdviewOverlay, GraphOverlay, MapTransform,
    MIN_MAP_WIDTH,
};

use std::path::Path;

use image::{Rgb, RgbImage};

use navmem_sim::Frame;

/// The RGB buffer of a frame as an image.
pub fn frame_rgb(f: &Frame) -> RgbImage {
    RgbImage::from_raw(f.width as u32, f.height as u32, f.rgb.clone())
        .expect("frame has width*height*3 bytes")
}

/// Depth as grey levels, near = bright, `max_depth` metres and beyond = black.
pub fn frame_depth(f: &Frame, max_depth: f32) -> RgbImage {
    RgbImage::from_fn(f.width as u32, f.height as u32, |x, y| {
        let d = f.depth[y as usize * f.width + x as usize];
        let g = (255.0 * (1.0 - (d / max_depth).clamp(0.0, 1.0))) as u8;
        Rgb([g, g, g])
    })
}

/// A distinct colour per instance id (0, the structure, is dark grey).
pub fn instance_color(id: u32) -> Rgb<u8> {
    if id == 0 {
        return Rgb([40, 40, 40]);
    }
    let mut h = id.wrapping_mul(0x9e37_79b9);
    h ^= h >> 15;
    h = h.wrapping_mul(0x85eb_ca6b);
    Rgb([
        (h & 0xff) as u8 | 0x30,
        ((h >> 8) & 0xff) as u8 | 0x30,
        ((h >> 16) & 0xff) as u8 | 0x30,
    ])
}

/// Instance ids as colours, one per id ([`instance_color`]).
pub fn frame_instance(f: &Frame) -> RgbImage {
    RgbImage::from_fn(f.width as u32, f.height as u32, |x, y| {
        instance_color(f.instance[y as usize * f.width + x as usize])
    })
}

/// Images side by side, with a small gap.
pub fn hstack(images: &[RgbImage]) -> RgbImage {
    let gap = 4;
    let w: u32 = images.iter().map(|i| i.width()).sum::<u32>()
        + gap * (images.len().saturating_sub(1) as u32);
    let h = images.iter().map(|i| i.height()).max().unwrap_or(0);
    let mut out = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let mut x = 0;
    for im in images {
        image::imageops::overlay(&mut out, im, x as i64, 0);
        x += im.width() + gap;
    }
    out
}

/// Write a PNG atomically (temporary file, then rename), creating the parent folder.
pub fn save_png(img: &RgbImage, path: &Path) -> Result<(), String> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create folder {}: {e}", dir.display()))?;
    }
    let tmp = path.with_extension("png.tmp");
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .map_err(|e| format!("cannot rename {} to {}: {e}", tmp.display(), path.display()))
}

/// Draw text with the 8x8 public-domain bitmap font, scaled by `scale`.
pub fn draw_text(img: &mut RgbImage, x: i32, y: i32, text: &str, color: Rgb<u8>, scale: u32) {
    use font8x8::UnicodeFonts;
    let mut cx = x;
    for ch in text.chars() {
        if let Some(glyph) = font8x8::BASIC_FONTS.get(ch) {
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        for sy in 0..scale {
                            for sx in 0..scale {
                                let px = cx + (col * scale + sx) as i32;
                                let py = y + (row as u32 * scale + sy) as i32;
                                if px >= 0
                                    && py >= 0
                                    && (px as u32) < img.width()
                                    && (py as u32) < img.height()
                                {
                                    img.put_pixel(px as u32, py as u32, color);
                                }
                            }
                        }
                    }
                }
            }
        }
        cx += 8 * scale as i32;
    }
}

/// `text` in lines of at most `max_chars` characters (the bitmap font is 8 px wide),
/// broken at spaces; a word longer than a line is broken inside.
pub fn wrap_text(text: &str, max_chars: usize) -> Vec<String> {
    let max = max_chars.max(1);
    let mut lines = Vec::new();
    let mut cur = String::new();
    for word in text.split(' ') {
        let mut word: Vec<char> = word.chars().collect();
        while word.len() > max {
            if !cur.is_empty() {
                lines.push(std::mem::take(&mut cur));
            }
            lines.push(word.drain(..max).collect());
        }
        let word: String = word.into_iter().collect();
        if !cur.is_empty() && cur.chars().count() + 1 + word.chars().count() > max {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(&word);
    }
    if !cur.is_empty() || lines.is_empty() {
        lines.push(cur);
    }
    lines
}

/// The image with a white strip of text lines below it, wrapped at word boundaries to the
/// image width (8 px per character).
pub fn caption(img: &RgbImage, lines: &[String]) -> RgbImage {
    let per_line = ((img.width().saturating_sub(8)) / 8).max(8) as usize;
    let wrapped: Vec<String> = lines.iter().flat_map(|l| wrap_text(l, per_line)).collect();
    let h = img.height() + 6 + 11 * wrapped.len() as u32;
    let mut out = RgbImage::from_pixel(img.width(), h, Rgb([255, 255, 255]));
    image::imageops::overlay(&mut out, img, 0, 0);
    for (i, l) in wrapped.iter().enumerate() {
        draw_text(
            &mut out,
            4,
            (img.height() + 4 + 11 * i as u32) as i32,
            l,
            Rgb([0, 0, 0]),
            1,
        );
    }
    out
}

/// Write an animated GIF of equally sized frames atomically (`delay_ms` per frame).
pub fn save_gif(frames: &[RgbImage], delay_ms: u32, path: &Path) -> Result<(), String> {
    use image::codecs::gif::{GifEncoder, Repeat};
    use image::{Delay, Frame as GifFrame, RgbaImage};
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create folder {}: {e}", dir.display()))?;
    }
    let tmp = path.with_extension("gif.tmp");
    {
        let file = std::fs::File::create(&tmp)
            .map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
        let mut enc = GifEncoder::new_with_speed(std::io::BufWriter::new(file), 10);
        enc.set_repeat(Repeat::Infinite)
            .map_err(|e| e.to_string())?;
        for f in frames {
            let rgba: RgbaImage = image::DynamicImage::ImageRgb8(f.clone()).to_rgba8();
            enc.encode_frame(GifFrame::from_parts(
                rgba,
                0,
                0,
                Delay::from_numer_denom_ms(delay_ms, 1),
            ))
            .map_err(|e| format!("cannot encode {}: {e}", tmp.display()))?;
        }
    }
    std::fs::rename(&tmp, path)
        .map_err(|e| format!("cannot rename {} to {}: {e}", tmp.display(), path.display()))
}
