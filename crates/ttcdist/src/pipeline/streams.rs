//! Fixed-capacity sample streams and their interpolation onto the window's grid.

use std::collections::VecDeque;

/// A fixed-capacity FIFO (no allocation once full).
#[derive(Debug, Clone)]
pub(super) struct Ring<T> {
    pub(super) buf: VecDeque<T>,
    cap: usize,
}

impl<T: Copy> Ring<T> {
    pub(super) fn new(cap: usize) -> Self {
        Self {
            buf: VecDeque::with_capacity(cap),
            cap,
        }
    }
    pub(super) fn push(&mut self, v: T) {
        if self.buf.len() == self.cap {
            self.buf.pop_front();
        }
        self.buf.push_back(v);
    }
    pub(super) fn len(&self) -> usize {
        self.buf.len()
    }
    pub(super) fn back(&self) -> Option<&T> {
        self.buf.back()
    }
    pub(super) fn is_full(&self) -> bool {
        self.buf.len() == self.cap
    }
}

/// Linear interpolation of a stamped 3-vector stream at `t` (held outside its range).
pub(super) fn interp3(ring: &Ring<(f64, [f64; 3])>, t: f64) -> Option<[f64; 3]> {
    let n = ring.len();
    if n == 0 {
        return None;
    }
    let b = &ring.buf;
    if t >= b[n - 1].0 {
        return Some(b[n - 1].1);
    }
    if t <= b[0].0 {
        return Some(b[0].1);
    }
    let mut i = n - 1;
    while i > 0 && b[i - 1].0 > t {
        i -= 1;
    }
    let (t0, v0) = b[i - 1];
    let (t1, v1) = b[i];
    let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
    Some([
        v0[0] + w * (v1[0] - v0[0]),
        v0[1] + w * (v1[1] - v0[1]),
        v0[2] + w * (v1[2] - v0[2]),
    ])
}

/// Zero-order hold: the latest value stamped at or before `t` (zero before the first).
pub(super) fn hold3(ring: &Ring<(f64, [f64; 3])>, t: f64) -> [f64; 3] {
    ring.buf
        .iter()
        .rev()
        .find(|(ts, _)| *ts <= t)
        .map_or([0.0; 3], |(_, v)| *v)
}
