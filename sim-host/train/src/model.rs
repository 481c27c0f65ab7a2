//! The trainer's networks in libtorch, built from the core's [`PolicySpec`] so that the
//! exported blob and the core's forward pass are the same network (tested by the export
//! parity test).
//!
//! - [`Actor`]: `[proprio | image]` → image encoder (conv…ELU, flatten, fc, ELU) and normalised
//!   proprio `(x − μ)/(σ + ε)` → LSTM(H) → ELU → fc ELU fc ELU fc → action mean; a
//!   state-independent log-std, clamped.
//! - [`Critic`]: the privileged, noise-free critic observation without β (`[state | scan]`) →
//!   scan encoder + normalised state → MLP → `outputs` (200 quantiles for DPPO, 1 value for
//!   PPO). It is feed-forward: it sees the full state, and a time-out's true final observation
//!   can be valued without a recurrent state.
//!
//! Initialisation: PyTorch's defaults (`U(±1/√fan_in)`) for convolutions, the encoder's fc and
//! the LSTM; the MLPs xavier-normal with gain 0.5 and the actor's output layer gain 0.005
//! (rsl_rl's DPPO `init_fade`), so the first actions are near zero.

use super::convs::{ConvStack, Tape};
use super::normaliser::Normaliser;
use ramm_core::arch::{EncoderSpec, PolicySpec};
use ramm_core::obs::NORM_EPS;
use std::sync::Mutex;
use tch::nn::{self, RNN};
use tch::{Kind, Tensor};

fn default_bound(fan_in: i64) -> nn::Init {
    let b = 1.0 / (fan_in.max(1) as f64).sqrt();
    nn::Init::Uniform { lo: -b, up: b }
}

fn linear_default(p: nn::Path, i: i64, o: i64) -> nn::Linear {
    let init = default_bound(i);
    nn::linear(p, i, o, nn::LinearConfig { ws_init: init, bs_init: Some(init), bias: true })
}

fn linear_xavier(p: nn::Path, i: i64, o: i64, gain: f64) -> nn::Linear {
    let std = gain * (2.0 / (i + o) as f64).sqrt();
    nn::linear(
        p,
        i,
        o,
        nn::LinearConfig {
            ws_init: nn::Init::Randn { mean: 0.0, stdev: std },
            bs_init: Some(default_bound(i)),
            bias: true,
        },
    )
}

/// The image encoder of a spec: conv…ELU, flatten (channel-major), fc, ELU.
///
/// The convolutions run in libtorch, or, once [`Encoder::fuse`] is called, in Rust
/// ([`ConvStack`]): a forward pass with gradients then leaves its tape behind, and
/// [`Encoder::backward`] must follow the loss's `backward()` to give the convolutions their
/// gradients (the fc layer stays in libtorch's graph).
#[derive(Debug)]
pub struct Encoder {
    spec: EncoderSpec,
    convs: Vec<nn::Conv2D>,
    fc: nn::Linear,
    dims: (i64, i64),
    /// Fused: the forward pass with gradients waiting for its [`Encoder::backward`].
    fused: Option<Mutex<Option<Pending>>>,
}

/// A fused forward pass waiting for its backward: the features (a leaf of libtorch's graph),
/// the weights it ran with and its tape.
#[derive(Debug)]
struct Pending {
    features: Tensor,
    stack: ConvStack,
    tape: Tape,
}

impl Encoder {
    /// Variables under `p` (`conv0`, `conv1`, …, `fc`).
    pub fn new(p: &nn::Path, spec: &EncoderSpec) -> Self {
        let convs = (0..spec.n_conv)
            .map(|i| {
                let c = &spec.convs[i];
                let (ci, _, _) = spec.conv_in(i);
                let fan = (ci * c.kernel_h * c.kernel_w) as i64;
                let cfg = nn::ConvConfig {
                    stride: c.stride as i64,
                    padding: c.padding as i64,
                    ws_init: default_bound(fan),
                    bs_init: default_bound(fan),
                    ..Default::default()
                };
                nn::conv2d(
                    p / format!("conv{i}"),
                    ci as i64,
                    c.out_channels as i64,
                    c.kernel_h as i64,
                    cfg,
                )
            })
            .collect();
        let fc = linear_default(p / "fc", spec.flat_len() as i64, spec.out as i64);
        let (h, w) = spec.image.dims();
        Self { spec: *spec, convs, fc, dims: (h as i64, w as i64), fused: None }
    }

