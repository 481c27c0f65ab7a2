//! Generalised advantage estimation with separate terminations and time-outs.
//!
//! Conventions (rsl_rl / docs/reference/rl-spec.md §1.4): `dones` include time-outs; a time-out
//! step's reward is bootstrapped with `γ · v_timeout` (the value of the true final state when the
//! env kept it, else the rsl_rl fallback `V(s_t)`), then
//!
//! ```text
//! δ_t = r_t + γ (1 − d_t) V(s_{t+1}) − V(s_t)
//! A_t = δ_t + γ λ (1 − d_t) A_{t+1},   A_T = 0,   V(s_T) = last_values
//! R_t = A_t + V(s_t)
//! ```

/// Advantages and returns of a rollout of `t` steps × `e` envs (time-major buffers).
///
/// `timeout_values[t·e + i]` is added as `γ · v` to the reward of steps where `timeouts` is set
/// (ignored elsewhere). Returns `(advantages, returns)`.
///
/// # Panics
/// If the buffer lengths do not match `t × e` (or `e` for `last_values`).
#[allow(clippy::too_many_arguments)]
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[bool],
    timeouts: &[bool],
    timeout_values: &[f32],
    last_values: &[f32],
    e: usize,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = rewards.len();
    assert!(e > 0 && n.is_multiple_of(e), "rewards must be T × E");
    for (name, len) in [
        ("values", values.len()),
        ("dones", dones.len()),
        ("timeouts", timeouts.len()),
        ("timeout_values", timeout_values.len()),
    ] {
        assert_eq!(len, n, "{name} must be T × E");
    }
    assert_eq!(last_values.len(), e, "last_values must be E");
    let t_len = n / e;
    let mut adv = vec![0.0f32; n];
    let mut next_adv = vec![0.0f32; e];
    for t in (0..t_len).rev() {
        for i in 0..e {
            let k = t * e + i;
            let r = rewards[k] + if timeouts[k] { gamma * timeout_values[k] } else { 0.0 };
            let not_done = if dones[k] { 0.0 } else { 1.0 };
            let v_next = if t + 1 < t_len { values[k + e] } else { last_values[i] };
            let delta = r + gamma * not_done * v_next - values[k];
            let a = delta + gamma * lambda * not_done * next_adv[i];
            adv[k] = a;
            next_adv[i] = a;
        }
    }
    let ret = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, ret)
}

/// Normalises advantages once over the whole rollout: `(A − mean) / (std + 1e-8)` over all
/// `T·E` entries, with the unbiased standard deviation (torch's `std`, as rsl_rl uses).
pub fn normalise(adv: &mut [f32]) {
    let n = adv.len();
    if n < 2 {
        return;
    }
    let mean = adv.iter().map(|&a| f64::from(a)).sum::<f64>() / n as f64;
    let var = adv.iter().map(|&a| (f64::from(a) - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    for a in adv.iter_mut() {
        *a = ((f64::from(*a) - mean) / (std + 1e-8)) as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same recursion written per env as an explicit loop over a single trajectory.
    fn naive(r: &[f32], v: &[f32], d: &[bool], last: f32, gamma: f32, lambda: f32) -> Vec<f32> {
        let t_len = r.len();
        let mut out = vec![0.0; t_len];
        for (t, o) in out.iter_mut().enumerate() {
            // Sum of discounted deltas until the first done (inclusive).
            let mut a = 0.0f64;
            let mut w = 1.0f64;
            for k in t..t_len {
                let v_next = if k + 1 < t_len { v[k + 1] } else { last };
                let nd = if d[k] { 0.0 } else { 1.0 };
                let delta =
                    f64::from(r[k]) + f64::from(gamma) * nd * f64::from(v_next) - f64::from(v[k]);
                a += w * delta;
                if d[k] {
                    break;
                }
                w *= f64::from(gamma * lambda);
            }
            *o = a as f32;
        }
        out
    }

    #[test]
    fn matches_a_naive_loop_per_env() {
        let (t_len, e) = (9, 3);
        let r: Vec<f32> = (0..t_len * e).map(|k| ((k * 37 % 11) as f32 - 5.0) * 0.1).collect();
        let v: Vec<f32> = (0..t_len * e).map(|k| ((k * 17 % 7) as f32 - 3.0) * 0.2).collect();
        let d: Vec<bool> = (0..t_len * e).map(|k| k % 7 == 3 || k == 26).collect();
        let last = [0.5, -0.25, 1.0];
        let (adv, ret) =
            gae(&r, &v, &d, &vec![false; t_len * e], &vec![0.0; t_len * e], &last, e, 0.99, 0.95);
        for i in 0..e {
            let col = |x: &[f32]| (0..t_len).map(|t| x[t * e + i]).collect::<Vec<f32>>();
            let cb: Vec<bool> = (0..t_len).map(|t| d[t * e + i]).collect();
            let want = naive(&col(&r), &col(&v), &cb, last[i], 0.99, 0.95);
            for (a, w) in col(&adv).iter().zip(&want) {
                assert!((a - w).abs() < 1e-5, "env {i}: {a} vs {w}");
            }
        }
        for ((a, v), rt) in adv.iter().zip(&v).zip(&ret) {
            assert!((a + v - rt).abs() < 1e-6);
        }
    }

    #[test]
    fn time_outs_bootstrap_from_the_given_value() {
        // One env, one step, a time-out with final-state value 2: A = r + γ·2 − V(s_0).
        let (adv, _) = gae(&[1.0], &[0.5], &[true], &[true], &[2.0], &[100.0], 1, 0.9, 0.95);
        assert!((adv[0] - (1.0 + 0.9 * 2.0 - 0.5)).abs() < 1e-6);
        // A termination ignores both the bootstrap and last_values.
        let (adv, _) = gae(&[1.0], &[0.5], &[true], &[false], &[2.0], &[100.0], 1, 0.9, 0.95);
        assert!((adv[0] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn normalised_advantages_have_zero_mean_unit_std() {
        let mut a: Vec<f32> = (0..100).map(|k| (k as f32).sin() * 3.0 + 1.0).collect();
        normalise(&mut a);
        let m: f32 = a.iter().sum::<f32>() / 100.0;
        let s = (a.iter().map(|x| (x - m).powi(2)).sum::<f32>() / 99.0).sqrt();
        assert!(m.abs() < 1e-5 && (s - 1.0).abs() < 1e-4, "{m} {s}");
    }
}
