//! Compares PNG encodings on real figures: decodes the given PNGs (8-bit RGB), re-encodes
//! their pixels `repeat` times with each `png` crate setting named on the command line, and
//! prints the thread's CPU time (from /proc/thread-self/stat, so other load on the machine
//! does not count) and the bytes per pass. Every encoding is checked to decode back to the
//! same pixels. The project's own setting is `fast-paeth` (see `src/raster.rs`).
//!
//! ```sh
//! cargo run --release -p figures --example png_encodings -- \
//!     default-sub,fast-paeth,fast-up 3 $(find results -name '*.png')
//! ```
//!
//! Settings: `{default,best,fast}-{none,sub,up,paeth,adaptive}` (compression level and
//! filter; `adaptive` is the png crate's per-row choice).

use std::error::Error;

type Image = (Vec<u8>, u32, u32);

fn decode(bytes: &[u8]) -> Result<Image, Box<dyn Error>> {
    let mut reader = png::Decoder::new(bytes).read_info()?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf)?;
    if (info.color_type, info.bit_depth) != (png::ColorType::Rgb, png::BitDepth::Eight) {
        return Err("not an 8-bit RGB PNG".into());
    }
    buf.truncate(info.buffer_size());
    Ok((buf, info.width, info.height))
}

fn setting(name: &str) -> Result<(png::Compression, png::FilterType, bool), Box<dyn Error>> {
    let (level, filter) = name.split_once('-').ok_or("setting is LEVEL-FILTER")?;
    let level = match level {
        "default" => png::Compression::Default,
        "best" => png::Compression::Best,
        "fast" => png::Compression::Fast,
        other => return Err(format!("unknown level {other}").into()),
    };
    let (filter, adaptive) = match filter {
        "none" => (png::FilterType::NoFilter, false),
        "sub" => (png::FilterType::Sub, false),
        "up" => (png::FilterType::Up, false),
        "paeth" => (png::FilterType::Paeth, false),
        "adaptive" => (png::FilterType::Sub, true),
        other => return Err(format!("unknown filter {other}").into()),
    };
    Ok((level, filter, adaptive))
}

fn encode(
    (rgb, w, h): &Image,
    (level, filter, adaptive): (png::Compression, png::FilterType, bool),
) -> Result<Vec<u8>, Box<dyn Error>> {
    let mut out = Vec::new();
    {
        let mut e = png::Encoder::new(&mut out, *w, *h);
        e.set_color(png::ColorType::Rgb);
        e.set_depth(png::BitDepth::Eight);
        e.set_compression(level);
        e.set_filter(filter);
        e.set_adaptive_filter(if adaptive {
            png::AdaptiveFilterType::Adaptive
        } else {
            png::AdaptiveFilterType::NonAdaptive
        });
        let mut writer = e.write_header()?;
        writer.write_image_data(rgb)?;
        writer.finish()?;
    }
    Ok(out)
}

/// CPU seconds (user + system) this thread has used, in clock ticks of 10 ms.
fn thread_cpu_seconds() -> Result<f64, Box<dyn Error>> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat")?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')').ok_or("unreadable stat")?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields[11].parse::<f64>()? + fields[12].parse::<f64>()?;
    Ok(ticks / 100.0)
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [settings, repeat, files @ ..] = args.as_slice() else {
        return Err("usage: png_encodings SETTING[,SETTING...] REPEAT FILE...".into());
    };
    let repeat: usize = repeat.parse()?;
    let mut images = Vec::with_capacity(files.len());
    for f in files {
        images.push(decode(&std::fs::read(f)?).map_err(|e| format!("{f}: {e}"))?);
    }
    let mpx: f64 = images
        .iter()
        .map(|(_, w, h)| *w as f64 * *h as f64)
        .sum::<f64>()
        / 1e6;
    println!("{} PNGs, {mpx:.1} Mpx, {repeat} passes", images.len());
    for name in settings.split(',') {
        let s = setting(name)?;
        let start = thread_cpu_seconds()?;
        let mut bytes = 0;
        for _ in 0..repeat {
            for image in &images {
                bytes += encode(image, s)?.len();
            }
        }
        let cpu = (thread_cpu_seconds()? - start) / repeat.max(1) as f64;
        for image in &images {
            if decode(&encode(image, s)?)? != *image {
                return Err(format!("{name}: decoded pixels differ").into());
            }
        }
        println!(
            "{name:16} {cpu:7.3} s CPU per pass {:11} bytes  {:6.0} Mpx/s",
            bytes / repeat.max(1),
            mpx / cpu
        );
    }
    Ok(())
}