    /// Runs the convolutions in Rust from now on ([`ConvStack`]); the caller runs
    /// [`Encoder::backward`] after every loss `backward()` through this encoder.
    pub fn fuse(&mut self) {
        self.fused = Some(Mutex::new(None));
    }

    /// `[N, h·w]` images → `[N, out]` features.
    ///
    /// # Panics
    /// Fused, if a forward pass with gradients finds the previous one's tape unused (a
    /// missing [`Encoder::backward`]: the convolutions would silently get no gradient).
    pub fn forward(&self, image: &Tensor) -> Tensor {
        let x = match &self.fused {
            Some(pending) => self.fused_features(pending, image),
            None => {
                let mut x = image.view([-1, 1, self.dims.0, self.dims.1]);
                for c in &self.convs {
                    x = x.apply(c).elu();
                }
                x.flatten(1, -1)
            }
        };
        x.apply(&self.fc).elu()
    }

    pub(crate) fn stack(&self) -> ConvStack {
        let (weights, biases): (Vec<_>, Vec<_>) = self
            .convs
            .iter()
            .map(|c| {
                let b = c.bs.as_ref().expect("encoder convolutions have a bias");
                (super::ppo::to_vec(&c.ws.detach()), super::ppo::to_vec(&b.detach()))
            })
            .unzip();
        ConvStack::new(&self.spec, &weights, &biases)
    }

    fn fused_features(&self, pending: &Mutex<Option<Pending>>, image: &Tensor) -> Tensor {
        let stack = self.stack();
        let images = super::ppo::to_vec(&image.detach());
        // Gradients are recorded when libtorch would record them: grad mode on and the
        // weights trainable (a product of a trainable tensor requires grad only then).
        let record = self.convs.first().is_some_and(|c| (&c.ws * 1.0).requires_grad());
        let (flat, tape) = stack.forward(&images, record);
        let n = (images.len() / stack.input_len().max(1)) as i64;
        let x = Tensor::from_slice(&flat).view([n, stack.output_len() as i64]);
        match tape {
            Some(tape) => {
                let features = x.set_requires_grad(true);
                let mut slot = pending.lock().expect("encoder tape lock");
                assert!(
                    slot.is_none(),
                    "fused encoder: the previous forward pass's tape was not used \
                     (Encoder::backward must follow the loss's backward)"
                );
                *slot = Some(Pending { features: features.shallow_clone(), stack, tape });
                features
            }
            None => x,
        }
    }

    /// Fused: the convolutions' gradients from the tape of the last forward pass with
    /// gradients, added to their `.grad` (as a libtorch backward would); a no-op otherwise.
    pub fn backward(&self) {
        let Some(pending) = &self.fused else { return };
        let Some(p) = pending.lock().expect("encoder tape lock").take() else { return };
        let g = p.features.grad();
        if !g.defined() {
            return;
        }
        let grads = p.stack.backward(&p.tape, &super::ppo::to_vec(&g));
        accumulate_grads(&self.conv_grads(&grads));
    }

    /// The convolutions' variables beside their gradients in `grads`.
    fn conv_grads<'a>(&'a self, grads: &'a super::convs::Grads) -> Vec<(&'a Tensor, &'a [f32])> {
        let mut out = Vec::new();
        for (c, (w, b)) in self.convs.iter().zip(grads.weights.iter().zip(&grads.biases)) {
            out.push((&c.ws, w.as_slice()));
            out.push((c.bs.as_ref().expect("encoder convolutions have a bias"), b.as_slice()));
        }
        out
    }
}

/// A linear layer's weights and biases as plain memory.
fn dense_of(l: &nn::Linear) -> super::dense::Dense {
    let size = l.ws.size();
    super::dense::Dense {
        w: super::ppo::to_vec(&l.ws),
        b: super::ppo::to_vec(l.bs.as_ref().expect("linear layers have a bias")),
        inp: size[1] as usize,
        out: size[0] as usize,
    }
}

/// Adds each gradient to its variable's `.grad`, as a libtorch backward pass would (one
/// backward pass through `Σ sum(var · grad)`).
fn accumulate_grads(pairs: &[(&Tensor, &[f32])]) {
    tch::with_grad(|| {
        let zero = Tensor::zeros([], (Kind::Float, tch::Device::Cpu));
        let total = pairs.iter().fold(zero, |total, (var, g)| {
            let g = Tensor::from_slice(g).view(var.size().as_slice());
            total + (*var * g).sum(Kind::Float)
        });
        total.backward();
    });
}

