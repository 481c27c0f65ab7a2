//! The architecture description shared by the trainer, the exporter and the core.
//!
//! One [`PolicySpec`] fixes every shape of a policy: the convolutional encoder of the image, the
//! 1-layer LSTM over `[encoder features | normalised proprio]` and the 3-layer MLP head. The
//! trainer builds its libtorch modules from it, the exporter names and shapes the blob tensors
//! from it ([`PolicySpec::tensors`]) and the core sizes its static buffers from it with `const fn`s
//! ([`PolicySpec::scratch_len`], [`PolicySpec::memory_len`]).
//!
//! The paper gives no sizes, so there are two profiles of the one description:
//! [`Profile::Cpu`] trains on two CPU cores in tens of minutes; [`Profile::Paper`] is the size the
//! paper's GPU setup suggests (LSTM 256, a DQN-style depth stack).
//!
//! Forward pass (ELU everywhere except the LSTM's own gates and the linear output):
//!
//! ```text
//! image ─conv─ELU─…─conv─ELU─flatten─fc─ELU─▶ f (E)
//! proprio ─(x−μ)/(σ+ε)─▶ p
//! [f | p] ─LSTM(H)─▶ h ─ELU─fc─ELU─fc─ELU─fc─▶ action mean
//! ```

// The const fns below index fixed-size arrays with loop counters bounded by the array lengths.
// Every shipped spec is a `const`, so they are evaluated by the compiler, where an out-of-range
// index is a compile error, not a run-time panic.
#![allow(clippy::indexing_slicing)]

use crate::obs::{self, Image, Role, Task};

/// Most convolution layers an encoder may have.
pub const MAX_CONV: usize = 3;
/// Most tensors a policy blob holds (normaliser 2, convs 2·3, fc 2, LSTM 4, MLP 6).
pub const MAX_TENSORS: usize = 20;

/// Size profile (training configs name it `cpu` or `paper`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// Small: trains on two CPU cores (LSTM 128).
    Cpu,
    /// Paper-sized: LSTM 256, DQN-style depth stack, FC 512.
    Paper,
}

/// One 2-D convolution: `out_channels` filters of `kernel_h × kernel_w`, equal stride and zero
/// padding on both axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvSpec {
    /// Output channels.
    pub out_channels: usize,
    /// Kernel height.
    pub kernel_h: usize,
    /// Kernel width.
    pub kernel_w: usize,
    /// Stride (both axes).
    pub stride: usize,
    /// Zero padding (both axes, both sides).
    pub padding: usize,
}

impl ConvSpec {
    const fn new(out_channels: usize, k: usize, stride: usize, padding: usize) -> Self {
        Self { out_channels, kernel_h: k, kernel_w: k, stride, padding }
    }
    const UNUSED: ConvSpec = ConvSpec::new(0, 0, 1, 0);

    /// Output `(height, width)` for an input of `(h, w)`: `(h + 2p − k) / s + 1` per axis.
    pub const fn out_dims(&self, h: usize, w: usize) -> (usize, usize) {
        let s = self.stride_or_one();
        (
            (h + 2 * self.padding - self.kernel_h) / s + 1,
            (w + 2 * self.padding - self.kernel_w) / s + 1,
        )
    }

    /// The stride, with 0 (which the layers reject) read as 1: no division by zero where the
    /// compiler cannot see that a spec passed by reference was validated.
    const fn stride_or_one(&self) -> usize {
        if self.stride == 0 { 1 } else { self.stride }
    }

    /// Scratch elements of the f32 convolution over inputs of `input`: its phase planes and
    /// output staging ([`PhaseGrid::scratch`]), then its table of tap offsets (one `u32` per
    /// tap, in an f32-sized slot).
    pub const fn scratch(&self, input: Chw) -> usize {
        self.phases(input).scratch(self.out_channels) + input.0 * self.kernel_h * self.kernel_w
    }

