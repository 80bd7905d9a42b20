//! A single-layer LSTM (Hochreiter & Schmidhuber 1997, with a forget gate) over a batch of
//! sequences, forward and backward through time by hand on `sgemm`, in the style of
//! [`crate::learn::nn`].
//!
//! Per step, for input `x_t` and previous state `(h, c)`:
//! `z = W_x x_t + W_h h + b`, split into the gates `i, f, g, o` (in that order, `H` each);
//! `i = sigma(z_i)`, `f = sigma(z_f)`, `g = tanh(z_g)`, `o = sigma(z_o)`;
//! `c' = f * c + i * g`, `h' = o * tanh(c')`.
//!
//! Sequences are time-major, `[T, B, in]` row-major. The state starts at zero, and is reset to
//! zero before step `t` of sample `b` wherever `reset[t * B + b]` is set (a sub-sequence that
//! starts later than the window; no gradient flows across a reset).
//!
//! # Parameter layout
//! One flat `Vec<f32>`: `W_x` `[4H, in]` row-major, then `W_h` `[4H, H]`, then `b` `[4H]`.
//! Initialisation: uniform in `+-1/sqrt(H)` (PyTorch's), forget-gate bias 1.

use rand::Rng;

use super::nn::{polyak, sgemm};

/// A one-layer LSTM.
#[derive(Debug, Clone, PartialEq)]
pub struct Lstm {
    in_dim: usize,
    hidden: usize,
    params: Vec<f32>,
}

/// Everything the forward pass keeps for the backward pass; reused across calls.
#[derive(Debug, Clone, Default)]
pub struct LstmWorkspace {
    t: usize,
    b: usize,
    x: Vec<f32>,
    reset: Vec<bool>,
    /// Gate activations `[T, B, 4H]`.
    gates: Vec<f32>,
    /// Cell states `[T, B, H]` after each step.
    c: Vec<f32>,
    /// `tanh(c)`.
    tc: Vec<f32>,
    /// Hidden states `[T, B, H]` after each step.
    h: Vec<f32>,
    /// States entering each step (after resets).
    h_prev: Vec<f32>,
    c_prev: Vec<f32>,
    dz: Vec<f32>,
    dh_next: Vec<f32>,
    dc_next: Vec<f32>,
}

impl LstmWorkspace {
    /// An empty workspace.
    pub fn new() -> Self {
        Self::default()
    }

    /// Hidden states of the last forward pass, `[T, B, H]`.
    pub fn hidden_states(&self) -> &[f32] {
        &self.h
    }

