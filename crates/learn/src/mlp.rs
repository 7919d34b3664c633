//! A fully connected network: the policy pi_theta of eq. 1, trained with the MSE of eq. 6.
//!
//! Layer `l` (0-based, `l < L = sizes.len() - 1`) maps `sizes[l]` inputs to `sizes[l + 1]`
//! outputs: `z_l = W_l a_{l-1} + b_l`, `a_l = tanh(z_l)` for hidden layers and `a_L = z_L`
//! (linear output). Parameters are `f64`; the passes compute in the network's [`Precision`]
//! (`f64` by default, or `f32` with `f64` master weights, see [`super::real`]).
//!
//! # Parameter layout
//!
//! All parameters live in ONE flat vector; per layer, in order `l = 0, 1, ...`:
//! `W_l` row-major (`sizes[l+1]` rows of `sizes[l]`: element `(o, i)` at `off_l + o * sizes[l] + i`),
//! then `b_l` (`sizes[l+1]` entries). Gradients use exactly the same layout, so the A-GEM and GEM
//! projections work on plain slices.
//!
//! # Batches
//!
//! Batched calls take inputs `n x d` row-major (one sample after another) and targets `n x out`.
//! Internally activations are stored the same way (sample-contiguous, i.e. feature x batch
//! column-major), the wide products go through nalgebra's `gemm` (which dispatches to
//! `matrixmultiply`), thin layers (a dimension <= 5, such as the 5-wide input and the 1-wide
//! output) through hand-written loops that vectorise. `tanh` is a vectorisable polynomial
//! version accurate to about 1e-16 absolute in `f64` ([`tanh`]) and 2e-7 in `f32`.

use std::cell::RefCell;

use nalgebra::{DMatrixView, DMatrixViewMut};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use super::real::Real;
pub use super::real::{Precision, tanh_f64 as tanh};
use lpt_base::check::{Checked, ensure};

/// Why a set of layer sizes or a parameter vector does not make a network.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MlpError {
    #[error("an MLP needs at least two layer sizes (input and output), got {0}")]
    TooFewLayers(usize),
    #[error("layer size {index} is zero")]
    ZeroWidth { index: usize },
    #[error("expected {expected} parameters for these sizes, found {found}")]
    ParamCount { expected: usize, found: usize },
    #[error("the layer sizes give more parameters than a network can have")]
    TooLarge,
}

/// A fully connected tanh network with a linear output; see the module docs for the layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MlpRepr", into = "MlpRepr")]
pub struct Mlp {
    sizes: Vec<usize>,
    params: Vec<f64>,
    /// Offset of `W_l` in `params` for each layer, plus the total count at the end.
    offsets: Vec<usize>,
    /// The arithmetic of every pass.
    precision: Precision,
    /// The parameters rounded to `f32` for the passes outside training, made on first use.
    single: SingleCache,
}

/// A cache of the parameters rounded to `f32` ([`Mlp::rounded_params`]), so that the `f32`
/// passes of a network not being trained (a policy driving, one control step at a time; the
/// b row) do not round every parameter on every call. Emptied whenever the parameters may
/// change ([`Mlp::params_mut`]); not part of the network's value.
#[derive(Debug, Clone, Default)]
struct SingleCache(std::sync::OnceLock<Vec<f32>>);

impl PartialEq for SingleCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// The serialised form: sizes, the flat parameters (offsets are derived and validated) and the
/// precision (absent at the default `f64`, so a default network serialises as it always has).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MlpRepr {
    sizes: Vec<usize>,
    params: Vec<f64>,
    #[serde(default, skip_serializing_if = "Precision::is_f64")]
    precision: Precision,
}

impl TryFrom<MlpRepr> for Mlp {
    type Error = MlpError;
    fn try_from(r: MlpRepr) -> Result<Self, MlpError> {
        Ok(Mlp::from_params(&r.sizes, r.params)?.with_precision(r.precision))
    }
}

impl From<Mlp> for MlpRepr {
    fn from(m: Mlp) -> Self {
        MlpRepr { sizes: m.sizes, params: m.params, precision: m.precision }
    }
}

/// Largest layer width [`Mlp::forward_one`] handles on the stack (wider nets use the heap).
const STACK_WIDTH: usize = 256;

thread_local! {
    static WORKSPACE: RefCell<Workspace> = RefCell::new(Workspace::default());
}

/// Reusable buffers for batched forward and backward passes. Grows to the largest batch seen and
/// never shrinks; holding one avoids all allocation in a training loop. The convenience methods
/// without `_with` use a thread-local one.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    /// The buffers of `f64` passes.
    wide: Buffers<f64>,
    /// The buffers of `f32` passes, and that pass's copies of the parameters, inputs, targets
    /// and (at most two) gradients rounded to `f32` (the parameters: for training passes only).
    narrow: Buffers<f32>,
    params32: Vec<f32>,
    inputs32: Vec<f32>,
    targets32: Vec<f32>,
    grads32: [Vec<f32>; 2],
}

impl Workspace {
    pub fn new() -> Self {
        Self::default()
    }
}

/// The per-pass buffers in the element type of the pass.
#[derive(Debug, Clone, Default)]
struct Buffers<T> {
    /// `acts[l]`: output of layer `l`, `sizes[l+1] x n` sample-contiguous.
    acts: Vec<Vec<T>>,
    /// Back-propagated error `dL/dz` of the current and previous layer.
    delta: Vec<T>,
    delta_prev: Vec<T>,
    /// Scratch for a transposed weight matrix or gradient (thin layers).
    scratch: Vec<T>,
}

impl<T: Real> Buffers<T> {
    fn prepare(&mut self, sizes: &[usize], n: usize) {
        let layers = sizes.len() - 1;
        self.acts.resize_with(layers, Vec::new);
        for (l, a) in self.acts.iter_mut().enumerate() {
            a.resize(sizes[l + 1] * n, T::zero());
        }
    }
}

/// `to = from` rounded to `f32` (resized to fit).
fn round_into(from: &[f64], to: &mut Vec<f32>) {
    to.resize(from.len(), 0.0);
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        return unsafe { convert_avx2(from, to) };
    }
    convert(from, to)
}