    /// The phase-plane layout of this convolution over inputs of shape `input`.
    pub const fn phases(&self, input: Chw) -> PhaseGrid {
        let (c, h, w) = input;
        let s = self.stride_or_one();
        let (hp, wp) = ((h + 2 * self.padding).div_ceil(s), (w + 2 * self.padding).div_ceil(s));
        let ho = if self.kernel_h <= h + 2 * self.padding { self.out_dims(h, w).0 } else { 0 };
        let span = (ho * wp).div_ceil(CONV_BLOCK) * CONV_BLOCK;
        let reach = self.kernel_h.saturating_sub(1) / s * wp + self.kernel_w.saturating_sub(1) / s;
        let plane = if span + reach > hp * wp { span + reach } else { hp * wp };
        PhaseGrid { stride: s, width: wp, span, plane, planes: c * s * s }
    }
}

/// Output pixels the convolution kernels compute per register block: 16 on x86-64 (two AVX or
/// four SSE registers per filter), 8 elsewhere (a Cortex-M's 32 single-precision registers hold
/// two filters' blocks and the operands).
#[cfg(target_arch = "x86_64")]
pub const CONV_BLOCK: usize = 16;
/// Output pixels the convolution kernels compute per register block.
#[cfg(not(target_arch = "x86_64"))]
pub const CONV_BLOCK: usize = 8;

/// How a convolution of stride `s` reads its input so that every kernel tap is one contiguous
/// run over the output pixels (no im2col).
///
/// The zero-padded input is split, per channel, into `s²` **phase planes**: plane `(py, px)`
/// holds the padded pixels `(r·s + py, q·s + px)` at row `r`, column `q`, rows `width` long.
/// Output pixel `(oy, ox)` is computed at the flattened position `p = oy·width + ox`, and its
/// tap `(ky, kx)` is then element `p + (ky / s)·width + kx / s` of plane `(ky mod s, kx mod s)`:
/// for a fixed tap, consecutive `p` read consecutive elements. The positions `ox ≥ w'` of each
/// row are computed and discarded (at most `⌈(k−1)/s⌉` of `width` columns).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PhaseGrid {
    /// The stride `s` (1 for a stride of 0, which the layers reject).
    pub stride: usize,
    /// Columns of a phase plane, `⌈(w + 2p) / s⌉`: also the row stride of the flattened output.
    pub width: usize,
    /// Flattened output positions computed, `h'·width` rounded up to [`CONV_BLOCK`].
    pub span: usize,
    /// Length of one phase plane: every position any tap reads for `p < span`.
    pub plane: usize,
    /// Phase planes, `in · s²`.
    pub planes: usize,
}

impl PhaseGrid {
    /// Scratch elements of a convolution with `out` filters: the phase planes, then the
    /// flattened output staging `out · span`.
    pub const fn scratch(&self, out: usize) -> usize {
        self.planes * self.plane + out * self.span
    }
}

/// The image encoder: a conv stack, flattened (channel-major, PyTorch order), then one linear
/// layer to `out` features.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EncoderSpec {
    /// The image it reads.
    pub image: Image,
    /// Convolutions; the first `n_conv` are used.
    pub convs: [ConvSpec; MAX_CONV],
    /// Number of convolutions.
    pub n_conv: usize,
    /// Feature width (the same for the teacher's and the student's encoder of a profile).
    pub out: usize,
}

/// `(channels, height, width)` of an activation.
pub type Chw = (usize, usize, usize);

