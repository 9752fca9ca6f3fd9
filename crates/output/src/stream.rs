//! The streamed files of a run directory (`metrics.csv` and the trajectory
//! parts), written by a background thread.
//!
//! Why a thread: under the realtime clock the coordinator records each step
//! on the thread that keeps the clock. A `write(2)` into the page cache is
//! usually microseconds, but on a journaling file system it can wait for
//! the journal's periodic commit (ext4 commits every 5 s by default) for
//! milliseconds, longer than a step's period: every agent of the swarm
//! then misses that step's deadline together. Here the recording thread
//! only appends to an in-memory buffer and hands full buffers over a
//! channel; the writer thread makes the system calls. The bytes, and their
//! order within each file, are exactly what writing in place gave.

use std::fs::File;
use std::io::{self, Write};
use std::path::PathBuf;
use std::sync::mpsc::{channel, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// Bytes gathered before a buffer is handed to the writer thread: one
/// `write` per ~10 steps of a 150-agent swarm's states.
const CHUNK: usize = 64 << 10;

enum Msg {
    /// A new file, created by the recording side; its id is its position.
    Open(PathBuf, File),
    /// Append these bytes to file `id`.
    Data(usize, Vec<u8>),
    /// Everything before this has been sent: write it and stop.
    Close,
}

/// The first write error, kept for the recording side to report.
type FirstError = Arc<Mutex<Option<String>>>;

/// The writer thread and the files it owns.
pub(crate) struct Streams {
    tx: Sender<Msg>,
    thread: Option<JoinHandle<io::Result<()>>>,
    error: FirstError,
    opened: usize,
}

impl Streams {
    /// Start the writer thread (no files yet).
    pub(crate) fn start() -> io::Result<Streams> {
        let (tx, rx) = channel::<Msg>();
        let error: FirstError = Arc::default();
        let thread_error = Arc::clone(&error);
        let thread = std::thread::Builder::new()
            .name("run-dir-writer".into())
            .spawn(move || {
                let mut files: Vec<(PathBuf, File)> = Vec::new();
                for msg in rx {
                    match msg {
                        Msg::Open(path, f) => files.push((path, f)),
                        Msg::Data(id, bytes) => {
                            let Some((path, f)) = files.get_mut(id) else {
                                continue;
                            };
                            if let Err(e) = f.write_all(&bytes) {
                                let text = format!("{}: {e}", path.display());
                                if let Ok(mut slot) = thread_error.lock() {
                                    slot.get_or_insert(text);
                                }
                                return Err(e);
                            }
                        }
                        Msg::Close => break,
                    }
                }
                Ok(())
            })?;
        Ok(Streams {
            tx,
            thread: Some(thread),
            error,
            opened: 0,
        })
    }

    /// Create `path` (on the calling thread, so that a refusal is reported
    /// at once) and return the buffer that streams into it.
    pub(crate) fn open(&mut self, path: PathBuf) -> io::Result<StreamBuf> {
        let f = File::create(&path)?;
        self.tx.send(Msg::Open(path, f)).map_err(|_| {
            io::Error::other(first_error(&self.error, "the writer thread has stopped"))
        })?;
        let id = self.opened;
        self.opened += 1;
        Ok(StreamBuf {
            id,
            buf: Vec::with_capacity(CHUNK),
            tx: self.tx.clone(),
            error: Arc::clone(&self.error),
        })
    }

    /// Wait until everything sent so far is written (flush every
    /// [`StreamBuf`] first) and stop the thread; the first write error, if
    /// any.
    pub(crate) fn close(&mut self) -> io::Result<()> {
        let Some(thread) = self.thread.take() else {
            return Ok(());
        };
        // A send fails only when the thread has stopped on an error, which
        // the join reports.
        let _ = self.tx.send(Msg::Close);
        match thread.join() {
            Ok(r) => r.map_err(|e| io::Error::new(e.kind(), first_error(&self.error, e))),
            Err(_) => Err(io::Error::other(
                "the run directory's writer thread panicked",
            )),
        }
    }
}

impl Drop for Streams {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

fn first_error(error: &FirstError, fallback: impl std::fmt::Display) -> String {
    error
        .lock()
        .ok()
        .and_then(|e| e.clone())
        .unwrap_or_else(|| fallback.to_string())
}

/// The recording side of one streamed file: appends go to memory, full
/// chunks to the writer thread.
pub(crate) struct StreamBuf {
    id: usize,
    buf: Vec<u8>,
    tx: Sender<Msg>,
    error: FirstError,
}

impl StreamBuf {
    fn hand_over(&mut self) -> io::Result<()> {
        if self.buf.is_empty() {
            return Ok(());
        }
        let bytes = std::mem::replace(&mut self.buf, Vec::with_capacity(CHUNK));
        self.tx.send(Msg::Data(self.id, bytes)).map_err(|_| {
            io::Error::other(first_error(&self.error, "the writer thread has stopped"))
        })
    }
}

impl Write for StreamBuf {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        self.buf.extend_from_slice(bytes);
        if self.buf.len() >= CHUNK {
            self.hand_over()?;
        }
        Ok(bytes.len())
    }

    /// Hands what is buffered to the writer thread (it is on disk only
    /// after [`Streams::close`]).
    fn flush(&mut self) -> io::Result<()> {
        self.hand_over()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_arrive_in_order_per_file() {
        let dir = std::env::temp_dir().join(format!("swarm-stream-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let paths = [dir.join("a"), dir.join("b")];
        let mut streams = Streams::start().unwrap();
        let mut bufs: Vec<StreamBuf> = paths
            .iter()
            .map(|p| streams.open(p.clone()).unwrap())
            .collect();
        let mut want = [Vec::new(), Vec::new()];
        for k in 0..50_000u32 {
            let i = (k % 3 == 0) as usize;
            let bytes = k.to_le_bytes();
            bufs[i].write_all(&bytes).unwrap();
            want[i].extend_from_slice(&bytes);
        }
        for b in &mut bufs {
            b.flush().unwrap();
        }
        streams.close().unwrap();
        for (p, w) in paths.iter().zip(&want) {
            assert_eq!(&std::fs::read(p).unwrap(), w);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_write_error_is_reported_with_its_file() {
        // /dev/full refuses every write with ENOSPC.
        let mut streams = Streams::start().unwrap();
        let mut bufs = [streams.open(PathBuf::from("/dev/full")).unwrap()];
        let chunk = vec![0u8; CHUNK];
        // The hand-over succeeds: the recording side never waits on the disk.
        bufs[0].write_all(&chunk).unwrap();
        let closed = streams.close().unwrap_err();
        assert!(closed.to_string().contains("/dev/full"), "{closed}");
        // Once the thread has stopped, the next hand-over names the cause.
        let later = bufs[0].write_all(&chunk).unwrap_err();
        assert!(later.to_string().contains("/dev/full"), "{later}");
    }

    /// The recording side hands 1 MiB over while the file takes nothing
    /// (a FIFO nobody reads, like a disk stalled in a journal commit): a
    /// `write` in place would block here until the reader reads.
    #[cfg(target_os = "linux")]
    #[test]
    fn recording_does_not_wait_for_a_stalled_file() {
        use std::io::Read;
        use std::os::unix::fs::OpenOptionsExt;
        let dir = std::env::temp_dir().join(format!("swarm-stream-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("stalled");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        // A reader end that does not read yet (non-blocking open, so that
        // the writer's open below finds a reader).
        let mut reader = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&fifo)
            .unwrap();
        let mut streams = Streams::start().unwrap();
        let mut buf = streams.open(fifo.clone()).unwrap();
        let chunk = vec![7u8; CHUNK];
        // 16 chunks: 16 times a pipe's capacity (64 KiB).
        for _ in 0..16 {
            buf.write_all(&chunk).unwrap();
        }
        buf.flush().unwrap();
        // Only now does the file take bytes: everything arrives.
        let drain = std::thread::spawn(move || {
            let mut got = 0usize;
            let mut b = vec![0u8; 1 << 16];
            while got < 16 * CHUNK {
                match reader.read(&mut b) {
                    Ok(0) => std::thread::sleep(std::time::Duration::from_millis(1)),
                    Ok(m) => got += m,
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                        std::thread::sleep(std::time::Duration::from_millis(1))
                    }
                    Err(e) => panic!("{e}"),
                }
            }
            got
        });
        streams.close().unwrap();
        assert_eq!(drain.join().unwrap(), 16 * CHUNK);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
