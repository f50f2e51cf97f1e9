//! Observation encoders: NHWC f32 `(B, H, W, C)` (or `(B, D)` vectors) in, `(B, latent)` out.
//!
//! | kind | network | used for |
//! |---|---|---|
//! | `minigrid` | conv 2x2 16, 32, 64 (ReLU) -> flatten -> Linear latent (512) -> ReLU | the authors' MiniGrid runs (policy and every module) |
//! | `espeholt` | 4 x [conv 3x3 s2 p1, 32, ELU] -> flatten -> Linear latent -> ReLU | the rewards library's "espeholt" (peer benchmark) |
//! | `mnih` | conv 32 8/4, 64 4/2, 64 3/1 (ReLU) -> Linear latent -> ReLU | the rewards library's default for 64x64 / 84x84 frames |
//! | `impala` | IMPALA ResNet [16, 32, 32] (conv 'same', maxpool 3/2, 2 res blocks) -> ReLU -> Linear 256 -> ReLU | Procgen policy |
//! | `nature` | Nature CNN (as `mnih`, latent 512) | Atari policy (4 x 84 x 84) |
//! | `mlp` | Linear 256 -> ReLU -> Linear latent | vector observations |
//!
//! Flattening is always in NHWC order (a fixed permutation of torch's NCHW order, which only
//! relabels the first Linear's inputs). Convolutions run either as im2col + matmul in NHWC
//! ([`ConvImpl::Im2col`], matmul-only backward) or as candle's conv2d in NCHW
//! ([`ConvImpl::Candle`]); both give the same outputs for the same weights.
//!
//! On CPU in f32 every encoder trains through [`Encoder::forward_tape`] and acts through
//! [`Encoder::infer`], the written-out passes of [`crate::tape`]: a chain of layers for the plain
//! stacks, a small node graph for IMPALA. They are several times faster than candle's graph (a
//! Nature-CNN PPO update of 256 frames went from 1.8 s to 0.2 s, an IMPALA one of 512 from 41 s
//! to 2.8 s). [`Encoder::forward`] stays candle's graph: the oracle, and the path on other
//! devices.

use std::sync::Arc;

use candle_core::{Module, Result as CResult, Tensor};
use serde::{Deserialize, Serialize};

use crate::init::Init;
use crate::layers::{Builder, Conv2d, Linear};
use crate::tape::graph::Graph;
use crate::tape::{self, Act, Pool, Tape};
use hire_core::{Error, ObsSpace, Result};

/// Which encoder network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EncoderKind {
    Minigrid,
    Espeholt,
    Mnih,
    Impala,
    Nature,
    Mlp,
}

/// A configured encoder: `auto` (picked from the observation space by the caller's rule, e.g.
/// [`EncoderKind::for_policy`] or [`EncoderKind::for_rewards`]) or a named kind.
///
/// In TOML and JSON a string: `auto` or an encoder name ([`EncoderKind::name`]), in any case;
/// written back in lower case. Any other string is a one-line error naming the valid values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum EncoderChoice {
    #[default]
    Auto,
    /// This encoder, whatever the space.
    Kind(EncoderKind),
}

impl EncoderChoice {
    /// The name used in configs (`auto`, `minigrid`, `espeholt`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            EncoderChoice::Auto => "auto",
            EncoderChoice::Kind(k) => k.name(),
        }
    }

    /// The named kind, or `auto`'s.
    pub fn or_auto(self, auto: EncoderKind) -> EncoderKind {
        match self {
            EncoderChoice::Auto => auto,
            EncoderChoice::Kind(k) => k,
        }
    }

    /// `auto` or an encoder name, ignoring case; the error message names the valid values.
    pub fn parse(s: &str) -> std::result::Result<Self, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(EncoderChoice::Auto);
        }
        match EncoderKind::ALL.into_iter().find(|k| k.name().eq_ignore_ascii_case(s)) {
            Some(k) => Ok(EncoderChoice::Kind(k)),
            None => Err(format!(
                "`auto` or an encoder name ({}) expected, got `{s}`",
                EncoderKind::ALL.map(|k| k.name()).join(", ")
            )),
        }
    }
}