impl EncoderSpec {
    /// Input `(c, h, w)` of convolution `i` (the image is one channel).
    pub const fn conv_in(&self, i: usize) -> Chw {
        let (h, w) = self.image.dims();
        let mut chw = (1, h, w);
        let mut j = 0;
        while j < i && j < self.n_conv && j < MAX_CONV {
            chw = self.conv_out(j, chw);
            j += 1;
        }
        chw
    }
    const fn conv_out(&self, i: usize, input: Chw) -> Chw {
        if i >= MAX_CONV {
            return input;
        }
        let c = &self.convs[i];
        let (h, w) = c.out_dims(input.1, input.2);
        (c.out_channels, h, w)
    }
    /// Output `(c, h, w)` of the conv stack.
    pub const fn conv_stack_out(&self) -> Chw {
        self.conv_in(self.n_conv)
    }
    /// Length of the flattened conv output (the fc layer's input).
    pub const fn flat_len(&self) -> usize {
        let (c, h, w) = self.conv_stack_out();
        c * h * w
    }
    /// Largest activation (input image included) anywhere in the encoder.
    pub const fn max_activation(&self) -> usize {
        let mut m = self.image.len();
        let mut i = 0;
        while i < self.n_conv {
            let (c, h, w) = self.conv_in(i + 1);
            if c * h * w > m {
                m = c * h * w;
            }
            i += 1;
        }
        if self.out > m { self.out } else { m }
    }
    /// Largest scratch of any convolution ([`ConvSpec::scratch`]), in elements.
    pub const fn max_conv_scratch(&self) -> usize {
        let mut m = 0;
        let mut i = 0;
        while i < self.n_conv && i < MAX_CONV {
            let p = self.convs[i].scratch(self.conv_in(i));
            if p > m {
                m = p;
            }
            i += 1;
        }
        m
    }
    /// Multiply-accumulates of one encoder pass.
    pub const fn macs(&self) -> usize {
        let mut m = 0;
        let mut i = 0;
        while i < self.n_conv {
            let (ci, _, _) = self.conv_in(i);
            let (co, ho, wo) = self.conv_in(i + 1);
            m += co * ho * wo * ci * self.convs[i].kernel_h * self.convs[i].kernel_w;
            i += 1;
        }
        m + self.flat_len() * self.out
    }
}

/// Role of a tensor in the blob, for documentation and quantisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TensorDesc {
    /// Stable name, PyTorch state-dict style (`lstm.weight_ih`).
    pub name: &'static str,
    /// Shape, outermost first; unused trailing dimensions are 0.
    pub shape: [usize; 4],
    /// Number of used dimensions.
    pub ndim: usize,
}

impl TensorDesc {
    const fn new(name: &'static str, shape: &[usize]) -> Self {
        let mut s = [0; 4];
        let mut i = 0;
        while i < shape.len() && i < 4 {
            s[i] = shape[i];
            i += 1;
        }
        Self { name, shape: s, ndim: shape.len() }
    }
    /// Number of elements.
    pub const fn numel(&self) -> usize {
        let mut n = 1;
        let mut i = 0;
        while i < self.ndim && i < 4 {
            n *= self.shape[i];
            i += 1;
        }
        n
    }
}

/// Every shape of one policy network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PolicySpec {
    /// Task it solves.
    pub task: Task,
    /// Teacher (height scan) or student (depth).
    pub role: Role,
    /// Size profile.
    pub profile: Profile,
    /// Width of the normalised proprio part of the observation.
    pub proprio: usize,
    /// Image encoder.
    pub encoder: EncoderSpec,
    /// LSTM hidden size `H`.
    pub hidden: usize,
    /// Hidden widths of the two inner MLP layers.
    pub mlp: [usize; 2],
    /// Action width.
    pub actions: usize,
}

const CONV_NAMES: [[&str; 2]; MAX_CONV] = [
    ["encoder.conv0.weight", "encoder.conv0.bias"],
    ["encoder.conv1.weight", "encoder.conv1.bias"],
    ["encoder.conv2.weight", "encoder.conv2.bias"],
];

