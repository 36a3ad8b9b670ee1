//! The master's side: [`IsolatedUnit`], a [`Unit`] whose FMU runs in a host process of its
//! own. Each call writes its arguments into the shared region, bumps the request word,
//! and waits for the reply word: spinning briefly (a step of a fast FMU answers within
//! microseconds), then sleeping on the futex while checking that the host is alive and,
//! with a step timeout, that it answers in time. A host that died or hung makes the call
//! fail with [`FailureKind::Fatal`], naming the signal, exit status or timeout, with the
//! FMU's last log lines; the host is killed and reaped, and its scratch folder removed.
//! After an [`interrupt`] (Ctrl-C), no call waits longer than [`INTERRUPT_GRACE`], step
//! timeout or not: a hung or stopped host cannot hold the interrupted run.

use std::collections::VecDeque;
use std::ffi::OsString;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::sync::atomic::AtomicBool;
use std::sync::atomic::Ordering::{Acquire, Relaxed, SeqCst};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use model_description::ModelDescription;
use orchestrator::{FailureKind, Unit, UnitError, UnitInterface};

use crate::host::{HIDDEN_COMMAND, PARENT_ENV, PRELOADED_ENV};
use crate::protocol::{
    self, LOG_SLOTS, MAGIC, MAX_CHUNK, MAX_PREFETCH, MAX_VALUES, Op, PREFETCH, QUEUE_WORDS,
    REGION_BYTES, REQUEST_WORDS,
};
use crate::shm::{self, Region};

/// How long the master spins for a reply before it sleeps (while spinning pays).
const MASTER_SPIN: Duration = Duration::from_micros(20);
/// How often a sleeping master checks that the host is alive.
const CHILD_POLL: Duration = Duration::from_millis(10);
/// Loading (unzip, dlopen, fmi2Instantiate) gets at least this long under a step timeout.
const LOAD_TIMEOUT_MIN: Duration = Duration::from_secs(30);
/// How long a host may take to free its instance and exit when the unit is dropped.
const QUIT_WAIT: Duration = Duration::from_secs(2);
/// How long a call may still wait for its host once the run was interrupted.
pub const INTERRUPT_GRACE: Duration = Duration::from_secs(1);
/// Set by [`interrupt`].
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Tells every isolated unit of this process that the run is interrupted (from a
/// Ctrl-C handler): calls waiting for a host, and later ones, wait at most
/// [`INTERRUPT_GRACE`] before the host is killed and the call fails.
pub fn interrupt() {
    INTERRUPTED.store(true, SeqCst);
}

/// Earlier messages an error carries when the failing call itself logged nothing (as
/// `fmu-import` does for an in-process instance).
const CONTEXT_WHEN_SILENT: usize = 5;

/// The program (and leading arguments) that runs [`crate::host::main`].
#[derive(Debug, Clone)]
pub struct HostCommand {
    program: PathBuf,
    args: Vec<OsString>,
}

impl HostCommand {
    /// `program` runs the host with the unit's arguments (e.g. the `proper-unit-host`
    /// binary).
    pub fn new(program: impl Into<PathBuf>) -> Self {
        HostCommand {
            program: program.into(),
            args: Vec::new(),
        }
    }

    /// This very program run with [`HIDDEN_COMMAND`] first: for binaries whose `main`
    /// hands that argument to [`crate::host::main`] (as `proper` does).
    pub fn this_program() -> std::io::Result<Self> {
        Ok(HostCommand {
            program: std::env::current_exe()?,
            args: vec![HIDDEN_COMMAND.into()],
        })
    }
}

/// How an isolated unit is started.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Turn the FMU's logging on (`fmi2Instantiate` `loggingOn`).
    pub logging_on: bool,
    /// Longest any one call may take before the host is declared hung and killed
    /// (loading gets at least 30 s); `None`: no limit.
    pub step_timeout: Option<Duration>,
    /// Where the host's scratch folder (its `TMPDIR`, which holds the extracted FMU) is
    /// made; default the system's temporary folder.
    pub temp_root: Option<PathBuf>,
}