impl std::fmt::Display for EncoderChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for EncoderChoice {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        EncoderChoice::parse(s).map_err(Error::Config)
    }
}

impl From<EncoderKind> for EncoderChoice {
    fn from(k: EncoderKind) -> Self {
        EncoderChoice::Kind(k)
    }
}

impl Serialize for EncoderChoice {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for EncoderChoice {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        EncoderChoice::parse(&s).map_err(serde::de::Error::custom)
    }
}

impl EncoderKind {
    /// All kinds, for listings and benches.
    pub const ALL: [EncoderKind; 6] = [
        EncoderKind::Minigrid,
        EncoderKind::Espeholt,
        EncoderKind::Mnih,
        EncoderKind::Impala,
        EncoderKind::Nature,
        EncoderKind::Mlp,
    ];

    /// Lower-case name (as in configs).
    pub fn name(self) -> &'static str {
        match self {
            EncoderKind::Minigrid => "minigrid",
            EncoderKind::Espeholt => "espeholt",
            EncoderKind::Mnih => "mnih",
            EncoderKind::Impala => "impala",
            EncoderKind::Nature => "nature",
            EncoderKind::Mlp => "mlp",
        }
    }

    /// Parse a lower-case name.
    pub fn from_name(s: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|k| k.name().eq_ignore_ascii_case(s)).ok_or_else(|| {
            let names: Vec<&str> = Self::ALL.iter().map(|k| k.name()).collect();
            Error::Config(format!("unknown encoder `{s}`; expected one of {}", names.join(", ")))
        })
    }

    /// The policy encoder for an observation space: MiniGrid for small (<= 16 x 16) images,
    /// IMPALA for 64 x 64 frames, Nature for 84 x 84, `mnih` for other images, MLP for vectors.
    pub fn for_policy(space: &ObsSpace) -> Self {
        match space.shape.as_slice() {
            [h, w, _] if *h <= 16 && *w <= 16 => EncoderKind::Minigrid,
            [64, 64, _] => EncoderKind::Impala,
            [84, 84, _] => EncoderKind::Nature,
            [_, _, _] => EncoderKind::Mnih,
            _ => EncoderKind::Mlp,
        }
    }

    /// The intrinsic-reward modules' encoder for a space: MiniGrid for small images (the authors'
    /// MiniGrid runs), `mnih` for frames (the library's default), MLP for vectors.
    pub fn for_rewards(space: &ObsSpace) -> Self {
        match space.shape.as_slice() {
            [h, w, _] if *h <= 16 && *w <= 16 => EncoderKind::Minigrid,
            [_, _, _] => EncoderKind::Mnih,
            _ => EncoderKind::Mlp,
        }
    }

    /// The latent size the network is defined with (512 MiniGrid/Nature, 256 IMPALA, 128 otherwise).
    pub fn default_latent(self) -> usize {
        match self {
            EncoderKind::Minigrid | EncoderKind::Nature => 512,
            EncoderKind::Impala => 256,
            EncoderKind::Espeholt | EncoderKind::Mnih | EncoderKind::Mlp => 128,
        }
    }

    /// Default convolution implementation: im2col (which the fast [`crate::tape`] path runs
    /// on CPU) for the plain conv stacks; candle's conv2d for IMPALA, whose pooling and residual
    /// blocks only exist in NCHW.
    pub fn default_conv_impl(self) -> ConvImpl {
        match self {
            EncoderKind::Minigrid | EncoderKind::Espeholt | EncoderKind::Mlp => ConvImpl::Im2col,
            EncoderKind::Mnih | EncoderKind::Nature => ConvImpl::Im2col,
            EncoderKind::Impala => ConvImpl::Candle,
        }
    }
}