/// `to = from` widened to `f64` (lengths equal).
fn widen_into(from: &[f32], to: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        return unsafe { convert_avx2(from, to) };
    }
    convert(from, to)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn convert_avx2<A: Real, B: Real>(from: &[A], to: &mut [B]) {
    convert(from, to)
}

/// `to[i] = from[i]` rounded or widened (the shorter length).
#[inline(always)]
fn convert<A: Real, B: Real>(from: &[A], to: &mut [B]) {
    for (t, &f) in to.iter_mut().zip(from) {
        *t = B::of_f64(f.to_f64());
    }
}

/// `(1/n) sum (p - t)^2`, the sum in the pass's type.
fn mean_squared_error<T: Real>(out: &[T], targets: &[T], n: usize) -> f64 {
    let sse = out.iter().zip(targets).fold(T::zero(), |s, (&p, &t)| s + (p - t) * (p - t));
    sse.to_f64() / n as f64
}

fn validate_sizes(sizes: &[usize]) -> Result<Vec<usize>, MlpError> {
    if sizes.len() < 2 {
        return Err(MlpError::TooFewLayers(sizes.len()));
    }
    if let Some(index) = sizes.iter().position(|&s| s == 0) {
        return Err(MlpError::ZeroWidth { index });
    }
    let mut offsets = Vec::with_capacity(sizes.len());
    let mut off = 0usize;
    for w in sizes.windows(2) {
        offsets.push(off);
        off = w[1]
            .checked_mul(w[0])
            .and_then(|n| n.checked_add(w[1]))
            .and_then(|n| n.checked_add(off))
            .ok_or(MlpError::TooLarge)?;
    }
    offsets.push(off);
    Ok(offsets)
}

impl Mlp {
    /// A network with Xavier/Glorot uniform weights, `W ~ U(-a, a)`, `a = sqrt(6 / (in + out))`,
    /// drawn in parameter order from `rng`, and zero biases; its passes compute in `f64`.
    ///
    /// # Panics
    /// If `sizes` has fewer than two entries or a zero entry.
    pub fn new(sizes: &[usize], rng: &mut impl Rng) -> Mlp {
        let offsets = validate_sizes(sizes).unwrap_or_else(|e| panic!("Mlp::new: {e}"));
        let mut params = vec![0.0; *offsets.last().expect("offsets non-empty")];
        for l in 0..sizes.len() - 1 {
            let (n_in, n_out) = (sizes[l], sizes[l + 1]);
            let limit = (6.0 / (n_in + n_out) as f64).sqrt();
            let w = &mut params[offsets[l]..offsets[l] + n_in * n_out];
            for p in w {
                *p = (2.0 * rng.random::<f64>() - 1.0) * limit;
            }
        }
        Mlp::from_params(sizes, params).unwrap_or_else(|e| panic!("Mlp::new: {e}"))
    }

    /// A network from given parameters (layout in the module docs), computing in `f64`.
    pub fn from_params(sizes: &[usize], params: Vec<f64>) -> Result<Mlp, MlpError> {
        let offsets = validate_sizes(sizes)?;
        let expected = *offsets.last().expect("offsets non-empty");
        if params.len() != expected {
            return Err(MlpError::ParamCount { expected, found: params.len() });
        }
        Ok(Mlp {
            sizes: sizes.to_vec(),
            params,
            offsets,
            precision: Precision::F64,
            single: SingleCache::default(),
        })
    }

    /// The same network computing its passes in `precision`.
    pub fn with_precision(mut self, precision: Precision) -> Mlp {
        self.precision = precision;
        self
    }

    /// The arithmetic of the passes.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Layer sizes, input first.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// `Ok` when the layer sizes are exactly `sizes` (input first), else the refusal of
    /// `PATH.sizes`. The parameter count always fits the sizes (it is checked when a network
    /// is built or deserialised), so this is the whole shape check of a restored network.
    pub fn check_sizes(&self, sizes: &[usize], path: &str) -> Checked {
        ensure(self.sizes == sizes, || {
            (format!("{path}.sizes"), format!("layers {:?}, the scenario's network is {sizes:?}", self.sizes))
        })
    }

    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Number of affine layers `L`.
    pub fn n_layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Total number of parameters (length of [`Mlp::params`] and of every gradient).
    pub fn n_params(&self) -> usize {
        self.params.len()
    }

    /// Flat parameters (layout in the module docs).
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// The parameters, to change (the `f32` copy of single-input passes is dropped).
    pub fn params_mut(&mut self) -> &mut [f64] {
        self.single = SingleCache::default();
        &mut self.params
    }

