//! Per preset network: one PPO-shaped update (forward, backward, global-norm clip, Adam) on a full
//! minibatch, and one batched inference over the preset's envs.
//!
//! Run single-threaded, as the CI machines should: `RAYON_NUM_THREADS=1 cargo bench -p hire-nn`.
//! (hire-ppo's bench times the real PPO loss on the MiniGrid agent.)

use candle_core::{D, Device, Module, Tensor};
use candle_nn::VarMap;
use criterion::{Criterion, criterion_group, criterion_main};
use hire_nn::encoder::{ConvImpl, EncoderOptions};
use hire_nn::{Adam, AdamConfig, Builder, Encoder, EncoderKind, Init, Linear};
use rand::SeedableRng;
use rand::rngs::StdRng;

struct Net {
    enc: Encoder,
    pi: Linear,
    v: Linear,
    opt: Adam,
}

fn net(kind: EncoderKind, shape: &[usize], imp: ConvImpl) -> Net {
    let vm = VarMap::new();
    let mut rng = StdRng::seed_from_u64(0);
    let mut b = Builder::new(&vm, &Device::Cpu, &mut rng);
    let enc = Encoder::new(&mut b.pp("encoder"), shape, EncoderOptions::new(kind).conv_impl(imp)).unwrap();
    let pi = b.linear("policy", enc.latent(), 7, Init::Orthogonal { gain: 0.01 }).unwrap();
    let v = b.linear("value", enc.latent(), 1, Init::Orthogonal { gain: 1.0 }).unwrap();
    let opt = Adam::new(&vm, AdamConfig { lr: 2.5e-4, eps: 1e-5, ..Default::default() }).unwrap();
    Net { enc, pi, v, opt }
}

fn batch(shape: &[usize], n: usize) -> Tensor {
    let len: usize = shape.iter().product();
    let data: Vec<f32> = (0..n * len).map(|i| ((i * 7919) % 11) as f32 / 11.0).collect();
    let mut dims = vec![n];
    dims.extend_from_slice(shape);
    Tensor::from_vec(data, dims, &Device::Cpu).unwrap()
}

/// A PPO-shaped loss: log-softmax + gather, ratio, clipped surrogate, entropy, value MSE.
fn update(net: &mut Net, x: &Tensor, actions: &Tensor, adv: &Tensor) {
    let h = net.enc.forward(x).unwrap();
    let logp = candle_nn::ops::log_softmax(&net.pi.forward(&h).unwrap(), D::Minus1).unwrap();
    let lp = logp.gather(actions, 1).unwrap().squeeze(1).unwrap();
    let ratio = lp.exp().unwrap();
    let pg = (ratio.broadcast_mul(adv).unwrap().minimum(&ratio.clamp(0.9, 1.1).unwrap().broadcast_mul(adv).unwrap()))
        .unwrap()
        .mean_all()
        .unwrap()
        .neg()
        .unwrap();
    let ent = (logp.exp().unwrap() * &logp).unwrap().sum(1).unwrap().mean_all().unwrap().neg().unwrap();
    let v = net.v.forward(&h).unwrap().squeeze(1).unwrap();
    let vl = (v - adv).unwrap().sqr().unwrap().mean_all().unwrap();
    let loss = ((pg - (ent * 0.01).unwrap()).unwrap() + (vl * 0.5).unwrap()).unwrap();
    net.opt.backward_step(&loss, Some(0.5)).unwrap();
}

fn bench(c: &mut Criterion) {
    // (kind, obs shape, minibatch of its preset, envs of its preset, conv impl)
    let cases: [(EncoderKind, &[usize], usize, usize, ConvImpl, &str); 7] = [
        (EncoderKind::Minigrid, &[7, 7, 3], 1024, 256, ConvImpl::Im2col, "minigrid"),
        (EncoderKind::Minigrid, &[7, 7, 3], 1024, 256, ConvImpl::Candle, "minigrid-candleconv"),
        (EncoderKind::Espeholt, &[7, 7, 3], 1024, 256, ConvImpl::Im2col, "espeholt"),
        (EncoderKind::Mlp, &[147], 1024, 256, ConvImpl::Im2col, "mlp"),
        (EncoderKind::Nature, &[84, 84, 4], 256, 8, ConvImpl::Candle, "nature"),
        (EncoderKind::Mnih, &[64, 64, 3], 256, 64, ConvImpl::Candle, "mnih"),
        (EncoderKind::Impala, &[64, 64, 3], 256, 64, ConvImpl::Candle, "impala"),
    ];
    let filter = std::env::var("HIRE_BENCH_NETS").ok();
    for (kind, shape, mb, envs, imp, name) in cases {
        if filter.as_deref().is_some_and(|f| !f.split(',').any(|x| x == name)) {
            continue;
        }
        let mut n = net(kind, shape, imp);
        let x = batch(shape, mb);
        let actions = Tensor::from_vec((0..mb as u32).map(|i| i % 7).collect(), (mb, 1), &Device::Cpu).unwrap();
        let adv = Tensor::from_vec((0..mb).map(|i| (i % 5) as f32 - 2.0).collect(), mb, &Device::Cpu).unwrap();
        let mut g = c.benchmark_group(name);
        g.sample_size(10);
        g.bench_function(format!("update_{mb}"), |b| b.iter(|| update(&mut n, &x, &actions, &adv)));
        let xi = batch(shape, envs);
        g.bench_function(format!("inference_{envs}"), |b| {
            b.iter(|| {
                let h = n.enc.forward(&xi).unwrap();
                (n.pi.forward(&h).unwrap(), n.v.forward(&h).unwrap())
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