impl PolicySpec {
    /// The spec of `task`, `role` and `profile`.
    pub const fn new(task: Task, role: Role, profile: Profile) -> Self {
        let image = obs::image(role);
        let (encoder, hidden, mlp) = match (profile, image) {
            (Profile::Cpu, Image::HeightScan) => (
                // 1×11×11 → 8×9×9 → 16×4×4 = 256 → 64
                EncoderSpec {
                    image,
                    convs: [
                        ConvSpec::new(8, 3, 1, 0),
                        ConvSpec::new(16, 3, 2, 0),
                        ConvSpec::UNUSED,
                    ],
                    n_conv: 2,
                    out: 64,
                },
                128,
                [128, 64],
            ),
            (Profile::Cpu, Image::Depth) => (
                // 1×58×87 → 8×18×28 → 16×8×13 → 16×3×6 = 288 → 64
                EncoderSpec {
                    image,
                    convs: [
                        ConvSpec::new(8, 5, 3, 0),
                        ConvSpec::new(16, 3, 2, 0),
                        ConvSpec::new(16, 3, 2, 0),
                    ],
                    n_conv: 3,
                    out: 64,
                },
                128,
                [128, 64],
            ),
            (Profile::Paper, Image::HeightScan) => (
                // 1×11×11 → 16×9×9 → 32×4×4 = 512 → 512
                EncoderSpec {
                    image,
                    convs: [
                        ConvSpec::new(16, 3, 1, 0),
                        ConvSpec::new(32, 3, 2, 0),
                        ConvSpec::UNUSED,
                    ],
                    n_conv: 2,
                    out: 512,
                },
                256,
                [256, 256],
            ),
            (Profile::Paper, Image::Depth) => (
                // DQN stack: 1×58×87 → 32×13×20 → 64×5×9 → 64×3×7 = 1344 → 512
                EncoderSpec {
                    image,
                    convs: [
                        ConvSpec::new(32, 8, 4, 0),
                        ConvSpec::new(64, 4, 2, 0),
                        ConvSpec::new(64, 3, 1, 0),
                    ],
                    n_conv: 3,
                    out: 512,
                },
                256,
                [256, 256],
            ),
        };
        Self {
            task,
            role,
            profile,
            proprio: obs::proprio_len(task, role),
            encoder,
            hidden,
            mlp,
            actions: obs::action_len(task),
        }
    }

    /// Full observation length (proprio + image).
    pub const fn obs_len(&self) -> usize {
        self.proprio + self.encoder.image.len()
    }
    /// LSTM input width: encoder features then normalised proprio.
    pub const fn lstm_input(&self) -> usize {
        self.encoder.out + self.proprio
    }
    /// Gate width `4H` (PyTorch order i, f, g, o).
    pub const fn gates(&self) -> usize {
        4 * self.hidden
    }
    /// Floats of persistent state a policy instance needs: `h`, `c` and the folded LSTM bias.
    pub const fn memory_len(&self) -> usize {
        2 * self.hidden + self.gates()
    }
    /// Floats of scratch one step needs: two ping-pong activation buffers
    /// ([`PolicySpec::activation_len`] each), the largest im2col matrix, the LSTM input and its gates.
    pub const fn scratch_len(&self) -> usize {
        2 * self.activation_len()
            + self.encoder.max_conv_scratch()
            + self.lstm_input()
            + self.gates()
    }
    /// Length of one ping-pong activation buffer: the largest activation of the network.
    pub const fn activation_len(&self) -> usize {
        let mut act = self.encoder.max_activation();
        if self.hidden > act {
            act = self.hidden;
        }
        if self.mlp[0] > act {
            act = self.mlp[0];
        }
        if self.mlp[1] > act {
            act = self.mlp[1];
        }
        act
    }
    /// Multiply-accumulates of one step (encoder, LSTM, MLP; activations not counted).
    pub const fn macs(&self) -> usize {
        self.encoder.macs()
            + self.gates() * (self.lstm_input() + self.hidden)
            + self.hidden * self.mlp[0]
            + self.mlp[0] * self.mlp[1]
            + self.mlp[1] * self.actions
    }
    /// Number of parameters (normaliser included).
    pub const fn param_count(&self) -> usize {
        let t = self.tensors();
        let mut n = 0;
        let mut i = 0;
        while i < t.1 {
            n += t.0[i].numel();
            i += 1;
        }
        n
    }

