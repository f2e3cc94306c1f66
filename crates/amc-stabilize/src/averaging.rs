//! Averaging warped frames: the direct average (5.14) and the recursive update of the
//! saccade mode (5.15).
//!
//! Each warped sample is a byte ([`crate::warp`]); the sums are exact integers, so
//! [`RecursiveAverage`] (add the newest warped frame, subtract the one that leaves the
//! window) gives exactly the same image as [`direct_into`] while the view is fixed.
//!
//! Pixel semantics: the output pixel is the mean of the frames that cover it (rounded to
//! the nearest byte), black where none does; the valid mask is 1 where **every** averaged
//! frame covers it (the dissertation's "filled by each of the averaged frames"), else 0.
//!
//! Note on (5.15): as printed, `I_{j+1} = 1/N [I_j + I_new - I_old]` divides the previous
//! average by `N` again; the recursion meant (and implemented) is on sums,
//! `S_{j+1} = S_j + I_new - I_old`, `I_{j+1} = S_{j+1} / N`.

use embodied_core::camera::lens32::Lens32;
use embodied_core::image::{Image, RgbImage};
use rayon::prelude::*;

use crate::kernel::{self, CHUNK};
use crate::lens::SourceLens;
use crate::warp::{Parallelism, PixelMap, WarpSource, ensure_size, use_parallel};
use crate::{Error, Result};

/// At most this many frames are averaged (sums of 16-bit lanes).
pub const MAX_FRAMES: usize = 256;

/// The direct average (5.14) of `sources[i]` warped by `maps[i]`, in one pass over the
/// output (no intermediate warped frames). `out` and `valid` must have the same size; the
/// return value is the number of valid pixels (covered by every source).
///
/// # Errors
/// [`Error::InvalidParameter`] when `sources` and `maps` differ in length or are empty,
/// [`Error::FrameSize`] when `valid` is not the size of `out`.
pub fn direct_into<S: WarpSource>(
    sources: &[S],
    maps: &[PixelMap],
    out: &mut RgbImage,
    valid: &mut Image<u8>,
    parallel: Parallelism,
) -> Result<usize> {
    direct_into_with(sources, maps, None, out, valid, parallel)
}

/// [`direct_into`] for DISTORTED source frames (e.g. fisheye, of `lens`'s size), each
/// sampled once: `maps[i]` takes output pixels to pixels of the lens's pinhole virtual
/// camera ([`SourceLens::virtual_camera`]), and the lens projects that pixel's ray to the
/// source position in closed form ([`crate::warp::distorted_source_position`]). This
/// replaces undistorting each frame to the virtual camera and warping that image (two
/// bilinear resamplings).
///
/// # Errors
/// As [`direct_into`]; [`Error::FrameSize`] when a source is not of `lens`'s size.
pub fn direct_into_distorted<S: WarpSource>(
    sources: &[S],
    maps: &[PixelMap],
    lens: &SourceLens,
    out: &mut RgbImage,
    valid: &mut Image<u8>,
    parallel: Parallelism,
) -> Result<usize> {
    for s in sources {
        Error::check_size("distorted source frame", lens.source_dimensions(), s.size())?;
    }
    direct_into_with(sources, maps, Some(lens), out, valid, parallel)
}