impl std::fmt::Display for EncoderKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How convolutions are computed (same weights and results either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ConvImpl {
    /// narrow/cat patches + matmul in NHWC (backward is matmul-only).
    Im2col,
    /// candle's conv2d in NCHW.
    Candle,
}

/// Options for [`Encoder::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderOptions {
    pub kind: EncoderKind,
    /// Output size.
    pub latent: usize,
    /// Init of every conv layer.
    pub init: Init,
    /// Init of the linear layers (`fc`, and the MLP's `fc0`): `init` too unless set apart with
    /// the `linear_init` method.
    pub linear_init: Init,
    pub conv_impl: ConvImpl,
}

impl EncoderOptions {
    /// The kind's defaults (its latent and conv implementation), orthogonal init with gain sqrt 2.
    pub fn new(kind: EncoderKind) -> Self {
        let init = Init::relu();
        Self { kind, latent: kind.default_latent(), init, linear_init: init, conv_impl: kind.default_conv_impl() }
    }
    /// With another latent size.
    pub fn latent(mut self, latent: usize) -> Self {
        self.latent = latent;
        self
    }
    /// With another init, for every layer.
    pub fn init(mut self, init: Init) -> Self {
        self.init = init;
        self.linear_init = init;
        self
    }
    /// With another init for the linear layers only (the authors' library: convs at gain sqrt 2,
    /// linear layers at gain 1; docs/faithfulness.md).
    pub fn linear_init(mut self, init: Init) -> Self {
        self.linear_init = init;
        self
    }
    /// With another conv implementation.
    pub fn conv_impl(mut self, conv_impl: ConvImpl) -> Self {
        self.conv_impl = conv_impl;
        self
    }
}

fn act(x: &Tensor, a: Act) -> CResult<Tensor> {
    match a {
        Act::Relu => x.relu(),
        Act::Elu => x.elu(1.0),
        Act::Identity => Ok(x.clone()),
    }
}

/// 3x3 max pooling with stride 2 of an NCHW tensor (already padded by 1), as the maximum of nine
/// strided views: candle's `max_pool2d` has no backward when the kernel differs from the stride.
pub fn max_pool_3x3_s2(h: &Tensor) -> CResult<Tensor> {
    let (_, _, hp, wp) = h.dims4()?;
    if hp < 3 || wp < 3 {
        candle_core::bail!("max_pool_3x3_s2 needs at least 3x3 input, got {hp}x{wp}");
    }
    let (ho, wo) = ((hp - 3) / 2 + 1, (wp - 3) / 2 + 1);
    // One extra edge row/column so every offset has 2 * out elements to fold.
    let h = h.pad_with_same(2, 0, 1)?.pad_with_same(3, 0, 1)?;
    let (b, c, _, w) = h.dims4()?;
    let mut out: Option<Tensor> = None;
    for dy in 0..3 {
        // Rows dy, dy + 2, ...: fold pairs of rows and keep the first of each pair.
        let r = h.narrow(2, dy, 2 * ho)?.reshape((b, c, ho, 2, w))?.narrow(3, 0, 1)?.squeeze(3)?;
        for dx in 0..3 {
            let v = r.narrow(3, dx, 2 * wo)?.reshape((b, c, ho, wo, 2))?.narrow(4, 0, 1)?.squeeze(4)?;
            out = Some(match out {
                None => v,
                Some(o) => o.maximum(&v)?,
            });
        }
    }
    out.ok_or_else(|| candle_core::Error::Msg("empty pooling window".into()))
}

/// One IMPALA stage: conv 'same' -> maxpool 3/2 -> 2 residual blocks.
#[derive(Debug, Clone)]
struct ImpalaStage {
    conv: Conv2d,
    res: [(Conv2d, Conv2d); 2],
}

#[derive(Debug, Clone)]
enum Body {
    /// Plain conv stack with one activation.
    Convs(Vec<Conv2d>, Act),
    Impala(Vec<ImpalaStage>),
    /// Vector input: no conv body.
    None,
}