    /// Index ranges of `W_l` and `b_l` in the flat vector.
    pub fn layer_ranges(&self, l: usize) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let w0 = self.offsets[l];
        let b0 = w0 + self.sizes[l] * self.sizes[l + 1];
        (w0..b0, b0..self.offsets[l + 1])
    }

    /// `W_l` and `b_l` of the parameters `params` (this network's, in the pass's type).
    fn layer<'p, T>(&self, params: &'p [T], l: usize) -> (&'p [T], &'p [T]) {
        let (w, b) = self.layer_ranges(l);
        (&params[w], &params[b])
    }

    /// One forward pass for a single input of a network with one output. Allocation-free for
    /// layers up to 256 wide (in `f32`, after the first call since the parameters changed).
    ///
    /// # Panics
    /// If the output is not one-dimensional or `x` has the wrong length.
    pub fn forward_one(&self, x: &[f64]) -> f64 {
        assert_eq!(self.output_dim(), 1, "forward_one needs a single output");
        assert_eq!(x.len(), self.input_dim(), "forward_one: input length");
        let widest = self.sizes.iter().copied().max().unwrap_or(0);
        if widest > STACK_WIDTH {
            let mut out = [0.0];
            self.forward_batch(x, &mut out);
            return out[0];
        }
        match self.precision {
            Precision::F64 => self.forward_one_in(&self.params, x),
            Precision::F32 => {
                let mut x32 = [0.0f32; STACK_WIDTH];
                convert(x, &mut x32[..x.len()]);
                self.forward_one_in(self.rounded_params(), &x32[..x.len()]).to_f64()
            }
        }
    }

    /// The parameters rounded to `f32`, made once per change of the parameters: what the `f32`
    /// passes of a network that is not being trained use (a driving policy, the b row). The
    /// training pass rounds into its workspace instead, since every step changes them.
    fn rounded_params(&self) -> &[f32] {
        self.single.0.get_or_init(|| {
            let mut rounded = Vec::new();
            round_into(&self.params, &mut rounded);
            rounded
        })
    }

    /// [`Mlp::forward_one`] with the parameters and input in the pass's type.
    fn forward_one_in<T: Real>(&self, params: &[T], x: &[T]) -> T {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { self.forward_one_avx2(params, x) };
        }
        self.forward_one_impl(params, x)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn forward_one_avx2<T: Real>(&self, params: &[T], x: &[T]) -> T {
        self.forward_one_impl(params, x)
    }

    #[inline(always)]
    fn forward_one_impl<T: Real>(&self, params: &[T], x: &[T]) -> T {
        let mut buf_a = [T::zero(); STACK_WIDTH];
        let mut buf_b = [T::zero(); STACK_WIDTH];
        buf_a[..x.len()].copy_from_slice(x);
        let (mut cur, mut next) = (&mut buf_a, &mut buf_b);
        let last = self.n_layers() - 1;
        for l in 0..=last {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layer(params, l);
            affine_one(w, b, n_in, &cur[..n_in], &mut next[..n_out]);
            if l < last {
                tanh_slice(&mut next[..n_out]);
            }
            std::mem::swap(&mut cur, &mut next);
        }
        cur[0]
    }

    /// Forward pass of `n` inputs (`n x d` row-major) into `out` (`n x out_dim`).
    pub fn forward_batch(&self, inputs: &[f64], out: &mut [f64]) {
        WORKSPACE.with_borrow_mut(|ws| self.forward_batch_with(ws, inputs, out));
    }

    /// [`Mlp::forward_batch`] with an explicit workspace.
    pub fn forward_batch_with(&self, ws: &mut Workspace, inputs: &[f64], out: &mut [f64]) {
        let n = self.batch_len(inputs);
        assert_eq!(out.len(), n * self.output_dim(), "forward_batch: output length");
        let last = self.n_layers() - 1;
        match self.precision {
            Precision::F64 => {
                self.forward_in(&self.params, &mut ws.wide, inputs, n);
                out.copy_from_slice(&ws.wide.acts[last]);
            }
            Precision::F32 => {
                round_into(inputs, &mut ws.inputs32);
                self.forward_in(self.rounded_params(), &mut ws.narrow, &ws.inputs32, n);
                widen_into(&ws.narrow.acts[last], out);
            }
        }
    }

    fn batch_len(&self, inputs: &[f64]) -> usize {
        let d = self.input_dim();
        assert_eq!(inputs.len() % d, 0, "inputs must be n x {d} row-major");
        inputs.len() / d
    }

    /// Runs the forward pass of `params` (this network's, in the pass's type), leaving every
    /// layer's output in `bufs.acts`.
    fn forward_in<T: Real>(&self, params: &[T], bufs: &mut Buffers<T>, inputs: &[T], n: usize) {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { self.forward_avx2(params, bufs, inputs, n) };
        }
        self.forward_impl(params, bufs, inputs, n)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn forward_avx2<T: Real>(&self, params: &[T], bufs: &mut Buffers<T>, inputs: &[T], n: usize) {
        self.forward_impl(params, bufs, inputs, n)
    }

    #[inline(always)]
    fn forward_impl<T: Real>(&self, params: &[T], bufs: &mut Buffers<T>, inputs: &[T], n: usize) {
        bufs.prepare(&self.sizes, n);
        let last = self.n_layers() - 1;
        for l in 0..=last {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layer(params, l);
            let (before, rest) = bufs.acts.split_at_mut(l);
            let x: &[T] = if l == 0 { inputs } else { &before[l - 1] };
            let z = &mut rest[0];
            affine_batch(w, b, n_in, n_out, n, x, z, &mut bufs.scratch);
            if l < last {
                tanh_slice(z);
            }
        }
    }

    /// The MSE of eq. 6, `(1/N) sum_k ||pi(s_k) - a_k||^2`, over `n` samples (`inputs` `n x d`
    /// row-major, `targets` `n x out`).
    pub fn loss(&self, inputs: &[f64], targets: &[f64]) -> f64 {
        WORKSPACE.with_borrow_mut(|ws| self.loss_with(ws, inputs, targets))
    }

    /// [`Mlp::loss`] with an explicit workspace.
    pub fn loss_with(&self, ws: &mut Workspace, inputs: &[f64], targets: &[f64]) -> f64 {
        let n = self.batch_len(inputs);
        assert_eq!(targets.len(), n * self.output_dim(), "loss: targets length");
        if n == 0 {
            return 0.0;
        }
        let last = self.n_layers() - 1;
        match self.precision {
            Precision::F64 => {
                self.forward_in(&self.params, &mut ws.wide, inputs, n);
                mean_squared_error(&ws.wide.acts[last], targets, n)
            }
            Precision::F32 => {
                round_into(inputs, &mut ws.inputs32);
                round_into(targets, &mut ws.targets32);
                self.forward_in(self.rounded_params(), &mut ws.narrow, &ws.inputs32, n);
                mean_squared_error(&ws.narrow.acts[last], &ws.targets32, n)
            }
        }
    }

    /// The MSE of eq. 6 (as [`Mlp::loss`]); its gradient with respect to every parameter is
    /// written (not added) into `grad` (length [`Mlp::n_params`], same layout).
    pub fn loss_and_grad(&self, inputs: &[f64], targets: &[f64], grad: &mut [f64]) -> f64 {
        WORKSPACE.with_borrow_mut(|ws| self.loss_and_grad_with(ws, inputs, targets, grad))
    }

    /// [`Mlp::loss_and_grad`] with an explicit workspace.
    pub fn loss_and_grad_with(
        &self,
        ws: &mut Workspace,
        inputs: &[f64],
        targets: &[f64],
        grad: &mut [f64],
    ) -> f64 {
        let n = self.batch_len(inputs);
        let mut loss = [0.0];
        self.loss_and_grads(ws, inputs, targets, &[n], &mut [grad], &mut loss);
        loss[0]
    }

    /// The loss and gradient of eq. 6 on two batches at once: `inputs` and `targets` hold
    /// batch A's `n_a` samples followed by batch B's; `grad_a` and `grad_b` receive each
    /// batch's own gradient (the mean over its own samples). Returns both losses. Bit for bit
    /// the same as two [`Mlp::loss_and_grad_with`] calls (every product but the weight
    /// gradients is computed per sample; those are summed per batch), with one forward and one
    /// input-gradient pass serving both batches (A-GEM's task and memory gradients).
    pub fn loss_and_grad_pair_with(
        &self,
        ws: &mut Workspace,
        inputs: &[f64],
        targets: &[f64],
        n_a: usize,
        grad_a: &mut [f64],
        grad_b: &mut [f64],
    ) -> (f64, f64) {
        let n = self.batch_len(inputs);
        assert!(n_a <= n, "loss_and_grad_pair: n_a = {n_a} of {n} samples");
        let n_b = n - n_a;
        // The products switch to matrixmultiply above 5 samples; one pass over both batches
        // computes exactly what the two separate passes would when both are that large.
        if n_a <= 5 || n_b <= 5 {
            let (d, o) = (self.input_dim(), self.output_dim());
            let a = self.loss_and_grad_with(ws, &inputs[..n_a * d], &targets[..n_a * o], grad_a);
            let b = self.loss_and_grad_with(ws, &inputs[n_a * d..], &targets[n_a * o..], grad_b);
            return (a, b);
        }
        let mut loss = [0.0; 2];
        self.loss_and_grads(ws, inputs, targets, &[n_a, n_b], &mut [grad_a, grad_b], &mut loss);
        (loss[0], loss[1])
    }

    /// Loss and gradient of consecutive batches of `sizes` (one or two) samples, each into its
    /// own entry of `grads` and `losses`.
    fn loss_and_grads(
        &self,
        ws: &mut Workspace,
        inputs: &[f64],
        targets: &[f64],
        sizes: &[usize],
        grads: &mut [&mut [f64]],
        losses: &mut [f64],
    ) {
        let n = self.batch_len(inputs);
        let n_outs = self.output_dim();
        assert_eq!(sizes.iter().sum::<usize>(), n, "loss_and_grad: batch sizes");
        assert_eq!(targets.len(), n * n_outs, "loss_and_grad: targets length");
        assert!(sizes.len() <= 2 && grads.len() == sizes.len(), "loss_and_grad: one or two batches");
        for grad in grads.iter() {
            assert_eq!(grad.len(), self.n_params(), "loss_and_grad: gradient length");
        }
        if n == 0 {
            grads.iter_mut().for_each(|g| g.fill(0.0));
            losses.fill(0.0);
            return;
        }
        match self.precision {
            Precision::F64 => {
                self.loss_and_grads_in(&self.params, &mut ws.wide, inputs, targets, sizes, grads, losses)
            }
            Precision::F32 => {
                round_into(&self.params, &mut ws.params32);
                round_into(inputs, &mut ws.inputs32);
                round_into(targets, &mut ws.targets32);
                let [g0, g1] = &mut ws.grads32;
                g0.resize(self.n_params(), 0.0);
                g1.resize(self.n_params(), 0.0);
                let mut narrow: [&mut [f32]; 2] = [g0, g1];
                let narrow = &mut narrow[..sizes.len()];
                self.loss_and_grads_in(
                    &ws.params32,
                    &mut ws.narrow,
                    &ws.inputs32,
                    &ws.targets32,
                    sizes,
                    narrow,
                    losses,
                );
                for (g, g32) in grads.iter_mut().zip(narrow.iter()) {
                    widen_into(g32, g);
                }
            }
        }
    }

    /// [`Mlp::loss_and_grads`] in the pass's type.
    #[allow(clippy::too_many_arguments)]
    fn loss_and_grads_in<T: Real>(
        &self,
        params: &[T],
        bufs: &mut Buffers<T>,
        inputs: &[T],
        targets: &[T],
        sizes: &[usize],
        grads: &mut [&mut [T]],
        losses: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { self.loss_and_grads_avx2(params, bufs, inputs, targets, sizes, grads, losses) };
        }
        self.loss_and_grads_impl(params, bufs, inputs, targets, sizes, grads, losses)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    fn loss_and_grads_avx2<T: Real>(
        &self,
        params: &[T],
        bufs: &mut Buffers<T>,
        inputs: &[T],
        targets: &[T],
        sizes: &[usize],
        grads: &mut [&mut [T]],
        losses: &mut [f64],
    ) {
        self.loss_and_grads_impl(params, bufs, inputs, targets, sizes, grads, losses)
    }

    /// Forward pass, then back-propagation of eq. 6 through every layer, each batch of `sizes`
    /// with its own mean (an empty batch gets a zero gradient and loss).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn loss_and_grads_impl<T: Real>(
        &self,
        params: &[T],
        bufs: &mut Buffers<T>,
        inputs: &[T],
        targets: &[T],
        sizes: &[usize],
        grads: &mut [&mut [T]],
        losses: &mut [f64],
    ) {
        let n: usize = sizes.iter().sum();
        self.forward_impl(params, bufs, inputs, n);
        let last = self.n_layers() - 1;
        let n_outs = self.output_dim();

        // dL/dz_L = (2/N) (a_L - y), N the size of the sample's own batch.
        bufs.delta.clear();
        let mut start = 0;
        for (&len, loss) in sizes.iter().zip(losses.iter_mut()) {
            let range = start * n_outs..(start + len) * n_outs;
            let scale = T::of_f64(2.0 / len as f64);
            let mut sse = T::zero();
            for (&p, &t) in bufs.acts[last][range.clone()].iter().zip(&targets[range]) {
                let e = p - t;
                sse += e * e;
                bufs.delta.push(scale * e);
            }
            *loss = if len == 0 { 0.0 } else { sse.to_f64() / len as f64 };
            start += len;
        }

        for l in (0..=last).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, _) = self.layer(params, l);
            let (gw_r, gb_r) = self.layer_ranges(l);
            let x: &[T] = if l == 0 { inputs } else { &bufs.acts[l - 1] };
            let mut start = 0;
            for (&len, grad) in sizes.iter().zip(grads.iter_mut()) {
                let (gw, gb) = grad[gw_r.start..gb_r.end].split_at_mut(gw_r.len());
                let d = &bufs.delta[start * n_out..(start + len) * n_out];
                let xs = &x[start * n_in..(start + len) * n_in];
                weight_grad(d, xs, n_in, n_out, len, gw, gb, &mut bufs.scratch);
                start += len;
            }
            if l > 0 {
                bufs.delta_prev.resize(n_in * n, T::zero());
                input_grad(w, &bufs.delta, n_in, n_out, n, &mut bufs.delta_prev, &mut bufs.scratch);
                // dL/dz_{l-1} = dL/da_{l-1} * (1 - a_{l-1}^2)
                for (d, &a) in bufs.delta_prev.iter_mut().zip(x) {
                    *d *= T::one() - a * a;
                }
                std::mem::swap(&mut bufs.delta, &mut bufs.delta_prev);
            }
        }
    }
}