enum Health {
    Alive,
    /// The host died or was killed; the message says how.
    Gone(String),
}

/// A unit whose FMU runs in a host process of its own.
pub struct IsolatedUnit {
    name: String,
    description: ModelDescription,
    /// Dropped first: the host quits (or is killed) and is reaped ...
    link: Link,
    /// ... before its scratch folder is removed.
    _scratch: tempfile::TempDir,
}

/// The host process and the region shared with it.
struct Link {
    region: Region,
    child: Child,
    seq: u32,
    step_timeout: Option<Duration>,
    health: Health,
    /// The last messages (sequence number, `category: message`), oldest first.
    log: VecDeque<(u32, String)>,
    log_seen: u32,
    /// Words of set calls waiting in the queue for the next request.
    queued: usize,
    /// Per base type (Real, Integer, Boolean): the value references of the first get after
    /// a step, got again right after the next step.
    prefetch: [Vec<u32>; 3],
    /// Whether the first get of each type since the last step is still to come.
    learning: [bool; 3],
    /// Whether the data words hold the values prefetched with the last step, per type.
    ready: [bool; 3],
    /// How long to spin for a reply.
    spinner: shm::Spinner,
}

/// The prefetch slot of a get operation.
fn type_index(op: Op) -> usize {
    match op {
        Op::GetReal => 0,
        Op::GetInteger => 1,
        _ => 2,
    }
}

fn failure(message: String) -> UnitError {
    UnitError {
        kind: FailureKind::Fatal,
        message,
        log: Vec::new(),
    }
}

/// Spawns every host from one thread that lives as long as the process: the hosts' parent-
/// death signal is tied to the thread that started them, so a host dies exactly when the
/// master process does, whichever thread loaded the unit.
fn spawn(command: Command) -> std::io::Result<Child> {
    type Request = (Command, mpsc::SyncSender<std::io::Result<Child>>);
    static SPAWNER: OnceLock<mpsc::Sender<Request>> = OnceLock::new();
    let spawner = SPAWNER.get_or_init(|| {
        let (tx, rx) = mpsc::channel::<Request>();
        std::thread::Builder::new()
            .name("proper-unit-spawner".into())
            .spawn(move || {
                for (mut command, back) in rx {
                    let _ = back.send(command.spawn());
                }
            })
            .expect("cannot start the thread that starts isolated units");
        tx
    });
    let (back, answer) = mpsc::sync_channel(1);
    spawner
        .send((command, back))
        .map_err(|_| std::io::Error::other("the spawner thread is gone"))?;
    answer
        .recv()
        .map_err(|_| std::io::Error::other("the spawner thread is gone"))?
}

/// The name and meaning of a signal that ends processes.
fn signal_name(signal: i32) -> String {
    let (name, meaning) = match signal {
        4 => ("SIGILL", "illegal instruction"),
        6 => ("SIGABRT", "aborted, e.g. by abort() or a failed assertion"),
        7 => ("SIGBUS", "bus error"),
        8 => ("SIGFPE", "arithmetic exception"),
        9 => ("SIGKILL", "killed"),
        11 => ("SIGSEGV", "segmentation fault: invalid memory access"),
        13 => ("SIGPIPE", "broken pipe"),
        15 => ("SIGTERM", "terminated"),
        _ => return format!("signal {signal}"),
    };
    format!("signal {signal} ({name}, {meaning})")
}