/// An observation encoder (see the module docs for the networks).
#[derive(Debug, Clone)]
pub struct Encoder {
    opts: EncoderOptions,
    body: Body,
    /// MLP hidden layer (`mlp` only).
    hidden: Option<Linear>,
    fc: Linear,
    /// Flattened body output size.
    flat: usize,
    /// The same network as [`tape`] layers (plain im2col stacks and MLPs), with its buffer pool.
    plain: Option<(Vec<tape::Layer>, Arc<Pool>)>,
    /// IMPALA as a [`tape::graph`] (residual blocks and pooling), with its buffer pool.
    graph: Option<(Graph, Arc<Pool>)>,
}

impl Encoder {
    /// Build the encoder for input `shape` (`[H, W, C]` or `[D]`) under the builder's prefix.
    pub fn new(b: &mut Builder<'_>, shape: &[usize], opts: EncoderOptions) -> Result<Self> {
        let kind = opts.kind;
        if opts.latent == 0 {
            return Err(Error::Config("encoder latent size must be positive".into()));
        }
        let init = opts.init;
        let image = |name: &str| -> Result<(usize, usize, usize)> {
            match shape {
                [h, w, c] if *h > 0 && *w > 0 && *c > 0 => Ok((*h, *w, *c)),
                _ => Err(Error::Invalid(format!("encoder `{name}` needs an H x W x C image, got shape {shape:?}"))),
            }
        };
        let too_small = |name: &str, (h, w): (usize, usize)| {
            Error::Invalid(format!(
                "encoder `{name}` cannot take {}x{} images (feature map vanishes, got {h}x{w})",
                shape[0], shape[1]
            ))
        };
        // Conv stack specs: (out channels, kernel, stride, padding).
        let stack = |b: &mut Builder<'_>, specs: &[(usize, usize, usize, usize)], act: Act| -> Result<(Body, usize)> {
            let (mut h, mut w, mut c) = image(kind.name())?;
            let mut convs = Vec::new();
            for (i, &(o, k, s, p)) in specs.iter().enumerate() {
                if h + 2 * p < k || w + 2 * p < k {
                    return Err(too_small(kind.name(), (h, w)));
                }
                let conv = b.conv2d(&format!("conv{}", i + 1), c, o, k, s, p, init)?;
                (h, w, c) = (conv.out_size(h), conv.out_size(w), o);
                convs.push(conv);
            }
            Ok((Body::Convs(convs, act), h * w * c))
        };
        let mnih = [(32, 8, 4, 0), (64, 4, 2, 0), (64, 3, 1, 0)];
        let (body, flat) = match kind {
            EncoderKind::Minigrid => stack(b, &[(16, 2, 1, 0), (32, 2, 1, 0), (64, 2, 1, 0)], Act::Relu)?,
            EncoderKind::Espeholt => stack(b, &[(32, 3, 2, 1); 4], Act::Elu)?,
            EncoderKind::Mnih | EncoderKind::Nature => stack(b, &mnih, Act::Relu)?,
            EncoderKind::Impala => {
                let (mut h, mut w, mut c) = image(kind.name())?;
                let mut stages = Vec::new();
                for (i, &o) in [16usize, 32, 32].iter().enumerate() {
                    let mut s = b.pp(&format!("stage{}", i + 1));
                    let conv = s.conv2d("conv", c, o, 3, 1, 1, init)?;
                    let mut block = |j: usize| -> Result<(Conv2d, Conv2d)> {
                        let mut r = s.pp(&format!("res{j}"));
                        Ok((r.conv2d("conv0", o, o, 3, 1, 1, init)?, r.conv2d("conv1", o, o, 3, 1, 1, init)?))
                    };
                    let res = [block(0)?, block(1)?];
                    // maxpool 3/2 with padding 1: ceil(h / 2).
                    (h, w, c) = (h.div_ceil(2), w.div_ceil(2), o);
                    stages.push(ImpalaStage { conv, res });
                }
                (Body::Impala(stages), h * w * c)
            }
            EncoderKind::Mlp => match shape {
                [d] if *d > 0 => (Body::None, *d),
                _ => {
                    return Err(Error::Invalid(format!(
                        "encoder `mlp` needs a vector observation, got shape {shape:?}"
                    )));
                }
            },
        };
        if flat == 0 {
            return Err(Error::Invalid(format!("encoder `{kind}` produces no features for shape {shape:?}")));
        }
        let (hidden, fc) = if kind == EncoderKind::Mlp {
            let hidden = b.linear("fc0", flat, 256, opts.linear_init)?;
            (Some(hidden), b.linear("fc", 256, opts.latent, opts.linear_init)?)
        } else {
            (None, b.linear("fc", flat, opts.latent, opts.linear_init)?)
        };
        let plain = plain_layers(&body, &hidden, &fc, shape, &opts).map(|l| (l, Arc::default()));
        let graph = impala_graph(&body, &fc, shape).map(|g| (g, Arc::default()));
        Ok(Self { opts, body, hidden, fc, flat, plain, graph })
    }

    /// The network as [`tape`] layers with their buffer pool, if it has that form.
    #[cfg(test)]
    pub(crate) fn plain_layers(&self) -> Option<&(Vec<tape::Layer>, Arc<Pool>)> {
        self.plain.as_ref()
    }

    /// The written-out layers when `x` can take the [`tape`] path (CPU, f32).
    fn plain_for(&self, x: &Tensor) -> Option<&(Vec<tape::Layer>, Arc<Pool>)> {
        self.plain.as_ref().filter(|_| cpu_f32(x))
    }

    /// The written-out graph when `x` can take the [`tape::graph`] path (CPU, f32).
    fn graph_for(&self, x: &Tensor) -> Option<&(Graph, Arc<Pool>)> {
        self.graph.as_ref().filter(|_| cpu_f32(x))
    }

    /// Encode for training: the output and, on the fast CPU path, the [`Tape`] to call after
    /// `loss.backward()` (see [`tape`]); elsewhere the output is part of candle's graph and the
    /// tape is `None`. Either way gradients end up in the same `GradStore`.
    pub fn forward_tape(&self, x: &Tensor) -> CResult<(Tensor, Option<Tape>)> {
        if let Some((layers, pool)) = self.plain_for(x) {
            return tape::forward_tape(layers, pool, &x.contiguous()?).map(|(y, t)| (y, Some(t)));
        }
        if let Some((graph, pool)) = self.graph_for(x) {
            return tape::graph::forward_tape(graph, pool, &x.contiguous()?).map(|(y, t)| (y, Some(Tape::graph(t))));
        }
        Ok((self.forward(x)?, None))
    }

    /// Encode without gradients (acting, scoring): the fast CPU path where there is one.
    pub fn infer(&self, x: &Tensor) -> CResult<Tensor> {
        if let Some((layers, pool)) = self.plain_for(x) {
            return tape::infer(layers, pool, &x.contiguous()?);
        }
        if let Some((graph, pool)) = self.graph_for(x) {
            return tape::graph::infer(graph, pool, &x.contiguous()?);
        }
        self.forward(x)?.detach().contiguous()
    }

    /// Output size.
    pub fn latent(&self) -> usize {
        self.opts.latent
    }

    /// Which network.
    pub fn kind(&self) -> EncoderKind {
        self.opts.kind
    }

    /// Size of the flattened conv features (the first Linear's input).
    pub fn flat_features(&self) -> usize {
        self.flat
    }

    /// Encode `(B, H, W, C)` images or `(B, D)` vectors into `(B, latent)`.
    pub fn forward(&self, x: &Tensor) -> CResult<Tensor> {
        self.forward_with(x, self.opts.conv_impl)
    }

    /// Encode with an explicit conv implementation (tests compare the two).
    pub fn forward_with(&self, x: &Tensor, imp: ConvImpl) -> CResult<Tensor> {
        let feats = match &self.body {
            Body::None => x.clone(),
            Body::Convs(convs, a) => {
                let mut h = to_layout(x, imp)?;
                for c in convs {
                    h = match (imp, a) {
                        (ConvImpl::Im2col, Act::Relu) => c.forward_nhwc_relu(&h)?,
                        _ => act(&conv(c, &h, imp)?, *a)?,
                    };
                }
                from_layout(&h, imp)?.flatten_from(1)?
            }
            Body::Impala(stages) => {
                // Max pooling exists only in NCHW, so IMPALA always runs NCHW.
                let mut h = to_layout(x, ConvImpl::Candle)?;
                for s in stages {
                    h = s.conv.forward_nchw(&h)?;
                    // 'same' padding with the edge value equals -inf padding for a 3x3 max.
                    h = h.pad_with_same(2, 1, 1)?.pad_with_same(3, 1, 1)?;
                    h = max_pool_3x3_s2(&h)?;
                    for (c0, c1) in &s.res {
                        let r = c1.forward_nchw(&c0.forward_nchw(&h.relu()?)?.relu()?)?;
                        h = (h + r)?;
                    }
                }
                from_layout(&h, ConvImpl::Candle)?.flatten_from(1)?.relu()?
            }
        };
        let feats = match &self.hidden {
            Some(l) => l.forward(&feats)?.relu()?,
            None => feats,
        };
        match (self.opts.kind, imp) {
            (EncoderKind::Mlp, _) => self.fc.forward(&feats),
            (_, ConvImpl::Im2col) => self.fc.forward_relu(&feats),
            _ => self.fc.forward(&feats)?.relu(),
        }
    }
}

