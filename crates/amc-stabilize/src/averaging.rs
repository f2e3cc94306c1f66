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

use embodied_core::image::{Image, RgbImage};
use rayon::prelude::*;

use crate::warp::{
    PixelMap, WarpSource, accumulate_chunk, ensure_size, lanes, use_parallel, warp_rgb_into,
};
use crate::{Error, Result};

/// At most this many frames are averaged (sums of 16-bit lanes).
pub const MAX_FRAMES: usize = 256;

/// `ceil(2^32 / n)` for `n` in `1..=MAX_FRAMES` (index 0 unused): `(x * m) >> 32` is
/// `x / n` exactly for `x < 2^16` (the error term stays below `1 / n`).
fn reciprocals() -> [u64; MAX_FRAMES + 1] {
    let mut r = [0u64; MAX_FRAMES + 1];
    for (n, m) in r.iter_mut().enumerate().skip(1) {
        *m = (1u64 << 32).div_ceil(n as u64);
    }
    r
}

/// `round(sum / n)` per lane through the reciprocal table (black for `n = 0`).
#[inline(always)]
fn mean_fast(sum: u64, n: u32, recip: &[u64; MAX_FRAMES + 1]) -> [u8; 3] {
    if n == 0 {
        return [0; 3];
    }
    let m = recip[(n as usize).min(MAX_FRAMES)];
    let half = u64::from(n / 2);
    lanes(sum).map(|s| (((u64::from(s) + half) * m) >> 32).min(255) as u8)
}

#[inline(always)]
fn mean_of(sum: [u32; 3], n: u32) -> [u8; 3] {
    if n == 0 {
        [0; 3]
    } else {
        // Round half up; a mean of bytes is at most 255.
        sum.map(|s| ((s + n / 2) / n).min(255) as u8)
    }
}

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
    parallel: bool,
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
    let total = sources.len() as u32;
    let w = out.width();
    // Rows in chunks of CHUNK pixels: per chunk, each source frame in turn (sequential
    // reads of the map and the sums; no per-pixel loop over frames).
    const CHUNK: usize = 128;
    let recip = reciprocals();
    let recip = &recip;
    let row = |y: usize, o: &mut [[u8; 3]], m: &mut [u8]| -> usize {
        let mut nvalid = 0;
        let mut sums = [0u64; CHUNK];
        let mut counts = [0u32; CHUNK];
        for (ci, (oc, mc)) in o.chunks_mut(CHUNK).zip(m.chunks_mut(CHUNK)).enumerate() {
            let len = oc.len();
            let x0 = ci * CHUNK;
            sums[..len].fill(0);
            counts[..len].fill(0);
            for (s, map) in sources.iter().zip(maps) {
                accumulate_chunk(s, map, y, x0, &mut sums[..len], &mut counts[..len]);
            }
            for (((op, mp), &sum), &cnt) in oc.iter_mut().zip(mc.iter_mut()).zip(&sums).zip(&counts)
            {
                *op = mean_fast(sum, cnt, recip);
                let ok = cnt == total;
                *mp = u8::from(ok);
                nvalid += usize::from(ok);
            }
        }
        nvalid
    };
    let n = if use_parallel(parallel, out.len()) {
        out.as_mut_slice()
            .par_chunks_mut(w)
            .zip(valid.as_mut_slice().par_chunks_mut(w))
            .enumerate()
            .map(|(y, (o, m))| row(y, o, m))
            .sum()
    } else {
        out.as_mut_slice()
            .chunks_mut(w)
            .zip(valid.as_mut_slice().chunks_mut(w))
            .enumerate()
            .map(|(y, (o, m))| row(y, o, m))
            .sum()
    };
    Ok(n)
}

/// The recursive average of the saccade mode (5.15): a window of the last `capacity`
/// warped frames kept as integer sums. [`RecursiveAverage::push`] warps one new frame,
/// adds it and subtracts the frame that leaves the window: two passes over the output
/// instead of `capacity` warps. Valid only while the view is fixed; after a saccade,
/// [`RecursiveAverage::clear`] and push the buffered frames again.
#[derive(Clone, Debug)]
pub struct RecursiveAverage {
    width: usize,
    height: usize,
    capacity: usize,
    sums: Vec<[u32; 3]>,
    counts: Vec<u32>,
    warped: Vec<RgbImage>,
    covered: Vec<Image<u8>>,
    /// Slot of the next frame to write (the oldest when full).
    next: usize,
    len: usize,
}

impl RecursiveAverage {
    /// An empty window of `capacity` frames of `width x height` output pixels; allocates
    /// all buffers now.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] on a zero capacity or size.
    pub fn new(width: usize, height: usize, capacity: usize) -> Result<Self> {
        if capacity == 0 {
            return Err(Error::invalid("capacity", "at least one frame"));
        }
        let blank = RgbImage::new(width, height, [0; 3])?;
        let mask = Image::new(width, height, 0u8)?;
        let n = width * height;
        Ok(Self {
            width,
            height,
            capacity,
            sums: vec![[0; 3]; n],
            counts: vec![0; n],
            warped: vec![blank; capacity],
            covered: vec![mask; capacity],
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
        self.sums.fill([0; 3]);
        self.counts.fill(0);
        self.next = 0;
        self.len = 0;
    }

    /// Warps `source` by `map`, adds it to the window and, when the window is full, first
    /// subtracts the oldest frame (5.15).
    ///
    /// # Errors
    /// None in practice (sizes are the window's own); kept for symmetry.
    pub fn push<S: WarpSource + ?Sized>(
        &mut self,
        source: &S,
        map: &PixelMap,
        parallel: bool,
    ) -> Result<()> {
        let slot = self.next;
        let full = self.len == self.capacity;
        let (warped, covered) = (&mut self.warped[slot], &mut self.covered[slot]);
        if full {
            for (((s, c), p), &m) in self
                .sums
                .iter_mut()
                .zip(self.counts.iter_mut())
                .zip(warped.as_slice())
                .zip(covered.as_slice())
            {
                if m != 0 {
                    s[0] -= u32::from(p[0]);
                    s[1] -= u32::from(p[1]);
                    s[2] -= u32::from(p[2]);
                    *c -= 1;
                }
            }
        }
        warp_rgb_into(source, map, warped, covered, parallel)?;
        for (((s, c), p), &m) in self
            .sums
            .iter_mut()
            .zip(self.counts.iter_mut())
            .zip(warped.as_slice())
            .zip(covered.as_slice())
        {
            if m != 0 {
                s[0] += u32::from(p[0]);
                s[1] += u32::from(p[1]);
                s[2] += u32::from(p[2]);
                *c += 1;
            }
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
        let mut nvalid = 0;
        for (((o, m), &s), &c) in out
            .as_mut_slice()
            .iter_mut()
            .zip(valid.as_mut_slice())
            .zip(&self.sums)
            .zip(&self.counts)
        {
            *o = mean_of(s, c);
            let ok = total > 0 && c == total;
            *m = u8::from(ok);
            nvalid += usize::from(ok);
        }
        nvalid
    }
}