/// Whether a product with these three dimensions goes through nalgebra's `gemm`, which hands it
/// to `matrixmultiply` exactly when all of them exceed 5 (below that it falls back to slow
/// column-wise products, which the hand-written thin-layer loops beat).
fn wide(a: usize, b: usize, c: usize) -> bool {
    a > 5 && b > 5 && c > 5
}

/// `z = W x + b` for one sample.
#[inline(always)]
fn affine_one<T: Real>(w: &[T], b: &[T], n_in: usize, x: &[T], z: &mut [T]) {
    if n_in >= 8 {
        for (o, zo) in z.iter_mut().enumerate() {
            *zo = b[o] + dot(&w[o * n_in..(o + 1) * n_in], x);
        }
    } else {
        // Thin input: accumulate column by column (independent chains over the outputs).
        z.copy_from_slice(b);
        for (i, &xi) in x.iter().enumerate() {
            for (o, zo) in z.iter_mut().enumerate() {
                *zo += w[o * n_in + i] * xi;
            }
        }
    }
}

/// `Z = W X + b 1^T` for `n` samples (`X`: `n_in x n`, `Z`: `n_out x n`, sample-contiguous).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn affine_batch<T: Real>(
    w: &[T],
    b: &[T],
    n_in: usize,
    n_out: usize,
    n: usize,
    x: &[T],
    z: &mut [T],
    scratch: &mut Vec<T>,
) {
    if wide(n_out, n_in, n) {
        for col in z.chunks_exact_mut(n_out) {
            col.copy_from_slice(b);
        }
        let wv = DMatrixView::from_slice_with_strides(w, n_out, n_in, n_in, 1);
        let xv = DMatrixView::from_slice(x, n_in, n);
        let mut zv = DMatrixViewMut::from_slice(z, n_out, n);
        zv.gemm(T::one(), &wv, &xv, T::one());
    } else if n_out < 8 {
        for (xj, zj) in x.chunks_exact(n_in).zip(z.chunks_exact_mut(n_out)) {
            for (o, zo) in zj.iter_mut().enumerate() {
                *zo = b[o] + dot(&w[o * n_in..(o + 1) * n_in], xj);
            }
        }
    } else {
        // Wide output, thin input or batch: axpy over the outputs with W^T rows.
        transpose(w, n_out, n_in, scratch);
        for (xj, zj) in x.chunks_exact(n_in).zip(z.chunks_exact_mut(n_out)) {
            zj.copy_from_slice(b);
            for (i, &xi) in xj.iter().enumerate() {
                axpy(xi, &scratch[i * n_out..(i + 1) * n_out], zj);
            }
        }
    }
}