    /// The blob tensors of this policy, in blob order, with their shapes (PyTorch layouts:
    /// conv `[out, in, kh, kw]`, linear `[out, in]`, LSTM `[4H, in]` with gates i, f, g, o).
    ///
    /// Returns the table and the number of used entries.
    pub const fn tensors(&self) -> ([TensorDesc; MAX_TENSORS], usize) {
        const EMPTY: TensorDesc = TensorDesc { name: "", shape: [0; 4], ndim: 0 };
        let mut t = [EMPTY; MAX_TENSORS];
        let mut n = 0;
        t[n] = TensorDesc::new("obs_norm.mean", &[self.proprio]);
        n += 1;
        t[n] = TensorDesc::new("obs_norm.std", &[self.proprio]);
        n += 1;
        let mut i = 0;
        while i < self.encoder.n_conv && i < MAX_CONV {
            let (ci, _, _) = self.encoder.conv_in(i);
            let c = &self.encoder.convs[i];
            t[n] = TensorDesc::new(CONV_NAMES[i][0], &[c.out_channels, ci, c.kernel_h, c.kernel_w]);
            n += 1;
            t[n] = TensorDesc::new(CONV_NAMES[i][1], &[c.out_channels]);
            n += 1;
            i += 1;
        }
        t[n] = TensorDesc::new("encoder.fc.weight", &[self.encoder.out, self.encoder.flat_len()]);
        n += 1;
        t[n] = TensorDesc::new("encoder.fc.bias", &[self.encoder.out]);
        n += 1;
        t[n] = TensorDesc::new("lstm.weight_ih", &[self.gates(), self.lstm_input()]);
        n += 1;
        t[n] = TensorDesc::new("lstm.weight_hh", &[self.gates(), self.hidden]);
        n += 1;
        t[n] = TensorDesc::new("lstm.bias_ih", &[self.gates()]);
        n += 1;
        t[n] = TensorDesc::new("lstm.bias_hh", &[self.gates()]);
        n += 1;
        t[n] = TensorDesc::new("mlp.0.weight", &[self.mlp[0], self.hidden]);
        n += 1;
        t[n] = TensorDesc::new("mlp.0.bias", &[self.mlp[0]]);
        n += 1;
        t[n] = TensorDesc::new("mlp.1.weight", &[self.mlp[1], self.mlp[0]]);
        n += 1;
        t[n] = TensorDesc::new("mlp.1.bias", &[self.mlp[1]]);
        n += 1;
        t[n] = TensorDesc::new("mlp.2.weight", &[self.actions, self.mlp[1]]);
        n += 1;
        t[n] = TensorDesc::new("mlp.2.bias", &[self.actions]);
        n += 1;
        (t, n)
    }

    /// A 32-bit fingerprint of every shape (FNV-1a), stored in blobs as the architecture id so
    /// that a blob trained for another architecture is refused before any tensor is read.
    pub const fn fingerprint(&self) -> u32 {
        let mut h: u32 = 0x811c_9dc5;
        let fields = [
            self.task as usize,
            self.role as usize,
            self.profile as usize,
            self.proprio,
            self.hidden,
            self.mlp[0],
            self.mlp[1],
            self.actions,
            self.encoder.out,
            self.encoder.n_conv,
        ];
        let mut i = 0;
        while i < fields.len() {
            h = fnv(h, fields[i] as u32);
            i += 1;
        }
        let mut c = 0;
        while c < MAX_CONV {
            let s = &self.encoder.convs[c];
            h = fnv(h, s.out_channels as u32);
            h = fnv(h, s.kernel_h as u32);
            h = fnv(h, s.kernel_w as u32);
            h = fnv(h, s.stride as u32);
            h = fnv(h, s.padding as u32);
            c += 1;
        }
        let (ih, iw) = self.encoder.image.dims();
        h = fnv(h, ih as u32);
        fnv(h, iw as u32)
    }

