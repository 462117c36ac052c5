//! Pinning a thread to one CPU, for busy-polling on a dedicated core (`monitor --ingest-cpu`,
//! `bench latency --producer-cpu`). Linux only (`sched_setaffinity`); elsewhere a pin is an
//! error that says so.

use crate::error::{Error, Result};

/// Pins the calling thread to CPU `cpu` (0-based). Threads it starts afterwards inherit the pin;
/// threads started before keep theirs.
///
/// Any CPU the kernel lets this process run on is accepted, also one beyond
/// `available_parallelism()` (a core kept free with `isolcpus`, a cgroup-limited machine); a CPU
/// that is absent, offline or outside the process's cpuset is refused by the kernel, and the error
/// names it.
pub fn pin_current_thread(cpu: usize) -> Result<()> {
    pin(cpu)
}

#[cfg(target_os = "linux")]
fn pin(cpu: usize) -> Result<()> {
    // `CPU_SET` indexes a fixed mask of CPU_SETSIZE bits (and panics beyond it)
    let max = libc::CPU_SETSIZE as usize;
    if cpu >= max {
        return Err(Error::setting(
            "cpu",
            cpu,
            format!(
                "a CPU of this machine (a number below {max}, the most sched_setaffinity takes)"
            ),
        ));
    }
    // SAFETY: `set` is a plain bit mask owned by this frame; sched_setaffinity(0, …) only reads
    // it and changes the calling thread's affinity.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        return Ok(());
    }
    let e = std::io::Error::last_os_error();
    let context = if e.raw_os_error() == Some(libc::EINVAL) {
        format!(
            "cannot pin the thread to CPU {cpu} (not a CPU this process may run on: absent, offline or outside its cpuset)"
        )
    } else {
        format!("cannot pin the thread to CPU {cpu}")
    };
    Err(Error::io(context, e))
}

#[cfg(not(target_os = "linux"))]
fn pin(cpu: usize) -> Result<()> {
    Err(Error::setting(
        "cpu",
        cpu,
        "no CPU pin: thread affinity is only set on Linux",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_is_pinned_to_an_existing_cpu_and_refused_one_that_is_not() {
        std::thread::spawn(|| {
            pin_current_thread(0).unwrap();
            // SAFETY: as above, a zeroed mask filled in by the kernel.
            let on_0 = unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set);
                libc::CPU_ISSET(0, &set) && libc::CPU_COUNT(&set) == 1
            };
            assert!(on_0);
        })
        .join()
        .unwrap();
        let e = pin_current_thread(100_000).unwrap_err().to_string();
        assert!(e.contains("a CPU of this machine"), "{e}");
        // below CPU_SETSIZE the kernel decides, and the error names the CPU
        let last = libc::CPU_SETSIZE as usize - 1;
        // SAFETY: sysconf only reads a system setting.
        let configured = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
        if (1..=last as libc::c_long).contains(&configured) {
            let e = std::thread::spawn(move || pin_current_thread(last))
                .join()
                .unwrap()
                .unwrap_err()
                .to_string();
            assert!(e.contains(&format!("CPU {last}")), "{e}");
            assert!(e.contains("not a CPU this process may run on"), "{e}");
        }
    }
}