/// `dW = D X^T` (row-major into `gw`) and `db = D 1` for `D` (`n_out x n`) and `X` (`n_in x n`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn weight_grad<T: Real>(
    delta: &[T],
    x: &[T],
    n_in: usize,
    n_out: usize,
    n: usize,
    gw: &mut [T],
    gb: &mut [T],
    scratch: &mut Vec<T>,
) {
    gb.fill(T::zero());
    for dj in delta.chunks_exact(n_out) {
        for (g, d) in gb.iter_mut().zip(dj) {
            *g += *d;
        }
    }
    if wide(n_out, n_in, n) {
        let dv = DMatrixView::from_slice(delta, n_out, n);
        let xtv = DMatrixView::from_slice_with_strides(x, n, n_in, n_in, 1);
        let mut gv = DMatrixViewMut::from_slice_with_strides_mut(gw, n_out, n_in, n_in, 1);
        gv.gemm(T::one(), &dv, &xtv, T::zero());
    } else if n_in >= n_out {
        gw.fill(T::zero());
        for (dj, xj) in delta.chunks_exact(n_out).zip(x.chunks_exact(n_in)) {
            for (o, &d) in dj.iter().enumerate() {
                axpy(d, xj, &mut gw[o * n_in..(o + 1) * n_in]);
            }
        }
    } else {
        // Accumulate dW^T (n_in x n_out) with contiguous axpys over the outputs, then transpose.
        scratch.clear();
        scratch.resize(n_in * n_out, T::zero());
        for (dj, xj) in delta.chunks_exact(n_out).zip(x.chunks_exact(n_in)) {
            for (i, &xi) in xj.iter().enumerate() {
                axpy(xi, dj, &mut scratch[i * n_out..(i + 1) * n_out]);
            }
        }
        for o in 0..n_out {
            for i in 0..n_in {
                gw[o * n_in + i] = scratch[i * n_out + o];
            }
        }
    }
}

/// `dX = W^T D` (`n_in x n`) for `D` (`n_out x n`).
#[inline(always)]
fn input_grad<T: Real>(
    w: &[T],
    delta: &[T],
    n_in: usize,
    n_out: usize,
    n: usize,
    dx: &mut [T],
    scratch: &mut Vec<T>,
) {
    if wide(n_in, n_out, n) {
        // Row-major W (n_out x n_in) read column-major is W^T (n_in x n_out).
        let wtv = DMatrixView::from_slice(w, n_in, n_out);
        let dv = DMatrixView::from_slice(delta, n_out, n);
        let mut dxv = DMatrixViewMut::from_slice(dx, n_in, n);
        dxv.gemm(T::one(), &wtv, &dv, T::zero());
    } else if n_out <= n_in {
        for (dj, dxj) in delta.chunks_exact(n_out).zip(dx.chunks_exact_mut(n_in)) {
            dxj.fill(T::zero());
            for (o, &d) in dj.iter().enumerate() {
                axpy(d, &w[o * n_in..(o + 1) * n_in], dxj);
            }
        }
    } else {
        transpose(w, n_out, n_in, scratch);
        for (dj, dxj) in delta.chunks_exact(n_out).zip(dx.chunks_exact_mut(n_in)) {
            for (i, v) in dxj.iter_mut().enumerate() {
                *v = dot(&scratch[i * n_out..(i + 1) * n_out], dj);
            }
        }
    }
}