/// Mean and standard deviation of a normaliser, as constant tensors.
#[derive(Debug)]
pub struct NormTensors {
    mean: Tensor,
    std: Tensor,
}

impl NormTensors {
    fn new(p: &nn::Path, dim: i64) -> Self {
        Self { mean: p.zeros_no_train("mean", &[dim]), std: p.ones_no_train("std", &[dim]) }
    }
    /// Copies the statistics in.
    pub fn set(&mut self, n: &Normaliser) {
        tch::no_grad(|| {
            self.mean.copy_(&Tensor::from_slice(&n.mean_f32()));
            self.std.copy_(&Tensor::from_slice(&n.std_f32()));
        });
    }
    fn apply(&self, x: &Tensor) -> Tensor {
        (x - &self.mean) / (&self.std + f64::from(NORM_EPS))
    }
}

/// The β-conditioned recurrent actor of a [`PolicySpec`].
#[derive(Debug)]
pub struct Actor {
    /// The architecture it mirrors.
    pub spec: PolicySpec,
    encoder: Encoder,
    lstm: nn::LSTM,
    mlp: [nn::Linear; 3],
    /// State-independent log standard deviation, `[actions]`.
    pub log_std: Tensor,
    /// The proprio normaliser (exported as `obs_norm`).
    pub norm: NormTensors,
    log_std_bounds: [f64; 2],
}

/// Runs `init` — creating networks — with libtorch's process-wide generator seeded with
/// `seed`, holding a lock so that another `seeded` initialisation in the process (a second
/// learner, a distiller, a test beside this one) cannot draw from the generator in between:
/// the same seed gives the same initial weights however many run at once.
pub fn seeded<R>(seed: u64, init: impl FnOnce() -> R) -> R {
    static GENERATOR: Mutex<()> = Mutex::new(());
    let _held = GENERATOR.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    tch::manual_seed(seed as i64);
    init()
}

/// The LSTM state `(h, c)`, each `[1, batch, H]`.
pub type Hidden = nn::LSTMState;

/// `state` with the rows of finished envs (`dones[e]`) zeroed: their next episode starts from
/// the zero state.
pub fn reset_done(state: Hidden, dones: &[bool]) -> Hidden {
    let keep: Vec<f32> = dones.iter().map(|&d| if d { 0.0 } else { 1.0 }).collect();
    let keep = Tensor::from_slice(&keep).view([1, dones.len() as i64, 1]);
    let nn::LSTMState((h, c)) = state;
    nn::LSTMState((h * &keep, c * &keep))
}

impl Actor {
    /// Variables under `p`: `encoder/…`, `lstm/…`, `mlp/{0,1,2}`, `log_std`, `obs_norm/…`.
    pub fn new(
        p: &nn::Path,
        spec: PolicySpec,
        init_noise_std: f64,
        log_std_bounds: [f64; 2],
    ) -> Self {
        let h = spec.hidden as i64;
        let init = default_bound(h);
        let lstm = nn::lstm(
            p / "lstm",
            spec.lstm_input() as i64,
            h,
            nn::RNNConfig {
                batch_first: false,
                w_ih_init: init,
                w_hh_init: init,
                b_ih_init: Some(init),
                b_hh_init: Some(init),
                ..Default::default()
            },
        );
        let m = &spec.mlp;
        let mlp = [
            linear_xavier(p / "mlp" / "0", h, m[0] as i64, 0.5),
            linear_xavier(p / "mlp" / "1", m[0] as i64, m[1] as i64, 0.5),
            linear_xavier(p / "mlp" / "2", m[1] as i64, spec.actions as i64, 0.005),
        ];
        Self {
            encoder: Encoder::new(&(p / "encoder"), &spec.encoder),
            lstm,
            mlp,
            log_std: p.var("log_std", &[spec.actions as i64], nn::Init::Const(init_noise_std.ln())),
            norm: NormTensors::new(&(p / "obs_norm"), spec.proprio as i64),
            log_std_bounds,
            spec,
        }
    }

    /// `[N, obs_len]` observations → `[N, lstm_input]` LSTM inputs `[features | normalised proprio]`.
    pub fn lstm_input(&self, obs: &Tensor) -> Tensor {
        let p = self.spec.proprio as i64;
        let proprio = obs.narrow(1, 0, p);
        let image = obs.narrow(1, p, self.spec.encoder.image.len() as i64);
        Tensor::cat(&[self.encoder.forward(&image), self.norm.apply(&proprio)], 1)
    }

