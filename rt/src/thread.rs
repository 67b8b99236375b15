//! Thread and memory set-up for the loop thread: CPU pinning, `SCHED_FIFO`, `mlockall`, stack
//! prefaulting and timer slack.
//!
//! Each is a start-up call (never on the hot path) that either succeeds or says exactly what it
//! tried and the errno. None decides whether a failure is fatal: without root a developer run
//! warns and goes on, a production run can refuse to start.

use std::hint::black_box;

use super::{last_errno, Result, RtError};

/// Pins the calling thread to CPU `cpu` (`sched_setaffinity` through `core_affinity`).
pub fn pin_current_thread(cpu: usize) -> Result<()> {
    let available =
        || core_affinity::get_core_ids().unwrap_or_default().into_iter().map(|c| c.id).collect::<Vec<_>>();
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(RtError::NoSuchCpu { cpu, available: available() });
    }
    if core_affinity::set_for_current(core_affinity::CoreId { id: cpu }) {
        return Ok(());
    }
    let errno = last_errno();
    if errno == libc::EINVAL {
        // The kernel's answer for a CPU outside the allowed (cgroup/cpuset) or online set.
        Err(RtError::NoSuchCpu { cpu, available: available() })
    } else {
        Err(RtError::Affinity { cpu, errno })
    }
}

/// Moves every other thread of this process off CPU `cpu` (`sched_setaffinity` on each task of
/// `/proc/self/task` but the caller), so threads started before the loop thread was pinned (the
/// logger) never run on the loop's CPU. On a kernel without full preemption (`preempt=none`
/// or `voluntary`) a normal thread inside a system call on that CPU delays the FIFO loop's
/// wake-up until the call returns. A thread allowed only on `cpu` is left alone. Returns how
/// many threads were moved. Start-up only: reads `/proc` and allocates.
pub fn move_other_threads_off_cpu(cpu: usize) -> Result<usize> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(RtError::NoSuchCpu { cpu, available: Vec::new() });
    }
    // SAFETY: SYS_gettid takes no arguments and returns the caller's thread id.
    let me = unsafe { libc::syscall(libc::SYS_gettid) } as libc::pid_t;
    let tasks = std::fs::read_dir("/proc/self/task")
        .map_err(|e| RtError::Affinity { cpu, errno: e.raw_os_error().unwrap_or(libc::EIO) })?;
    let mut moved = 0;
    for tid in tasks.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<libc::pid_t>().ok()) {
        if tid == me {
            continue;
        }
        // SAFETY: an all-zero cpu_set_t is a valid empty set.
        let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
        let size = std::mem::size_of::<libc::cpu_set_t>();
        // SAFETY: `set` is a writable cpu_set_t of `size` bytes for the call.
        if unsafe { libc::sched_getaffinity(tid, size, &mut set) } != 0 {
            continue; // the thread has exited
        }
        // SAFETY: `cpu` < CPU_SETSIZE (checked above); `set` is a valid cpu_set_t.
        if !unsafe { libc::CPU_ISSET(cpu, &set) } {
            continue;
        }
        // SAFETY: as above.
        unsafe { libc::CPU_CLR(cpu, &mut set) };
        // SAFETY: `set` is a valid cpu_set_t.
        if unsafe { libc::CPU_COUNT(&set) } == 0 {
            continue;
        }
        // SAFETY: `set` is a valid cpu_set_t of `size` bytes, only read.
        if unsafe { libc::sched_setaffinity(tid, size, &set) } != 0 {
            let errno = last_errno();
            if errno != libc::ESRCH {
                return Err(RtError::Affinity { cpu, errno });
            }
        } else {
            moved += 1;
        }
    }
    Ok(moved)
}

/// The CPU the calling thread runs on now (`sched_getcpu`), `None` if unknown.
pub fn current_cpu() -> Option<usize> {
    Some(rustix::thread::sched_getcpu())
}

/// Gives the calling thread the real-time policy `SCHED_FIFO` at priority `prio`
/// (`pthread_setschedparam`). Needs root or `CAP_SYS_NICE` (or an `RLIMIT_RTPRIO` ≥ `prio`).
///
/// The kernel's RT throttling (`/proc/sys/kernel/sched_rt_runtime_us`, 95 % by default) still
/// applies: a runaway FIFO thread cannot starve the host entirely.
pub fn set_fifo_priority(prio: i32) -> Result<()> {
    // SAFETY: both calls take a policy constant and only return a value.
    let (min, max) = unsafe {
        (libc::sched_get_priority_min(libc::SCHED_FIFO), libc::sched_get_priority_max(libc::SCHED_FIFO))
    };
    if !(min..=max).contains(&prio) {
        return Err(RtError::PriorityOutOfRange { prio, min, max });
    }
    let param = libc::sched_param { sched_priority: prio };
    // SAFETY: pthread_self() is the calling thread, which is alive for the call; `param` is a
    // valid sched_param that outlives the call and is only read.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        // pthread functions return the error number instead of setting errno.
        Err(RtError::FifoPriority { prio, errno: rc })
    }
}