/// Row-major `rows x cols` into row-major `cols x rows`.
#[inline(always)]
fn transpose<T: Real>(a: &[T], rows: usize, cols: usize, out: &mut Vec<T>) {
    out.clear();
    out.resize(rows * cols, T::zero());
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = a[r * cols + c];
        }
    }
}

/// `y += a x`.
#[inline(always)]
fn axpy<T: Real>(a: T, x: &[T], y: &mut [T]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * *xi;
    }
}

/// Dot product with eight independent partial sums in two 4-lane groups (vectorises; fixed
/// summation order).
#[inline(always)]
fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut lo = [T::zero(); 4];
    let mut hi = [T::zero(); 4];
    let mut ca = a.chunks_exact(8);
    let mut cb = b.chunks_exact(8);
    for (x, y) in (&mut ca).zip(&mut cb) {
        let x: &[T; 8] = x.try_into().expect("chunk of 8");
        let y: &[T; 8] = y.try_into().expect("chunk of 8");
        for k in 0..4 {
            lo[k] += x[k] * y[k];
            hi[k] += x[k + 4] * y[k + 4];
        }
    }
    let mut tail = T::zero();
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        tail += *x * *y;
    }
    let s: [T; 4] = std::array::from_fn(|k| lo[k] + hi[k]);
    ((s[0] + s[2]) + (s[1] + s[3])) + tail
}

/// Applies [`tanh`] to every element (vectorised, with AVX2 where the CPU has it; the result is
/// bitwise the same either way).
pub fn tanh_in_place(z: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time).
        return unsafe { tanh_slice_avx2(z) };
    }
    tanh_slice(z)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn tanh_slice_avx2<T: Real>(z: &mut [T]) {
    tanh_slice(z)
}

#[inline(always)]
fn tanh_slice<T: Real>(z: &mut [T]) {
    for v in z {
        *v = v.fast_tanh();
    }
}