    /// LSTM output `[…, H]` → action means `[…, A]` (ELU, then the MLP).
    pub fn head(&self, h: &Tensor) -> Tensor {
        let x = h.elu().apply(&self.mlp[0]).elu().apply(&self.mlp[1]).elu();
        x.apply(&self.mlp[2])
    }

    /// Zero state for `batch` sequences.
    pub fn zero_state(&self, batch: i64) -> Hidden {
        self.lstm.zero_state(batch)
    }

    /// One step of `E` envs: `[E, obs_len]` → action means `[E, A]` and the next state.
    pub fn step(&self, obs: &Tensor, state: &Hidden) -> (Tensor, Hidden) {
        self.step_inputs(&self.lstm_input(obs), state)
    }

    /// One LSTM step on precomputed inputs `[E, lstm_input]` → action means and the next state.
    pub fn step_inputs(&self, x: &Tensor, state: &Hidden) -> (Tensor, Hidden) {
        let (h, next) = self.lstm.seq_init(&x.unsqueeze(0), state);
        (self.head(&h.squeeze_dim(0)), next)
    }

    /// The encoder's variables are under `<prefix>.encoder.`; everything else (normaliser,
    /// LSTM, MLP, log-std) is the head that distillation copies from the teacher.
    pub fn encoder_prefix(prefix: &str) -> String {
        format!("{prefix}.encoder.")
    }

    /// Action means `[V, A]` of `V` real steps of padded trajectories (a recurrent minibatch,
    /// [`super::recurrent::Plan`]): `obs` `[V, obs_len]` holds the steps in the plan's `valid`
    /// order and `valid` their positions `l · m + j` in the padded `[L, m]` layout, which the
    /// LSTM runs from `state` (`[1, m, H]`).
    ///
    /// The encoder and the head run on the `V` real steps only; the LSTM reads zeros at the
    /// padding. Padding follows each trajectory's last step, so what it holds never reaches a
    /// real step's output or gradient: the result is the padded computation's at the real steps.
    pub fn trajectories(
        &self,
        obs: &Tensor,
        valid: &Tensor,
        (l, m): (i64, i64),
        state: &Hidden,
    ) -> Tensor {
        let x = self.lstm_input(obs);
        let width = x.size()[1];
        let padded = Tensor::zeros([l * m, width], (x.kind(), x.device())).index_copy(0, valid, &x);
        let (h, _) = self.lstm.seq_init(&padded.view([l, m, width]), state);
        self.head(&h.view([l * m, -1]).index_select(0, valid))
    }

    /// Runs the encoder's convolutions in Rust ([`Encoder::fuse`]).
    pub fn fuse_encoder(&mut self) {
        self.encoder.fuse();
    }

    /// After a loss's `backward()`: the fused encoder's convolution gradients
    /// ([`Encoder::backward`]).
    pub fn encoder_backward(&self) {
        self.encoder.backward();
    }

    /// The clamped log standard deviation.
    pub fn log_std(&self) -> Tensor {
        self.log_std.clamp(self.log_std_bounds[0], self.log_std_bounds[1])
    }
}

/// The name of the variable under `prefix` that holds the core's blob tensor `name`
/// (`lstm.weight_ih` is libtorch's `lstm.weight_ih_l0`; every other name is the same path).
pub fn var_name(prefix: &str, name: &str) -> String {
    match name.strip_prefix("lstm.") {
        Some(rest) => format!("{prefix}.lstm.{rest}_l0"),
        None => format!("{prefix}.{name}"),
    }
}

/// The actor's tensors under `prefix` in the core's blob order and names
/// ([`PolicySpec::tensors`]), as contiguous f32 CPU tensors.
///
/// # Errors
/// A tensor of the spec that the variables do not hold, or whose shape differs.
pub fn blob_tensors(
    vars: &std::collections::HashMap<String, Tensor>,
    prefix: &str,
    spec: &PolicySpec,
) -> anyhow::Result<Vec<(&'static str, Tensor)>> {
    let (table, n) = spec.tensors();
    table
        .iter()
        .take(n)
        .map(|d| {
            let key = var_name(prefix, d.name);
            let t = vars.get(&key).ok_or_else(|| anyhow::anyhow!("no variable {key}"))?;
            let want: Vec<i64> = d.shape[..d.ndim].iter().map(|&x| x as i64).collect();
            anyhow::ensure!(
                t.size() == want,
                "{key}: shape {:?}, the spec says {want:?}",
                t.size()
            );
            Ok((d.name, t.detach().to_kind(Kind::Float).contiguous()))
        })
        .collect()
}

