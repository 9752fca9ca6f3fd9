//! A headless Chromium driven over the DevTools protocol, for the replay
//! page's end-to-end test and for measuring it (`examples/replay_probe.rs`).
//!
//! Chromium is started with `--remote-debugging-pipe`: it reads commands on
//! its file descriptor 3 and writes answers and events on 4, each one JSON
//! message followed by a NUL byte. The flags are those that keep a headless
//! Chromium off the network by itself (`--disable-background-networking`,
//! `--disable-component-update`, ...) and a fresh `--user-data-dir`; with
//! [`LaunchOptions::net_log`] it also writes its network log
//! (`--log-net-log`), which [`net_log_requests`] reads back.
//!
//! The binary is `$SWARM_CHROMIUM` if set, else `chromium` (then
//! `chromium-browser`, `google-chrome`) on `PATH`; where there is none,
//! [`BrowserError::NotFound`] says how to install it ([`INSTALL_HINT`]).

use serde_json::{json, Value};
use std::ffi::OsString;
use std::fs;
use std::io::{self, Read, Write};
use std::os::fd::{FromRawFd, RawFd};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// How to get a browser where there is none.
pub const INSTALL_HINT: &str = "install Debian's chromium with `apt-get install -y chromium` \
     (.ci/run does this when it is missing), or set SWARM_CHROMIUM to a Chromium or Chrome binary";

/// Why the browser could not be driven.
#[derive(Debug, thiserror::Error)]
pub enum BrowserError {
    /// No browser binary.
    #[error("no Chromium found (looked for $SWARM_CHROMIUM, then chromium, chromium-browser, google-chrome on PATH): {INSTALL_HINT}")]
    NotFound,
    /// The binary could not be started.
    #[error("cannot start {path}: {source}")]
    Spawn {
        /// The binary.
        path: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// The browser closed its end of the pipe (it exited or crashed).
    #[error("the browser closed the DevTools pipe; its stderr ends with:\n{0}")]
    Closed(String),
    /// No answer in time.
    #[error("timed out after {0:?} waiting for {1}")]
    Timeout(Duration, String),
    /// The browser answered with an error, or the page threw.
    #[error("{method}: {message}")]
    Protocol {
        /// The command.
        method: String,
        /// The browser's message.
        message: String,
    },
    /// The pipe or a file failed.
    #[error("{0}")]
    Io(#[from] io::Error),
}

/// Where the browser binary is: `$SWARM_CHROMIUM`, else the first of
/// `chromium`, `chromium-browser`, `google-chrome` on `PATH`.
pub fn find_chromium() -> Result<PathBuf, BrowserError> {
    if let Some(p) = std::env::var_os("SWARM_CHROMIUM") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(BrowserError::NotFound)
        };
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        for dir in std::env::split_paths(&path) {
            let p = dir.join(name);
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    Err(BrowserError::NotFound)
}

/// Options of [`Browser::launch`].
#[derive(Clone, Debug, Default)]
pub struct LaunchOptions {
    /// Write the browser's network log here (`--log-net-log`).
    pub net_log: Option<PathBuf>,
    /// More command-line flags.
    pub extra_args: Vec<String>,
}

/// The flags every launch uses (besides the pipe, the profile and the log).
pub const FLAGS: &[&str] = &[
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-default-apps",
    "--no-default-browser-check",
    "--disable-domain-reliability",
    "--disable-client-side-phishing-detection",
    "--disable-features=NetworkTimeServiceQuerying,MediaRouter,OptimizationHints,Translate",
    "--hide-scrollbars",
    "--mute-audio",
];

/// A running headless browser.
pub struct Browser {
    child: Child,
    to: fs::File,
    rx: Receiver<Value>,
    next_id: u64,
    /// Every event received so far, in order.
    events: Vec<Value>,
    profile: PathBuf,
    closed: bool,
}

/// An open page (a DevTools session on one target).
#[derive(Clone, Debug)]
pub struct Page {
    /// DevTools session id.
    pub session: String,
    /// Target id.
    pub target: String,
}

fn pipe_high() -> io::Result<(RawFd, RawFd)> {
    let mut fds = [0 as libc::c_int; 2];
    // SAFETY: pipe2 writes two descriptors into the array it is given.
    if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) } != 0 {
        return Err(io::Error::last_os_error());
    }
    // Move both above 9 so that the child's dup2 onto 3 and 4 never
    // overwrites one of them.
    let mut out = [0; 2];
    for k in 0..2 {
        // SAFETY: fcntl on a descriptor we own.
        let fd = unsafe { libc::fcntl(fds[k], libc::F_DUPFD_CLOEXEC, 10) };
        let err = io::Error::last_os_error();
        // SAFETY: closing the original descriptor we own.
        unsafe { libc::close(fds[k]) };
        if fd < 0 {
            return Err(err);
        }
        out[k] = fd;
    }
    Ok((out[0], out[1]))
}