    /// Short stable name, e.g. `nav-student-cpu`, used in file names and manifests.
    pub const fn name(&self) -> &'static str {
        match (self.task, self.role, self.profile) {
            (Task::Navigation, Role::Student, Profile::Cpu) => "nav-student-cpu",
            (Task::Navigation, Role::Teacher, Profile::Cpu) => "nav-teacher-cpu",
            (Task::Pick, Role::Student, Profile::Cpu) => "pick-student-cpu",
            (Task::Pick, Role::Teacher, Profile::Cpu) => "pick-teacher-cpu",
            (Task::Navigation, Role::Student, Profile::Paper) => "nav-student-paper",
            (Task::Navigation, Role::Teacher, Profile::Paper) => "nav-teacher-paper",
            (Task::Pick, Role::Student, Profile::Paper) => "pick-student-paper",
            (Task::Pick, Role::Teacher, Profile::Paper) => "pick-teacher-paper",
        }
    }
}

const fn fnv(mut h: u32, v: u32) -> u32 {
    let bytes = v.to_le_bytes();
    let mut i = 0;
    while i < 4 {
        h ^= bytes[i] as u32;
        h = h.wrapping_mul(0x0100_0193);
        i += 1;
    }
    h
}

/// Navigation student, CPU profile: the policy the firmware runs.
pub const NAV_STUDENT_CPU: PolicySpec =
    PolicySpec::new(Task::Navigation, Role::Student, Profile::Cpu);
/// Navigation teacher, CPU profile.
pub const NAV_TEACHER_CPU: PolicySpec =
    PolicySpec::new(Task::Navigation, Role::Teacher, Profile::Cpu);
/// Navigation student, paper profile.
pub const NAV_STUDENT_PAPER: PolicySpec =
    PolicySpec::new(Task::Navigation, Role::Student, Profile::Paper);

/// Every spec, for tools that iterate over them.
pub const ALL: [PolicySpec; 8] = [
    PolicySpec::new(Task::Navigation, Role::Student, Profile::Cpu),
    PolicySpec::new(Task::Navigation, Role::Teacher, Profile::Cpu),
    PolicySpec::new(Task::Pick, Role::Student, Profile::Cpu),
    PolicySpec::new(Task::Pick, Role::Teacher, Profile::Cpu),
    PolicySpec::new(Task::Navigation, Role::Student, Profile::Paper),
    PolicySpec::new(Task::Navigation, Role::Teacher, Profile::Paper),
    PolicySpec::new(Task::Pick, Role::Student, Profile::Paper),
    PolicySpec::new(Task::Pick, Role::Teacher, Profile::Paper),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_student_shapes() {
        let s = NAV_STUDENT_CPU;
        assert_eq!(s.encoder.conv_in(1), (8, 18, 28));
        assert_eq!(s.encoder.conv_in(2), (16, 8, 13));
        assert_eq!(s.encoder.conv_stack_out(), (16, 3, 6));
        assert_eq!(s.encoder.flat_len(), 288);
        assert_eq!(s.lstm_input(), 64 + 45);
    }

    #[test]
    fn paper_student_is_the_dqn_stack() {
        let s = NAV_STUDENT_PAPER;
        assert_eq!(s.encoder.conv_in(1), (32, 13, 20));
        assert_eq!(s.encoder.conv_in(2), (64, 5, 9));
        assert_eq!(s.encoder.flat_len(), 64 * 3 * 7);
    }

    #[test]
    fn teacher_and_student_encoders_share_the_feature_width() {
        for p in [Profile::Cpu, Profile::Paper] {
            for t in [Task::Navigation, Task::Pick] {
                let a = PolicySpec::new(t, Role::Teacher, p);
                let b = PolicySpec::new(t, Role::Student, p);
                assert_eq!(a.encoder.out, b.encoder.out);
                assert_eq!(a.hidden, b.hidden);
            }
        }
    }

    #[test]
    fn fingerprints_are_distinct() {
        for (i, a) in ALL.iter().enumerate() {
            for b in ALL.iter().skip(i + 1) {
                assert_ne!(a.fingerprint(), b.fingerprint(), "{} vs {}", a.name(), b.name());
            }
        }
    }
}
