//! PNG output: plotters draws into an in-memory RGB buffer (`BitMapBackend::with_buffer`)
//! and the `png` crate encodes it with fixed settings (8-bit RGB, Sub filter, non-adaptive,
//! default compression, no text or time chunks), so the bytes depend only on the pixels.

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
        encoder.set_compression(png::Compression::Default);
        encoder.set_filter(png::FilterType::Sub);
        encoder.set_adaptive_filter(png::AdaptiveFilterType::NonAdaptive);
        let mut writer = encoder.write_header().map_err(png_err)?;
        writer.write_image_data(rgb).map_err(png_err)?;
        writer.finish().map_err(png_err)?;
    }
    Ok(out)
}
