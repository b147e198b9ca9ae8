//! PNG output: plotters draws into an in-memory RGB buffer (`BitMapBackend::with_buffer`)
//! and the `png` crate encodes it with fixed settings (8-bit RGB, no text or time chunks), so
//! the bytes depend only on the pixels.
//!
//! The settings are chosen for encoding time: the paper's run encodes about 320 Mpx of PNG,
//! and zlib-style deflate at the default level (miniz_oxide) took about 14 % of its CPU.
//! `Compression::Fast` is the `fdeflate` compressor, made for filtered image rows; on the
//! paper's own figures it encodes 11–14× faster than the default level with the Sub
//! filter, at about twice the bytes (docs/speed.md; the `png_encodings` example measures it). The Paeth filter, for every row, is the fast filter that
//! compresses these figures best (plots are mostly flat white with anti-aliased lines and
//! text: Paeth predicts both flat areas and vertical edges; Sub left about 1.5× its bytes, Up
//! 1.4×, and the per-row adaptive choice saves 6 % more for 1.6–1.8× the time). Any PNG decoder
//! reads the result; the pixels are exactly the buffer's (tested below and in
//! `chart`).

use crate::FigureError;

/// Encodes a packed 8-bit RGB buffer of `width`×`height` pixels as PNG.
pub(crate) fn encode_rgb(
    figure: &str,
    rgb: &[u8],
    width: u32,
    height: u32,
) -> Result<Vec<u8>, FigureError> {
    let expected = width as usize * height as usize * 3;
    if rgb.len() != expected {
        return Err(FigureError::Png {
            figure: figure.to_string(),
            reason: format!(
                "buffer holds {} bytes, {width}x{height} RGB needs {expected}",
                rgb.len()
            ),
        });
    }
    let png_err = |e: png::EncodingError| FigureError::Png {
        figure: figure.to_string(),
        reason: e.to_string(),
    };
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Fast);
        encoder.set_filter(png::FilterType::Paeth);
        encoder.set_adaptive_filter(png::AdaptiveFilterType::NonAdaptive);
        let mut writer = encoder.write_header().map_err(png_err)?;
        writer.write_image_data(rgb).map_err(png_err)?;
        writer.finish().map_err(png_err)?;
    }
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Width, height and the 8-bit RGB pixels of a PNG, decoded by the `png` crate.
    pub(crate) fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let mut reader = png::Decoder::new(bytes).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// A deterministic pseudo-random byte stream (xorshift), for pixels no filter predicts.
    fn noise(len: usize, mut state: u64) -> Vec<u8> {
        (0..len)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 24) as u8
            })
            .collect()
    }

    fn assert_round_trip(rgb: &[u8], width: u32, height: u32) {
        let png = encode_rgb("test", rgb, width, height).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
        let (w, h, back) = decode(&png);
        assert_eq!((w, h), (width, height));
        assert!(back == rgb, "{width}x{height}: decoded pixels differ");
    }

    #[test]
    fn decodes_to_the_pixels_it_encodes() {
        // Flat white with a few lines and a gradient: what a plot looks like.
        let (w, h) = (97u32, 61u32);
        let mut rgb = vec![255u8; (w * h * 3) as usize];
        for y in 0..h {
            for x in 0..w {
                let i = ((y * w + x) * 3) as usize;
                if x == y || y == 30 {
                    rgb[i..i + 3].copy_from_slice(&[20, 90, 200]);
                } else if x > 80 {
                    rgb[i..i + 3].copy_from_slice(&[(x * 2) as u8, (y * 4) as u8, 128]);
                }
            }
        }
        assert_round_trip(&rgb, w, h);
        // Noise: the compressed stream would be larger than the raw rows, so the encoder
        // stores them; still the same pixels.
        assert_round_trip(&noise(300 * 200 * 3, 0x9e37_79b9_7f4a_7c15), 300, 200);
        // Degenerate shapes: one pixel, one row, one column.
        assert_round_trip(&[1, 2, 3], 1, 1);
        assert_round_trip(&noise(4000 * 3, 7), 4000, 1);
        assert_round_trip(&noise(3 * 500, 11), 1, 500);
    }

    #[test]
    fn same_pixels_give_the_same_bytes() {
        let rgb = noise(64 * 64 * 3, 3);
        assert_eq!(
            encode_rgb("a", &rgb, 64, 64).unwrap(),
            encode_rgb("b", &rgb, 64, 64).unwrap()
        );
    }

    #[test]
    fn a_buffer_of_the_wrong_size_is_an_error() {
        let err = encode_rgb("fig", &[0; 10], 2, 2).unwrap_err();
        assert!(err.to_string().contains("needs 12"), "{err}");
    }
}
