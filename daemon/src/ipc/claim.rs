//! One daemon per set of services: before it opens anything of iceoryx2, `hapticd run`
//! takes an exclusive `flock` on a file named for its domain and prefix, and writes its
//! pid into it. A second daemon on the same services finds the lock held, reads who
//! holds it, and stops without having touched a service (a second instance used to
//! publish twists into the running daemon before it found out, issue 11 item 3).
//!
//! The kernel drops the lock when the holder dies, `kill -9` included, so a crashed
//! daemon never blocks the next one; the file itself stays and is reused.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// Why the services could not be claimed.
#[derive(Debug, thiserror::Error)]
pub enum ClaimError {
    /// Another daemon holds them.
    #[error(
        "another hapticd (pid {holder}) already runs the services {prefix}/* in iceoryx2 domain {domain:?}; \
         this one touched nothing (lock {})",
        path.display()
    )]
    Held {
        /// The holder's pid, as it wrote it ("unknown" if unreadable).
        holder: String,
        /// The service prefix.
        prefix: String,
        /// The domain.
        domain: String,
        /// The lock file.
        path: PathBuf,
    },
    /// The lock file could not be made or locked.
    #[error("cannot claim the services with lock {}: {source}", path.display())]
    Io {
        /// The lock file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// The lock file of `prefix` in `domain`, in `dir`. The prefix's `/` become `_`, so
/// the name is one file name; the domain keeps daemons of different domains apart.
pub fn lock_path(dir: &Path, domain: &str, prefix: &str) -> PathBuf {
    let prefix: String = prefix
        .chars()
        .map(|c| if c == '/' { '_' } else { c })
        .collect();
    let domain = if domain.is_empty() { "iox2" } else { domain };
    dir.join(format!("{domain}_{prefix}.hapticd.lock"))
}

/// The claim of one daemon on its services; held until dropped or the process ends.
#[derive(Debug)]
pub struct Claim {
    _file: File,
    path: PathBuf,
}

impl Claim {
    /// Takes the claim on `prefix` in `domain`, with its lock file in `dir` (created,
    /// mode 0750 as iceoryx2 makes it, if missing). Never waits: a held lock is [`ClaimError::Held`].
    pub fn take(dir: &Path, domain: &str, prefix: &str) -> Result<Self, ClaimError> {
        let path = lock_path(dir, domain, prefix);
        let io = |source| ClaimError::Io {
            path: path.clone(),
            source,
        };
        if !dir.exists() {
            std::fs::DirBuilder::new()
                .recursive(true)
                .mode(0o750)
                .create(dir)
                .map_err(io)?;
        }
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .open(&path)
            .map_err(io)?;
        // SAFETY: plain FFI on a descriptor we own.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                return Err(ClaimError::Held {
                    holder: if holder.is_empty() {
                        "unknown".into()
                    } else {
                        holder.to_owned()
                    },
                    prefix: prefix.to_owned(),
                    domain: domain.to_owned(),
                    path,
                });
            }
            return Err(io(e));
        }
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        writeln!(file, "{}", std::process::id()).map_err(io)?;
        file.flush().map_err(io)?;
        Ok(Self { _file: file, path })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("hapticd-claim-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_second_claim_on_the_same_services_names_the_first() {
        let dir = scratch("twice");
        let first = Claim::take(&dir, "d", "a/hapticd").unwrap();
        let err = Claim::take(&dir, "d", "a/hapticd").unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains(&format!("pid {}", std::process::id())),
            "{text}"
        );
        assert!(text.contains("a/hapticd/*"), "{text}");
        // Other services, or another domain, are free.
        let _other = Claim::take(&dir, "d", "b/hapticd").unwrap();
        let _elsewhere = Claim::take(&dir, "e", "a/hapticd").unwrap();
        drop(first);
        // Released with the holder.
        let _again = Claim::take(&dir, "d", "a/hapticd").unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_lock_file_is_one_file_name() {
        let p = lock_path(Path::new("/r"), "", "x/y/hapticd");
        assert_eq!(p, Path::new("/r/iox2_x_y_hapticd.hapticd.lock"));
    }
}
