//! Observations into network input tensors.

use candle_core::{Device, Tensor};

use crate::backend::HireResultExt;
use hire_core::{Error, ObsRef, ObsSpace, Result};

/// A batch of `batch` observations as an f32 tensor `(batch, *space.shape)` (NHWC for images),
/// each element multiplied by `scale` (e.g. `1/255` for pixels, `1` for MiniGrid symbols).
///
/// u8 observations are converted to f32 once, here; nothing upstream of the network holds floats.
pub fn obs_to_tensor(obs: ObsRef<'_>, batch: usize, space: &ObsSpace, scale: f32, device: &Device) -> Result<Tensor> {
    let len = space.len();
    if obs.len() != batch * len {
        return Err(Error::Invalid(format!(
            "{batch} observations of shape {:?} need {} values, got {}",
            space.shape,
            batch * len,
            obs.len()
        )));
    }
    let mut data = vec![0f32; obs.len()];
    obs.to_f32_into(&mut data, scale);
    let mut dims = Vec::with_capacity(space.shape.len() + 1);
    dims.push(batch);
    dims.extend_from_slice(&space.shape);
    Tensor::from_vec(data, dims, device).hire()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn u8_images_become_scaled_nhwc_floats() {
        let space = ObsSpace::image(2, 1, 3, 255.0);
        let raw: Vec<u8> = (0..12).map(|i| i * 20).collect();
        let t = obs_to_tensor(ObsRef::U8(&raw), 2, &space, 0.5, &Device::Cpu).unwrap();
        assert_eq!(t.dims(), &[2, 2, 1, 3]);
        let v = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(v[5], 50.0);
        let e = obs_to_tensor(ObsRef::U8(&raw), 3, &space, 1.0, &Device::Cpu).unwrap_err();
        assert!(e.to_string().contains("need 18 values"), "{e}");
    }
}
