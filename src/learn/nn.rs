//! A small, dependency-light f32 multi-layer perceptron for the learning core.
//!
//! What it is for: the actor and critic networks of [`crate::learn::ddpg`]. It is a plain
//! fully-connected net with ReLU hidden layers and a tanh or identity output, evaluated on a
//! row-major batch (`[batch, features]`), with a hand-written backward pass that yields both the
//! parameter gradients and the gradient with respect to the input (the DDPG actor update needs
//! dQ/da from the critic, whose input is `concat(state, action)`).
//!
//! All matrix products go straight to `matrixmultiply::sgemm` with explicit strides (transposes
//! are expressed as strides, never materialised); element-wise work is plain slice loops. With the
//! crate's default features `matrixmultiply` is single-threaded, so results are deterministic:
//! same seed, same inputs -> bit-identical outputs.
//!
//! # Parameter layout
//! All parameters live in one flat `Vec<f32>` so that Adam and soft target updates are single
//! loops. For layer `l` (0-based, `sizes[l] -> sizes[l+1]`) the weight `W_l` comes first, shape
//! `[out, in]` row-major (PyTorch's `nn.Linear` convention, `y = x W^T + b`), followed by the
//! bias `b_l`, shape `[out]`. [`Mlp::layer_ranges`] gives the offsets.

use rand::Rng;

/// Activation applied to the output layer (hidden layers are always ReLU).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum OutputActivation {
    /// `y = z` (critic / value heads).
    Identity,
    /// `y = tanh(z)`, output in (-1, 1) (deterministic actor heads).
    Tanh,
}

impl OutputActivation {
    /// Stable name used in checkpoints (`"identity"` or `"tanh"`).
    pub fn name(self) -> &'static str {
        match self {
            OutputActivation::Identity => "identity",
            OutputActivation::Tanh => "tanh",
        }
    }

    /// Inverse of [`OutputActivation::name`].
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "identity" => Some(OutputActivation::Identity),
            "tanh" => Some(OutputActivation::Tanh),
            _ => None,
        }
    }
}

/// Offsets of one layer's weight and bias inside the flat parameter vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayerRange {
    /// Input width of the layer.
    pub fan_in: usize,
    /// Output width of the layer.
    pub fan_out: usize,
    /// Offset of `W` (`[fan_out, fan_in]`, row-major).
    pub weight: usize,
    /// Offset of `b` (`[fan_out]`).
    pub bias: usize,
}

/// A fully-connected net: ReLU hidden layers, [`OutputActivation`] on the last layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    out_act: OutputActivation,
    layers: Vec<LayerRange>,
    params: Vec<f32>,
}

/// Per-batch scratch space: keeps every layer's activations from the last forward pass for use by
/// [`Mlp::backward`]. Reused across calls; it grows when the batch grows and never shrinks.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    batch: usize,
    /// `acts[0]` is the input, `acts[l + 1]` the (post-activation) output of layer `l`.
    acts: Vec<Vec<f32>>,
    delta: Vec<f32>,
    delta_prev: Vec<f32>,
}

impl Workspace {
    /// An empty workspace; buffers are sized on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// Output of the last forward pass, `[batch, out]` row-major.
    pub fn output(&self) -> &[f32] {
        self.acts.last().map(|v| v.as_slice()).unwrap_or(&[])
    }

    /// Batch size of the last forward pass.
    pub fn batch(&self) -> usize {
        self.batch
    }
}

/// Scratch space of [`Mlp::forward_one`]: two activation buffers, reused across calls.
#[derive(Debug, Clone, Default)]
pub struct InferenceScratch {
    a: Vec<f32>,
    b: Vec<f32>,
}

/// A dot product in eight independent lanes, so the compiler can keep them in one SIMD register
/// (a single running sum is a dependency chain it may not reorder).
fn dot(x: &[f32], y: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let (xc, yc) = (x.chunks_exact(8), y.chunks_exact(8));
    let tail: f32 = xc
        .remainder()
        .iter()
        .zip(yc.remainder())
        .map(|(a, b)| a * b)
        .sum();
    for (a, b) in xc.zip(yc) {
        for k in 0..8 {
            lanes[k] += a[k] * b[k];
        }
    }
    lanes.iter().sum::<f32>() + tail
}

