//! Observation and action spaces, and compact observation buffers.

use serde::{Deserialize, Serialize};

/// Element type of observations. Images stay `u8` until a network needs floats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ObsDtype {
    U8,
    F32,
}

/// The space of one observation.
///
/// Images are stored channels-last, `shape = [H, W, C]`, row-major; vectors have `shape = [D]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObsSpace {
    pub shape: Vec<usize>,
    pub dtype: ObsDtype,
    /// Largest value an element can take (255 for pixels, 10 for MiniGrid symbols).
    pub high: f32,
}

impl ObsSpace {
    /// An `H x W x C` u8 image space.
    pub fn image(h: usize, w: usize, c: usize, high: f32) -> Self {
        Self { shape: vec![h, w, c], dtype: ObsDtype::U8, high }
    }
    /// A `D`-dimensional f32 vector space.
    pub fn vector(d: usize) -> Self {
        Self { shape: vec![d], dtype: ObsDtype::F32, high: f32::INFINITY }
    }
    /// Number of scalars in one observation.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
    /// True for a zero-sized space.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Is this an image (3 dimensions)?
    pub fn is_image(&self) -> bool {
        self.shape.len() == 3
    }
}

/// A discrete action space with `n` actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActionSpace {
    pub n: usize,
}

/// A borrowed batch of observations, `len = count * space.len()`.
#[derive(Debug, Clone, Copy)]
pub enum ObsRef<'a> {
    U8(&'a [u8]),
    F32(&'a [f32]),
}

impl<'a> ObsRef<'a> {
    /// Number of scalars.
    pub fn len(&self) -> usize {
        match self {
            ObsRef::U8(v) => v.len(),
            ObsRef::F32(v) => v.len(),
        }
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Sub-range `[start, end)` of scalars.
    pub fn slice(&self, start: usize, end: usize) -> ObsRef<'a> {
        match self {
            ObsRef::U8(v) => ObsRef::U8(&v[start..end]),
            ObsRef::F32(v) => ObsRef::F32(&v[start..end]),
        }
    }
    /// Element `i` as f32.
    pub fn get_f32(&self, i: usize) -> f32 {
        match self {
            ObsRef::U8(v) => v[i] as f32,
            ObsRef::F32(v) => v[i],
        }
    }
    /// Copy into f32 (`out.len() == self.len()`), multiplying by `scale`.
    pub fn to_f32_into(&self, out: &mut [f32], scale: f32) {
        match self {
            ObsRef::U8(v) => out.iter_mut().zip(v.iter()).for_each(|(o, &x)| *o = x as f32 * scale),
            ObsRef::F32(v) => out.iter_mut().zip(v.iter()).for_each(|(o, &x)| *o = x * scale),
        }
    }
    /// Owned copy.
    pub fn to_owned(&self) -> ObsData {
        match self {
            ObsRef::U8(v) => ObsData::U8(v.to_vec()),
            ObsRef::F32(v) => ObsData::F32(v.to_vec()),
        }
    }
}

/// An owned batch of observations.
#[derive(Debug, Clone, PartialEq)]
pub enum ObsData {
    U8(Vec<u8>),
    F32(Vec<f32>),
}

impl ObsData {
    /// Zeroed buffer of `len` scalars of the space's dtype.
    pub fn zeros(dtype: ObsDtype, len: usize) -> Self {
        match dtype {
            ObsDtype::U8 => ObsData::U8(vec![0; len]),
            ObsDtype::F32 => ObsData::F32(vec![0.0; len]),
        }
    }
    /// Borrow.
    pub fn as_ref(&self) -> ObsRef<'_> {
        match self {
            ObsData::U8(v) => ObsRef::U8(v),
            ObsData::F32(v) => ObsRef::F32(v),
        }
    }
    /// Number of scalars.
    pub fn len(&self) -> usize {
        self.as_ref().len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Overwrite `[start, start + src.len())` with `src` (dtypes must match).
    pub fn write_at(&mut self, start: usize, src: ObsRef<'_>) {
        match (self, src) {
            (ObsData::U8(d), ObsRef::U8(s)) => d[start..start + s.len()].copy_from_slice(s),
            (ObsData::F32(d), ObsRef::F32(s)) => d[start..start + s.len()].copy_from_slice(s),
            (ObsData::F32(d), ObsRef::U8(s)) => {
                d[start..start + s.len()].iter_mut().zip(s).for_each(|(o, &x)| *o = x as f32)
            }
            // An env whose space says u8 should not send floats; round and saturate rather than panic.
            (ObsData::U8(d), ObsRef::F32(s)) => {
                d[start..start + s.len()].iter_mut().zip(s).for_each(|(o, &x)| *o = x.round().clamp(0.0, 255.0) as u8)
            }
        }
    }
}
