//! `ramm replay`: the shipped student on `ramm-core` f32 through the 30 Hz control loop, driven
//! by the reference input sequence with injected faults.
//!
//! Until the simulator exists this is an open-loop replay: the input does not react to the
//! commands, and the shipped weights are untrained (their manifest says so). What it shows is the
//! deployment path end to end — blob → manifest check → policy → 30 Hz control loop with β as a
//! live input — and the loop's safety rules on injected faults.

use anyhow::Result;
use ramm_core::control::Mode;
use ramm_core::obs::DEPTH_LEN;
use ramm_weights::reference;

/// Arguments of `ramm replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// β values to run at (Wang; clamped to the trained range by the control loop).
    #[arg(long, value_delimiter = ',', default_values_t = [-1.0, 0.0, 1.0])]
    betas: Vec<f32>,
    /// Ticks per β (the reference sequence repeats, with an episode reset each time round).
    #[arg(long, default_value_t = 90)]
    ticks: usize,
    /// Inject a fault every this many ticks (NaN joint, stale depth, in turn); 0 = none.
    #[arg(long, default_value_t = 30)]
    fault_every: usize,
}

/// Runs `ramm replay`.
pub fn main(args: &Args) -> Result<()> {
    let policy = ramm_host::policy_file::PolicyFile::shipped_nav_student("student");
    let (spec, blob, manifest) = (policy.spec, policy.blob(), policy.manifest());
    println!(
        "weights: {} ({} bytes, crc32 {:08x}), trained: {}, source: {}",
        manifest.arch,
        manifest.blob.len,
        manifest.blob.crc32,
        manifest.provenance.trained,
        manifest.provenance.source
    );
    if !manifest.provenance.trained {
        println!(
            "note: these weights are UNTRAINED; the actions below exercise the pipeline, not a skill"
        );
    }
    let mut config = reference::CONFIG;
    config.beta_range = manifest.risk.beta_range();

    println!();
    println!(
        "{:>6} {:>6} {:>7} {:>6} {:>10} {:>10} {:>10} {:>10} {:>7}",
        "β", "ticks", "policy", "safe", "|v| mean", "|ω| mean", "|Δq| mean", "overruns", "β adj"
    );
    let mut depth = vec![0.0; DEPTH_LEN];
    for &beta in &args.betas {
        let mut buffers = ramm_host::policy_file::LoopBuffers::new(spec);
        let mut ctl = buffers.control_loop(&blob, config)?;
        let (mut policy_ticks, mut v, mut w, mut dq) = (0usize, 0.0f64, 0.0f64, 0.0f64);
        for t in 0..args.ticks {
            let step = t % reference::STEPS;
            reference::depth(step, &mut depth);
            let mut frame = reference::sensor_frame(step, &depth);
            let now = reference::now(t);
            frame.proprio_stamp = now;
            frame.depth_stamp = reference::depth_stamp(t);
            frame.episode_start = step == 0;
            if args.fault_every > 0 && t > 0 && t % args.fault_every == 0 {
                if (t / args.fault_every) % 2 == 1 {
                    frame.robot.joint_pos[1] = f32::NAN;
                } else {
                    frame.depth_stamp =
                        now.saturating_sub(ramm_core::time::Duration::from_millis(500));
                }
            }
            let cmd = ctl.tick(now, &frame, beta);
            if cmd.mode == Mode::Policy {
                policy_ticks += 1;
                let [vx, vy, wz] = cmd.setpoint.base_twist;
                v += f64::from((vx * vx + vy * vy).sqrt());
                w += f64::from(wz.abs());
                dq += cmd
                    .setpoint
                    .arm_targets
                    .iter()
                    .zip(frame.robot.joint_pos)
                    .map(|(a, b)| f64::from((a - b).abs()))
                    .sum::<f64>()
                    / 5.0;
            }
        }
        let s = ctl.stats();
        let n = policy_ticks.max(1) as f64;
        println!(
            "{:>6.2} {:>6} {:>7} {:>6} {:>10.4} {:>10.4} {:>10.4} {:>10} {:>7}",
            beta,
            s.ticks,
            policy_ticks,
            s.safe_ticks,
            v / n,
            w / n,
            dq / n,
            s.overruns,
            s.beta_adjusted
        );
    }
    Ok(())
}
