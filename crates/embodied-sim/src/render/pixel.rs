//! The output pixel types of the renderer: `f32` grey or `[u8; 3]` RGB.

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for [u8; 3] {}
}

/// A pixel type the renderer writes: `f32` (grey, Rec. 601 luma of the scene's colours,
/// in `[0, 1]`) or `[u8; 3]` (8-bit RGB, `round(255 c)`). Sealed: the two are the
/// renderer's formats.
pub trait Pixel: Copy + Default + Send + sealed::Sealed {
    /// Whether the renderer accumulates three channels for this type.
    #[doc(hidden)]
    const RGB: bool;
    /// Converts a finished row (values in `[0, 1]`, one or three per pixel) to pixels.
    #[doc(hidden)]
    fn write_row(values: &[f32], out: &mut [Self]);
}

impl Pixel for f32 {
    const RGB: bool = false;
    fn write_row(values: &[f32], out: &mut [f32]) {
        out.copy_from_slice(&values[..out.len()]);
    }
}

impl Pixel for [u8; 3] {
    const RGB: bool = true;
    fn write_row(values: &[f32], out: &mut [[u8; 3]]) {
        for (o, c) in out.iter_mut().zip(values.chunks_exact(3)) {
            *o = [0, 1, 2].map(|k| (c[k] * 255.0).round() as u8);
        }
    }
}