impl IsolatedUnit {
    /// Starts a host process with `host`, loads the FMU at `fmu` into it as instance
    /// `name`, and reads its model description.
    pub fn spawn(
        host: &HostCommand,
        fmu: &Path,
        name: &str,
        options: &Options,
    ) -> Result<IsolatedUnit, UnitError> {
        let io = |what: &str, e: std::io::Error| UnitError {
            // A full disk is said as such (exit 3), as when loading in process.
            kind: if e.kind() == std::io::ErrorKind::StorageFull {
                FailureKind::NoSpace
            } else {
                FailureKind::Error
            },
            ..UnitError::error(format!("cannot isolate unit '{name}': {what}: {e}"))
        };
        let root = options.temp_root.clone().unwrap_or_else(std::env::temp_dir);
        let scratch = tempfile::Builder::new()
            .prefix("proper-unit-")
            .tempdir_in(&root)
            .map_err(|e| io(&format!("cannot make a folder in {}", root.display()), e))?;
        let (region, fd) = Region::create(&format!("proper-unit-{name}"), REGION_BYTES)
            .map_err(|e| io("cannot make the shared memory", e))?;
        region.header().magic.store(MAGIC, SeqCst);
        let mut command = Command::new(&host.program);
        command
            .args(&host.args)
            .arg(fmu)
            .arg(name)
            .arg(if options.logging_on { "1" } else { "0" })
            .stdin(Stdio::from(fd))
            .env("TMPDIR", scratch.path())
            .env(PARENT_ENV, std::process::id().to_string())
            .env_remove(PRELOADED_ENV)
            // Ctrl-C at the terminal goes to the master only, which stops the run cleanly.
            .process_group(0);
        let child = spawn(command).map_err(|e| {
            io(
                &format!("cannot start the unit host {}", host.program.display()),
                e,
            )
        })?;
        let mut link = Link {
            region,
            child,
            seq: 0,
            step_timeout: options.step_timeout,
            health: Health::Alive,
            log: VecDeque::with_capacity(LOG_SLOTS),
            log_seen: 0,
            queued: 0,
            prefetch: Default::default(),
            learning: [false; 3],
            ready: [false; 3],
            spinner: shm::Spinner::new(MASTER_SPIN),
        };
        let load_timeout = options.step_timeout.map(|t| t.max(LOAD_TIMEOUT_MIN));
        let description = link.call_within(Op::Hello, load_timeout).and_then(|()| {
            let len = link.region.words()[1].load(Relaxed) as usize;
            let xml = String::from_utf8(link.read_staging(len)?)
                .map_err(|e| UnitError::error(format!("modelDescription.xml is not UTF-8: {e}")))?;
            ModelDescription::from_xml(&xml)
                .map_err(|e| UnitError::error(format!("modelDescription.xml: {e}")))
        });
        match description {
            Ok(description) => Ok(IsolatedUnit {
                name: name.to_string(),
                description,
                link,
                _scratch: scratch,
            }),
            Err(e) => {
                // The host goes, then its folder.
                drop(link);
                drop(scratch);
                Err(e)
            }
        }
    }

    /// The FMU's model description (as the host read it).
    pub fn description(&self) -> &ModelDescription {
        &self.description
    }

    /// The host's process id.
    pub fn pid(&self) -> u32 {
        self.link.child.id()
    }

    /// Requests sent to the host so far (each one round trip).
    pub fn round_trips(&self) -> u32 {
        self.link.seq
    }
}

impl Link {
    /// One request: the arguments are in the data words already.
    fn call(&mut self, op: Op) -> Result<(), UnitError> {
        self.call_within(op, self.step_timeout)
    }

    /// An error if the host is gone.
    fn check_alive(&self, op: Op) -> Result<(), UnitError> {
        match &self.health {
            Health::Alive => Ok(()),
            Health::Gone(how) => Err(failure(format!(
                "{} is not possible: the unit's process {how}",
                op.function()
            ))),
        }
    }