fn direct_into_with<S: WarpSource>(
    sources: &[S],
    maps: &[PixelMap],
    lens: Option<&SourceLens>,
    out: &mut RgbImage,
    valid: &mut Image<u8>,
    parallel: Parallelism,
) -> Result<usize> {
    if sources.len() != maps.len() {
        return Err(Error::invalid(
            "maps",
            format!(
                "one map per source frame: {} sources, {} maps",
                sources.len(),
                maps.len()
            ),
        ));
    }
    if sources.is_empty() || sources.len() > MAX_FRAMES {
        return Err(Error::invalid(
            "sources",
            format!("1 to {MAX_FRAMES} frames to average, got {}", sources.len()),
        ));
    }
    Error::check_size("valid mask", out.dimensions(), valid.dimensions())?;
    let (w, h) = out.dimensions();
    // Rows in chunks of `kernel::CHUNK` pixels: per chunk, each source frame in turn
    // (sequential reads of the map and the sums; no per-pixel loop over frames). Parallel
    // tasks of `ROWS_PER_TASK` rows (the kernel's setup is per task).
    const ROWS_PER_TASK: usize = 8;
    let interpolate = lens.is_some_and(|l| kernel::interpolates(l, maps, (w, h)));
    let rows = |y0: usize, o: &mut [[u8; 3]], m: &mut [u8]| -> usize {
        match lens.map(|l| (l, &l.lens)) {
            None => kernel::direct_rows(sources, &kernel::Homography, maps, (y0, w), o, m),
            Some((source, Lens32::KannalaBrandt(lens))) => {
                let c = kernel::Projected::new(source, lens, interpolate);
                kernel::direct_rows(sources, &c, maps, (y0, w), o, m)
            }
            Some((source, Lens32::RadTan(lens))) => {
                let c = kernel::Projected::new(source, lens, interpolate);
                kernel::direct_rows(sources, &c, maps, (y0, w), o, m)
            }
        }
    };
    let n = if use_parallel(parallel, out.len()) {
        let block = ROWS_PER_TASK * w;
        out.as_mut_slice()
            .par_chunks_mut(block)
            .zip(valid.as_mut_slice().par_chunks_mut(block))
            .enumerate()
            .map(|(t, (o, m))| rows(t * ROWS_PER_TASK, o, m))
            .sum()
    } else {
        rows(0, out.as_mut_slice(), valid.as_mut_slice())
    };
    Ok(n)
}

/// The recursive average of the saccade mode (5.15): a window of the last `capacity`
/// warped frames kept as integer sums. [`RecursiveAverage::push`] warps one new frame,
/// adds it and subtracts the frame that leaves the window: one fused pass over the output
/// instead of `capacity` warps. Valid only while the view is fixed; after a saccade,
/// [`RecursiveAverage::clear`] and push the buffered frames again.
#[derive(Clone, Debug)]
pub struct RecursiveAverage {
    width: usize,
    height: usize,
    capacity: usize,
    /// `sum R | sum B << 16` per output pixel.
    sums_rb: Vec<u32>,
    /// `sum G | count << 16` per output pixel.
    sums_ga: Vec<u32>,
    /// The warped frames of the window, packed `R | G << 8 | B << 16 | covered << 24`
    /// (0 where not covered).
    warped: Vec<Vec<u32>>,
    /// Slot of the next frame to write (the oldest when full).
    next: usize,
    len: usize,
}

impl RecursiveAverage {
    /// An empty window of `capacity` frames of `width x height` output pixels; allocates
    /// all buffers now.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] on a zero size or a capacity outside
    /// `1..=MAX_FRAMES`.
    pub fn new(width: usize, height: usize, capacity: usize) -> Result<Self> {
        if capacity == 0 || capacity > MAX_FRAMES {
            return Err(Error::invalid(
                "capacity",
                format!("1 to {MAX_FRAMES} frames, got {capacity}"),
            ));
        }
        // Checks the size (zero or overflowing sizes are errors).
        let _ = Image::new(width, height, 0u8)?;
        let n = width * height;
        Ok(Self {
            width,
            height,
            capacity,
            sums_rb: vec![0; n],
            sums_ga: vec![0; n],
            warped: vec![vec![0; n]; capacity],
            next: 0,
            len: 0,
        })
    }

    /// Number of frames in the window.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the window is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The window's capacity (`N_avg`).
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Empties the window (sums to zero).
    pub fn clear(&mut self) {
        self.sums_rb.fill(0);
        self.sums_ga.fill(0);
        self.next = 0;
        self.len = 0;
    }

    /// Warps `source` by `map`, adds it to the window and, when the window is full, first
    /// subtracts the oldest frame (5.15); rows in parallel for outputs of at least
    /// [`crate::warp::PARALLEL_MIN_PIXELS`] pixels when `parallel`.
    ///
    /// # Errors
    /// None in practice (sizes are the window's own); kept for symmetry.
    pub fn push<S: WarpSource + ?Sized>(
        &mut self,
        source: &S,
        map: &PixelMap,
        parallel: Parallelism,
    ) -> Result<()> {
        self.push_with(source, map, None, parallel)
    }