/// Locks all current and future pages of the process in RAM (`mlockall(MCL_CURRENT |
/// MCL_FUTURE)`), so the loop never takes a major page fault. Needs root, `CAP_IPC_LOCK` or a
/// large enough `RLIMIT_MEMLOCK`.
///
/// With `MCL_FUTURE`, later allocations (including iceoryx2 segments mapped after this call)
/// are locked too; call it after opening the ports if the lock limit is tight.
pub fn lock_memory() -> Result<()> {
    use rustix::mm::MlockAllFlags;
    rustix::mm::mlockall(MlockAllFlags::CURRENT | MlockAllFlags::FUTURE)
        .map_err(|e| RtError::MemoryLock { errno: e.raw_os_error() })
}

/// Touches about `bytes` of the calling thread's stack so the pages exist (and, after
/// [`lock_memory`], stay resident) before the loop runs: the loop's first deep call then takes
/// no page fault.
///
/// `bytes` must stay well below the thread's stack size (8 MiB for the main thread by default,
/// 2 MiB for `std::thread::spawn`): this overflows the stack otherwise. 64–256 KiB is typical.
pub fn prefault_stack(bytes: usize) {
    const CHUNK: usize = 4096;
    // One page-sized frame per level; the array is read again after the recursive call, so
    // each frame stays live while the deeper ones are touched (no tail call can reuse it).
    #[inline(never)]
    fn touch(remaining: usize) {
        let mut page = [0u8; CHUNK];
        black_box(&mut page);
        if remaining > CHUNK {
            touch(remaining - CHUNK);
        }
        black_box(&page);
    }
    if bytes > 0 {
        touch(bytes);
    }
}

/// Sets the calling thread's timer slack (`prctl(PR_SET_TIMERSLACK)`), ns: how much later than
/// asked the kernel may fire its timers to batch wake-ups (50 µs by default for normal threads;
/// `SCHED_FIFO` threads get none anyway). 1 ns is the minimum; **0 resets** the thread to its
/// default slack.
pub fn set_timer_slack_ns(ns: u64) -> Result<()> {
    rustix::thread::set_current_timer_slack(std::num::NonZeroU64::new(ns))
        .map_err(|e| RtError::TimerSlack { ns, errno: e.raw_os_error() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefaulting_the_stack_returns() {
        prefault_stack(0);
        prefault_stack(1);
        prefault_stack(128 * 1024);
    }

    #[test]
    fn an_impossible_cpu_is_refused_with_the_available_list() {
        // Run on a thread of its own so the test thread's affinity is untouched on success.
        std::thread::spawn(|| match pin_current_thread(100_000) {
            Err(RtError::NoSuchCpu { cpu, available }) => {
                assert_eq!(cpu, 100_000);
                assert!(!available.is_empty());
            }
            other => panic!("{other:?}"),
        })
        .join()
        .unwrap();
    }

    #[test]
    fn pinning_to_an_allowed_cpu_moves_the_thread_there() {
        std::thread::spawn(|| {
            let cpu = core_affinity::get_core_ids().unwrap()[0].id;
            pin_current_thread(cpu).unwrap();
            assert_eq!(current_cpu(), Some(cpu));
        })
        .join()
        .unwrap();
    }

    /// Runs in a child process of its own (the test binary re-run on this one test): moving
    /// every other thread off a CPU would also move the test harness's threads.
    #[test]
    fn other_threads_leave_the_loop_cpu() {
        const CHILD: &str = "DUJD_TEST_MOVE_THREADS_CHILD";
        if std::env::var_os(CHILD).is_none() {
            let status = std::process::Command::new(std::env::current_exe().unwrap())
                .args(["--exact", "rt::thread::tests::other_threads_leave_the_loop_cpu", "--test-threads=1"])
                .env(CHILD, "1")
                .status()
                .unwrap();
            assert!(status.success(), "child test failed: {status}");
            return;
        }
        let cpus = core_affinity::get_core_ids().unwrap();
        if cpus.len() < 2 {
            return; // nothing to move them to
        }
        let cpu = cpus[0].id;
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let other = std::thread::spawn(move || {
            rx.recv().unwrap();
            core_affinity::get_core_ids().unwrap()
        });
        std::thread::spawn(move || {
            pin_current_thread(cpu).unwrap();
            assert!(move_other_threads_off_cpu(cpu).unwrap() >= 1);
        })
        .join()
        .unwrap();
        tx.send(()).unwrap();
        let allowed = other.join().unwrap();
        assert!(!allowed.iter().any(|c| c.id == cpu), "{allowed:?} still has CPU {cpu}");
    }

    #[test]
    fn a_priority_outside_the_fifo_range_is_refused_before_any_system_call() {
        assert!(matches!(set_fifo_priority(1_000), Err(RtError::PriorityOutOfRange { prio: 1_000, .. })));
    }

    #[test]
    fn timer_slack_can_be_set_on_a_thread() {
        std::thread::spawn(|| set_timer_slack_ns(1).unwrap()).join().unwrap();
    }

    #[test]
    fn errors_name_the_attempt_and_the_errno() {
        let e = RtError::FifoPriority { prio: 80, errno: libc::EPERM };
        let s = e.to_string();
        assert!(s.contains("SCHED_FIFO priority 80"), "{s}");
        assert!(s.contains("errno 1"), "{s}");
        assert!(s.contains("CAP_SYS_NICE"), "{s}");
    }
}