    fn call_within(&mut self, op: Op, timeout: Option<Duration>) -> Result<(), UnitError> {
        self.check_alive(op)?;
        let mark = self.log_seen;
        let words = self.region.words();
        let header = self.region.header();
        words[0].store(op as u64, Relaxed);
        header.queued.store(self.queued as u32, Relaxed);
        self.queued = 0;
        self.ready = [false; 3];
        self.seq = self.seq.wrapping_add(1);
        header.request.store(self.seq, SeqCst);
        if header.host_sleeping.load(SeqCst) != 0 {
            shm::wake(&header.request);
        }
        let outcome = self.wait_reply(timeout);
        self.drain_log();
        let words = self.region.words();
        match outcome {
            Ok(()) => match protocol::kind_of(words[0].load(Relaxed)) {
                None => {
                    if op == Op::DoStep {
                        let got = words[1].load(Relaxed);
                        self.ready = [0, 1, 2].map(|k| got & (1 << k) != 0);
                    }
                    Ok(())
                }
                Some(kind) => Err(UnitError {
                    kind,
                    message: protocol::get_message(words),
                    log: self.log_since(mark),
                }),
            },
            Err(mut e) => {
                self.health = Health::Gone(e.message.clone());
                e.message = format!("the unit's process {} in {}", e.message, op.function());
                e.log = self.log_since(mark);
                Err(e)
            }
        }
    }

    /// Waits for the reply to the last request; an error says what became of the host
    /// (which is then dead and reaped).
    fn wait_reply(&mut self, timeout: Option<Duration>) -> Result<(), UnitError> {
        let header = self.region.header();
        let seq = self.seq;
        if self.spinner.spin(|| header.reply.load(Acquire) == seq) {
            return Ok(());
        }
        let started = Instant::now();
        let mut interrupted_at: Option<Instant> = None;
        loop {
            header.master_sleeping.store(1, SeqCst);
            let seen = header.reply.load(SeqCst);
            if seen == seq {
                header.master_sleeping.store(0, Relaxed);
                return Ok(());
            }
            let slice = match timeout {
                Some(t) => CHILD_POLL.min(t.saturating_sub(started.elapsed())),
                None => CHILD_POLL,
            };
            shm::wait(&header.reply, seen, slice);
            header.master_sleeping.store(0, Relaxed);
            if header.reply.load(Acquire) == seq {
                return Ok(());
            }
            match self.child.try_wait() {
                Ok(Some(status)) => return Err(failure(ended(self.child.id(), status))),
                Ok(None) => {}
                Err(e) => {
                    return Err(failure(format!(
                        "(pid {}) cannot be watched ({e})",
                        self.child.id()
                    )));
                }
            }
            if INTERRUPTED.load(Relaxed)
                && interrupted_at.get_or_insert_with(Instant::now).elapsed() >= INTERRUPT_GRACE
            {
                let _ = self.child.kill();
                let _ = self.child.wait();
                return Err(failure(format!(
                    "(pid {}) did not answer within {} s of the interrupt and was killed",
                    self.child.id(),
                    INTERRUPT_GRACE.as_secs_f64()
                )));
            }
            if let Some(t) = timeout
                && started.elapsed() >= t
            {
                let _ = self.child.kill();
                let _ = self.child.wait();
                return Err(failure(format!(
                    "(pid {}) did not answer within the step timeout of {} s and was killed",
                    self.child.id(),
                    t.as_secs_f64()
                )));
            }
        }
    }

    /// Moves the messages the host wrote since the last call into `self.log`.
    fn drain_log(&mut self) {
        let written = self.region.header().log_written.load(Acquire);
        if written.wrapping_sub(self.log_seen) as usize > LOG_SLOTS {
            self.log_seen = written.wrapping_sub(LOG_SLOTS as u32);
        }
        while self.log_seen != written {
            if self.log.len() == LOG_SLOTS {
                self.log.pop_front();
            }
            let line = protocol::get_log(self.region.words(), self.log_seen);
            self.log.push_back((self.log_seen, line));
            self.log_seen = self.log_seen.wrapping_add(1);
        }
    }

