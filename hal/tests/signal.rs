//! SIGTERM ends the runner cleanly: the current tick finishes and the task's shutdown runs.
//! (Its own test binary: the signal flag is process-wide.)

use ramm_hal::rt::{self, RtRequest};
use ramm_hal::runner::{Periodic, Runner, RunnerConfig, StdTime, StopCause, TickInfo};
use ramm_hal::units::{Instant, PERIOD};
use std::ops::ControlFlow;

struct Task {
    ticks: u64,
    shutdowns: u32,
}

impl Periodic for Task {
    fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
        self.ticks += 1;
        if info.index == 3 {
            let pid = std::process::id().to_string();
            let ok = std::process::Command::new("kill").args(["-TERM", &pid]).status();
            assert!(ok.is_ok_and(|s| s.success()));
        }
        ControlFlow::Continue(())
    }
    fn shutdown(&mut self, _: Instant) {
        self.shutdowns += 1;
    }
}

#[test]
fn sigterm_stops_the_runner_and_runs_the_shutdown() {
    assert!(rt::stop_on_signals());
    let cfg = RunnerConfig { period: PERIOD, max_ticks: Some(300), realtime: RtRequest::default() };
    let mut task = Task { ticks: 0, shutdowns: 0 };
    let report = Runner::new(StdTime::new(), cfg).run(&mut task);
    assert_eq!(report.stopped_by, StopCause::Requested);
    assert!((4..10).contains(&task.ticks), "{}", task.ticks);
    assert_eq!(task.shutdowns, 1);
    assert!(rt::signalled());
}
