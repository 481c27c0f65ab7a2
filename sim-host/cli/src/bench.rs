//! `ramm bench`: the control step against this machine's single-core roofline, in one run.
//!
//! Measured in the same process, one thread, one after the other:
//! - the `cpu`- and `paper`-profile student steps (median of many runs);
//! - the machine's single-core f32 GEMM rate (`matrixmultiply::sgemm`, a tuned SIMD kernel) at a
//!   size that runs from cache;
//! - the streaming read bandwidth over a buffer the size of the step's weights (in-cache
//!   bandwidth for the cpu profile) and over 256 MiB (DRAM bandwidth).
//!
//! The roofline time of a step is `max(FLOPs / GEMM rate, weight bytes / bandwidth)`: a step
//! reads every weight once and does `2·MACs` FLOPs, so no implementation can beat it by much.

use anyhow::{Context, Result};
use ramm_core::arch::{NAV_STUDENT_CPU, NAV_STUDENT_PAPER, PolicySpec};
use ramm_core::weights::{Blob, f32_blob_len};
use ramm_host::input;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Arguments of `ramm bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Median step time of both profiles against this machine's single-core roofline.
    Roofline {
        /// Seconds to spend on each measurement.
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
    },
    /// Simulator throughput: env-steps/s of the navigation teacher and student groups at 1 and 2
    /// threads, and memory per env.
    Sim {
        /// Envs in the vectorised env (several values: checks that cost is linear in N).
        #[arg(long, value_delimiter = ',', default_values_t = [64, 256, 1024])]
        envs: Vec<usize>,
        /// Seconds per measurement.
        #[arg(long, default_value_t = 3.0)]
        seconds: f64,
    },
    /// Run `steps` policy steps on input variant `input` (for instruction counting under
    /// `valgrind --tool=callgrind`; see `scripts/constant-time.sh`).
    Ir {
        /// Input variant: 0 = reference input, 1 = all zeros, 2 = extreme values, 3 = random,
        /// 4 = NaN, 5 = the observations in `--frames` (one per step).
        #[arg(long, default_value_t = 0)]
        input: u32,
        /// Policy steps to run (default 5); with `--save-frames`, the observations kept (default
        /// the whole episode).
        #[arg(long)]
        steps: Option<usize>,
        /// Step the int8 student (`ramm_weights::NAV_STUDENT_CPU_INT8`) instead of the f32 one.
        #[arg(long)]
        int8: bool,
        /// Observations for input 5 (f32 little-endian, one after the other).
        #[arg(long)]
        frames: Option<std::path::PathBuf>,
        /// Record a deployment episode of the shipped student (seed 7, top level), write its
        /// observations here for `--frames`, and exit.
        #[arg(long)]
        save_frames: Option<std::path::PathBuf>,
    },
    /// Seconds of one PPO/DPPO update of the navigation teacher on a synthetic rollout (the
    /// `cpu` preset's sizes unless overridden), for comparison with the same update in
    /// PyTorch (scripts/pytorch-anchor). Needs the `train` feature.
    Update {
        /// Algorithm and distortion.
        #[arg(long, value_enum, default_value_t = crate::Algo::DppoWang)]
        algo: crate::Algo,
        /// Envs (sequences) in the rollout.
        #[arg(long, default_value_t = 256)]
        envs: usize,
        /// Steps per env.
        #[arg(long, default_value_t = 96)]
        steps: usize,
        /// Updates to time (the first is a warm-up and is not counted).
        #[arg(long, default_value_t = 4)]
        repeats: usize,
        /// libtorch threads.
        #[arg(long, default_value_t = 2)]
        threads: i32,
    },
}

fn median_time(seconds: f64, mut f: impl FnMut()) -> Duration {
    for _ in 0..3 {
        f();
    }
    let mut samples = Vec::new();
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < seconds || samples.len() < 11 {
        let t = Instant::now();
        f();
        samples.push(t.elapsed());
    }
    samples.sort();
    samples[samples.len() / 2]
}

fn step_time(spec: &'static PolicySpec, seconds: f64) -> Result<Duration> {
    let mut values = vec![0.0f32; ramm_weights::untrained::largest_tensor(spec)];
    let len = f32_blob_len(spec);
    let mut store = vec![0u128; len.div_ceil(16)];
    let bytes: &mut [u8] = &mut bytemuck::cast_slice_mut(&mut store)[..len];
    ramm_weights::untrained::write(spec, 1, &mut values, bytes)?;
    let blob = Blob::parse(bytes)?;
    let mut buffers = ramm_host::policy_file::PolicyBuffers::new(spec);
    let mut p = buffers.policy(&blob)?;
    let obs: Vec<f32> = (0..spec.obs_len()).map(|i| 1.0 + (i % 7) as f32 * 0.1).collect();
    let mut a = vec![0.0; spec.actions];
    Ok(median_time(seconds, || p.step(black_box(&obs), &mut a).unwrap_or(())))
}

fn sgemm_gflops(seconds: f64) -> f64 {
    let n = 256;
    let a = vec![1.0f32; n * n];
    let b = vec![0.5f32; n * n];
    let mut c = vec![0.0f32; n * n];
    let t = median_time(seconds, || {
        // SAFETY-free API: matrixmultiply's sgemm is `unsafe` because it takes raw pointers.
        #[allow(unsafe_code)]
        // SAFETY: the pointers cover n×n row-major matrices with the strides given.
        unsafe {
            matrixmultiply::sgemm(
                n,
                n,
                n,
                1.0,
                a.as_ptr(),
                n as isize,
                1,
                b.as_ptr(),
                n as isize,
                1,
                0.0,
                c.as_mut_ptr(),
                n as isize,
                1,
            );
        }
        black_box(&c);
    });
    2.0 * (n * n * n) as f64 / t.as_secs_f64() / 1e9
}

fn read_bandwidth(bytes: usize, seconds: f64) -> f64 {
    let v = vec![1.0f32; bytes / 4];
    let t = median_time(seconds, || {
        let (chunks, _) = v.as_chunks::<16>();
        let mut acc = [0.0f32; 16];
        for c in chunks {
            for (a, x) in acc.iter_mut().zip(c) {
                *a += x;
            }
        }
        black_box(acc);
    });
    bytes as f64 / t.as_secs_f64() / 1e9
}

/// Runs `ramm bench`.
pub fn main(args: &Args) -> Result<()> {
    match &args.what {
        What::Roofline { seconds } => roofline(*seconds),
        What::Ir { input, steps, int8, frames, save_frames } => {
            ir(*input, *steps, *int8, frames.as_deref(), save_frames.as_deref())
        }
        What::Sim { envs, seconds } => envs.iter().try_for_each(|&n| sim(n, *seconds)),
        What::Update { algo, envs, steps, repeats, threads } => {
            update(*algo, *envs, *steps, *repeats, *threads)
        }
    }
}

#[cfg(feature = "train")]
fn update(
    algo: crate::Algo,
    envs: usize,
    steps: usize,
    repeats: usize,
    threads: i32,
) -> Result<()> {
    use ramm_core::arch::Profile;
    use ramm_core::obs::Task;
    use ramm_sim::env::nav::NavTask;
    use ramm_sim::env::vec_env::{Groups, VecEnv};
    use ramm_train::config::TrainConfig;
    use ramm_train::{ppo::Learner, runner};
    ramm_train::keep_freed_memory();
    anyhow::ensure!(repeats >= 1, "--repeats must be at least 1 (the warm-up is not counted)");
    tch::set_num_threads(threads);
    let (a, d) = algo.risk();
    let algo = algo.name();
    let mut cfg = TrainConfig::preset(Task::Navigation, a, d, Profile::Cpu);
    cfg.runner.envs = envs;
    cfg.runner.steps_per_env = steps;
    cfg.ppo.schedule = ramm_train::config::LrSchedule::Fixed;
    cfg.runner.threads = usize::try_from(threads).context("--threads must be ≥ 0")?;
    cfg.validate().context("task config")?;
    // The Rust kernels (fused encoder and critic, quantile loss) run on rayon's global pool:
    // the same thread count as libtorch's, as `ramm train` sets it.
    let _ = rayon::ThreadPoolBuilder::new().num_threads(cfg.runner.threads).build_global();
    let spec = runner::teacher_spec(&cfg);
    let env = VecEnv::new(NavTask::many(&cfg.nav, envs), 1, Groups::TEACHER);
    // Multiply-accumulates of one sample through the actor and the critic (forward).
    let enc = ramm_train::ppo::teacher_encoder(&spec);
    let state = env.dims().critic - enc.image.len();
    let [h0, h1, h2] = cfg.model.critic_hidden;
    let critic_macs = enc.macs()
        + (enc.out + state + usize::from(cfg.model.critic_beta)) * h0
        + h0 * h1
        + h1 * h2
        + h2 * cfg.critic_outputs();
    let sample_macs = spec.macs() + critic_macs;
    let (epochs, mbs) = (cfg.ppo.epochs, cfg.ppo.minibatches);
    let mut l = Learner::new(cfg, spec, env);
    let mut times = Vec::new();
    let mut phases = [0.0f64; 8];
    for k in 0..=repeats {
        let s = l.synthetic_update(k as u64);
        if k > 0 {
            times.push(s.update_s);
            for (acc, (_, v)) in phases.iter_mut().zip(s.phases.named()) {
                *acc += v / repeats as f64;
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let med = times[times.len() / 2];
    let samples = (envs * steps * epochs) as f64;
    println!(
        "ramm (tch) {algo}: {envs} envs × {steps} steps, {epochs} epochs × {mbs} minibatches, {threads} threads: \
         median {med:.3} s per update ({:.0} sample-passes/s), runs {times:.3?}",
        samples / med
    );
    // A sample-pass is the forward and a backward of about twice its cost: 3 × 2 FLOP per MAC.
    let flop = 6.0 * sample_macs as f64 * samples;
    let peak = sgemm_gflops(1.0) * f64::from(threads.max(1));
    println!(
        "  {:.0} GFLOP per update (actor {} + critic {} MAC per sample, forward; backward 2×): \
         {:.1} GFLOP/s, {:.0} % of this machine's sgemm peak ({peak:.0} GFLOP/s: \
         matrixmultiply 256³ on one core × {threads}); at the peak: {:.2} s",
        flop / 1e9,
        spec.macs(),
        critic_macs,
        flop / med / 1e9,
        100.0 * flop / med / 1e9 / peak,
        flop / (peak * 1e9)
    );
    let total: f64 = phases.iter().sum();
    let names = ramm_train::ppo::UpdatePhases::default().named();
    for ((name, _), v) in names.iter().zip(phases) {
        println!("  {name:<16} {v:>7.3} s  {:>5.1} %", 100.0 * v / total.max(1e-12));
    }
    Ok(())
}

#[cfg(not(feature = "train"))]
fn update(_: crate::Algo, _: usize, _: usize, _: usize, _: i32) -> Result<()> {
    anyhow::bail!(
        "`ramm bench update` needs the `train` feature (libtorch): . scripts/torch-env.sh first"
    )
}

/// Records one deployment episode of the shipped student and writes its observations.
fn save_episode(path: &std::path::Path, steps: Option<usize>) -> Result<()> {
    let rec = ramm_host::quantize::Recording::top_level(7, 1, (-1.0, 1.0));
    let driver = Blob::parse(ramm_weights::NAV_STUDENT_CPU)?;
    let mut episode = rec.record(&driver, 0)?;
    if let Some(n) = steps {
        anyhow::ensure!(episode.len() >= n, "the episode has {} steps, not {n}", episode.len());
        episode.truncate(n);
    }
    let bytes: Vec<u8> = episode.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    ramm_host::atomic::write(path, bytes)?;
    println!("wrote {} observations to {}", episode.len(), path.display());
    Ok(())
}

fn ir(
    input: u32,
    steps: Option<usize>,
    int8: bool,
    frames: Option<&std::path::Path>,
    save_frames: Option<&std::path::Path>,
) -> Result<()> {
    if let Some(path) = save_frames {
        return save_episode(path, steps);
    }
    let steps = steps.unwrap_or(5);
    let spec = &NAV_STUDENT_CPU;
    let bytes =
        if int8 { ramm_weights::NAV_STUDENT_CPU_INT8 } else { ramm_weights::NAV_STUDENT_CPU };
    let blob = Blob::parse(bytes)?;
    let mut buffers = ramm_host::policy_file::PolicyBuffers::new(spec);
    let mut p = buffers.policy(&blob)?;
    let frames: Vec<Vec<f32>> = if input == 5 {
        let path = frames.context("input 5 needs --frames")?;
        let bytes = input::read(path, input::Kind::Log)?;
        let all: Vec<f32> =
            bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
        let episode: Vec<Vec<f32>> =
            all.chunks_exact(spec.obs_len()).map(<[f32]>::to_vec).collect();
        anyhow::ensure!(episode.len() >= steps, "{} holds {} steps", path.display(), episode.len());
        episode.into_iter().take(steps).collect()
    } else {
        let mut obs = vec![0.0; spec.obs_len()];
        ramm_weights::reference::adversarial_observation(input, &mut obs);
        vec![obs; steps]
    };
    let mut a = vec![0.0; spec.actions];
    for obs in &frames {
        p.step(black_box(obs), &mut a)?;
    }
    println!("input {input}: action {a:?}");
    Ok(())
}

fn roofline(s: f64) -> Result<()> {
    let gflops = sgemm_gflops(s);
    let dram = read_bandwidth(256 << 20, s);
    println!(
        "machine, one core: sgemm {gflops:.1} GFLOP/s (matrixmultiply, 256³), DRAM read {dram:.1} GB/s"
    );
    println!();
    println!(
        "{:<18} {:>9} {:>10} {:>11} {:>11} {:>10} {:>11} {:>9}",
        "step", "MMAC", "weights", "in-cache", "median", "GFLOP/s", "roofline", "× roof"
    );
    for spec in [&NAV_STUDENT_CPU, &NAV_STUDENT_PAPER] {
        let t = step_time(spec, s)?;
        let wbytes = f32_blob_len(spec);
        let bw = read_bandwidth(wbytes, s);
        let flops = 2.0 * spec.macs() as f64;
        let roof = (flops / (gflops * 1e9)).max(wbytes as f64 / (bw * 1e9));
        println!(
            "{:<18} {:>9.3} {:>8} kB {:>6.1} GB/s {:>8.1} µs {:>10.2} {:>8.1} µs {:>9.2}",
            spec.name(),
            spec.macs() as f64 / 1e6,
            wbytes / 1000,
            bw,
            t.as_secs_f64() * 1e6,
            flops / t.as_secs_f64() / 1e9,
            roof * 1e6,
            t.as_secs_f64() / roof
        );
    }
    Ok(())
}

fn throughput<T: ramm_sim::env::vec_env::Env>(
    tasks: Vec<T>,
    groups: ramm_sim::env::vec_env::Groups,
    threads: usize,
    seconds: f64,
) -> Result<f64> {
    use ramm_sim::env::vec_env::VecEnv;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    Ok(pool.install(|| {
        let mut v = VecEnv::new(tasks, 1, groups);
        let n = v.len();
        let mut rng = 0x9E37_79B9u32;
        let mut actions = vec![0.0f32; n * v.dims().action];
        let mut steps = 0u64;
        let start = Instant::now();
        while start.elapsed().as_secs_f64() < seconds {
            for a in actions.iter_mut() {
                rng ^= rng << 13;
                rng ^= rng >> 17;
                rng ^= rng << 5;
                *a = rng as f32 / u32::MAX as f32 * 2.0 - 1.0;
            }
            v.step(&actions);
            steps += n as u64;
        }
        steps as f64 / start.elapsed().as_secs_f64()
    }))
}

fn sim(envs: usize, seconds: f64) -> Result<()> {
    use ramm_sim::env::config::NavConfig;
    use ramm_sim::env::nav::NavTask;
    use ramm_sim::env::pick::config::PickConfig;
    use ramm_sim::env::pick::task::PickTask;
    use ramm_sim::env::vec_env::Groups;
    let cfg = NavConfig::default();
    let pick = PickConfig::default();
    println!("{envs} envs, random actions in [-1, 1], auto-reset");
    println!("{:<16} {:>8} {:>14} {:>12}", "task / group", "threads", "env-steps/s", "µs/env-step");
    for (name, task, groups) in [
        ("nav teacher", 0, Groups::TEACHER),
        ("nav student", 0, Groups::STUDENT),
        ("pick teacher", 1, Groups::TEACHER),
        ("pick student", 1, Groups::STUDENT),
    ] {
        let mut rates = Vec::new();
        for threads in [1usize, 2] {
            let rate = if task == 0 {
                throughput(NavTask::many(&cfg, envs), groups, threads, seconds)?
            } else {
                throughput(PickTask::many(&pick, envs), groups, threads, seconds)?
            };
            println!(
                "{:<16} {:>8} {:>14.0} {:>12.1}",
                name,
                threads,
                rate,
                1e6 * threads as f64 / rate
            );
            rates.push(rate);
        }
        println!("{:<16} 2-thread scaling {:.2}×", "", rates[1] / rates[0]);
    }
    // Memory per env, measured: heap bytes held by a VecEnv of N envs (counting allocator).
    for (name, task, groups) in [
        ("nav teacher", 0, Groups::TEACHER),
        ("nav student", 0, Groups::STUDENT),
        ("pick teacher", 1, Groups::TEACHER),
        ("pick student", 1, Groups::STUDENT),
    ] {
        let before = crate::ALLOCATOR.allocated();
        let bytes = if task == 0 {
            let v = ramm_sim::env::vec_env::VecEnv::new(NavTask::many(&cfg, envs), 1, groups);
            let b = crate::ALLOCATOR.allocated().saturating_sub(before);
            drop(v);
            b
        } else {
            let v = ramm_sim::env::vec_env::VecEnv::new(PickTask::many(&pick, envs), 1, groups);
            let b = crate::ALLOCATOR.allocated().saturating_sub(before);
            drop(v);
            b
        };
        println!(
            "memory per env, {name}: {:.1} kB (heap bytes held by a VecEnv of {envs} envs)",
            bytes as f64 / envs as f64 / 1000.0
        );
    }
    Ok(())
}