    /// The messages from number `mark` on; if there are none, the last few before.
    fn log_since(&self, mark: u32) -> Vec<String> {
        let recent: Vec<String> = self
            .log
            .iter()
            .filter(|(seq, _)| seq.wrapping_sub(mark) < u32::MAX / 2)
            .map(|(_, l)| l.clone())
            .collect();
        if !recent.is_empty() {
            return recent;
        }
        let skip = self.log.len().saturating_sub(CONTEXT_WHEN_SILENT);
        self.log.iter().skip(skip).map(|(_, l)| l.clone()).collect()
    }

    /// Reads `len` bytes of the host's staging buffer.
    fn read_staging(&mut self, len: usize) -> Result<Vec<u8>, UnitError> {
        let mut out = Vec::with_capacity(len);
        while out.len() < len {
            let n = (len - out.len()).min(MAX_CHUNK);
            let words = self.region.words();
            words[1].store(out.len() as u64, Relaxed);
            words[2].store(n as u64, Relaxed);
            self.call(Op::ReadStaging)?;
            if !protocol::get_bytes(self.region.words(), 3, n, &mut out) {
                return Err(UnitError::error("the unit's process sent too many bytes"));
            }
        }
        Ok(out)
    }

    /// Makes `bytes` the host's staging buffer.
    fn write_staging(&mut self, bytes: &[u8]) -> Result<(), UnitError> {
        let mut at = 0;
        loop {
            let chunk = &bytes[at..(at + MAX_CHUNK).min(bytes.len())];
            let words = self.region.words();
            words[1].store(at as u64, Relaxed);
            words[2].store(chunk.len() as u64, Relaxed);
            protocol::put_bytes(words, 3, chunk);
            self.call(Op::WriteStaging)?;
            at += chunk.len();
            if at >= bytes.len() {
                return Ok(());
            }
        }
    }

    /// A set call: queued for the next request when it fits (no round trip), else sent
    /// at once in chunks. Value `i` as a word is `value(i)`.
    fn queue_set(
        &mut self,
        op: Op,
        vrs: &[u32],
        values: usize,
        value: impl Fn(usize) -> u64,
    ) -> Result<(), UnitError> {
        self.check_alive(op)?;
        let need = 2 + 2 * vrs.len();
        if vrs.len() != values || need > QUEUE_WORDS {
            return self.set_values(op, vrs, values, value);
        }
        if vrs.is_empty() {
            return Ok(());
        }
        if self.queued + need > QUEUE_WORDS {
            self.call(Op::Flush)?;
        }
        let n = vrs.len();
        let entry = &self.region.words()[REQUEST_WORDS + self.queued..][..need];
        entry[0].store(op as u64, Relaxed);
        entry[1].store(n as u64, Relaxed);
        for (w, vr) in entry[2..2 + n].iter().zip(vrs) {
            w.store(u64::from(*vr), Relaxed);
        }
        for (i, w) in entry[2 + n..].iter().enumerate() {
            w.store(value(i), Relaxed);
        }
        self.queued += need;
        // Inputs changed: outputs got before may be stale.
        self.ready = [false; 3];
        self.learning = [false; 3];
        Ok(())
    }

    /// Writes the prefetch blocks of a DoStep request.
    fn put_prefetch(&self) {
        let words = self.region.words();
        let total: usize = self.prefetch.iter().map(Vec::len).sum();
        let mut at = PREFETCH;
        for vrs in &self.prefetch {
            let vrs = if total <= MAX_PREFETCH { &vrs[..] } else { &[] };
            words[at].store(vrs.len() as u64, Relaxed);
            for (w, vr) in words[at + 1..].iter().zip(vrs) {
                w.store(u64::from(*vr), Relaxed);
            }
            at += 1 + 2 * vrs.len();
        }
    }

    /// Where the prefetched values of type `k` are.
    fn prefetched(&self, k: usize) -> &[std::sync::atomic::AtomicU64] {
        let at = PREFETCH
            + self.prefetch[..k]
                .iter()
                .map(|v| 1 + 2 * v.len())
                .sum::<usize>();
        let n = self.prefetch[k].len();
        &self.region.words()[at + 1 + n..at + 1 + 2 * n]
    }