/// `C[m x n] = alpha * A[m x k] * B[k x n] + beta * C`, with arbitrary (row, column) strides.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    rsa: usize,
    csa: usize,
    b: &[f32],
    rsb: usize,
    csb: usize,
    beta: f32,
    c: &mut [f32],
    rsc: usize,
    csc: usize,
) {
    // Bounds: the largest index touched in each operand must exist.
    assert!(m == 0 || k == 0 || a.len() > (m - 1) * rsa + (k - 1) * csa);
    assert!(k == 0 || n == 0 || b.len() > (k - 1) * rsb + (n - 1) * csb);
    assert!(m == 0 || n == 0 || c.len() > (m - 1) * rsc + (n - 1) * csc);
    // SAFETY: the asserts above guarantee every element addressed through the given strides lies
    // inside the slices; `c` does not alias `a` or `b` (distinct borrows).
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            beta,
            c.as_mut_ptr(),
            rsc as isize,
            csc as isize,
        );
    }
}

impl Mlp {
    /// A net with layer widths `sizes` (`[in, hidden.., out]`, at least two entries, all > 0).
    ///
    /// Initialisation (deterministic given `rng`): hidden (ReLU) layers He-uniform,
    /// `W ~ U(-sqrt(6/fan_in), sqrt(6/fan_in))`; the output layer Xavier-uniform,
    /// `W ~ U(-sqrt(6/(fan_in+fan_out)), +..)`, scaled by `out_scale` (1.0 = plain Xavier; DDPG
    /// uses a small final layer so the initial policy and Q estimates are near zero). Biases 0.
    pub fn new<R: Rng + ?Sized>(
        sizes: &[usize],
        out_act: OutputActivation,
        out_scale: f32,
        rng: &mut R,
    ) -> Self {
        let mut net = Self::zeros(sizes, out_act);
        let nl = net.layers.len();
        for (l, lr) in net.layers.clone().iter().enumerate() {
            let limit = if l + 1 < nl {
                (6.0 / lr.fan_in as f64).sqrt() as f32
            } else {
                out_scale * (6.0 / (lr.fan_in + lr.fan_out) as f64).sqrt() as f32
            };
            for w in &mut net.params[lr.weight..lr.bias] {
                *w = rng.random_range(-limit..=limit);
            }
        }
        net
    }

    /// A net of the given shape with every parameter 0 (used when loading a checkpoint).
    pub fn zeros(sizes: &[usize], out_act: OutputActivation) -> Self {
        assert!(
            sizes.len() >= 2,
            "an MLP needs at least input and output sizes"
        );
        assert!(sizes.iter().all(|&s| s > 0), "layer sizes must be positive");
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        let mut off = 0;
        for w in sizes.windows(2) {
            let (fan_in, fan_out) = (w[0], w[1]);
            layers.push(LayerRange {
                fan_in,
                fan_out,
                weight: off,
                bias: off + fan_in * fan_out,
            });
            off += fan_in * fan_out + fan_out;
        }
        Self {
            sizes: sizes.to_vec(),
            out_act,
            layers,
            params: vec![0.0; off],
        }
    }

    /// Layer widths `[in, hidden.., out]`.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Input width.
    pub fn in_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Output width.
    pub fn out_dim(&self) -> usize {
        *self.sizes.last().unwrap()
    }

    /// Output activation.
    pub fn output_activation(&self) -> OutputActivation {
        self.out_act
    }

    /// Where each layer's weight and bias sit in [`Mlp::params`].
    pub fn layer_ranges(&self) -> &[LayerRange] {
        &self.layers
    }

    /// Number of scalar parameters.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// All parameters, flat (see the module docs for the layout).
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// All parameters, flat and mutable.
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Multiply-adds of one forward pass for one sample (sum of `fan_in * fan_out`).
    pub fn macs_per_sample(&self) -> usize {
        self.layers.iter().map(|l| l.fan_in * l.fan_out).sum()
    }

