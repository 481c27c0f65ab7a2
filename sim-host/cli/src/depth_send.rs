//! `ramm depth-send`: the camera node's side of the depth link (`ramm_hal::depth_link`) over UDP,
//! fed by the simulator — the scripted controller driving navigation episodes, one depth frame
//! every third 30 Hz step (10 Hz, as the camera) — so a controller board can be run on the bench
//! with depth frames and no robot. Each frame goes out as `depth_link` chunks, one per datagram,
//! stamped with its age when sent.

use anyhow::{Context, Result, bail};
use ramm_hal::depth_link::{self, MAX_CHUNK_LEN};
use ramm_hal::units::Duration;
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::nav::{NavTask, scripted_action};
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::Env;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The controller's depth-link address.
    #[arg(long, default_value = "192.168.1.99:5005")]
    to: SocketAddr,
    /// Frames to send (0: until interrupted).
    #[arg(long, default_value_t = 0)]
    frames: u64,
    /// Frames per second.
    #[arg(long, default_value_t = 10.0)]
    hz: f64,
    /// Bytes per datagram (at most 1472, one datagram on a 1 500-byte MTU).
    #[arg(long, default_value_t = MAX_CHUNK_LEN)]
    chunk_len: usize,
    /// The rooms' seed.
    #[arg(long, default_value_t = 1000)]
    seed: u64,
}

pub fn main(a: &Args) -> Result<()> {
    if !(a.hz.is_finite() && a.hz > 0.0 && a.hz <= 100.0) {
        bail!("--hz {}: want a rate in (0, 100]", a.hz);
    }
    let chunks = depth_link::chunks_for(a.chunk_len)
        .map_err(|_| anyhow::anyhow!("--chunk-len {}: want 56 ..= {MAX_CHUNK_LEN}", a.chunk_len))?;
    let local: SocketAddr = if a.to.is_ipv4() { "0.0.0.0:0".parse()? } else { "[::]:0".parse()? };
    let socket = UdpSocket::bind(local).context("UDP socket")?;
    let cfg = Arc::new(NavConfig::default());
    let mut task = NavTask::new(cfg);
    let mut episode = 0u64;
    let mut rng = Rng::for_episode(a.seed, 0, episode);
    task.reset(&mut rng);
    let period = std::time::Duration::from_secs_f64(1.0 / a.hz);
    let start = Instant::now();
    println!("depth-send: to {} at {} Hz, {chunks} datagrams a frame", a.to, a.hz);
    let mut sent = 0u64;
    while a.frames == 0 || sent < a.frames {
        // Three control steps of the scripted controller per camera frame.
        for _ in 0..3 {
            let r = task.step(&scripted_action(&task), &mut rng);
            if r.terminated || r.truncated {
                episode += 1;
                rng = Rng::for_episode(a.seed, 0, episode);
                task.reset(&mut rng);
            }
        }
        task.render_depth_now();
        let captured = Instant::now();
        let seq = (sent & 0xFFFF) as u16;
        let mut failed = None;
        depth_link::encode(
            seq,
            Duration::from_micros(captured.elapsed().as_micros() as u64),
            task.depth(),
            a.chunk_len,
            |chunk| {
                if let Err(e) = socket.send_to(chunk, a.to) {
                    failed.get_or_insert(e);
                }
            },
        )
        .map_err(|e| anyhow::anyhow!("encode: {e:?}"))?;
        if let Some(e) = failed {
            return Err(e).with_context(|| format!("send to {}", a.to));
        }
        sent += 1;
        // Drift-free: the k-th frame leaves at start + k·period.
        let next = start + period.mul_f64(sent as f64);
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    println!("depth-send: {sent} frames ({} episodes)", episode + 1);
    Ok(())
}
