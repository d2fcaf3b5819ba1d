//! Makes the small PNGs of `docs/gallery/` from a `stopgo paper` folder: each chosen figure
//! averaged down by 2 in both directions (600 x 400), reduced to an indexed PNG of its 256 most
//! frequent colours (every other pixel takes the nearest of them) and written at the strongest
//! compression, so that the gallery stays a few hundred kB. The figures' own colours (the kinds'
//! palette, the 20 speed bins) are among the most frequent, so they survive exactly.
//!
//! Usage: `cargo run --release -p stopgo-host --example gallery -- PAPER_DIR OUT_DIR`
//! (`docs/gallery/README.md` gives the whole command sequence).

use anyhow::{Context, Result, ensure};
use std::path::{Path, PathBuf};

/// The figures of the gallery, as `stopgo paper` names them.
const FIGURES: &[&str] = &[
    "fig1_space_time",
    "fig2_curves",
    "fig5_space_time_by_kind_MAV-2pct",
    "fig5_speed_over_time_MAV-2pct",
    "fig5_wave_fronts_all-HV",
    "fig6_curves_mpr2pct",
];

/// Decodes an 8-bit RGB or RGBA PNG into RGB.
fn read_rgb(path: &Path) -> Result<(u32, u32, Vec<u8>)> {
    let file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .with_context(|| format!("reading {}", path.display()))?;
    let mut buffer = vec![0; reader.output_buffer_size().context("PNG too large")?];
    let frame = reader.next_frame(&mut buffer)?;
    ensure!(
        frame.bit_depth == png::BitDepth::Eight,
        "{}: not 8-bit",
        path.display()
    );
    let channels = match frame.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => anyhow::bail!("{}: colour type {other:?}", path.display()),
    };
    let rgb = buffer[..frame.buffer_size()]
        .chunks(channels)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    Ok((frame.width, frame.height, rgb))
}

/// Averages every 2 x 2 block of pixels into one.
fn halve(width: u32, height: u32, rgb: &[u8]) -> (u32, u32, Vec<u8>) {
    let (w, h) = (width / 2, height / 2);
    let mut out = Vec::with_capacity(w as usize * h as usize * 3);
    let at = |x: u32, y: u32, c: usize| {
        u32::from(rgb[(y as usize * width as usize + x as usize) * 3 + c])
    };
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let sum = at(2 * x, 2 * y, c)
                    + at(2 * x + 1, 2 * y, c)
                    + at(2 * x, 2 * y + 1, c)
                    + at(2 * x + 1, 2 * y + 1, c);
                out.push(((sum + 2) / 4) as u8);
            }
        }
    }
    (w, h, out)
}

/// The 256 most frequent colours (ties by colour value, so the result is deterministic) and
/// each pixel's index of the nearest of them.
fn quantise(rgb: &[u8]) -> (Vec<[u8; 3]>, Vec<u8>) {
    let mut counts: std::collections::HashMap<[u8; 3], u32> = std::collections::HashMap::new();
    for p in rgb.chunks(3) {
        *counts.entry([p[0], p[1], p[2]]).or_default() += 1;
    }
    let mut colours: Vec<([u8; 3], u32)> = counts.into_iter().collect();
    colours.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let palette: Vec<[u8; 3]> = colours.iter().take(256).map(|c| c.0).collect();
    let mut nearest: std::collections::HashMap<[u8; 3], u8> = std::collections::HashMap::new();
    let indices = rgb
        .chunks(3)
        .map(|p| {
            let c = [p[0], p[1], p[2]];
            *nearest.entry(c).or_insert_with(|| {
                let d = |q: &[u8; 3]| {
                    (0..3)
                        .map(|i| (i32::from(c[i]) - i32::from(q[i])).pow(2))
                        .sum::<i32>()
                };
                (0..palette.len())
                    .min_by_key(|&i| d(&palette[i]))
                    .unwrap_or(0) as u8
            })
        })
        .collect();
    (palette, indices)
}

fn write_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<()> {
    let (palette, indices) = quantise(rgb);
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, width, height);
    encoder.set_color(png::ColorType::Indexed);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_palette(palette.concat());
    encoder.set_compression(png::Compression::High);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&indices)?;
    writer.finish()?;
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: gallery PAPER_DIR OUT_DIR";
    let paper: PathBuf = args.next().context(usage)?.into();
    let out: PathBuf = args.next().context(usage)?.into();
    std::fs::create_dir_all(&out)?;
    let mut total = 0;
    for stem in FIGURES {
        let (w, h, rgb) = read_rgb(&paper.join(format!("{stem}.png")))?;
        let (w, h, small) = halve(w, h, &rgb);
        let path = out.join(format!("{stem}.png"));
        write_png(&path, w, h, &small)?;
        let size = std::fs::metadata(&path)?.len();
        total += size;
        println!("{:>8} bytes  {}", size, path.display());
    }
    println!("{total:>8} bytes in all");
    Ok(())
}