    /// [`RecursiveAverage::push`] of a DISTORTED source frame sampled once through
    /// `lens`, as [`direct_into_distorted`] (`map` takes output pixels to pixels of the
    /// lens's pinhole virtual camera).
    ///
    /// # Errors
    /// [`Error::FrameSize`] when `source` is not of `lens`'s size.
    pub fn push_distorted<S: WarpSource + ?Sized>(
        &mut self,
        source: &S,
        map: &PixelMap,
        lens: &SourceLens,
        parallel: Parallelism,
    ) -> Result<()> {
        Error::check_size(
            "distorted source frame",
            lens.source_dimensions(),
            source.size(),
        )?;
        self.push_with(source, map, Some(lens), parallel)
    }

    fn push_with<S: WarpSource + ?Sized>(
        &mut self,
        source: &S,
        map: &PixelMap,
        lens: Option<&SourceLens>,
        parallel: Parallelism,
    ) -> Result<()> {
        let slot = self.next;
        let full = self.len == self.capacity;
        let w = self.width;
        let interpolate = lens
            .is_some_and(|l| kernel::interpolates(l, std::slice::from_ref(map), (w, self.height)));
        let warped = &mut self.warped[slot];
        // Per band of `kernel::KNOT` rows (the bands of the direct average's sweep):
        // subtract the leaving frame, warp the new one into its slot, add it.
        let band = kernel::KNOT * w;
        let rows = |b: usize, (rb, (ga, wp)): (&mut [u32], (&mut [u32], &mut [u32]))| {
            kernel::dispatch(
                #[inline(always)]
                || {
                    if full {
                        for ((rb, ga), &p) in rb.iter_mut().zip(ga.iter_mut()).zip(wp.iter()) {
                            *rb -= p & 0x00FF_00FF;
                            *ga -= (p >> 8) & 0x00FF_00FF;
                        }
                    }
                },
            );
            let y0 = b * kernel::KNOT;
            match lens.map(|l| (l, &l.lens)) {
                None => kernel::warp_rows_packed(source, &kernel::Homography, map, (y0, w), wp),
                Some((source_lens, Lens32::KannalaBrandt(lens))) => {
                    let c = kernel::Projected::new(source_lens, lens, interpolate);
                    kernel::warp_rows_packed(source, &c, map, (y0, w), wp)
                }
                Some((source_lens, Lens32::RadTan(lens))) => {
                    let c = kernel::Projected::new(source_lens, lens, interpolate);
                    kernel::warp_rows_packed(source, &c, map, (y0, w), wp)
                }
            };
            kernel::dispatch(
                #[inline(always)]
                || {
                    for ((rb, ga), &p) in rb.iter_mut().zip(ga.iter_mut()).zip(wp.iter()) {
                        *rb += p & 0x00FF_00FF;
                        *ga += (p >> 8) & 0x00FF_00FF;
                    }
                },
            );
        };
        if use_parallel(parallel, w * self.height) {
            self.sums_rb
                .par_chunks_mut(band)
                .zip(
                    self.sums_ga
                        .par_chunks_mut(band)
                        .zip(warped.par_chunks_mut(band)),
                )
                .enumerate()
                .for_each(|(b, r)| rows(b, r));
        } else {
            self.sums_rb
                .chunks_mut(band)
                .zip(self.sums_ga.chunks_mut(band).zip(warped.chunks_mut(band)))
                .enumerate()
                .for_each(|(b, r)| rows(b, r));
        }
        self.next = (slot + 1) % self.capacity;
        if !full {
            self.len += 1;
        }
        Ok(())
    }

    /// The current average into `out` and the valid mask into `valid` (resized to the
    /// window's size if needed); returns the number of valid pixels.
    pub fn render_into(&self, out: &mut RgbImage, valid: &mut Image<u8>) -> usize {
        ensure_size(out, self.width, self.height, [0; 3]);
        ensure_size(valid, self.width, self.height, 0);
        let total = self.len as u32;
        if total == 0 {
            out.as_mut_slice().fill([0; 3]);
            valid.as_mut_slice().fill(0);
            return 0;
        }
        kernel::dispatch(
            #[inline(always)]
            || {
                let mut nvalid = 0;
                for (((o, m), rb), ga) in out
                    .as_mut_slice()
                    .chunks_mut(CHUNK)
                    .zip(valid.as_mut_slice().chunks_mut(CHUNK))
                    .zip(self.sums_rb.chunks(CHUNK))
                    .zip(self.sums_ga.chunks(CHUNK))
                {
                    nvalid += kernel::write_means(rb, ga, total, o, m);
                }
                nvalid
            },
        )
    }
}