/// The privileged critic: `[state | scan]` → `outputs` values.
#[derive(Debug)]
pub struct Critic {
    encoder: Encoder,
    mlp: Vec<nn::Linear>,
    out: nn::Linear,
    state_len: i64,
    scan_len: i64,
    beta_input: bool,
    /// The state normaliser.
    pub norm: NormTensors,
}

impl Critic {
    /// Variables under `p`; the scan is the last `encoder.image.len()` values of an observation
    /// of `obs_len`. With `beta_input` the MLP also takes the episode's β (un-normalised, it
    /// already lies in the distortion's range), beside the encoded scan and the state.
    pub fn new(
        p: &nn::Path,
        obs_len: usize,
        encoder: &EncoderSpec,
        hidden: [usize; 3],
        outputs: usize,
        beta_input: bool,
    ) -> Self {
        let scan_len = encoder.image.len();
        let state_len = obs_len - scan_len;
        let mut width = (encoder.out + state_len + usize::from(beta_input)) as i64;
        let mut mlp = Vec::new();
        for (i, &h) in hidden.iter().enumerate() {
            mlp.push(linear_xavier(p / "mlp" / i.to_string(), width, h as i64, 0.5));
            width = h as i64;
        }
        Self {
            encoder: Encoder::new(&(p / "encoder"), encoder),
            out: linear_xavier(p / "out", width, outputs as i64, 0.5),
            mlp,
            state_len: state_len as i64,
            scan_len: scan_len as i64,
            beta_input,
            norm: NormTensors::new(&(p / "obs_norm"), state_len as i64),
        }
    }

    /// Length of the normalised state part.
    pub fn state_len(&self) -> usize {
        self.state_len as usize
    }

    /// Runs the encoder's convolutions in Rust ([`Encoder::fuse`]).
    pub fn fuse_encoder(&mut self) {
        self.encoder.fuse();
    }

    /// After a loss's `backward()`: the fused encoder's convolution gradients
    /// ([`Encoder::backward`]).
    pub fn encoder_backward(&self) {
        self.encoder.backward();
    }

    /// Whether β is an input.
    pub fn takes_beta(&self) -> bool {
        self.beta_input
    }

    /// The critic's weights and normaliser as plain memory ([`super::dense::FusedCritic`]:
    /// the value loss and its gradient in Rust), whether or not its encoder is fused.
    pub fn fused(&self) -> super::dense::FusedCritic {
        let eps = NORM_EPS;
        super::dense::FusedCritic {
            convs: self.encoder.stack(),
            fc: dense_of(&self.encoder.fc),
            hidden: self.mlp.iter().map(dense_of).collect(),
            out: dense_of(&self.out),
            mean: super::ppo::to_vec(&self.norm.mean),
            std_eps: super::ppo::to_vec(&self.norm.std).iter().map(|&s| s + eps).collect(),
            beta_input: self.beta_input,
        }
    }

    /// Adds the gradients of a [`super::dense::FusedCritic::backward`] to the variables'
    /// `.grad`.
    pub fn add_grads(&self, g: &super::dense::CriticGrads) {
        let mut pairs = self.encoder.conv_grads(&g.convs);
        let layers = std::iter::once((&self.encoder.fc, &g.fc))
            .chain(self.mlp.iter().zip(&g.hidden))
            .chain(std::iter::once((&self.out, &g.out)));
        for (l, d) in layers {
            pairs.push((&l.ws, d.w.as_slice()));
            pairs.push((l.bs.as_ref().expect("linear layers have a bias"), d.b.as_slice()));
        }
        accumulate_grads(&pairs);
    }

    /// `[N, obs_len]` and, for a critic that takes β, `[N]` betas → `[N, outputs]`.
    ///
    /// # Panics
    /// If `betas` is given to a β-blind critic or missing for one that takes β.
    pub fn forward(&self, obs: &Tensor, betas: Option<&Tensor>) -> Tensor {
        let state = self.norm.apply(&obs.narrow(1, 0, self.state_len));
        let scan = obs.narrow(1, self.state_len, self.scan_len);
        let mut parts = vec![self.encoder.forward(&scan), state];
        match (self.beta_input, betas) {
            (true, Some(b)) => parts.push(b.view([-1, 1])),
            (false, None) => {}
            (want, _) => panic!("critic takes β: {want}, but betas given: {}", !want),
        }
        let mut x = Tensor::cat(&parts, 1);
        for l in &self.mlp {
            x = x.apply(l).elu();
        }
        x.apply(&self.out)
    }
}
