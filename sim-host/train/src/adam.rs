//! Adam with a global gradient-norm clip, whose whole state is named tensors (so a checkpoint
//! holds it and a resumed run continues with the same moments).
//!
//! The update is torch's `Adam` (no weight decay, no amsgrad):
//! `m ← β₁m + (1−β₁)g`, `v ← β₂v + (1−β₂)g²`,
//! `p ← p − lr · (m / (1−β₁ᵗ)) / (√v / √(1−β₂ᵗ) + ε)`; tested against `tch::nn::Adam`.
//! Parameters without a gradient (frozen ones) are skipped.

use tch::{Kind, Tensor};

/// Adam over a fixed, named parameter list.
#[derive(Debug)]
pub struct Adam {
    /// Learning rate.
    pub lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    /// Steps taken.
    pub steps: i64,
    params: Vec<(String, Tensor)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
}

impl Adam {
    /// Adam over `params` (name, tensor), torch's default β and ε.
    pub fn new(params: Vec<(String, Tensor)>, lr: f64) -> Self {
        let m = params.iter().map(|(_, p)| p.zeros_like()).collect();
        let v = params.iter().map(|(_, p)| p.zeros_like()).collect();
        Self { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, steps: 0, params, m, v }
    }

    /// Zeroes every parameter's gradient.
    pub fn zero_grad(&mut self) {
        for (_, p) in &self.params {
            let mut g = p.grad();
            if g.defined() {
                let _ = g.detach_().zero_();
            }
        }
    }

    /// The global L2 norm of all gradients, scaled down to `max_norm` if above it (torch's
    /// `clip_grad_norm_`, coefficient `max_norm / (norm + 1e-6)`); returns the norm before
    /// clipping.
    pub fn clip_grad_norm(&mut self, max_norm: f64) -> f64 {
        tch::no_grad(|| {
            let grads: Vec<Tensor> =
                self.params.iter().map(|(_, p)| p.grad()).filter(Tensor::defined).collect();
            if grads.is_empty() {
                return 0.0;
            }
            let sq: Vec<Tensor> = grads.iter().map(|g| g.square().sum(Kind::Double)).collect();
            let norm = Tensor::stack(&sq, 0).sum(Kind::Double).sqrt().double_value(&[]);
            let coef = max_norm / (norm + 1e-6);
            if coef < 1.0 {
                for g in &grads {
                    let mut g = g.shallow_clone();
                    let _ = g.g_mul_scalar_(coef);
                }
            }
            norm
        })
    }

    /// One Adam step on every parameter that has a gradient.
    pub fn step(&mut self) {
        self.steps += 1;
        let t = self.steps as f64;
        let bc1 = 1.0 - self.beta1.powf(t);
        let bc2 = (1.0 - self.beta2.powf(t)).sqrt();
        let (b1, b2, eps, lr) = (self.beta1, self.beta2, self.eps, self.lr);
        tch::no_grad(|| {
            for (((_, p), m), v) in self.params.iter().zip(&mut self.m).zip(&mut self.v) {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let _ = m.g_mul_scalar_(b1).g_add_(&(&g * (1.0 - b1)));
                let _ = v.g_mul_scalar_(b2).g_add_(&(g.square() * (1.0 - b2)));
                let denom = v.sqrt() / bc2 + eps;
                let mut p = p.shallow_clone();
                let _ = p.g_sub_(&(&*m / &denom * (lr / bc1)));
            }
        });
    }

    /// The state as named tensors (`adam.m.<param>`, `adam.v.<param>`) and the step count.
    pub fn state(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::with_capacity(2 * self.params.len());
        for ((name, _), (m, v)) in self.params.iter().zip(self.m.iter().zip(&self.v)) {
            out.push((format!("adam.m.{name}"), m.shallow_clone()));
            out.push((format!("adam.v.{name}"), v.shallow_clone()));
        }
        out
    }

    /// Restores the moments from named tensors (as [`Adam::state`] wrote them).
    ///
    /// # Errors
    /// A moment missing or of another shape.
    pub fn load_state(
        &mut self,
        tensors: &std::collections::HashMap<String, Tensor>,
        steps: i64,
    ) -> anyhow::Result<()> {
        for ((name, p), (m, v)) in self.params.iter().zip(self.m.iter_mut().zip(&mut self.v)) {
            for (kind, slot) in [("m", m), ("v", v)] {
                let key = format!("adam.{kind}.{name}");
                let t =
                    tensors.get(&key).ok_or_else(|| anyhow::anyhow!("checkpoint lacks {key}"))?;
                anyhow::ensure!(
                    t.size() == p.size(),
                    "{key}: shape {:?} vs {:?}",
                    t.size(),
                    p.size()
                );
                tch::no_grad(|| slot.copy_(t));
            }
        }
        self.steps = steps;
        Ok(())
    }
}