/// Whether the AVX2 builds of the hot loops can run. Those builds compute exactly the same
/// floating-point operations in the same order (Rust never contracts `a * b + c` into an FMA),
/// so results do not depend on it; only the vector width does.
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn random_batch(rng: &mut ChaCha8Rng, n: usize, d: usize, o: usize) -> (Vec<f64>, Vec<f64>) {
        let x = (0..n * d).map(|_| 2.0 * rng.random::<f64>() - 1.0).collect();
        let y = (0..n * o).map(|_| 2.0 * rng.random::<f64>() - 1.0).collect();
        (x, y)
    }

    fn rel_err(a: f64, b: f64) -> f64 {
        (a - b).abs() / (a.abs() + b.abs()).max(1e-8)
    }

    /// Central difference of the loss at parameter `p`.
    fn fd(net: &Mlp, x: &[f64], y: &[f64], p: usize) -> f64 {
        let h = 1e-5 * (1.0 + net.params()[p].abs());
        let mut plus = net.clone();
        plus.params_mut()[p] += h;
        let mut minus = net.clone();
        minus.params_mut()[p] -= h;
        (plus.loss(x, y) - minus.loss(x, y)) / (2.0 * h)
    }

    /// Largest relative error of the analytic gradient over the given parameters.
    fn max_grad_error(net: &Mlp, x: &[f64], y: &[f64], which: &[usize]) -> f64 {
        let mut g = vec![f64::NAN; net.n_params()];
        let loss = net.loss_and_grad(x, y, &mut g);
        assert!((loss - net.loss(x, y)).abs() <= 1e-15 * loss.max(1.0));
        which.iter().map(|&p| rel_err(g[p], fd(net, x, y, p))).fold(0.0, f64::max)
    }

    #[test]
    fn gradient_matches_finite_differences_every_parameter() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        // Batch 13 takes the gemm path for the 8x7 layer; batch 3 the thin loops everywhere;
        // [5, 3, 9, 2] exercises thin-hidden and multi-output branches.
        for (sizes, n) in
            [(vec![5, 8, 7, 1], 13), (vec![5, 8, 7, 1], 3), (vec![5, 3, 9, 2], 11), (vec![6, 12, 10, 7], 9)]
        {
            let mut net = Mlp::new(&sizes, &mut rng);
            // Non-zero biases so their gradients are exercised away from the init.
            for p in net.params_mut() {
                *p += 0.1 * (2.0 * rng.random::<f64>() - 1.0);
            }
            let (x, y) = random_batch(&mut rng, n, sizes[0], *sizes.last().unwrap());
            let all: Vec<usize> = (0..net.n_params()).collect();
            let err = max_grad_error(&net, &x, &y, &all);
            eprintln!("sizes {sizes:?} batch {n}: max rel err {err:.3e}");
            assert!(err < 1e-5, "sizes {sizes:?} batch {n}: max rel err {err}");
        }
    }

    #[test]
    fn gradient_matches_finite_differences_paper_size() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let net = Mlp::new(&[5, 64, 64, 1], &mut rng);
        let (x, y) = random_batch(&mut rng, 64, 5, 1);
        let mut which: Vec<usize> = (0..300).map(|_| rng.random_range(0..net.n_params())).collect();
        // Always include the output bias and the first input weight.
        which.push(net.n_params() - 1);
        which.push(0);
        let err = max_grad_error(&net, &x, &y, &which);
        eprintln!("[5, 64, 64, 1] batch 64: max rel err {err:.3e}");
        assert!(err < 1e-5, "max rel err {err}");
    }

    #[test]
    fn forward_one_equals_batched_forward() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let net = Mlp::new(&[5, 64, 64, 1], &mut rng);
        let (x, _) = random_batch(&mut rng, 40, 5, 1);
        let mut out = vec![0.0; 40];
        net.forward_batch(&x, &mut out);
        for (j, xj) in x.chunks_exact(5).enumerate() {
            let one = net.forward_one(xj);
            assert!((one - out[j]).abs() <= 1e-12, "{one} vs {}", out[j]);
        }
        // A net wider than the stack buffers goes through the heap path.
        let wide = Mlp::new(&[5, 300, 1], &mut rng);
        let mut o = [0.0];
        wide.forward_batch(&x[..5], &mut o);
        assert!((wide.forward_one(&x[..5]) - o[0]).abs() <= 1e-12);
    }

    #[test]
    fn loss_is_mse_of_forward() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let net = Mlp::new(&[5, 16, 1], &mut rng);
        let (x, y) = random_batch(&mut rng, 7, 5, 1);
        let mse: f64 =
            x.chunks_exact(5).zip(&y).map(|(xj, yj)| (net.forward_one(xj) - yj).powi(2)).sum::<f64>() / 7.0;
        assert!((net.loss(&x, &y) - mse).abs() < 1e-14);
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_builds_are_bitwise_identical_to_portable() {
        if !has_avx2() {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let net = Mlp::new(&[5, 64, 64, 1], &mut rng);
        let (x, y) = random_batch(&mut rng, 64, 5, 1);
        let (mut ws1, mut ws2) = (Workspace::new(), Workspace::new());
        let (mut g1, mut g2) = (vec![0.0; net.n_params()], vec![0.0; net.n_params()]);
        let (mut l1, mut l2) = ([0.0], [0.0]);
        let p = net.params();
        net.loss_and_grads_impl(p, &mut ws1.wide, &x, &y, &[64], &mut [&mut g1], &mut l1);
        // SAFETY: AVX2 checked above.
        unsafe { net.loss_and_grads_avx2(p, &mut ws2.wide, &x, &y, &[64], &mut [&mut g2], &mut l2) };
        assert_eq!(l1[0].to_bits(), l2[0].to_bits());
        assert_eq!(g1, g2);
        let o1 = net.forward_one_impl(p, &x[..5]);
        // SAFETY: AVX2 checked above.
        let o2 = unsafe { net.forward_one_avx2(p, &x[..5]) };
        assert_eq!(o1.to_bits(), o2.to_bits());
        let mut t1: Vec<f64> = (0..1001).map(|k| (k as f64 - 500.0) * 0.013).collect();
        let mut t2 = t1.clone();
        tanh_slice(&mut t1);
        // SAFETY: AVX2 checked above.
        unsafe { tanh_slice_avx2(&mut t2) };
        assert_eq!(t1, t2);
        let mut t1: Vec<f32> = (0..1001).map(|k| (k as f32 - 500.0) * 0.013).collect();
        let mut t2 = t1.clone();
        tanh_slice(&mut t1);
        // SAFETY: AVX2 checked above.
        unsafe { tanh_slice_avx2(&mut t2) };
        assert_eq!(t1, t2);
    }

    /// One pass over two batches gives each batch's loss and gradient exactly as two passes.
    #[test]
    fn pair_gradient_equals_two_separate_gradients_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let net = Mlp::new(&[5, 64, 64, 1], &mut rng);
        for (n_a, n_b) in [(64, 64), (64, 37), (6, 64), (64, 6), (3, 64), (64, 0), (1, 1), (200, 513)] {
            let (x, y) = random_batch(&mut rng, n_a + n_b, 5, 1);
            let mut ws = Workspace::new();
            let (mut ga, mut gb) = (vec![0.0; net.n_params()], vec![0.0; net.n_params()]);
            let (la, lb) = net.loss_and_grad_pair_with(&mut ws, &x, &y, n_a, &mut ga, &mut gb);
            let (mut ea, mut eb) = (vec![0.0; net.n_params()], vec![0.0; net.n_params()]);
            let ka = net.loss_and_grad(&x[..5 * n_a], &y[..n_a], &mut ea);
            let kb = net.loss_and_grad(&x[5 * n_a..], &y[n_a..], &mut eb);
            assert_eq!((la.to_bits(), lb.to_bits()), (ka.to_bits(), kb.to_bits()), "{n_a}+{n_b}");
            let bits = |g: &[f64]| g.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&ga), bits(&ea), "{n_a}+{n_b}: gradient A");
            assert_eq!(bits(&gb), bits(&eb), "{n_a}+{n_b}: gradient B");
        }
    }

    /// The `f32` passes compute what the `f64` ones do, to single precision: the loss and every
    /// gradient entry against the `f64` gradient (relative to the gradient's largest entry),
    /// for the paper's network and batch, a pair of batches, and thin layers.
    #[test]
    fn f32_passes_match_f64_to_single_precision() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for (sizes, n_a, n_b) in
            [(vec![5, 64, 64, 1], 64, 64), (vec![5, 8, 7, 1], 13, 0), (vec![5, 3, 9, 2], 11, 9)]
        {
            let net64 = Mlp::new(&sizes, &mut rng);
            let net32 = net64.clone().with_precision(Precision::F32);
            let (x, y) = random_batch(&mut rng, n_a + n_b, sizes[0], *sizes.last().unwrap());
            let mut ws = Workspace::new();
            let np = net64.n_params();
            let (mut a64, mut b64, mut a32, mut b32) =
                (vec![0.0; np], vec![0.0; np], vec![0.0; np], vec![0.0; np]);
            let l64 = net64.loss_and_grad_pair_with(&mut ws, &x, &y, n_a, &mut a64, &mut b64);
            let l32 = net32.loss_and_grad_pair_with(&mut ws, &x, &y, n_a, &mut a32, &mut b32);
            assert!(
                rel_err(l64.0, l32.0) < 1e-5 && (n_b == 0 || rel_err(l64.1, l32.1) < 1e-5),
                "{l64:?} {l32:?}"
            );
            for (g64, g32) in [(&a64, &a32), (&b64, &b32)] {
                let scale = g64.iter().fold(0.0f64, |m, g| m.max(g.abs())).max(1e-300);
                let worst = g64.iter().zip(g32).fold(0.0f64, |m, (a, b)| m.max((a - b).abs() / scale));
                assert!(worst < 1e-5, "sizes {sizes:?}: gradient error {worst:e} of the largest entry");
                assert!(g32.iter().any(|&g| g != 0.0) || n_b == 0);
            }
            // The f32 gradient is the exact gradient of the f32 network, not of the f64 one:
            // it differs from f64 in the last digits (the precision does something).
            assert_ne!(a64, a32);
            let outs = (n_a + n_b) * net64.output_dim();
            let (mut out64, mut out32) = (vec![0.0; outs], vec![0.0; outs]);
            net64.forward_batch_with(&mut ws, &x, &mut out64);
            net32.forward_batch_with(&mut ws, &x, &mut out32);
            for (a, b) in out64.iter().zip(&out32) {
                assert!((a - b).abs() < 1e-5 * (1.0 + a.abs()), "{a} vs {b}");
            }
            let pooled = (l32.0 * n_a as f64 + l32.1 * n_b as f64) / (n_a + n_b) as f64;
            assert!(rel_err(net32.loss_with(&mut ws, &x, &y), pooled) < 1e-5);
        }
    }

    /// In `f32`, one input through `forward_one` equals the batched pass bit for bit at the
    /// paper's size (both are the same `f32` arithmetic on the same rounded parameters).
    #[test]
    fn f32_forward_one_equals_batched_forward() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let net = Mlp::new(&[5, 64, 64, 1], &mut rng).with_precision(Precision::F32);
        let (x, _) = random_batch(&mut rng, 3, 5, 1);
        let mut out = vec![0.0; 3];
        net.forward_batch(&x, &mut out);
        for (j, xj) in x.chunks_exact(5).enumerate() {
            assert!((net.forward_one(xj) - out[j]).abs() <= 1e-6, "{} vs {}", net.forward_one(xj), out[j]);
        }
    }

    /// The cached f32 parameters of single-input passes follow every change of the parameters.
    #[test]
    fn f32_forward_one_sees_changed_parameters() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let mut net = Mlp::new(&[5, 16, 16, 1], &mut rng).with_precision(Precision::F32);
        let (x, _) = random_batch(&mut rng, 1, 5, 1);
        let before = net.forward_one(&x);
        let last = net.n_params() - 1; // the output bias
        net.params_mut()[last] += 0.5;
        let after = net.forward_one(&x);
        assert!((after - before - 0.5).abs() < 1e-6, "{before} -> {after}");
        let mut out = [0.0];
        net.forward_batch(&x, &mut out);
        assert!((after - out[0]).abs() <= 1e-6, "{after} vs the batched {}", out[0]);
        let copy = net.clone();
        assert_eq!(copy, net);
        assert_eq!(copy.forward_one(&x).to_bits(), after.to_bits());
    }

    /// The precision survives serialisation, and is absent from a default (`f64`) network's
    /// form, which therefore reads as it always did.
    #[test]
    fn precision_round_trips_and_is_absent_at_the_default() {
        let net = Mlp::new(&[5, 4, 1], &mut ChaCha8Rng::seed_from_u64(9));
        assert!(!serde_json::to_string(&net).unwrap().contains("precision"));
        let json = serde_json::to_string(&net.clone().with_precision(Precision::F32)).unwrap();
        assert!(json.contains(r#""precision":"f32""#), "{json}");
        assert_eq!(serde_json::from_str::<Mlp>(&json).unwrap().precision(), Precision::F32);
        let bytes = rmp_serde::to_vec_named(&net.clone().with_precision(Precision::F32)).unwrap();
        assert_eq!(rmp_serde::from_slice::<Mlp>(&bytes).unwrap(), net.with_precision(Precision::F32));
    }

    #[test]
    fn init_is_seeded_and_xavier() {
        let a = Mlp::new(&[5, 64, 64, 1], &mut ChaCha8Rng::seed_from_u64(7));
        let b = Mlp::new(&[5, 64, 64, 1], &mut ChaCha8Rng::seed_from_u64(7));
        let c = Mlp::new(&[5, 64, 64, 1], &mut ChaCha8Rng::seed_from_u64(8));
        assert_eq!(a.n_params(), 5 * 64 + 64 + 64 * 64 + 64 + 64 + 1);
        assert_eq!(a, b);
        assert_ne!(a, c);
        let (w, bias) = a.layer_ranges(1);
        let limit = (6.0f64 / 128.0).sqrt();
        assert!(a.params()[w.clone()].iter().all(|p| p.abs() <= limit));
        let max = a.params()[w].iter().fold(0.0f64, |m, p| m.max(p.abs()));
        assert!(max > 0.9 * limit);
        assert!(a.params()[bias].iter().all(|&p| p == 0.0));
    }

    #[test]
    fn serde_round_trip_and_validation() {
        let net = Mlp::new(&[5, 4, 1], &mut ChaCha8Rng::seed_from_u64(9));
        let json = serde_json::to_string(&net).unwrap();
        let back: Mlp = serde_json::from_str(&json).unwrap();
        assert_eq!(back.sizes(), net.sizes());
        for (a, b) in back.params().iter().zip(net.params()) {
            assert!((a - b).abs() <= 1e-15 * a.abs().max(1e-300));
        }
        let bad = r#"{"sizes":[5,4,1],"params":[0.0]}"#;
        assert!(serde_json::from_str::<Mlp>(bad).is_err());
        assert!(Mlp::from_params(&[5], vec![]).is_err());
        assert!(Mlp::from_params(&[5, 0, 1], vec![]).is_err());
    }

    #[test]
    fn check_sizes_compares_the_layers() {
        let m = Mlp::new(&[5, 8, 1], &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(m.check_sizes(&[5, 8, 1], "p"), Ok(()));
        // [5, 2, 11, 1] has the same 57 parameters: only the sizes tell them apart.
        let same_count = Mlp::from_params(&[5, 2, 11, 1], m.params().to_vec()).unwrap();
        let e = same_count.check_sizes(&[5, 8, 1], "p").unwrap_err();
        assert_eq!(e.0, "p.sizes");
        assert!(e.1.contains("[5, 2, 11, 1]") && e.1.contains("[5, 8, 1]"), "{}", e.1);
        // Sizes whose parameter count overflows are an error, not a panic.
        assert_eq!(Mlp::from_params(&[5, usize::MAX, 2], Vec::new()), Err(MlpError::TooLarge));
    }
}
