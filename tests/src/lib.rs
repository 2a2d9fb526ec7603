//! The harness of the integration tests (tests/tests/): finds the release binaries,
//! runs them with a watchdog, gives each test its own folder and run id, and
//! checks that nothing of a run is left behind (processes, /dev/shm files).
//!
//! The binaries are built by `cargo build --release --workspace` (the README's
//! test command does it first); a missing binary, or one older than a source file it
//! was built from, fails the test with that advice: a plain `cargo test` never runs
//! stale binaries.

use std::collections::BTreeSet;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

const BUILD: &str = "run `cargo build --release --workspace` first";

/// Set (to anything) where every test must run: a test whose tool is missing then fails
/// instead of skipping (`.ci/run`, after it installed the tools).
pub const REQUIRE_TOOLS: &str = "SWARM_REQUIRE_TOOLS";

/// `Some(path)` when `ok`, else a test that cannot run here: it prints `SKIPPED: {test}:
/// {why}` and gets `None`, or fails with `why` when [`REQUIRE_TOOLS`] is set.
pub fn tool_or_skip(test: &str, path: PathBuf, ok: bool, why: &str) -> Option<PathBuf> {
    if ok {
        return Some(path);
    }
    assert!(
        std::env::var_os(REQUIRE_TOOLS).is_none(),
        "{test}: {why}, and {REQUIRE_TOOLS} is set"
    );
    // Straight to the stderr handle: the test harness captures eprintln! of passing
    // tests, and a skip must be seen.
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "SKIPPED: {test}: {why}");
    None
}

/// A release binary of the workspace, built from the current source.
pub fn bin(name: &str) -> PathBuf {
    static CHECKED: Mutex<BTreeSet<String>> = Mutex::new(BTreeSet::new());
    let dir = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target"));
    let p = dir.join("release").join(name);
    assert!(p.exists(), "{} is missing: {BUILD}", p.display());
    let mut checked = CHECKED.lock().unwrap_or_else(|e| e.into_inner());
    if !checked.contains(name) {
        if let Err(e) = current(&p) {
            panic!("{e}");
        }
        checked.insert(name.to_string());
    }
    p
}

/// The files of a dep-info file's rule `target: dep dep ...` (spaces escaped as `\ `).
pub fn dep_files(text: &str) -> Vec<PathBuf> {
    let Some((_, deps)) = text.lines().next().and_then(|l| l.split_once(": ")) else {
        return Vec::new();
    };
    let mut files = Vec::new();
    let mut cur = String::new();
    let mut chars = deps.chars();
    while let Some(c) = chars.next() {
        match c {
            '\\' => cur.extend(chars.next()),
            ' ' => {
                if !cur.is_empty() {
                    files.push(PathBuf::from(std::mem::take(&mut cur)));
                }
            }
            c => cur.push(c),
        }
    }
    if !cur.is_empty() {
        files.push(PathBuf::from(cur));
    }
    files
}

fn mtime(p: &Path) -> Result<SystemTime, String> {
    std::fs::metadata(p)
        .and_then(|m| m.modified())
        .map_err(|e| format!("{}: {e}", p.display()))
}

/// Whether binary `bin` was built from the current source: cargo's dep-info next to it
/// (`<bin>.d`) lists every source file it was built from, and none may be newer than the
/// binary (the test cargo uses itself to decide what to rebuild).
pub fn current(bin: &Path) -> Result<(), String> {
    let d = bin.with_extension("d");
    let text = std::fs::read_to_string(&d).map_err(|e| {
        format!(
            "cannot tell whether {} is built from the current source ({}: {e}): {BUILD}",
            bin.display(),
            d.display()
        )
    })?;
    let built = mtime(bin)?;
    let files = dep_files(&text);
    if files.is_empty() {
        return Err(format!("{} lists no source file: {BUILD}", d.display()));
    }
    for f in files {
        let changed =
            mtime(&f).map_err(|e| format!("{e} (a source of {}): {BUILD}", bin.display()))?;
        if changed > built {
            return Err(format!(
                "{} is older than its source {}: {BUILD}",
                bin.display(),
                f.display()
            ));
        }
    }
    Ok(())
}

/// A run id no other test (or test run) uses: `t-<tag>-<pid>-<k>`.
pub fn run_id(tag: &str) -> String {
    static K: AtomicU32 = AtomicU32::new(0);
    format!(
        "t-{tag}-{}-{}",
        std::process::id(),
        K.fetch_add(1, Ordering::Relaxed)
    )
}

/// A fresh temporary folder, removed on drop.
pub fn tmp() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("swarm-test-")
        .tempdir()
        .expect("creating a temporary folder")
}

