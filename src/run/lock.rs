//! One writer per results folder: `sweep.lock`, held by `sweep run` (also `--resume`) and
//! `sweep merge` for their whole life.
//!
//! **Design.** The lock is a file, `DIR/sweep.lock`, holding one JSON line: the holder's pid, host,
//! start time and command line. It is *published* complete — written and synced under a private
//! name first, then linked into place with `link(2)`, which fails atomically when the name exists
//! (the `O_EXCL` of a hard link, and the classic lock that also holds on NFS, where `O_EXCL`
//! creation was long unreliable) — so a reader never sees a half-written lock. While the holder
//! lives it also holds an exclusive `flock` on the file (std's [`File::try_lock`]).
//!
//! * **Another host** (a Slurm requeue on another node of a shared filesystem, a duplicate array
//!   task): the file exists, so the second writer is refused with the holder's pid and host. Its
//!   liveness cannot be checked from here, so it is never taken over automatically; the message
//!   says to remove the file once that process is known to be gone.
//! * **This host, holder alive**: refused the same way.
//! * **This host, holder dead** (SIGKILL, OOM, a node reboot): the kernel released its `flock`, so
//!   `try_lock` on the file succeeds — a liveness test without the pid-reuse trap of `kill(pid, 0)`.
//!   The take-over is rename-based and race-free: with the stale file's `flock` held and its inode
//!   still the one at `sweep.lock` (checked after locking), the new lock (already `flock`ed by its
//!   writer) is `rename`d over it in one step. A rival that opened the stale file either fails its
//!   `try_lock` while the winner holds it, or gets it after the rename and finds that the path no
//!   longer names that inode, and starts over — seeing the winner's live lock.
//!
//! The lock is removed when the [`FolderLock`] is dropped (end of the run, an error, Ctrl-C); a
//! SIGKILL leaves it behind, stale, for the next writer on this host to take over.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The lock file of a results folder.
pub const LOCK: &str = "sweep.lock";

/// What the lock file says about its holder.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LockHolder {
    pub pid: u32,
    pub host: String,
    /// Seconds since the Unix epoch.
    pub started_unix: u64,
    /// The holder's command line.
    pub command: String,
}

impl std::fmt::Display for LockHolder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "pid {} on host {} since {} (unix s): `{}`",
            self.pid, self.host, self.started_unix, self.command
        )
    }
}

/// Why a folder's lock was not taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{} is locked by another sweep writer, pid {} on host {} (since {} unix s: `{}`); wait for it to finish, or remove {} once that process is known to be gone", lock.display(), holder.pid, holder.host, holder.started_unix, holder.command, lock.display())]
    Held { lock: PathBuf, holder: LockHolder },
    #[error("{} exists but cannot be read as a lock ({reason}); another sweep may be writing this folder; remove the file once no sweep runs on it", lock.display())]
    Unreadable { lock: PathBuf, reason: String },
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: io::Error },
}

/// The host name (`/proc/sys/kernel/hostname`, else `$HOSTNAME`, else `unknown`).
pub fn host_name() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok().filter(|s| !s.is_empty()))
        .unwrap_or_else(|| "unknown".into())
}

/// An exclusive hold on a results folder, released (the lock file removed) on drop.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    /// The published lock file, `flock`ed for as long as this value lives.
    file: File,
}

impl FolderLock {
    /// Takes the lock of folder `dir` (which must exist) for `command`.
    pub fn acquire(dir: &Path, command: &str) -> Result<Self, LockError> {
        let path = dir.join(LOCK);
        let io_at = |p: &Path| {
            let p = p.to_path_buf();
            move |source| LockError::Io { path: p, source }
        };
        let holder = LockHolder {
            pid: std::process::id(),
            host: host_name(),
            started_unix: super::execute::now_unix(),
            command: command.to_string(),
        };
        let tmp = dir.join(format!(".{LOCK}.{}.tmp", holder.pid));
        let mut file = File::create(&tmp).map_err(io_at(&tmp))?;
        let publish = (|| -> io::Result<()> {
            file.try_lock().map_err(io::Error::other)?;
            let line = serde_json::to_string(&holder).expect("JSON") + "\n";
            file.write_all(line.as_bytes())?;
            file.sync_all()
        })();
        if let Err(e) = publish {
            let _ = fs::remove_file(&tmp);
            return Err(LockError::Io {
                path: tmp,
                source: e,
            });
        }
        let taken = Self::publish(&path, &tmp);
        let _ = fs::remove_file(&tmp);
        taken?;
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(Self { path, file })
    }

