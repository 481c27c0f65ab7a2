//! Jitter of the 30 Hz runner: wake-up lateness (how long after its absolute deadline each tick
//! starts) over a run, idle and with CPU-load threads, as a histogram and p50 / p99 / max.
//!
//! Each tick does the real work of a control tick: the shipped student (`ramm-core` f32) through
//! `Cycle`, the safety layer and `HsrCan`, to the simulated HSR node over the virtual bus. The
//! runner asks for `SCHED_FIFO` 80 and `mlockall`; the report says whether it got them. A third
//! run under load without real-time scheduling shows what it buys (when it was granted).
//!
//! `cargo run --release -p ramm-hal --example jitter -- [seconds per run, default 10]`

use ramm_core::control::ControlLoop;
use ramm_core::obs::{DEPTH_LEN, TaskInput};
use ramm_hal::can::HsrCan;
use ramm_hal::cycle::{Cycle, TickInput};
use ramm_hal::node::HsrNode;
use ramm_hal::rt::{Outcome, RtRequest};
use ramm_hal::runner::{Periodic, RunReport, Runner, RunnerConfig, StdTime, TickInfo};
use ramm_hal::safety::SafetyConfig;
use ramm_hal::units::{Instant, PERIOD};
use ramm_hal::vbus::{Bus, Port};
use ramm_testkit::ShippedStudent;
use std::ops::ControlFlow;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

struct Tick<'a, 'w, 'm> {
    bus: &'a Bus,
    robot: HsrCan<Port<'a>>,
    node: HsrNode<Port<'a>>,
    cycle: Cycle,
    ctl: ControlLoop<'w, 'm>,
    depth: Vec<f32>,
    work_us: Vec<u64>,
}

impl Periodic for Tick<'_, '_, '_> {
    fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
        let t0 = std::time::Instant::now();
        let now = info.now;
        self.bus.set_time(now);
        self.node.step(now);
        // A live camera's noise: every frame differs (an unchanged one would be frozen).
        self.depth[0] = 3.0 + (info.index % 100) as f32 * 1e-3;
        let input = TickInput {
            task: TaskInput::Navigation { ee_target: [1.5, 0.5, 0.7] },
            depth: &self.depth,
            depth_stamp: now,
            episode_start: info.index == 0,
        };
        let ctl = &mut self.ctl;
        self.cycle.tick(now, &mut self.robot, &input, |f| ctl.tick(now, f, 0.0));
        self.work_us.push(t0.elapsed().as_micros() as u64);
        ControlFlow::Continue(())
    }
    fn shutdown(&mut self, _now: Instant) {}
}

fn run(seconds: u64, load: usize, realtime: RtRequest) -> (RunReport, Vec<u64>) {
    let mut student = ShippedStudent::default();
    let ctl = student.control_loop(ramm_weights::reference::CONFIG);
    let bus = Bus::new();
    let mut task = Tick {
        bus: &bus,
        robot: HsrCan::new(bus.attach().expect("port")),
        node: HsrNode::new(bus.attach().expect("port"), [0.3, -1.57, 0.0, 0.0, 0.0]),
        cycle: Cycle::new(SafetyConfig::HSR),
        ctl,
        depth: vec![3.0; DEPTH_LEN],
        work_us: Vec::new(),
    };
    let stop = Arc::new(AtomicBool::new(false));
    let loaders: Vec<_> = (0..load)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let ticks = seconds * 1_000_000 / PERIOD.as_micros();
    let cfg = RunnerConfig { period: PERIOD, max_ticks: Some(ticks), realtime };
    let report = Runner::new(StdTime::new(), cfg).run(&mut task);
    stop.store(true, Ordering::Relaxed);
    for l in loaders {
        let _ = l.join();
    }
    (report, task.work_us)
}

fn summary(name: &str, r: &RunReport, work: &[u64]) -> String {
    let mut w = work.to_vec();
    w.sort_unstable();
    let p50 = w.get(w.len() / 2).copied().unwrap_or(0);
    format!(
        "{name:<38} ticks {:>4}  skipped {:>2}  lateness p50 {:>5} µs  p99 {:>5} µs  max {:>5} µs  (tick work p50 {p50} µs)",
        r.ticks,
        r.skipped,
        r.lateness.quantile(0.5),
        r.lateness.quantile(0.99),
        r.lateness.max()
    )
}

fn main() {
    let seconds: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let rt = RtRequest { fifo_priority: Some(80), lock_memory: true };
    println!(
        "30 Hz runner jitter, {seconds} s per run, {cores} cores, load = {cores} spinning threads"
    );
    let mut lines = Vec::new();
    let runs: Vec<(&str, usize, RtRequest)> = vec![
        ("idle", 0, rt),
        ("under load", cores, rt),
        ("under load, no SCHED_FIFO", cores, RtRequest::default()),
    ];
    for (name, load, req) in runs {
        let (report, work) = run(seconds, load, req);
        println!("\n{name}: {}", report.rt);
        print!("{}", report.lateness.render());
        let fifo = match report.rt.fifo {
            Outcome::Applied => "SCHED_FIFO",
            Outcome::NotRequested => "normal priority",
            _ => "SCHED_FIFO refused",
        };
        lines.push(summary(&format!("{name} [{fifo}]"), &report, &work));
    }
    println!();
    for l in lines {
        println!("{l}");
    }
}
