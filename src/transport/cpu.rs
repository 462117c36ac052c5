//! Pinning a thread to one CPU, for busy-polling on a dedicated core (`monitor --ingest-cpu`,
//! `bench latency --producer-cpu`). Linux only (`sched_setaffinity`); elsewhere a pin is an
//! error that says so.

use crate::error::{Error, Result};

/// Pins the calling thread to CPU `cpu` (0-based). Threads it starts afterwards inherit the pin;
/// threads started before keep theirs.
pub fn pin_current_thread(cpu: usize) -> Result<()> {
    let n = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cpu >= n {
        return Err(Error::setting(
            "cpu",
            cpu,
            format!("a CPU of this machine (0..{})", n - 1),
        ));
    }
    pin(cpu)
}

#[cfg(target_os = "linux")]
fn pin(cpu: usize) -> Result<()> {
    // SAFETY: `set` is a plain bit mask owned by this frame; sched_setaffinity(0, …) only reads
    // it and changes the calling thread's affinity.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(Error::io(
            format!("cannot pin the thread to CPU {cpu}"),
            std::io::Error::last_os_error(),
        ))
    }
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
    }
}