    /// Batched forward pass. `x` is `[batch, in]` row-major. The activations are kept in `ws`
    /// for [`Mlp::backward`]; the returned slice is the output, `[batch, out]` row-major.
    pub fn forward<'w>(&self, x: &[f32], batch: usize, ws: &'w mut Workspace) -> &'w [f32] {
        assert_eq!(x.len(), batch * self.in_dim(), "input is not [batch, in]");
        ws.batch = batch;
        ws.acts.resize_with(self.sizes.len(), Vec::new);
        for (a, &s) in ws.acts.iter_mut().zip(&self.sizes) {
            a.resize(batch * s, 0.0);
        }
        ws.acts[0].copy_from_slice(x);
        let nl = self.layers.len();
        for (l, lr) in self.layers.iter().enumerate() {
            let (lo, hi) = ws.acts.split_at_mut(l + 1);
            let input = &lo[l];
            let out = &mut hi[0];
            // out = input [B x in] * W^T [in x out]; W is [out, in] row-major, so W^T has
            // row stride 1 and column stride `in`.
            let w = &self.params[lr.weight..lr.bias];
            let b = &self.params[lr.bias..lr.bias + lr.fan_out];
            sgemm(
                batch, lr.fan_in, lr.fan_out, input, lr.fan_in, 1, w, 1, lr.fan_in, 0.0, out,
                lr.fan_out, 1,
            );
            let last = l + 1 == nl;
            for row in out.chunks_exact_mut(lr.fan_out) {
                if !last {
                    for (y, &bb) in row.iter_mut().zip(b) {
                        let z = *y + bb;
                        *y = if z > 0.0 { z } else { 0.0 };
                    }
                } else {
                    match self.out_act {
                        OutputActivation::Identity => {
                            for (y, &bb) in row.iter_mut().zip(b) {
                                *y += bb;
                            }
                        }
                        OutputActivation::Tanh => {
                            for (y, &bb) in row.iter_mut().zip(b) {
                                *y = (*y + bb).tanh();
                            }
                        }
                    }
                }
            }
        }
        ws.output()
    }

    /// Forward pass of one input row for inference (the serving path): each output is the dot
    /// product of a weight row with the input, read in place. sgemm packs both operands into
    /// panels on every call, which for a single row costs more than the product itself. Agrees
    /// with [`Mlp::forward`] up to f32 rounding (the sums run in another order), so training,
    /// whose results are reproduced bit for bit, keeps using `forward`. `scratch` is reused
    /// across calls; the output is returned as a slice of it.
    pub fn forward_one<'s>(&self, x: &[f32], scratch: &'s mut InferenceScratch) -> &'s [f32] {
        assert_eq!(
            x.len(),
            self.in_dim(),
            "input is not one row of the net's input width"
        );
        let InferenceScratch { a, b } = scratch;
        a.clear();
        a.extend_from_slice(x);
        let nl = self.layers.len();
        for (l, lr) in self.layers.iter().enumerate() {
            let w = &self.params[lr.weight..lr.bias];
            let bias = &self.params[lr.bias..lr.bias + lr.fan_out];
            b.clear();
            b.extend(
                w.chunks_exact(lr.fan_in)
                    .zip(bias)
                    .map(|(row, &bb)| dot(row, a) + bb),
            );
            if l + 1 < nl {
                b.iter_mut().for_each(|y| *y = y.max(0.0));
            } else if self.out_act == OutputActivation::Tanh {
                b.iter_mut().for_each(|y| *y = y.tanh());
            }
            std::mem::swap(a, b);
        }
        a
    }

    /// Backward pass through the activations of the last [`Mlp::forward`] on `ws`.
    ///
    /// `d_out` is dL/dy for the net output `y` (`[batch, out]`). If `grads` is given it is
    /// overwritten with dL/dθ in the flat parameter layout (length [`Mlp::num_params`]). If
    /// `d_input` is given it is overwritten with dL/dx (`[batch, in]`). Skipping either saves
    /// its matrix products (the actor update needs only the critic's input gradient).
    pub fn backward(
        &self,
        ws: &mut Workspace,
        d_out: &[f32],
        mut grads: Option<&mut [f32]>,
        mut d_input: Option<&mut [f32]>,
    ) {
        let batch = ws.batch;
        assert_eq!(ws.acts.len(), self.sizes.len(), "backward before forward");
        assert_eq!(
            d_out.len(),
            batch * self.out_dim(),
            "d_out is not [batch, out]"
        );
        if let Some(g) = grads.as_deref() {
            assert_eq!(g.len(), self.params.len(), "grads has the wrong length");
        }
        if let Some(d) = d_input.as_deref() {
            assert_eq!(d.len(), batch * self.in_dim(), "d_input is not [batch, in]");
        }
        let nl = self.layers.len();
        // delta = dL/dz of the output layer.
        let mut delta = std::mem::take(&mut ws.delta);
        let mut delta_prev = std::mem::take(&mut ws.delta_prev);
        delta.clear();
        let y = &ws.acts[nl];
        match self.out_act {
            OutputActivation::Identity => delta.extend_from_slice(d_out),
            OutputActivation::Tanh => {
                delta.extend(d_out.iter().zip(y).map(|(&d, &t)| d * (1.0 - t * t)))
            }
        }
        for l in (0..nl).rev() {
            let lr = self.layers[l];
            let input = &ws.acts[l];
            if let Some(g) = grads.as_deref_mut() {
                // dW [out x in] = delta^T [out x B] * input [B x in].
                let (gw, gb) = g[lr.weight..lr.bias + lr.fan_out].split_at_mut(lr.bias - lr.weight);
                sgemm(
                    lr.fan_out, batch, lr.fan_in, &delta, 1, lr.fan_out, input, lr.fan_in, 1, 0.0,
                    gw, lr.fan_in, 1,
                );
                gb.fill(0.0);
                for row in delta.chunks_exact(lr.fan_out) {
                    for (s, &d) in gb.iter_mut().zip(row) {
                        *s += d;
                    }
                }
            }
            let need_dx = l > 0 || d_input.is_some();
            if !need_dx {
                break;
            }
            // dX [B x in] = delta [B x out] * W [out x in], computed as the transposed problem
            // dX^T = W^T delta^T: matrixmultiply packs W, the big operand, fast only when it is
            // contiguous along the packing direction, which W^T (row stride 1) is.
            let w = &self.params[lr.weight..lr.bias];
            let target: &mut [f32] = if l == 0 {
                d_input.as_deref_mut().unwrap()
            } else {
                delta_prev.resize(batch * lr.fan_in, 0.0);
                &mut delta_prev
            };
            sgemm(
                lr.fan_in, lr.fan_out, batch, w, 1, lr.fan_in, &delta, 1, lr.fan_out, 0.0, target,
                1, lr.fan_in,
            );
            if l > 0 {
                // Through the ReLU of layer l-1: its output is `input`.
                // Always-write select: compiles to a vector blend (a conditional store was a
                // branch per element, ~10% of an update under misprediction).
                for (d, &a) in delta_prev.iter_mut().zip(input.iter()) {
                    *d = if a > 0.0 { *d } else { 0.0 };
                }
                std::mem::swap(&mut delta, &mut delta_prev);
            }
        }
        ws.delta = delta;
        ws.delta_prev = delta_prev;
    }

    /// Polyak / soft target update: `self = tau * src + (1 - tau) * self`.
    pub fn soft_update_from(&mut self, src: &Mlp, tau: f32) {
        assert_eq!(
            self.sizes, src.sizes,
            "soft update between different shapes"
        );
        polyak(&mut self.params, &src.params, tau);
    }
}