    /// A set call in chunks: value `i` as a word is `value(i)`.
    fn set_values(
        &mut self,
        op: Op,
        vrs: &[u32],
        values: usize,
        value: impl Fn(usize) -> u64,
    ) -> Result<(), UnitError> {
        if vrs.len() != values {
            return Err(UnitError::error(format!(
                "{}: {} value references but {values} values (the two slices must have the same length)",
                op.function(),
                vrs.len()
            )));
        }
        for start in (0..vrs.len()).step_by(MAX_VALUES) {
            let n = (vrs.len() - start).min(MAX_VALUES);
            let words = self.region.words();
            words[1].store(n as u64, Relaxed);
            for (w, vr) in words[2..2 + n].iter().zip(&vrs[start..start + n]) {
                w.store(u64::from(*vr), Relaxed);
            }
            for (i, w) in words[2 + n..2 + 2 * n].iter().enumerate() {
                w.store(value(start + i), Relaxed);
            }
            self.call(op)?;
        }
        Ok(())
    }

    /// A get call in chunks: `put(i, word)` receives value `i`.
    fn get_values(
        &mut self,
        op: Op,
        vrs: &[u32],
        values: usize,
        mut put: impl FnMut(usize, u64),
    ) -> Result<(), UnitError> {
        if vrs.len() != values {
            return Err(UnitError::error(format!(
                "{}: {} value references but room for {values} values (the two slices must have the same length)",
                op.function(),
                vrs.len()
            )));
        }
        let k = type_index(op);
        if self.ready[k] && self.prefetch[k] == vrs {
            // Got with the step, in the same round trip.
            self.ready[k] = false;
            self.learning[k] = false;
            for (i, w) in self.prefetched(k).iter().enumerate() {
                put(i, w.load(Relaxed));
            }
            return Ok(());
        }
        if std::mem::take(&mut self.learning[k]) {
            self.prefetch[k].clear();
            self.prefetch[k].extend_from_slice(vrs);
        }
        for start in (0..vrs.len()).step_by(MAX_VALUES) {
            let n = (vrs.len() - start).min(MAX_VALUES);
            let words = self.region.words();
            words[1].store(n as u64, Relaxed);
            for (w, vr) in words[2..2 + n].iter().zip(&vrs[start..start + n]) {
                w.store(u64::from(*vr), Relaxed);
            }
            self.call(op)?;
            for (i, w) in self.region.words()[2 + n..2 + 2 * n].iter().enumerate() {
                put(start + i, w.load(Relaxed));
            }
        }
        Ok(())
    }
}

/// How a host process ended, for messages.
fn ended(pid: u32, status: ExitStatus) -> String {
    match (status.signal(), status.code()) {
        (Some(signal), _) => format!("(pid {pid}) was killed by {}", signal_name(signal)),
        (None, Some(code)) => format!("(pid {pid}) exited with status {code}"),
        (None, None) => format!("(pid {pid}) ended ({status})"),
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        if matches!(self.health, Health::Alive) {
            // Quit frees the instance and removes the extracted FMU before answering.
            let _ = self.call_within(Op::Quit, Some(QUIT_WAIT));
        }
        let deadline = Instant::now() + QUIT_WAIT;
        loop {
            match self.child.try_wait() {
                Ok(Some(_)) => break,
                Err(_) | Ok(None) if Instant::now() >= deadline => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    break;
                }
                Err(_) | Ok(None) => std::thread::sleep(Duration::from_millis(1)),
            }
        }
    }
}

