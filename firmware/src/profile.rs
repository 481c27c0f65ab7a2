//! The policy step's cost, layer by layer, on whatever clock the target has — QEMU's instruction
//! count ([`crate::icount::Counter::masked_clock`]) or a board's DWT cycle counter. Shared by
//! `constant-time` (QEMU) and the STM32H743 firmware's start-up profile, which run it on the
//! same six inputs ([`INPUTS`], [`fill`]).
//!
//! [`step_timed`] reads the clock at every activation [`Policy::step_observed`] shows
//! (`Tap::id` 0..15, in forward order) and once after the step; slot `i` is the work between
//! tap `i - 1` (or the start) and tap `i`, slot [`TAIL`] the work after the last tap.

use core::cell::RefCell;
use ramm_core::policy::{Policy, PolicyError, Tap};

/// Slots of a profile: one per tap, and the tail.
pub const SLOTS: usize = 16;
/// The slot of the work after the last tap (the last layer and the action's squashing).
pub const TAIL: usize = SLOTS - 1;

/// What each slot's work is (the shipped students' 3 convolutions, 3-layer MLP).
pub const SLOT_NAMES: [&str; SLOTS] = [
    "input",
    "conv0",
    "elu0",
    "conv1",
    "elu1",
    "conv2",
    "elu2",
    "fc",
    "elu-fc+proprio",
    "lstm",
    "mlp0-in",
    "mlp0",
    "elu-mlp0",
    "mlp1",
    "elu-mlp1",
    "mlp2+out",
];

/// The inputs of `scripts/constant-time.sh`: 0 reference values, 1 zeros, 2 ±1e30, 3 random,
/// 4 NaN ([`ramm_weights::reference::adversarial_observation`]), 5 the observations of a
/// recorded deployment episode (`ramm bench ir --save-frames`, built in from `RAMM_CT_FRAMES`).
pub const INPUTS: u32 = 6;
/// The recorded episode's input.
pub const RECORDED: u32 = 5;

/// Fills `obs` with step `step` of `input` ([`INPUTS`]); `recorded` holds the recorded
/// episode's observations (f32, little-endian, one observation a step). `false` when the
/// recorded episode has no such step (or none at all).
pub fn fill(input: u32, step: usize, obs: &mut [f32], recorded: &[u8]) -> bool {
    if input != RECORDED {
        // One observation for every step of the input, as the host check does.
        ramm_weights::reference::adversarial_observation(input, obs);
        return true;
    }
    let n = obs.len() * 4;
    let Some(bytes) = recorded.get(step * n..(step + 1) * n) else { return false };
    for (o, b) in obs.iter_mut().zip(bytes.chunks_exact(4)) {
        if let [a, b, c, d] = *b {
            *o = f32::from_le_bytes([a, b, c, d]);
        }
    }
    true
}

/// One policy step with `clock` read at every tap: the cost of each slot in clock units.
///
/// # Errors
/// As [`Policy::step`].
pub fn step_timed(
    policy: &mut Policy<'_, '_>,
    obs: &[f32],
    action: &mut [f32],
    clock: &mut dyn FnMut() -> u64,
) -> Result<[u64; SLOTS], PolicyError> {
    let start = clock();
    let state = RefCell::new((clock, start, [0u64; SLOTS]));
    let mark = |slot: usize| {
        let mut s = state.borrow_mut();
        let t = (s.0)();
        let dt = t.saturating_sub(s.1);
        s.1 = t;
        if let Some(c) = s.2.get_mut(slot.min(TAIL)) {
            *c += dt;
        }
    };
    policy.step_observed(obs, action, |t: Tap, _| mark(t.id()), |t: Tap, _| mark(t.id()))?;
    mark(TAIL);
    Ok(state.into_inner().2)
}