/// `target = tau * source + (1 - tau) * target`, entry by entry (soft target updates).
pub(crate) fn polyak(target: &mut [f32], source: &[f32], tau: f32) {
    assert_eq!(
        target.len(),
        source.len(),
        "soft update between different shapes"
    );
    for (t, &s) in target.iter_mut().zip(source) {
        *t = tau * s + (1.0 - tau) * *t;
    }
}

/// Adam (Kingma & Ba 2015) over a flat parameter vector, with bias correction.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// Learning rate (step size).
    pub lr: f32,
    /// First-moment decay; default 0.9.
    pub beta1: f32,
    /// Second-moment decay; default 0.999.
    pub beta2: f32,
    /// Denominator fuzz; default 1e-8.
    pub eps: f32,
    /// First-moment estimates, one per parameter.
    pub m: Vec<f32>,
    /// Second-moment estimates, one per parameter.
    pub v: Vec<f32>,
    /// Number of steps taken so far.
    pub t: u64,
}

impl Adam {
    /// Adam with learning rate `lr`, betas (0.9, 0.999), eps 1e-8, for `n` parameters.
    pub fn new(n: usize, lr: f32) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One descent step: `params -= lr * m_hat / (sqrt(v_hat) + eps)`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        assert_eq!(params.len(), self.m.len());
        assert_eq!(grads.len(), self.m.len());
        self.t += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let bc1 = 1.0 - (b1 as f64).powf(self.t as f64);
        let bc2 = 1.0 - (b2 as f64).powf(self.t as f64);
        // Fold both corrections into the step size: lr * sqrt(bc2) / bc1, eps scaled alike.
        let step = (self.lr as f64 * bc2.sqrt() / bc1) as f32;
        let eps = (self.eps as f64 * bc2.sqrt()) as f32;
        for (((p, &g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= step * *m / (v.sqrt() + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Independent f64 forward pass written from the definition (per-sample loops, no GEMM).
    fn forward_f64(net: &Mlp, params: &[f64], x: &[f64]) -> Vec<f64> {
        let mut a = x.to_vec();
        let nl = net.layers.len();
        for (l, lr) in net.layers.iter().enumerate() {
            let mut z = vec![0.0; lr.fan_out];
            for (o, zo) in z.iter_mut().enumerate() {
                let mut s = params[lr.bias + o];
                for i in 0..lr.fan_in {
                    s += params[lr.weight + o * lr.fan_in + i] * a[i];
                }
                *zo = if l + 1 < nl {
                    s.max(0.0)
                } else {
                    match net.out_act {
                        OutputActivation::Identity => s,
                        OutputActivation::Tanh => s.tanh(),
                    }
                };
            }
            a = z;
        }
        a
    }

    /// Loss L = sum_{b,o} c[b,o] * y[b,o] with fixed coefficients c, so dL/dy = c.
    fn loss_f64(net: &Mlp, params: &[f64], x: &[f64], batch: usize, c: &[f64]) -> f64 {
        let (ni, no) = (net.in_dim(), net.out_dim());
        let mut s = 0.0;
        for b in 0..batch {
            let y = forward_f64(net, params, &x[b * ni..(b + 1) * ni]);
            for o in 0..no {
                s += c[b * no + o] * y[o];
            }
        }
        s
    }

    fn setup() -> (Mlp, Vec<f32>, Vec<f32>, usize) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let net = Mlp::new(&[5, 7, 6, 3], OutputActivation::Tanh, 1.0, &mut rng);
        let batch = 4;
        let x: Vec<f32> = (0..batch * 5)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let c: Vec<f32> = (0..batch * 3)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        (net, x, c, batch)
    }

    /// Max relative error `|a - r| / max(|r|, floor)` over all entries.
    fn max_rel_err(a: &[f32], r: &[f64], floor: f64) -> f64 {
        a.iter()
            .zip(r)
            .map(|(&a, &r)| (a as f64 - r).abs() / r.abs().max(floor))
            .fold(0.0, f64::max)
    }

    /// Central differences in f64 (h = 1e-6) of the independent f64 forward pass.
    fn numeric_grads(net: &Mlp, x: &[f32], c: &[f32], batch: usize) -> (Vec<f64>, Vec<f64>) {
        let p: Vec<f64> = net.params.iter().map(|&v| v as f64).collect();
        let xd: Vec<f64> = x.iter().map(|&v| v as f64).collect();
        let cd: Vec<f64> = c.iter().map(|&v| v as f64).collect();
        let h = 1e-6;
        let mut gp = vec![0.0; p.len()];
        for i in 0..p.len() {
            let (mut pp, mut pm) = (p.clone(), p.clone());
            pp[i] += h;
            pm[i] -= h;
            gp[i] = (loss_f64(net, &pp, &xd, batch, &cd) - loss_f64(net, &pm, &xd, batch, &cd))
                / (2.0 * h);
        }
        let mut gx = vec![0.0; xd.len()];
        for i in 0..xd.len() {
            let (mut xp, mut xm) = (xd.clone(), xd.clone());
            xp[i] += h;
            xm[i] -= h;
            gx[i] = (loss_f64(net, &p, &xp, batch, &cd) - loss_f64(net, &p, &xm, batch, &cd))
                / (2.0 * h);
        }
        (gp, gx)
    }

    #[test]
    fn learn_nn_forward_matches_reference() {
        let (net, x, _, batch) = setup();
        let mut ws = Workspace::new();
        let y = net.forward(&x, batch, &mut ws).to_vec();
        let p: Vec<f64> = net.params.iter().map(|&v| v as f64).collect();
        for b in 0..batch {
            let xr: Vec<f64> = x[b * 5..(b + 1) * 5].iter().map(|&v| v as f64).collect();
            let r = forward_f64(&net, &p, &xr);
            assert!(max_rel_err(&y[b * 3..(b + 1) * 3], &r, 1e-3) < 1e-5);
        }
    }

    #[test]
    fn learn_nn_forward_one_matches_reference() {
        // The small net (widths not multiples of the 8 dot-product lanes) and one of the
        // served actors' size, both against the f64 definition.
        let (small, x, _, _) = setup();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let big = Mlp::new(&[60, 512, 512, 40], OutputActivation::Tanh, 1.0, &mut rng);
        let xb: Vec<f32> = (0..60)
            .map(|i| ((i * 37 % 17) as f32 - 8.0) / 8.0)
            .collect();
        let mut scratch = InferenceScratch::default();
        for (net, row) in [(&small, &x[..5]), (&big, &xb[..])] {
            let p: Vec<f64> = net.params.iter().map(|&v| v as f64).collect();
            let xr: Vec<f64> = row.iter().map(|&v| v as f64).collect();
            let want = forward_f64(net, &p, &xr);
            let got = net.forward_one(row, &mut scratch).to_vec();
            assert_eq!(got.len(), want.len());
            assert!(max_rel_err(&got, &want, 1e-3) < 1e-5, "{got:?} vs {want:?}");
            // The same result a second time from the reused scratch.
            assert_eq!(net.forward_one(row, &mut scratch), &got[..]);
        }
    }

    #[test]
    fn learn_nn_gradient_check() {
        let (net, x, c, batch) = setup();
        let mut ws = Workspace::new();
        net.forward(&x, batch, &mut ws);
        let mut g = vec![f32::NAN; net.num_params()];
        let mut dx = vec![f32::NAN; x.len()];
        net.backward(&mut ws, &c, Some(&mut g), Some(&mut dx));
        let (gp, gx) = numeric_grads(&net, &x, &c, batch);
        // Sanity: the check is not vacuous (gradients are not all ~0).
        assert!(gp.iter().filter(|v| v.abs() > 1e-2).count() > net.num_params() / 4);
        assert!(gx.iter().all(|v| v.abs() > 0.0));
        // f32 analytic vs f64 numeric: relative 1e-4, floored at 1e-3 for tiny entries.
        let ep = max_rel_err(&g, &gp, 1e-3);
        let ex = max_rel_err(&dx, &gx, 1e-3);
        assert!(ep < 1e-4, "parameter gradient rel err {ep}");
        assert!(ex < 1e-4, "input gradient rel err {ex}");
        // The tolerance is tight enough to catch a 1% error in any single entry.
        let worst = gp
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.abs().partial_cmp(&b.1.abs()).unwrap())
            .unwrap()
            .0;
        let mut bad = g.clone();
        bad[worst] *= 1.01;
        assert!(max_rel_err(&bad, &gp, 1e-3) > 1e-4);
        // ... and a gradient of the wrong output activation (identity instead of tanh).
        let mut ident = net.clone();
        ident.out_act = OutputActivation::Identity;
        let mut ws2 = Workspace::new();
        ident.forward(&x, batch, &mut ws2);
        let mut g2 = vec![0.0; net.num_params()];
        ident.backward(&mut ws2, &c, Some(&mut g2), None);
        assert!(max_rel_err(&g2, &gp, 1e-3) > 1e-2);
    }

    #[test]
    fn learn_nn_backward_partial_outputs_agree() {
        let (net, x, c, batch) = setup();
        let mut ws = Workspace::new();
        net.forward(&x, batch, &mut ws);
        let mut g = vec![0.0; net.num_params()];
        let mut dx = vec![0.0; x.len()];
        net.backward(&mut ws, &c, Some(&mut g), Some(&mut dx));
        let mut g_only = vec![0.0; net.num_params()];
        net.backward(&mut ws, &c, Some(&mut g_only), None);
        let mut dx_only = vec![0.0; x.len()];
        net.backward(&mut ws, &c, None, Some(&mut dx_only));
        assert_eq!(g, g_only);
        assert_eq!(dx, dx_only);
    }

    #[test]
    fn learn_nn_init_is_seeded_and_bounded() {
        let a = Mlp::new(
            &[4, 8, 2],
            OutputActivation::Tanh,
            1.0,
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        let b = Mlp::new(
            &[4, 8, 2],
            OutputActivation::Tanh,
            1.0,
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        let c = Mlp::new(
            &[4, 8, 2],
            OutputActivation::Tanh,
            1.0,
            &mut ChaCha8Rng::seed_from_u64(2),
        );
        assert_eq!(a.params, b.params);
        assert_ne!(a.params, c.params);
        let l0 = a.layers[0];
        let he = (6.0f32 / 4.0).sqrt();
        assert!(a.params[l0.weight..l0.bias].iter().all(|w| w.abs() <= he));
        assert!(a.params[l0.bias..l0.bias + 8].iter().all(|&b| b == 0.0));
        let l1 = a.layers[1];
        let xa = (6.0f32 / 10.0).sqrt();
        assert!(a.params[l1.weight..l1.bias].iter().all(|w| w.abs() <= xa));
    }

    #[test]
    fn learn_adam_first_step_and_soft_update() {
        // Adam's first bias-corrected step is -lr * sign(g) (up to eps), whatever |g|.
        let mut p = vec![1.0f32, 1.0, 1.0];
        let mut opt = Adam::new(3, 0.01);
        opt.step(&mut p, &[0.5, -2.0, 1e-3]);
        for (v, want) in p.iter().zip([0.99f32, 1.01, 0.99]) {
            assert!((v - want).abs() < 1e-5, "{v} vs {want}");
        }
        // Second step with the same gradient: m_hat = g, v_hat = g^2 -> again -lr*sign(g).
        opt.step(&mut p, &[0.5, -2.0, 1e-3]);
        for (v, want) in p.iter().zip([0.98f32, 1.02, 0.98]) {
            assert!((v - want).abs() < 1e-5, "{v} vs {want}");
        }
        let mut t = Mlp::zeros(&[1, 1], OutputActivation::Identity);
        let mut s = Mlp::zeros(&[1, 1], OutputActivation::Identity);
        s.params_mut().copy_from_slice(&[2.0, 4.0]);
        t.params_mut().copy_from_slice(&[1.0, 0.0]);
        t.soft_update_from(&s, 0.25);
        assert_eq!(t.params(), &[1.25, 1.0]);
    }
}