impl Unit for IsolatedUnit {
    fn name(&self) -> &str {
        &self.name
    }
    fn interface(&self) -> UnitInterface {
        orchestrator::interface_of(&self.description)
    }
    fn setup_experiment(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
        tolerance: Option<f64>,
    ) -> Result<(), UnitError> {
        let words = self.link.region.words();
        words[1].store(start_time.to_bits(), Relaxed);
        words[2].store(u64::from(stop_time.is_some()), Relaxed);
        words[3].store(stop_time.unwrap_or(0.0).to_bits(), Relaxed);
        words[4].store(u64::from(tolerance.is_some()), Relaxed);
        words[5].store(tolerance.unwrap_or(0.0).to_bits(), Relaxed);
        self.link.call(Op::Setup)
    }
    fn enter_initialization(&mut self) -> Result<(), UnitError> {
        self.link.call(Op::EnterInit)
    }
    fn exit_initialization(&mut self) -> Result<(), UnitError> {
        self.link.call(Op::ExitInit)
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), UnitError> {
        self.link
            .queue_set(Op::SetReal, vrs, values.len(), |i| values[i].to_bits())
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), UnitError> {
        let n = out.len();
        self.link
            .get_values(Op::GetReal, vrs, n, |i, w| out[i] = f64::from_bits(w))
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), UnitError> {
        self.link.queue_set(Op::SetInteger, vrs, values.len(), |i| {
            u64::from(values[i] as u32)
        })
    }
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<(), UnitError> {
        let n = out.len();
        self.link
            .get_values(Op::GetInteger, vrs, n, |i, w| out[i] = w as u32 as i32)
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), UnitError> {
        self.link
            .queue_set(Op::SetBoolean, vrs, values.len(), |i| u64::from(values[i]))
    }
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> Result<(), UnitError> {
        let n = out.len();
        self.link
            .get_values(Op::GetBoolean, vrs, n, |i, w| out[i] = w != 0)
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<(), UnitError> {
        if vrs.len() != values.len() {
            return Err(UnitError::error(format!(
                "fmi2SetString: {} value references but {} values",
                vrs.len(),
                values.len()
            )));
        }
        for (vrs, values) in vrs.chunks(MAX_VALUES).zip(values.chunks(MAX_VALUES)) {
            self.link
                .write_staging(&crate::host::join_strings(values))?;
            let words = self.link.region.words();
            words[1].store(vrs.len() as u64, Relaxed);
            for (w, vr) in words[2..].iter().zip(vrs) {
                w.store(u64::from(*vr), Relaxed);
            }
            self.link.call(Op::SetString)?;
        }
        Ok(())
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), UnitError> {
        let words = self.link.region.words();
        words[1].store(t.to_bits(), Relaxed);
        words[2].store(h.to_bits(), Relaxed);
        self.link.put_prefetch();
        let outcome = self.link.call(Op::DoStep);
        self.link.learning = [true; 3];
        outcome
    }
    fn terminated(&mut self) -> Option<f64> {
        self.link.call(Op::Terminated).ok()?;
        let words = self.link.region.words();
        (words[1].load(Relaxed) != 0).then(|| f64::from_bits(words[2].load(Relaxed)))
    }
    fn save_state(&mut self) -> Result<(), UnitError> {
        self.link.call(Op::SaveState)
    }
    fn restore_state(&mut self) -> Result<(), UnitError> {
        self.link.call(Op::RestoreState)
    }
    fn serialize_state(&mut self) -> Result<Vec<u8>, UnitError> {
        self.link.call(Op::Serialize)?;
        let len = self.link.region.words()[1].load(Relaxed) as usize;
        self.link.read_staging(len)
    }
    fn deserialize_state(&mut self, bytes: &[u8]) -> Result<(), UnitError> {
        self.link.write_staging(bytes)?;
        self.link.call(Op::Deserialize)
    }
    fn reset(&mut self) -> Result<(), UnitError> {
        self.link.call(Op::Reset)
    }
    fn terminate(&mut self) -> Result<(), UnitError> {
        self.link.call(Op::Terminate)
    }
    fn log_messages(&self) -> Vec<String> {
        self.link.log.iter().map(|(_, l)| l.clone()).collect()
    }
}
