//! Real-time setup of the calling thread: `SCHED_FIFO` and memory locking, when permitted.
//!
//! Both are requests: without the privilege (`CAP_SYS_NICE`, `CAP_IPC_LOCK` or a large
//! enough `RLIMIT_MEMLOCK`) the kernel refuses them and [`apply`] reports the refusal with
//! its errno; the runner then goes on at normal priority. Nothing here is fatal.
#![allow(unsafe_code)] // two libc calls; each block states why it is sound

/// What to ask for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RtRequest {
    /// `SCHED_FIFO` at this priority (1–99).
    pub fifo_priority: Option<i32>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`: no page faults on the control path.
    pub lock_memory: bool,
}

/// What happened to one request.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Not asked for.
    NotRequested,
    /// In effect.
    Applied,
    /// Refused by the kernel with this errno (`EPERM` = 1 when not permitted).
    Refused(i32),
    /// Not available on this platform.
    Unsupported,
}

/// What [`apply`] achieved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RtStatus {
    /// `SCHED_FIFO`.
    pub fifo: Outcome,
    /// Memory locking.
    pub memory_locked: Outcome,
    /// The thread's scheduling policy and priority before, for [`restore`].
    previous: Option<(i32, i32)>,
}

impl core::fmt::Display for RtStatus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let s = |f: &mut core::fmt::Formatter<'_>, o: Outcome| match o {
            Outcome::NotRequested => f.write_str("not requested"),
            Outcome::Applied => f.write_str("applied"),
            Outcome::Refused(e) => {
                write!(f, "refused ({})", std::io::Error::from_raw_os_error(e))
            }
            Outcome::Unsupported => f.write_str("unsupported"),
        };
        f.write_str("SCHED_FIFO ")?;
        s(f, self.fifo)?;
        f.write_str(", mlockall ")?;
        s(f, self.memory_locked)
    }
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

/// Applies `req` to the calling thread (and, for memory locking, the process).
#[cfg(target_os = "linux")]
pub fn apply(req: &RtRequest) -> RtStatus {
    let mut previous = None;
    let fifo = match req.fifo_priority {
        None => Outcome::NotRequested,
        Some(p) => {
            let mut old = libc::sched_param { sched_priority: 0 };
            // SAFETY: pid 0 is the calling thread; `old` is a valid `sched_param` for the kernel
            // to fill; neither call touches other memory.
            let policy = unsafe { libc::sched_getscheduler(0) };
            if policy >= 0 && unsafe { libc::sched_getparam(0, &mut old) } == 0 {
                previous = Some((policy, old.sched_priority));
            }
            let param = libc::sched_param { sched_priority: p.clamp(1, 99) };
            // SAFETY: `param` is a valid, initialised `sched_param` that outlives the call; pid 0
            // names the calling thread; the call only changes scheduling attributes.
            let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
            if rc == 0 { Outcome::Applied } else { Outcome::Refused(errno()) }
        }
    };
    let memory_locked = if req.lock_memory {
        // SAFETY: mlockall takes only flags and touches no memory of ours; it either pins the
        // address space or fails with an errno.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 { Outcome::Applied } else { Outcome::Refused(errno()) }
    } else {
        Outcome::NotRequested
    };
    RtStatus { fifo, memory_locked, previous }
}

/// Puts the calling thread back to the scheduling it had before [`apply`] (threads spawned by
/// a `SCHED_FIFO` thread inherit its policy, so a runner gives it back when it ends).
#[cfg(target_os = "linux")]
pub fn restore(status: &RtStatus) {
    if let (Outcome::Applied, Some((policy, prio))) = (status.fifo, status.previous) {
        let param = libc::sched_param { sched_priority: prio };
        // SAFETY: as in `apply`: a valid `sched_param`, pid 0 = the calling thread.
        unsafe {
            libc::sched_setscheduler(0, policy, &param);
        }
    }
}

/// Nothing to restore off Linux.
#[cfg(not(target_os = "linux"))]
pub fn restore(_status: &RtStatus) {}

/// Applies `req` to the calling thread: unsupported off Linux.
#[cfg(not(target_os = "linux"))]
pub fn apply(req: &RtRequest) -> RtStatus {
    let u = |asked: bool| if asked { Outcome::Unsupported } else { Outcome::NotRequested };
    RtStatus {
        fifo: u(req.fifo_priority.is_some()),
        memory_locked: u(req.lock_memory),
        previous: None,
    }
}

/// Undoes the memory lock (for tests and benchmarks that run several configurations).
#[cfg(target_os = "linux")]
pub fn unlock_memory() {
    // SAFETY: munlockall takes no arguments and only unpins pages.
    unsafe {
        libc::munlockall();
    }
}

/// Undoes the memory lock: nothing to do off Linux.
#[cfg(not(target_os = "linux"))]
pub fn unlock_memory() {}

static SIGNALLED: core::sync::atomic::AtomicBool = core::sync::atomic::AtomicBool::new(false);

#[cfg(target_os = "linux")]
extern "C" fn on_signal(_: libc::c_int) {
    // Async-signal-safe: one atomic store.
    SIGNALLED.store(true, core::sync::atomic::Ordering::Release);
}

/// Makes SIGINT and SIGTERM stop every [`Runner`](crate::runner::Runner) after its current
/// tick (so its task's shutdown sends the safe stop), instead of killing the process. Returns
/// whether both handlers were installed.
#[cfg(target_os = "linux")]
pub fn stop_on_signals() -> bool {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only performs an atomic store, which is async-signal-safe; `signal`
    // itself only replaces the disposition of the two signals.
    unsafe {
        libc::signal(libc::SIGINT, handler) != libc::SIG_ERR
            && libc::signal(libc::SIGTERM, handler) != libc::SIG_ERR
    }
}

/// Signals are not handled off Linux.
#[cfg(not(target_os = "linux"))]
pub fn stop_on_signals() -> bool {
    false
}

/// Whether a signal installed by [`stop_on_signals`] has arrived.
pub fn signalled() -> bool {
    SIGNALLED.load(core::sync::atomic::Ordering::Acquire)
}
