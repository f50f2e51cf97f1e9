//! The candle backend seen from hire: the device for a [`hire_core::Device`], and candle errors
//! as one-line [`hire_core::Error::Backend`] errors ([`HireResultExt`]).

/// The candle device for a hire device.
///
/// `Cuda` works only when candle was built with its `cuda` feature; otherwise the error says so.
pub fn device(d: hire_core::Device) -> hire_core::Result<candle_core::Device> {
    match d {
        hire_core::Device::Cpu => Ok(candle_core::Device::Cpu),
        hire_core::Device::Cuda(i) => candle_core::Device::new_cuda(i)
            .map_err(|e| hire_core::Error::Backend(format!("cannot open CUDA device {i}: {}", one_line(&e)))),
    }
}

/// Convert a candle error into hire's one-line backend error.
pub fn candle_error(e: candle_core::Error) -> hire_core::Error {
    hire_core::Error::Backend(format!("candle: {}", one_line(&e)))
}

/// First line of an error's display (candle errors may carry a multi-line backtrace).
fn one_line(e: &impl std::fmt::Display) -> String {
    e.to_string().lines().next().unwrap_or_default().trim().to_string()
}

/// `.hire()` on candle results: `tensor_op().hire()?` inside functions returning `hire_core::Result`.
pub trait HireResultExt<T> {
    fn hire(self) -> hire_core::Result<T>;
}

impl<T> HireResultExt<T> for candle_core::Result<T> {
    fn hire(self) -> hire_core::Result<T> {
        self.map_err(candle_error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candle_errors_become_one_line_backend_errors() {
        let t = candle_core::Tensor::zeros((2, 3), candle_core::DType::F32, &candle_core::Device::Cpu).unwrap();
        let e = t.reshape((4, 4)).hire().unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, hire_core::Error::Backend(_)));
        assert!(msg.starts_with("candle: "), "{msg}");
        assert!(!msg.contains('\n'), "{msg}");
        assert!(device(hire_core::Device::Cpu).unwrap().is_cpu());
    }
}