    /// Links the complete, `flock`ed `tmp` in as `path`, taking over a stale lock of this host.
    fn publish(path: &Path, tmp: &Path) -> Result<(), LockError> {
        let here = host_name();
        // A few rounds: each one either publishes, finds a live holder, or saw the lock change
        // under it (a rival's take-over or release) and looks again.
        for _ in 0..100 {
            match fs::hard_link(tmp, path) {
                Ok(()) => return Ok(()),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
                Err(source) => {
                    return Err(LockError::Io {
                        path: path.to_path_buf(),
                        source,
                    })
                }
            }
            let mut existing = match OpenOptions::new().read(true).open(path) {
                Ok(f) => f,
                Err(e) if e.kind() == io::ErrorKind::NotFound => continue, // released meanwhile
                Err(source) => {
                    return Err(LockError::Io {
                        path: path.to_path_buf(),
                        source,
                    })
                }
            };
            // Read the holder from the handle that is try-locked below (the same inode).
            let mut text = String::new();
            let _ = io::Read::read_to_string(&mut existing, &mut text);
            let holder: Option<LockHolder> = serde_json::from_str(text.trim()).ok();
            let same_host = holder.as_ref().is_some_and(|h| h.host == here);
            if !same_host {
                return Err(match holder {
                    Some(holder) => LockError::Held {
                        lock: path.to_path_buf(),
                        holder,
                    },
                    None if text.is_empty() => {
                        // Cannot be a published lock of this sweep (those are complete); an older
                        // or foreign writer's. Treated as held.
                        LockError::Unreadable {
                            lock: path.to_path_buf(),
                            reason: "empty".into(),
                        }
                    }
                    None => LockError::Unreadable {
                        lock: path.to_path_buf(),
                        reason: "not a sweep lock".into(),
                    },
                });
            }
            let holder = holder.expect("same host implies parsed");
            if existing.try_lock().is_err() {
                return Err(LockError::Held {
                    lock: path.to_path_buf(),
                    holder,
                });
            }
            // The holder is dead. Take over only if `path` still names the file we locked.
            let (ours, now) = match (existing.metadata(), fs::metadata(path)) {
                (Ok(a), Ok(b)) => (a, b),
                _ => continue,
            };
            if ours.ino() != now.ino() || ours.dev() != now.dev() {
                continue;
            }
            fs::rename(tmp, path).map_err(|source| LockError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            return Ok(());
        }
        Err(LockError::Unreadable {
            lock: path.to_path_buf(),
            reason: "it kept changing while being taken".into(),
        })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Remove the name only while it is still ours (it always is, unless someone removed it
        // by hand), then release the flock by closing the file.
        if let (Ok(a), Ok(b)) = (self.file.metadata(), fs::metadata(&self.path)) {
            if a.ino() == b.ino() && a.dev() == b.dev() {
                let _ = fs::remove_file(&self.path);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sweep-lock-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_second_writer_is_refused_with_the_holders_pid_and_host() {
        let d = scratch("second");
        let first = FolderLock::acquire(&d, "sweep run a").unwrap();
        let e = FolderLock::acquire(&d, "sweep run b")
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        assert!(e.contains(&host_name()), "{e}");
        drop(first);
        assert!(!d.join(LOCK).exists());
        let again = FolderLock::acquire(&d, "sweep run c").unwrap();
        drop(again);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_stale_lock_of_this_host_is_taken_over_and_one_of_another_host_is_not() {
        let d = scratch("stale");
        let stale = LockHolder {
            pid: 999_999,
            host: host_name(),
            started_unix: 1,
            command: "sweep run killed".into(),
        };
        fs::write(d.join(LOCK), serde_json::to_string(&stale).unwrap()).unwrap();
        let l = FolderLock::acquire(&d, "sweep run next").unwrap();
        let now: LockHolder =
            serde_json::from_str(fs::read_to_string(d.join(LOCK)).unwrap().trim()).unwrap();
        assert_eq!(now.pid, std::process::id());
        drop(l);
        let remote = LockHolder {
            host: "some-other-node".into(),
            ..stale
        };
        fs::write(d.join(LOCK), serde_json::to_string(&remote).unwrap()).unwrap();
        let e = FolderLock::acquire(&d, "sweep run requeued")
            .unwrap_err()
            .to_string();
        assert!(e.contains("pid 999999 on host some-other-node"), "{e}");
        fs::remove_dir_all(&d).unwrap();
    }
}
