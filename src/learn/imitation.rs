//! Supervised imitation: fit a network to an expert's answers by mean squared error (behaviour
//! cloning; with the data of later rounds gathered on the learner's own states, DAgger).
//!
//! Knows nothing of UAVs: rows of inputs and targets, minibatches drawn without replacement,
//! Adam on the flat parameters of [`Mlp`].

use crate::learn::nn::{Adam, Mlp, Workspace};
use rand::seq::SliceRandom;
use rand::Rng;

/// Mean squared error of `net` on `inputs` (`[rows, in]`) against `targets` (`[rows, out]`),
/// averaged over rows and outputs.
pub fn mse(net: &Mlp, inputs: &[f32], targets: &[f32]) -> f64 {
    let rows = targets.len() / net.out_dim().max(1);
    if rows == 0 {
        return 0.0;
    }
    let mut ws = Workspace::new();
    let mut sum = 0.0f64;
    for start in (0..rows).step_by(4096) {
        let b = (rows - start).min(4096);
        let x = &inputs[start * net.in_dim()..(start + b) * net.in_dim()];
        let y = net.forward(x, b, &mut ws);
        let t = &targets[start * net.out_dim()..(start + b) * net.out_dim()];
        sum += y
            .iter()
            .zip(t)
            .map(|(a, b)| ((a - b) as f64).powi(2))
            .sum::<f64>();
    }
    sum / (rows * net.out_dim()) as f64
}

/// One pass over the data in random minibatches of `batch` rows, each an Adam step on the mean
/// squared error. Returns the mean of the minibatch losses.
pub fn fit_epoch<R: Rng + ?Sized>(
    net: &mut Mlp,
    adam: &mut Adam,
    inputs: &[f32],
    targets: &[f32],
    batch: usize,
    rng: &mut R,
) -> f64 {
    fit_epoch_weighted(net, adam, inputs, targets, |_| 1.0, batch, rng)
}

/// [`fit_epoch`] on a weighted mean squared error: row r's squared errors count `weight(t_r)`
/// times (`t_r` its targets, the weight finite and > 0), each minibatch's loss divided by its
/// rows' total weight. With every weight 1 it is [`fit_epoch`] step for step.
pub fn fit_epoch_weighted<R: Rng + ?Sized>(
    net: &mut Mlp,
    adam: &mut Adam,
    inputs: &[f32],
    targets: &[f32],
    weight: impl Fn(&[f32]) -> f32,
    batch: usize,
    rng: &mut R,
) -> f64 {
    let (din, dout) = (net.in_dim(), net.out_dim());
    let rows = targets.len() / dout;
    assert_eq!(
        inputs.len(),
        rows * din,
        "inputs and targets disagree on rows"
    );
    let batch = batch.max(1);
    let mut order: Vec<usize> = (0..rows).collect();
    order.shuffle(rng);
    let mut ws = Workspace::new();
    let mut grads = vec![0.0f32; net.num_params()];
    let (mut x, mut t, mut d, mut w) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut loss_sum, mut batches) = (0.0f64, 0usize);
    for chunk in order.chunks(batch) {
        x.clear();
        t.clear();
        w.clear();
        for &r in chunk {
            x.extend_from_slice(&inputs[r * din..(r + 1) * din]);
            let tr = &targets[r * dout..(r + 1) * dout];
            t.extend_from_slice(tr);
            w.push(weight(tr));
        }
        let b = chunk.len();
        let total: f32 = w.iter().sum();
        let y = net.forward(&x, b, &mut ws);
        // L = sum_r w_r sum (y - t)^2 / (W dout): dL/dy = 2 w_r (y - t) / (W dout).
        let scale = 2.0 / (total * dout as f32);
        d.clear();
        let mut loss = 0.0f64;
        for (k, (a, b)) in y.iter().zip(&t).enumerate() {
            let e = a - b;
            let wr = w[k / dout];
            loss += wr as f64 * (e as f64) * (e as f64);
            d.push(scale * wr * e);
        }
        loss_sum += loss / (total as f64 * dout as f64);
        batches += 1;
        net.backward(&mut ws, &d, Some(&mut grads), None);
        adam.step(net.params_mut(), &grads);
    }
    loss_sum / batches.max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::nn::OutputActivation;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn fits_a_known_function() {
        // y = (x0 - x1) / 2 and 0.8 x0 x1 on [-1, 1]^2: a small net gets the error well under
        // what predicting the targets' mean leaves (the variances: 1/6 and 0.64/9).
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let rows = 4000;
        let mut x = Vec::new();
        let mut y = Vec::new();
        for _ in 0..rows {
            let (a, b): (f32, f32) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            x.extend([a, b]);
            y.extend([(a - b) / 2.0, 0.8 * a * b]);
        }
        let mut net = Mlp::new(&[2, 32, 32, 2], OutputActivation::Tanh, 1.0, &mut rng);
        let mut adam = Adam::new(net.num_params(), 3e-3);
        let before = mse(&net, &x, &y);
        for _ in 0..60 {
            fit_epoch(&mut net, &mut adam, &x, &y, 64, &mut rng);
        }
        let after = mse(&net, &x, &y);
        let baseline = (1.0 / 6.0 + 0.64 / 9.0) / 2.0;
        assert!(after < 0.05 * baseline, "mse {after} (before {before})");
    }

    #[test]
    fn a_weight_pulls_a_constant_fit_toward_the_heavy_rows() {
        // One input, targets 0 (weight 3) and 1 (weight 1) in equal numbers: the weighted
        // least-squares constant is (3 * 0 + 1 * 1) / 4 = 0.25, the unweighted 0.5.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let rows = 512;
        let x = vec![0.0f32; rows];
        let y: Vec<f32> = (0..rows).map(|r| (r % 2) as f32).collect();
        for (weight, want) in [(3.0f32, 0.25f32), (1.0, 0.5)] {
            let mut net = Mlp::new(&[1, 8, 1], OutputActivation::Tanh, 1.0, &mut rng);
            let mut adam = Adam::new(net.num_params(), 1e-2);
            for _ in 0..150 {
                let w = |t: &[f32]| if t[0] == 0.0 { weight } else { 1.0 };
                fit_epoch_weighted(&mut net, &mut adam, &x, &y, w, 64, &mut rng);
            }
            let mut ws = Workspace::new();
            let got = net.forward(&[0.0], 1, &mut ws)[0];
            assert!(
                (got - want).abs() < 0.03,
                "weight {weight}: {got} vs {want}"
            );
        }
    }
}