/// What a finished command printed and how it ended.
#[derive(Debug)]
pub struct Output {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

impl Output {
    pub fn code(&self) -> i32 {
        self.status.code().unwrap_or(-1)
    }
    /// Panics with everything printed unless the exit code is `code`.
    pub fn expect_code(&self, code: i32) -> &Self {
        assert_eq!(
            self.code(),
            code,
            "exit code {} (wanted {code})\n--- stdout\n{}\n--- stderr\n{}",
            self.code(),
            self.stdout,
            self.stderr
        );
        self
    }
    pub fn ok(&self) -> &Self {
        self.expect_code(0)
    }
}

/// A spawned process, killed (with its process group) if the test drops it alive.
pub struct Proc {
    pub child: Child,
}

impl Proc {
    pub fn spawn(mut cmd: Command) -> Proc {
        use std::os::unix::process::CommandExt;
        cmd.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0);
        Proc {
            child: cmd.spawn().expect("spawning a binary"),
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    pub fn signal(&self, sig: nix::sys::signal::Signal) {
        let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(self.pid()), sig);
    }

    /// Wait for the end (at most `limit`, then kill and panic) and collect the output.
    pub fn wait(mut self, limit: Duration) -> Output {
        let mut out = self.child.stdout.take().expect("piped stdout");
        let mut err = self.child.stderr.take().expect("piped stderr");
        let t_out = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        });
        let t_err = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = err.read_to_string(&mut s);
            s
        });
        let deadline = Instant::now() + limit;
        let status = loop {
            if let Some(st) = self.child.try_wait().expect("waiting for a child") {
                break st;
            }
            if Instant::now() > deadline {
                self.kill_group();
                let _ = self.child.wait();
                let (o, e) = (
                    t_out.join().unwrap_or_default(),
                    t_err.join().unwrap_or_default(),
                );
                panic!("still running after {limit:?}; killed\n--- stdout\n{o}\n--- stderr\n{e}");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        Output {
            status,
            stdout: t_out.join().unwrap_or_default(),
            stderr: t_err.join().unwrap_or_default(),
        }
    }

    fn kill_group(&self) {
        let _ = nix::sys::signal::killpg(
            nix::unistd::Pid::from_raw(self.pid()),
            nix::sys::signal::Signal::SIGKILL,
        );
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            self.kill_group();
            let _ = self.child.wait();
        }
    }
}

/// A command of a workspace binary.
pub fn cmd(name: &str, args: &[&str]) -> Command {
    let mut c = Command::new(bin(name));
    c.args(args).current_dir(root()).env_remove("RUST_LOG");
    c
}

/// Run `swarm ARGS` to the end (watchdog: `limit`).
pub fn swarm(args: &[&str], limit: Duration) -> Output {
    Proc::spawn(cmd("swarm", args)).wait(limit)
}

/// Generous watchdog for one command on a loaded 2-core machine.
pub const WATCHDOG: Duration = Duration::from_secs(240);

/// The /dev/shm files of run `id`.
pub fn shm_files(id: &str) -> Vec<String> {
    fn walk(dir: &Path, prefix: &str, out: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&e.path(), prefix, out);
            } else if name.starts_with(prefix) {
                out.push(name);
            }
        }
    }
    let mut v = Vec::new();
    // The run's files, and under /dev/shm/iceoryx2/ its services' and nodes' static files.
    walk(Path::new("/dev/shm"), &format!("iox2_swarm_{id}_"), &mut v);
    v.sort();
    v
}

/// Whether process `pid` exists (a zombie counts as gone).
pub use launch::procfs::alive;

/// Pids of live processes whose command line mentions `needle` (e.g. a run id).
pub fn processes_mentioning(needle: &str) -> Vec<u32> {
    let me = std::process::id();
    let mut v = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if pid == me {
            continue;
        }
        if let Ok(c) = std::fs::read(format!("/proc/{pid}/cmdline")) {
            if String::from_utf8_lossy(&c).contains(needle) && alive(pid) {
                v.push(pid);
            }
        }
    }
    v
}

/// Wait until `f` holds, up to `limit`; returns whether it did.
pub fn wait_until(limit: Duration, mut f: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + limit;
    loop {
        if f() {
            return true;
        }
        if Instant::now() > deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Assert that nothing of run `id` is left: no process, no /dev/shm file.
pub fn assert_clean(id: &str) {
    let gone = wait_until(Duration::from_secs(10), || {
        processes_mentioning(id).is_empty()
    });
    assert!(
        gone,
        "processes of run {id} remain: {:?}",
        processes_mentioning(id)
    );
    let files = shm_files(id);
    assert!(
        files.is_empty(),
        "/dev/shm files of run {id} remain: {files:?}"
    );
}

/// Parse a JSON file of a run folder.
pub fn json(path: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

/// Read a file of a run folder to a string.
pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

/// The `--out` argument of a folder.
pub fn arg(p: &Path) -> String {
    p.display().to_string()
}

/// A run folder for a test to read: `swarm sim SCENARIO ARGS.. --no-plots --out OUT`,
/// which must succeed.
pub fn sim_folder(out: &Path, scenario: &str, args: &[&str]) {
    let out = arg(out);
    let mut all = vec!["sim", scenario];
    all.extend_from_slice(args);
    all.extend(["--no-plots", "--out", &out]);
    swarm(&all, WATCHDOG).ok();
}