fn cpu_f32(x: &Tensor) -> bool {
    x.device().is_cpu() && x.dtype() == candle_core::DType::F32
}

/// IMPALA as a [`tape::graph`], node for node what [`Encoder::forward`] computes (in NHWC, so
/// the flatten order is the same): per stage conv -> max pool 3/2 -> 2 x (h + conv1(relu(conv0(
/// relu(h))))), then relu -> Linear -> relu.
fn impala_graph(body: &Body, fc: &Linear, shape: &[usize]) -> Option<Graph> {
    let Body::Impala(stages) = body else { return None };
    let &[mut h, mut w, mut c] = shape else { return None };
    let layer = |conv: &Conv2d, (h, w, c): (usize, usize, usize), act| -> Option<tape::Layer> {
        let g = conv.geometry(h, w, c).ok()?;
        Some(tape::Layer { geo: Some(g), weight: conv.weight.clone(), bias: conv.bias.clone(), act })
    };
    let mut g = Graph::new(h * w * c);
    let mut x = 0;
    for s in stages {
        x = g.layer(layer(&s.conv, (h, w, c), Act::Identity)?, x);
        c = s.conv.out;
        x = g.max_pool(x, h, w, c);
        (h, w) = (h.div_ceil(2), w.div_ceil(2));
        for (c0, c1) in &s.res {
            let r = g.relu(x);
            let r = g.layer(layer(c0, (h, w, c), Act::Relu)?, r);
            let r = g.layer(layer(c1, (h, w, c), Act::Identity)?, r);
            x = g.add(x, r);
        }
    }
    let x = g.relu(x);
    let dense = tape::Layer { geo: None, weight: fc.weight().clone(), bias: fc.bias()?.clone(), act: Act::Relu };
    g.layer(dense, x);
    Some(g)
}