    /// The hidden state after the last step, `[B, H]`.
    pub fn last_hidden(&self) -> &[f32] {
        let n = self.h.len() / self.t.max(1);
        &self.h[self.h.len() - n..]
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl Lstm {
    /// An LSTM from `in_dim` inputs to `hidden` units, initialised from `rng`.
    pub fn new<R: Rng + ?Sized>(in_dim: usize, hidden: usize, rng: &mut R) -> Self {
        let mut l = Self::zeros(in_dim, hidden);
        let k = 1.0 / (hidden as f32).sqrt();
        for p in &mut l.params {
            *p = rng.random_range(-k..=k);
        }
        let b = l.bias_offset();
        l.params[b + hidden..b + 2 * hidden].fill(1.0);
        l
    }

    /// All-zero parameters of the given shape (for loading).
    pub fn zeros(in_dim: usize, hidden: usize) -> Self {
        assert!(in_dim > 0 && hidden > 0, "LSTM sizes must be positive");
        Lstm {
            in_dim,
            hidden,
            params: vec![0.0; 4 * hidden * (in_dim + hidden + 1)],
        }
    }

    /// Input width.
    pub fn in_dim(&self) -> usize {
        self.in_dim
    }

    /// Hidden width H.
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// Parameters, flat (see the module docs).
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// Parameters, flat and mutable.
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    fn wh_offset(&self) -> usize {
        4 * self.hidden * self.in_dim
    }

    fn bias_offset(&self) -> usize {
        4 * self.hidden * (self.in_dim + self.hidden)
    }

    /// Polyak update `self = tau * src + (1 - tau) * self`.
    pub fn soft_update_from(&mut self, src: &Lstm, tau: f32) {
        polyak(&mut self.params, &src.params, tau);
    }

    /// Forward over `t` steps of `b` sequences: `x` is `[t, b, in]`; `reset` (empty, or
    /// `[t, b]`) zeroes the state before a step. Returns every hidden state, `[t, b, H]`.
    pub fn forward<'w>(
        &self,
        x: &[f32],
        t: usize,
        b: usize,
        reset: &[bool],
        ws: &'w mut LstmWorkspace,
    ) -> &'w [f32] {
        let (ni, h) = (self.in_dim, self.hidden);
        let g4 = 4 * h;
        assert_eq!(x.len(), t * b * ni, "input is not [T, B, in]");
        assert!(
            reset.is_empty() || reset.len() == t * b,
            "reset is not [T, B]"
        );
        ws.t = t;
        ws.b = b;
        ws.x.clear();
        ws.x.extend_from_slice(x);
        ws.reset.clear();
        ws.reset.extend_from_slice(reset);
        ws.gates.resize(t * b * g4, 0.0);
        for v in [
            &mut ws.c,
            &mut ws.tc,
            &mut ws.h,
            &mut ws.h_prev,
            &mut ws.c_prev,
        ] {
            v.resize(t * b * h, 0.0);
        }
        let wx = &self.params[..self.wh_offset()];
        let wh = &self.params[self.wh_offset()..self.bias_offset()];
        let bias = &self.params[self.bias_offset()..];
        // All input projections at once: Z = X W_x^T, [TB x 4H].
        sgemm(
            t * b,
            ni,
            g4,
            x,
            ni,
            1,
            wx,
            1,
            ni,
            0.0,
            &mut ws.gates,
            g4,
            1,
        );
        for step in 0..t {
            let (sb, se) = (step * b * h, (step + 1) * b * h);
            if step == 0 {
                ws.h_prev[sb..se].fill(0.0);
                ws.c_prev[sb..se].fill(0.0);
            } else {
                let (done, rest) = ws.h.split_at(sb);
                ws.h_prev[sb..se].copy_from_slice(&done[sb - b * h..]);
                let _ = rest;
                let (done, _) = ws.c.split_at(sb);
                ws.c_prev[sb..se].copy_from_slice(&done[sb - b * h..]);
            }
            if !ws.reset.is_empty() {
                for j in 0..b {
                    if ws.reset[step * b + j] {
                        ws.h_prev[sb + j * h..sb + (j + 1) * h].fill(0.0);
                        ws.c_prev[sb + j * h..sb + (j + 1) * h].fill(0.0);
                    }
                }
            }
            let z = &mut ws.gates[step * b * g4..(step + 1) * b * g4];
            sgemm(b, h, g4, &ws.h_prev[sb..se], h, 1, wh, 1, h, 1.0, z, g4, 1);
            for j in 0..b {
                let zr = &mut z[j * g4..(j + 1) * g4];
                for (v, &bb) in zr.iter_mut().zip(bias) {
                    *v += bb;
                }
                for v in &mut zr[..2 * h] {
                    *v = sigmoid(*v);
                }
                for v in &mut zr[2 * h..3 * h] {
                    *v = v.tanh();
                }
                for v in &mut zr[3 * h..] {
                    *v = sigmoid(*v);
                }
                let o = sb + j * h;
                for u in 0..h {
                    let (i, f, g, og) = (zr[u], zr[h + u], zr[2 * h + u], zr[3 * h + u]);
                    let c = f * ws.c_prev[o + u] + i * g;
                    let tc = c.tanh();
                    ws.c[o + u] = c;
                    ws.tc[o + u] = tc;
                    ws.h[o + u] = og * tc;
                }
            }
        }
        &ws.h
    }

