//! Times the pieces of the MiniGrid encoder's forward and backward (for optimisation work).
//! `RAYON_NUM_THREADS=1 cargo run --release -p hire-nn --example profile_minigrid`
use std::time::Instant;

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use hire_nn::{Builder, Init};
use rand::SeedableRng;

fn time<T>(name: &str, reps: usize, mut f: impl FnMut() -> T) -> T {
    let mut out = f();
    let t = Instant::now();
    for _ in 0..reps {
        out = f();
    }
    println!("{name:40} {:8.3} ms", t.elapsed().as_secs_f64() * 1e3 / reps as f64);
    out
}

fn main() {
    let dev = Device::Cpu;
    let vm = VarMap::new();
    let mut rng = rand::rngs::StdRng::seed_from_u64(0);
    let mut b = Builder::new(&vm, &dev, &mut rng);
    let c1 = b.conv2d("c1", 3, 16, 2, 1, 0, Init::relu()).unwrap();
    let c2 = b.conv2d("c2", 16, 32, 2, 1, 0, Init::relu()).unwrap();
    let c3 = b.conv2d("c3", 32, 64, 2, 1, 0, Init::relu()).unwrap();
    let fc = b.linear("fc", 1024, 512, Init::relu()).unwrap();
    let n = 1024;
    let x = Tensor::ones((n, 7, 7, 3), candle_core::DType::F32, &dev).unwrap();
    let h1 = time("conv1 nhwc", 5, || c1.forward_nhwc(&x).unwrap().relu().unwrap());
    let h2 = time("conv2 nhwc", 5, || c2.forward_nhwc(&h1).unwrap().relu().unwrap());
    let h3 = time("conv3 nhwc", 5, || c3.forward_nhwc(&h2).unwrap().relu().unwrap());
    let f = h3.flatten_from(1).unwrap();
    let _ = time("fc", 5, || candle_core::Module::forward(&fc, &f).unwrap());
    let a: Vec<Tensor> = (0..4).map(|i| h2.narrow(1, i / 2, 4).unwrap().narrow(2, i % 2, 4).unwrap()).collect();
    let _ = time("cat 4 narrows (conv3 patches)", 5, || Tensor::cat(&a, 3).unwrap());
    let ac: Vec<Tensor> = a.iter().map(|t| t.contiguous().unwrap()).collect();
    let _ = time("narrow.contiguous x4", 5, || a.iter().map(|t| t.contiguous().unwrap()).collect::<Vec<_>>());
    let _ = time("cat 4 contiguous", 5, || Tensor::cat(&ac, 3).unwrap());
    let cols = Tensor::cat(&ac, 3).unwrap().reshape((n * 16, 128)).unwrap();
    let w = Tensor::ones((128, 64), candle_core::DType::F32, &dev).unwrap();
    let _ = time("matmul (16k x 128) x (128 x 64)", 5, || cols.matmul(&w).unwrap());
    let total = time("full fwd+bwd", 3, || {
        let y = c1.forward_nhwc(&x).unwrap().relu().unwrap();
        let y = c2.forward_nhwc(&y).unwrap().relu().unwrap();
        let y = c3.forward_nhwc(&y).unwrap().relu().unwrap();
        let y = candle_core::Module::forward(&fc, &y.flatten_from(1).unwrap()).unwrap().relu().unwrap();
        y.sum_all().unwrap().backward().unwrap()
    });
    drop(total);
    let fwd = || {
        let y = c1.forward_nhwc(&x).unwrap().relu().unwrap();
        let y = c2.forward_nhwc(&y).unwrap().relu().unwrap();
        let y = c3.forward_nhwc(&y).unwrap().relu().unwrap();
        candle_core::Module::forward(&fc, &y.flatten_from(1).unwrap()).unwrap().relu().unwrap().sum_all().unwrap()
    };
    let _ = time("full fwd only", 3, fwd);
    let l = fwd();
    let _ = time("backward only", 3, || l.backward().unwrap());
    let big = Tensor::ones((1024, 1024), candle_core::DType::F32, &dev).unwrap();
    let _ = time("relu 1024x1024", 5, || big.relu().unwrap());
    let g = Tensor::ones((1024, 512), candle_core::DType::F32, &dev).unwrap();
    let _ = time("fc grad-w matmul g^T x", 5, || g.t().unwrap().matmul(&f).unwrap());
    let _ = time("fc grad-x matmul g w", 5, || g.matmul(fc.weight()).unwrap());
    let bias = Tensor::ones(512, candle_core::DType::F32, &dev).unwrap();
    let _ = time("broadcast_add bias", 5, || g.broadcast_add(&bias).unwrap());
    let _ = time("sum(0) 1024x512", 5, || g.sum(0).unwrap());
}