/// The encoder as plain [`tape`] layers: im2col conv stacks (NHWC, flattened in NHWC order, as
/// [`Encoder::forward`] does) and MLPs. `None` for IMPALA and for candle-conv encoders.
fn plain_layers(
    body: &Body,
    hidden: &Option<Linear>,
    fc: &Linear,
    shape: &[usize],
    opts: &EncoderOptions,
) -> Option<Vec<tape::Layer>> {
    let dense =
        |l: &Linear, act| Some(tape::Layer { geo: None, weight: l.weight().clone(), bias: l.bias()?.clone(), act });
    let mut layers = Vec::new();
    match body {
        Body::Convs(convs, a) if opts.conv_impl == ConvImpl::Im2col => {
            let &[mut h, mut w, mut c] = shape else { return None };
            for conv in convs {
                let g = conv.geometry(h, w, c).ok()?;
                layers.push(tape::Layer {
                    geo: Some(g),
                    weight: conv.weight.clone(),
                    bias: conv.bias.clone(),
                    act: *a,
                });
                (h, w, c) = (g.ho, g.wo, conv.out);
            }
            layers.push(dense(fc, Act::Relu)?);
        }
        Body::None => {
            layers.push(dense(hidden.as_ref()?, Act::Relu)?);
            layers.push(dense(fc, Act::Identity)?);
        }
        _ => return None,
    }
    Some(layers)
}