    /// Backward through time from the last [`Lstm::forward`] on `ws`. `d_h` is dL/dh_t for every
    /// step (`[T, B, H]`; zero where the loss does not read h_t). `grads`, if given, is
    /// overwritten with dL/dθ; `d_x`, if given, with dL/dx (`[T, B, in]`).
    pub fn backward(
        &self,
        ws: &mut LstmWorkspace,
        d_h: &[f32],
        grads: Option<&mut [f32]>,
        d_x: Option<&mut [f32]>,
    ) {
        let (t, b, ni, h) = (ws.t, ws.b, self.in_dim, self.hidden);
        let g4 = 4 * h;
        assert_eq!(d_h.len(), t * b * h, "d_h is not [T, B, H]");
        let wx = &self.params[..self.wh_offset()];
        let wh = &self.params[self.wh_offset()..self.bias_offset()];
        ws.dz.resize(t * b * g4, 0.0);
        ws.dh_next.clear();
        ws.dh_next.resize(b * h, 0.0);
        ws.dc_next.clear();
        ws.dc_next.resize(b * h, 0.0);
        for step in (0..t).rev() {
            let sb = step * b * h;
            for j in 0..b {
                let o = sb + j * h;
                let gr = &ws.gates[(step * b + j) * g4..(step * b + j + 1) * g4];
                let dz = &mut ws.dz[(step * b + j) * g4..(step * b + j + 1) * g4];
                for u in 0..h {
                    let (i, f, g, og) = (gr[u], gr[h + u], gr[2 * h + u], gr[3 * h + u]);
                    let tc = ws.tc[o + u];
                    let dh = d_h[o + u] + ws.dh_next[j * h + u];
                    let dc = ws.dc_next[j * h + u] + dh * og * (1.0 - tc * tc);
                    dz[u] = dc * g * i * (1.0 - i);
                    dz[h + u] = dc * ws.c_prev[o + u] * f * (1.0 - f);
                    dz[2 * h + u] = dc * i * (1.0 - g * g);
                    dz[3 * h + u] = dh * tc * og * (1.0 - og);
                    ws.dc_next[j * h + u] = dc * f;
                }
            }
            // dh_prev = dZ_t W_h, [B x H].
            let dz = &ws.dz[step * b * g4..(step + 1) * b * g4];
            sgemm(b, g4, h, dz, g4, 1, wh, h, 1, 0.0, &mut ws.dh_next, h, 1);
            if !ws.reset.is_empty() {
                for j in 0..b {
                    if ws.reset[step * b + j] {
                        ws.dh_next[j * h..(j + 1) * h].fill(0.0);
                        ws.dc_next[j * h..(j + 1) * h].fill(0.0);
                    }
                }
            }
        }
        let tb = t * b;
        if let Some(g) = grads {
            assert_eq!(g.len(), self.params.len(), "grads has the wrong length");
            let (gwx, rest) = g.split_at_mut(self.wh_offset());
            let (gwh, gb) = rest.split_at_mut(4 * h * h);
            // dW_x = dZ^T X, dW_h = dZ^T H_prev, db = column sums of dZ.
            sgemm(g4, tb, ni, &ws.dz, 1, g4, &ws.x, ni, 1, 0.0, gwx, ni, 1);
            sgemm(g4, tb, h, &ws.dz, 1, g4, &ws.h_prev, h, 1, 0.0, gwh, h, 1);
            gb.fill(0.0);
            for row in ws.dz.chunks_exact(g4) {
                for (s, &d) in gb.iter_mut().zip(row) {
                    *s += d;
                }
            }
        }
        if let Some(dx) = d_x {
            assert_eq!(dx.len(), tb * ni, "d_x is not [T, B, in]");
            sgemm(tb, g4, ni, &ws.dz, g4, 1, wx, ni, 1, 0.0, dx, ni, 1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Independent f64 LSTM, per sample and per unit from the equations (no GEMM).
    fn forward_f64(
        ni: usize,
        h: usize,
        p: &[f64],
        x: &[f64],
        t: usize,
        b: usize,
        reset: &[bool],
    ) -> Vec<f64> {
        let wx = |r: usize, c: usize| p[r * ni + c];
        let wh = |r: usize, c: usize| p[4 * h * ni + r * h + c];
        let bias = |r: usize| p[4 * h * (ni + h) + r];
        let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
        let mut out = vec![0.0; t * b * h];
        for j in 0..b {
            let (mut hs, mut cs) = (vec![0.0; h], vec![0.0; h]);
            for s in 0..t {
                if !reset.is_empty() && reset[s * b + j] {
                    hs.fill(0.0);
                    cs.fill(0.0);
                }
                let xt = &x[(s * b + j) * ni..(s * b + j + 1) * ni];
                let z = |r: usize| {
                    bias(r)
                        + (0..ni).map(|c| wx(r, c) * xt[c]).sum::<f64>()
                        + (0..h).map(|c| wh(r, c) * hs[c]).sum::<f64>()
                };
                let (mut hn, mut cn) = (vec![0.0; h], vec![0.0; h]);
                for u in 0..h {
                    let i = sig(z(u));
                    let f = sig(z(h + u));
                    let g = z(2 * h + u).tanh();
                    let o = sig(z(3 * h + u));
                    cn[u] = f * cs[u] + i * g;
                    hn[u] = o * cn[u].tanh();
                }
                hs = hn;
                cs = cn;
                out[(s * b + j) * h..(s * b + j + 1) * h].copy_from_slice(&hs);
            }
        }
        out
    }

    #[test]
    fn learn_lstm_forward_and_gradient_check() {
        let (ni, h, t, b) = (3, 4, 5, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let net = Lstm::new(ni, h, &mut rng);
        let x: Vec<f32> = (0..t * b * ni)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let c: Vec<f32> = (0..t * b * h)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        // Sample 1 restarts at step 2: its first two steps must not reach its later outputs.
        let mut reset = vec![false; t * b];
        reset[2 * b + 1] = true;
        let mut ws = LstmWorkspace::new();
        let y = net.forward(&x, t, b, &reset, &mut ws).to_vec();
        let pd: Vec<f64> = net.params.iter().map(|&v| v as f64).collect();
        let xd: Vec<f64> = x.iter().map(|&v| v as f64).collect();
        let cd: Vec<f64> = c.iter().map(|&v| v as f64).collect();
        let yr = forward_f64(ni, h, &pd, &xd, t, b, &reset);
        for (a, r) in y.iter().zip(&yr) {
            assert!((*a as f64 - r).abs() < 1e-5, "{a} vs {r}");
        }
        let loss = |p: &[f64], x: &[f64]| -> f64 {
            forward_f64(ni, h, p, x, t, b, &reset)
                .iter()
                .zip(&cd)
                .map(|(y, c)| y * c)
                .sum()
        };
        let mut g = vec![f32::NAN; net.num_params()];
        let mut dx = vec![f32::NAN; x.len()];
        net.backward(&mut ws, &c, Some(&mut g), Some(&mut dx));
        let eps = 1e-6;
        let rel = |a: f32, r: f64| (a as f64 - r).abs() / r.abs().max(1e-3);
        let mut worst: f64 = 0.0;
        for i in 0..pd.len() {
            let (mut pp, mut pm) = (pd.clone(), pd.clone());
            pp[i] += eps;
            pm[i] -= eps;
            let num = (loss(&pp, &xd) - loss(&pm, &xd)) / (2.0 * eps);
            worst = worst.max(rel(g[i], num));
        }
        assert!(worst < 1e-3, "parameter gradient rel err {worst}");
        let mut worst_x: f64 = 0.0;
        for i in 0..xd.len() {
            let (mut xp, mut xm) = (xd.clone(), xd.clone());
            xp[i] += eps;
            xm[i] -= eps;
            let num = (loss(&pd, &xp) - loss(&pd, &xm)) / (2.0 * eps);
            worst_x = worst_x.max(rel(dx[i], num));
            // Inputs of sample 1 before its reset only reach outputs before the reset.
            let (s, j) = (i / ni / b, (i / ni) % b);
            if j == 1 && s < 2 {
                let later: f64 = (2..t)
                    .flat_map(|s2| (0..h).map(move |u| (s2 * b + 1) * h + u))
                    .map(|k| {
                        let yp = forward_f64(ni, h, &pd, &xp, t, b, &reset)[k];
                        let ym = forward_f64(ni, h, &pd, &xm, t, b, &reset)[k];
                        (yp - ym).abs()
                    })
                    .sum();
                assert_eq!(later, 0.0);
            }
        }
        assert!(worst_x < 1e-3, "input gradient rel err {worst_x}");
        // The check is not vacuous: gradients are sizeable, and a 1% error is caught.
        assert!(g.iter().filter(|v| v.abs() > 1e-2).count() > net.num_params() / 4);
        let k = g
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.abs().partial_cmp(&b.1.abs()).unwrap())
            .unwrap()
            .0;
        let (mut pp, mut pm) = (pd.clone(), pd.clone());
        pp[k] += eps;
        pm[k] -= eps;
        let num = (loss(&pp, &xd) - loss(&pm, &xd)) / (2.0 * eps);
        assert!(rel(g[k] * 1.01, num) > 1e-3);
    }
}