static PROFILE_SEQ: AtomicU64 = AtomicU64::new(0);

/// Base64 decoding (standard alphabet, padding optional).
pub fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let bytes: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
    let body = bytes
        .strip_suffix(b"==")
        .or_else(|| bytes.strip_suffix(b"="))
        .unwrap_or(&bytes);
    let mut out = Vec::with_capacity(body.len() * 3 / 4);
    for chunk in body.chunks(4) {
        let mut v = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            v |= val(c)? << (18 - 6 * k);
        }
        let n = match chunk.len() {
            4 => 3,
            3 => 2,
            2 => 1,
            _ => return None,
        };
        out.extend_from_slice(&v.to_be_bytes()[1..1 + n]);
    }
    Some(out)
}

impl Browser {
    /// Start a headless browser with a fresh profile.
    pub fn launch(opts: &LaunchOptions) -> Result<Browser, BrowserError> {
        let exe = find_chromium()?;
        let profile = std::env::temp_dir().join(format!(
            "swarm-view-chromium-{}-{}",
            std::process::id(),
            PROFILE_SEQ.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = fs::remove_dir_all(&profile);
        fs::create_dir_all(&profile)?;
        let stderr = fs::File::create(profile.join("stderr.log"))?;
        // cmd: we write, the browser reads on fd 3; ev: it writes on fd 4.
        let (cmd_r, cmd_w) = pipe_high()?;
        let (ev_r, ev_w) = pipe_high()?;
        let mut args: Vec<OsString> = FLAGS.iter().map(OsString::from).collect();
        let mut ud = OsString::from("--user-data-dir=");
        ud.push(profile.join("profile"));
        args.push(ud);
        args.push("--remote-debugging-pipe".into());
        if let Some(log) = &opts.net_log {
            let mut a = OsString::from("--log-net-log=");
            a.push(log);
            args.push(a);
        }
        args.extend(opts.extra_args.iter().map(OsString::from));
        args.push("about:blank".into());
        let mut cmd = Command::new(&exe);
        cmd.args(&args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(stderr);
        // SAFETY: only async-signal-safe calls (dup2) between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                if libc::dup2(cmd_r, 3) < 0 || libc::dup2(ev_w, 4) < 0 {
                    return Err(io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let spawned = cmd.spawn();
        // SAFETY: these are the child's ends, ours to close now.
        unsafe {
            libc::close(cmd_r);
            libc::close(ev_w);
        }
        let child = match spawned {
            Ok(c) => c,
            Err(source) => {
                // SAFETY: our ends, never wrapped.
                unsafe {
                    libc::close(cmd_w);
                    libc::close(ev_r);
                }
                return Err(BrowserError::Spawn { path: exe, source });
            }
        };
        // SAFETY: we own these descriptors and hand them to File once.
        let to = unsafe { fs::File::from_raw_fd(cmd_w) };
        let mut from = unsafe { fs::File::from_raw_fd(ev_r) };
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let mut buf: Vec<u8> = Vec::new();
            let mut chunk = vec![0u8; 1 << 16];
            loop {
                match from.read(&mut chunk) {
                    Ok(0) | Err(_) => return,
                    Ok(k) => buf.extend_from_slice(&chunk[..k]),
                }
                while let Some(end) = buf.iter().position(|&b| b == 0) {
                    let msg: Vec<u8> = buf.drain(..=end).collect();
                    if let Ok(v) = serde_json::from_slice::<Value>(&msg[..end]) {
                        if tx.send(v).is_err() {
                            return;
                        }
                    }
                }
            }
        });
        Ok(Browser {
            child,
            to,
            rx,
            next_id: 0,
            events: Vec::new(),
            profile,
            closed: false,
        })
    }

    /// The last lines the browser wrote to stderr.
    fn stderr_tail(&self) -> String {
        let s = fs::read_to_string(self.profile.join("stderr.log")).unwrap_or_default();
        let lines: Vec<&str> = s.lines().collect();
        lines[lines.len().saturating_sub(15)..].join("\n")
    }

    fn recv(
        &mut self,
        deadline: Instant,
        timeout: Duration,
        what: &str,
    ) -> Result<Value, BrowserError> {
        let left = deadline.saturating_duration_since(Instant::now());
        match self.rx.recv_timeout(left) {
            Ok(v) => Ok(v),
            Err(RecvTimeoutError::Timeout) => Err(BrowserError::Timeout(timeout, what.to_string())),
            Err(RecvTimeoutError::Disconnected) => Err(BrowserError::Closed(self.stderr_tail())),
        }
    }

    /// Send a command and wait (up to 60 s) for its result.
    pub fn call(
        &mut self,
        page: Option<&Page>,
        method: &str,
        params: Value,
    ) -> Result<Value, BrowserError> {
        self.next_id += 1;
        let id = self.next_id;
        let mut msg = json!({"id": id, "method": method, "params": params});
        if let Some(p) = page {
            msg["sessionId"] = json!(p.session);
        }
        let mut bytes = serde_json::to_vec(&msg).map_err(io::Error::other)?;
        bytes.push(0);
        if self.to.write_all(&bytes).is_err() {
            return Err(BrowserError::Closed(self.stderr_tail()));
        }
        let timeout = Duration::from_secs(60);
        let deadline = Instant::now() + timeout;
        loop {
            let v = self.recv(deadline, timeout, method)?;
            if v.get("id").and_then(Value::as_u64) == Some(id) {
                if let Some(e) = v.get("error") {
                    return Err(BrowserError::Protocol {
                        method: method.into(),
                        message: e.to_string(),
                    });
                }
                return Ok(v.get("result").cloned().unwrap_or(Value::Null));
            }
            if v.get("method").is_some() {
                self.events.push(v);
            }
        }
    }

    /// Every event received so far (`{"method", "params", "sessionId"}`).
    pub fn events(&self) -> &[Value] {
        &self.events
    }

    /// Wait for an event `method` of `page` among the events from index
    /// `since` on.
    pub fn wait_event(
        &mut self,
        page: &Page,
        method: &str,
        since: usize,
        timeout: Duration,
    ) -> Result<Value, BrowserError> {
        let matches = |v: &Value| {
            v.get("method").and_then(Value::as_str) == Some(method)
                && v.get("sessionId").and_then(Value::as_str) == Some(page.session.as_str())
        };
        if let Some(v) = self.events[since.min(self.events.len())..]
            .iter()
            .find(|v| matches(v))
        {
            return Ok(v.clone());
        }
        let deadline = Instant::now() + timeout;
        loop {
            let v = self.recv(deadline, timeout, method)?;
            if v.get("method").is_some() {
                let hit = matches(&v);
                self.events.push(v.clone());
                if hit {
                    return Ok(v);
                }
            }
        }
    }

    /// Open a new page of `width × height` CSS pixels (device scale 1),
    /// with the Page, Network and Runtime domains enabled.
    pub fn new_page(&mut self, width: u32, height: u32) -> Result<Page, BrowserError> {
        let t = self.call(None, "Target.createTarget", json!({"url": "about:blank"}))?;
        let target = t["targetId"].as_str().unwrap_or_default().to_string();
        let a = self.call(
            None,
            "Target.attachToTarget",
            json!({"targetId": &target, "flatten": true}),
        )?;
        let page = Page {
            session: a["sessionId"].as_str().unwrap_or_default().to_string(),
            target,
        };
        for m in ["Page.enable", "Network.enable", "Runtime.enable"] {
            self.call(Some(&page), m, json!({}))?;
        }
        self.call(
            Some(&page),
            "Emulation.setDeviceMetricsOverride",
            json!({"width": width, "height": height, "deviceScaleFactor": 1, "mobile": false}),
        )?;
        Ok(page)
    }

    /// Close a page.
    pub fn close_page(&mut self, page: Page) -> Result<(), BrowserError> {
        self.call(None, "Target.closeTarget", json!({"targetId": page.target}))?;
        Ok(())
    }

    /// Load `url` and wait for its load event.
    pub fn navigate(&mut self, page: &Page, url: &str) -> Result<(), BrowserError> {
        let mark = self.events.len();
        let r = self.call(Some(page), "Page.navigate", json!({"url": url}))?;
        if let Some(e) = r.get("errorText").and_then(Value::as_str) {
            return Err(BrowserError::Protocol {
                method: "Page.navigate".into(),
                message: format!("{url}: {e}"),
            });
        }
        self.wait_event(page, "Page.loadEventFired", mark, Duration::from_secs(60))?;
        Ok(())
    }

    /// Evaluate a JavaScript expression in the page (promises awaited) and
    /// return its value; an exception is an error.
    pub fn eval(&mut self, page: &Page, expr: &str) -> Result<Value, BrowserError> {
        let r = self.call(
            Some(page),
            "Runtime.evaluate",
            json!({"expression": expr, "returnByValue": true, "awaitPromise": true}),
        )?;
        if let Some(ex) = r.get("exceptionDetails") {
            return Err(BrowserError::Protocol {
                method: "Runtime.evaluate".into(),
                message: format!("{expr}: {ex}"),
            });
        }
        Ok(r["result"].get("value").cloned().unwrap_or(Value::Null))
    }

    /// Evaluate `expr` every 20 ms until it is truthy; return its value.
    pub fn wait_for(
        &mut self,
        page: &Page,
        expr: &str,
        timeout: Duration,
    ) -> Result<Value, BrowserError> {
        let deadline = Instant::now() + timeout;
        loop {
            let v = self.eval(page, expr)?;
            let truthy = !matches!(&v, Value::Null | Value::Bool(false))
                && v.as_f64() != Some(0.0)
                && v.as_str() != Some("");
            if truthy {
                return Ok(v);
            }
            if Instant::now() > deadline {
                return Err(BrowserError::Timeout(timeout, expr.to_string()));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// A PNG screenshot of the page's viewport.
    pub fn screenshot(&mut self, page: &Page) -> Result<Vec<u8>, BrowserError> {
        let r = self.call(
            Some(page),
            "Page.captureScreenshot",
            json!({"format": "png"}),
        )?;
        r["data"]
            .as_str()
            .and_then(base64_decode)
            .ok_or_else(|| BrowserError::Protocol {
                method: "Page.captureScreenshot".into(),
                message: "no PNG data in the answer".into(),
            })
    }

    /// Dispatch a real mouse event with the left button at CSS pixel
    /// (x, y): `mousePressed`, `mouseMoved` (with the button held: a drag)
    /// or `mouseReleased`.
    pub fn mouse(&mut self, page: &Page, kind: &str, x: f64, y: f64) -> Result<(), BrowserError> {
        let buttons = if kind == "mouseReleased" { 0 } else { 1 };
        self.call(
            Some(page),
            "Input.dispatchMouseEvent",
            json!({
                "type": kind, "x": x, "y": y, "button": "left",
                "buttons": buttons, "clickCount": 1
            }),
        )?;
        Ok(())
    }

    /// Press and release a key (`key` as in `KeyboardEvent.key`, e.g. `End`).
    pub fn key(
        &mut self,
        page: &Page,
        key: &str,
        code: &str,
        key_code: u32,
    ) -> Result<(), BrowserError> {
        for kind in ["rawKeyDown", "keyUp"] {
            self.call(
                Some(page),
                "Input.dispatchKeyEvent",
                json!({"type": kind, "key": key, "code": code, "windowsVirtualKeyCode": key_code}),
            )?;
        }
        Ok(())
    }

    /// Close the browser (it then finishes its network log) and remove its
    /// profile. A browser that does not exit within 15 s is killed.
    pub fn close(mut self) -> Result<(), BrowserError> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Result<(), BrowserError> {
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        let _ = self.call(None, "Browser.close", json!({}));
        let deadline = Instant::now() + Duration::from_secs(15);
        let mut result = Ok(());
        loop {
            match self.child.try_wait() {
                Ok(Some(_)) => break,
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(20))
                }
                _ => {
                    // Our own child, by its pid.
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    result = Err(BrowserError::Timeout(
                        Duration::from_secs(15),
                        "the browser to exit after Browser.close (killed)".into(),
                    ));
                    break;
                }
            }
        }
        let _ = fs::remove_dir_all(&self.profile);
        result
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}

/// One request in a network log.
#[derive(Clone, Debug, PartialEq)]
pub struct NetRequest {
    /// The URL.
    pub url: String,
    /// The request's initiator origin (`not an origin` for the browser's own).
    pub initiator: String,
    /// Its network isolation key (the top frame's site and the frame's).
    pub isolation_key: String,
}

impl NetRequest {
    /// Whether a page made it (rather than the browser itself): it has an
    /// initiator origin, or belongs to a `file://` page's isolation key.
    pub fn is_from_page(&self) -> bool {
        self.initiator != "not an origin" || self.isolation_key.contains("file://")
    }
}

/// Every URL request (`URL_REQUEST_START_JOB`) in a Chromium network log
/// (`--log-net-log`, read after the browser has exited).
pub fn net_log_requests(path: &Path) -> Result<Vec<NetRequest>, BrowserError> {
    let text = fs::read_to_string(path)?;
    let log: Value = serde_json::from_str(&text).map_err(|e| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: {e}", path.display()),
        )
    })?;
    let start_job = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
        .as_u64()
        .ok_or_else(|| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{}: no URL_REQUEST_START_JOB constant", path.display()),
            )
        })?;
    let s = |v: &Value| v.as_str().unwrap_or_default().to_string();
    Ok(log["events"]
        .as_array()
        .map(|a| a.as_slice())
        .unwrap_or_default()
        .iter()
        .filter(|e| e["type"].as_u64() == Some(start_job))
        .filter_map(|e| {
            let p = &e["params"];
            p.get("url").map(|u| NetRequest {
                url: s(u),
                initiator: s(&p["initiator"]),
                isolation_key: s(&p["network_isolation_key"]),
            })
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips() {
        for n in 0..40usize {
            let b: Vec<u8> = (0..n).map(|k| (k * 37 + 11) as u8).collect();
            assert_eq!(base64_decode(&crate::replay::base64(&b)).unwrap(), b);
        }
        assert!(base64_decode("a$==").is_none());
    }

    #[test]
    fn requests_are_told_apart_by_initiator_and_isolation_key() {
        let browser_own = NetRequest {
            url: "https://update.googleapis.com/x".into(),
            initiator: "not an origin".into(),
            isolation_key: "null null".into(),
        };
        let page = NetRequest {
            url: "http://127.0.0.1:9/x".into(),
            initiator: "null".into(),
            isolation_key: "file:// [internally: file://] file:// [internally: file://]".into(),
        };
        assert!(!browser_own.is_from_page());
        assert!(page.is_from_page());
    }
}