/// NHWC input to the layout `imp` computes in.
fn to_layout(x: &Tensor, imp: ConvImpl) -> CResult<Tensor> {
    match imp {
        ConvImpl::Im2col => Ok(x.clone()),
        ConvImpl::Candle => x.permute((0, 3, 1, 2))?.contiguous(),
    }
}

/// Back to NHWC (for a layout-independent flatten order).
fn from_layout(x: &Tensor, imp: ConvImpl) -> CResult<Tensor> {
    match imp {
        ConvImpl::Im2col => Ok(x.clone()),
        ConvImpl::Candle => x.permute((0, 2, 3, 1))?.contiguous(),
    }
}

fn conv(c: &Conv2d, x: &Tensor, imp: ConvImpl) -> CResult<Tensor> {
    match imp {
        ConvImpl::Im2col => c.forward_nhwc(x),
        ConvImpl::Candle => c.forward_nchw(x),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};
    use candle_nn::VarMap;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    fn build(kind: EncoderKind, shape: &[usize]) -> (VarMap, Encoder) {
        let vm = VarMap::new();
        let mut rng = StdRng::seed_from_u64(5);
        let enc =
            Encoder::new(&mut Builder::new(&vm, &Device::Cpu, &mut rng).pp("enc"), shape, EncoderOptions::new(kind))
                .unwrap();
        (vm, enc)
    }

    fn input(shape: &[usize], batch: usize) -> Tensor {
        let n: usize = batch * shape.iter().product::<usize>();
        let v: Vec<f32> = (0..n).map(|i| ((i * 37 % 11) as f32) / 11.0).collect();
        let mut dims = vec![batch];
        dims.extend_from_slice(shape);
        Tensor::from_vec(v, dims, &Device::Cpu).unwrap()
    }

    #[test]
    fn every_encoder_has_the_documented_output_and_flatten_sizes() {
        let cases: [(EncoderKind, &[usize], usize, usize); 7] = [
            (EncoderKind::Minigrid, &[7, 7, 3], 1024, 512),
            (EncoderKind::Espeholt, &[7, 7, 3], 32, 128),
            (EncoderKind::Espeholt, &[64, 64, 3], 512, 128),
            (EncoderKind::Mnih, &[64, 64, 3], 1024, 128),
            (EncoderKind::Nature, &[84, 84, 4], 3136, 512),
            (EncoderKind::Impala, &[64, 64, 3], 2048, 256),
            (EncoderKind::Mlp, &[10], 10, 128),
        ];
        for (kind, shape, flat, latent) in cases {
            let (_, enc) = build(kind, shape);
            assert_eq!(enc.flat_features(), flat, "{kind} {shape:?}");
            let y = enc.forward(&input(shape, 2)).unwrap();
            assert_eq!(y.dims(), &[2, latent], "{kind} {shape:?}");
            let v = y.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            assert!(v.iter().all(|x| x.is_finite()));
            if kind != EncoderKind::Mlp {
                assert!(v.iter().all(|&x| x >= 0.0), "{kind} output must be ReLU'd");
            }
            assert!(v.iter().any(|&x| x != 0.0), "{kind} output is all zero");
        }
    }

    #[test]
    fn impossible_shapes_are_errors_not_panics() {
        let vm = VarMap::new();
        let mut rng = StdRng::seed_from_u64(5);
        let mut b = Builder::new(&vm, &Device::Cpu, &mut rng);
        let e = Encoder::new(&mut b.pp("a"), &[7, 7, 3], EncoderOptions::new(EncoderKind::Mnih)).unwrap_err();
        assert!(e.to_string().contains("mnih"), "{e}");
        assert!(Encoder::new(&mut b.pp("b"), &[10], EncoderOptions::new(EncoderKind::Minigrid)).is_err());
        assert!(Encoder::new(&mut b.pp("c"), &[7, 7, 3], EncoderOptions::new(EncoderKind::Mlp)).is_err());
        assert!(EncoderKind::from_name("resnet").unwrap_err().to_string().contains("minigrid"));
        assert_eq!(EncoderKind::from_name("IMPALA").unwrap(), EncoderKind::Impala);
    }

    /// The fast im2col MiniGrid encoder equals the plain candle-conv2d version (values and grads).
    #[test]
    fn minigrid_im2col_equals_candle_conv_oracle() {
        for kind in [EncoderKind::Minigrid, EncoderKind::Espeholt] {
            let (vm, enc) = build(kind, &[7, 7, 3]);
            let x = input(&[7, 7, 3], 4);
            let a = enc.forward_with(&x, ConvImpl::Im2col).unwrap();
            let b = enc.forward_with(&x, ConvImpl::Candle).unwrap();
            let diff =
                (&a - &b).unwrap().abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar::<f32>().unwrap();
            assert!(diff < 1e-5, "{kind}: outputs differ by {diff}");
            let ga = a.sqr().unwrap().sum_all().unwrap().backward().unwrap();
            let gb = b.sqr().unwrap().sum_all().unwrap().backward().unwrap();
            let vars: Vec<Var> = crate::optim::sorted_vars(&vm).into_iter().map(|(_, v)| v).collect();
            assert!(!vars.is_empty());
            for v in vars {
                let (x, y) = (ga.get(v.as_tensor()).unwrap(), gb.get(v.as_tensor()).unwrap());
                let d =
                    (x - y).unwrap().abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar::<f32>().unwrap();
                let s = y.abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar::<f32>().unwrap();
                assert!(d <= 1e-4 * s.max(1.0), "{kind}: grads differ by {d} (scale {s})");
            }
        }
    }

    #[test]
    fn default_choices_follow_the_obs_space() {
        assert_eq!(EncoderKind::for_policy(&ObsSpace::image(7, 7, 3, 10.0)), EncoderKind::Minigrid);
        assert_eq!(EncoderKind::for_policy(&ObsSpace::image(64, 64, 3, 255.0)), EncoderKind::Impala);
        assert_eq!(EncoderKind::for_policy(&ObsSpace::image(84, 84, 4, 255.0)), EncoderKind::Nature);
        assert_eq!(EncoderKind::for_policy(&ObsSpace::vector(4)), EncoderKind::Mlp);
        assert_eq!(EncoderKind::for_rewards(&ObsSpace::image(64, 64, 3, 255.0)), EncoderKind::Mnih);
        let s = serde_json::to_string(&EncoderKind::Espeholt).unwrap();
        assert_eq!(s, "\"espeholt\"");
    }
}

#[cfg(test)]
mod maxpool_tests {
    use candle_core::{Device, Var};

    #[test]
    fn max_pool_3x3_s2_matches_candle_forward_and_has_a_gradient() {
        let dev = Device::Cpu;
        for (h, w) in [(10usize, 10usize), (9, 7), (66, 66)] {
            let data: Vec<f32> = (0..2 * 3 * h * w).map(|i| ((i * 7919) % 113) as f32 - 50.0).collect();
            let x = Var::from_vec(data, (2, 3, h, w), &dev).unwrap();
            let ours = super::max_pool_3x3_s2(x.as_tensor()).unwrap();
            let want = x.as_tensor().max_pool2d_with_stride(3, 2).unwrap();
            assert_eq!(ours.dims(), want.dims());
            let d = (ours.clone() - want).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
            assert_eq!(d, 0.0);
            // Each output element routes its gradient to one input: the gradient sums to the count.
            let grads = ours.sum_all().unwrap().backward().unwrap();
            let g = grads.get(x.as_tensor()).unwrap();
            let total = g.sum_all().unwrap().to_scalar::<f32>().unwrap();
            assert_eq!(total as usize, ours.elem_count());
        }
    }
}
