//! The benchmark's own threads kept off the measured CPU (issue 11): while a
//! [`Pinned`] lives, the thread that made it, and every thread it starts afterwards
//! (the pty feeder `bench-feed`, the twist publisher, the output readers), run on one
//! CPU only. The processes under test must not inherit that: a child started through
//! [`unpinned`] gets back the CPUs the process had before, and pins itself as its
//! configuration says.

use std::io;
use std::os::unix::process::CommandExt;
use std::process::Command;
use std::sync::{Mutex, PoisonError};

/// The CPUs before the pin, while one is in force.
static BEFORE: Mutex<Option<libc::cpu_set_t>> = Mutex::new(None);

fn affinity() -> io::Result<libc::cpu_set_t> {
    // SAFETY: the set is zeroed, and the kernel writes at most its size into it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) == 0 {
            Ok(set)
        } else {
            Err(io::Error::last_os_error())
        }
    }
}

fn set_affinity(set: &libc::cpu_set_t) -> io::Result<()> {
    // SAFETY: a valid set of its own size.
    if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set) } == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// The CPUs the calling thread may run on.
pub fn cpus() -> io::Result<Vec<usize>> {
    let set = affinity()?;
    // SAFETY: CPU_ISSET reads the set within CPU_SETSIZE.
    Ok((0..libc::CPU_SETSIZE as usize)
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
        .collect())
}

/// The harness pinned to one CPU; dropping it gives the calling thread its CPUs back.
#[derive(Debug)]
pub struct Pinned {
    before: libc::cpu_set_t,
    /// The CPU.
    pub cpu: usize,
}

/// Pins the calling thread, and so every thread it starts from now on, to `cpu`.
pub fn pin(cpu: usize) -> io::Result<Pinned> {
    let before = affinity()?;
    hapticd::rt::pin_to_cpu(cpu)?;
    *BEFORE.lock().unwrap_or_else(PoisonError::into_inner) = Some(before);
    Ok(Pinned { before, cpu })
}

impl Drop for Pinned {
    fn drop(&mut self) {
        *BEFORE.lock().unwrap_or_else(PoisonError::into_inner) = None;
        let _ = set_affinity(&self.before);
    }
}

/// Makes `cmd`'s child start on the CPUs the process had before [`pin`] (nothing
/// changes while no pin is in force), so the process under test is not confined to
/// the harness's CPU.
pub fn unpinned(cmd: &mut Command) -> &mut Command {
    if let Some(set) = *BEFORE.lock().unwrap_or_else(PoisonError::into_inner) {
        // SAFETY: the hook only makes one system call, which is async-signal-safe,
        // on a set copied into it before the fork.
        unsafe {
            cmd.pre_exec(move || set_affinity(&set));
        }
    }
    cmd
}

#[cfg(test)]
mod tests {
    use super::*;

    fn allowed_of(status: &str) -> String {
        status
            .lines()
            .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
            .unwrap_or("")
            .trim()
            .to_owned()
    }

    #[test]
    fn the_harness_threads_stay_on_its_cpu_and_children_get_the_machine_back() {
        // On a thread of its own, so no other test's thread is pinned.
        std::thread::spawn(|| {
            let before = cpus().unwrap();
            let own = std::fs::read_to_string("/proc/thread-self/status").unwrap();
            let Some(&cpu) = before.first() else {
                panic!("no CPU allowed")
            };
            let pinned = pin(cpu).unwrap();
            assert_eq!(cpus().unwrap(), vec![cpu]);
            let started = std::thread::spawn(cpus).join().unwrap().unwrap();
            assert_eq!(
                started,
                vec![cpu],
                "a thread started later inherits the pin"
            );
            let child = unpinned(Command::new("cat").arg("/proc/self/status"))
                .output()
                .unwrap();
            let child = String::from_utf8_lossy(&child.stdout).into_owned();
            assert_eq!(
                allowed_of(&child),
                allowed_of(&own),
                "the child runs where the process could before the pin"
            );
            drop(pinned);
            assert_eq!(cpus().unwrap(), before);
        })
        .join()
        .unwrap();
    }
}
