//! The unit's host process: loads one FMU with `fmu-import` (as an in-process
//! [`FmuUnit`], so results are those of the in-process path bit for bit), then answers
//! the master's requests from the shared region until told to quit.
//!
//! Started by the master with the region's memfd as standard input, `TMPDIR` set to a
//! scratch folder the master removes, and arguments `FMU INSTANCE LOGGING(0|1)`. It dies
//! with its master (parent-death signal), dumps no core, and sits in a process group of
//! its own so a Ctrl-C at the terminal reaches only the master, which then stops the run
//! cleanly. The FMU's log messages go into the region's log ring as they arrive, so the
//! master has them even when the FMU crashes in the middle of a call.

use std::ffi::OsString;
use std::os::fd::AsFd;
use std::os::unix::process::CommandExt;
use std::process::{Command, ExitCode};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use orchestrator::{FailureKind, FmuUnit, Unit, UnitError};

use crate::protocol::{
    self, MAGIC, MAX_CHUNK, MAX_VALUES, Op, PREFETCH, QUEUE_WORDS, REGION_BYTES, REQUEST_WORDS,
    STATUS_OK,
};
use crate::shm::{self, Header, Region};

/// The argument by which a binary runs [`main`] instead of its usual work (`proper` uses
/// it; see [`crate::HostCommand::this_program`]).
pub const HIDDEN_COMMAND: &str = "__unit-host";
/// The master's process id: the host exits when its parent is another one.
pub(crate) const PARENT_ENV: &str = "PROPER_UNIT_PARENT";
/// Set when the host runs again with libpython preloaded.
pub(crate) const PRELOADED_ENV: &str = "PROPER_UNIT_PRELOADED";
/// How long the host spins for the next request before it sleeps (while spinning pays).
const HOST_SPIN: Duration = Duration::from_micros(20);
/// How often a sleeping host checks that its master is alive.
const PARENT_POLL: Duration = Duration::from_millis(200);

/// Runs the host with the arguments after the program name (and after
/// [`HIDDEN_COMMAND`]); returns when the master says quit or goes away.
pub fn main(mut args: impl Iterator<Item = OsString>) -> ExitCode {
    let (Some(fmu), Some(instance), Some(logging)) = (args.next(), args.next(), args.next()) else {
        eprintln!("usage: proper-unit-host FMU INSTANCE LOGGING (started by proper, not by hand)");
        return ExitCode::from(2);
    };
    let parent = std::env::var(PARENT_ENV)
        .ok()
        .and_then(|p| p.parse::<i32>().ok());
    // Die with the master; a crash dumps no core into the user's folder.
    let _ = rustix::process::set_parent_process_death_signal(Some(rustix::process::Signal::KILL));
    if parent.is_none() || parent != rustix::process::getppid().map(|p| p.as_raw_nonzero().get()) {
        eprintln!("proper-unit-host: not started by its master (or the master is gone)");
        return ExitCode::from(2);
    }
    let no_core = rustix::process::Rlimit {
        current: Some(0),
        maximum: rustix::process::getrlimit(rustix::process::Resource::Core).maximum,
    };
    let _ = rustix::process::setrlimit(rustix::process::Resource::Core, no_core);
    let region = match std::io::stdin()
        .as_fd()
        .try_clone_to_owned()
        .and_then(|fd| Region::open(fd, REGION_BYTES))
    {
        Ok(r) if r.header().magic.load(Ordering::Acquire) == MAGIC => r,
        Ok(_) => {
            eprintln!("proper-unit-host: standard input is not a region made by proper");
            return ExitCode::from(2);
        }
        Err(e) => {
            eprintln!("proper-unit-host: cannot map the shared region on standard input: {e}");
            return ExitCode::from(2);
        }
    };
    // The host lives for as long as the region: the logger may refer to it for good.
    let region: &'static Region = Box::leak(Box::new(region));
    let instance = instance.to_string_lossy().into_owned();
    let _ = log::set_logger(Box::leak(Box::new(RingLogger {
        region,
        prefix: format!("[{instance}] "),
        lock: Mutex::new(()),
    })));
    log::set_max_level(log::LevelFilter::Trace);
    let fmu = std::path::PathBuf::from(fmu);
    // The error keeps its kind (a full disk while extracting is NoSpace, as in process).
    let loaded = FmuUnit::open(&fmu, &instance, logging == "1").map_err(|mut e| {
        if crate::python::needs_libpython(&e.message) {
            e.message = run_again_with_libpython(&e.message);
        }
        e
    });
    serve(region, loaded, parent.unwrap_or(0))
}

/// Starts this host again with libpython preloaded (returns only if it cannot: why).
fn run_again_with_libpython(message: &str) -> String {
    if std::env::var_os(PRELOADED_ENV).is_some() {
        return format!(
            "{message}\nhint: the FMU still misses Python symbols with LD_PRELOAD={}; {}",
            std::env::var("LD_PRELOAD").unwrap_or_default(),
            crate::python::MANUAL
        );
    }
    let lib = match crate::python::libpython() {
        Ok(lib) => lib,
        Err(why) => return format!("{message}\nhint: {why}"),
    };
    let exe = match std::env::current_exe() {
        Ok(exe) => exe,
        Err(e) => {
            return format!("{message}; cannot find the unit host to preload libpython ({e})");
        }
    };
    // Standard input (the region) and the environment carry over.
    let error = Command::new(exe)
        .args(std::env::args_os().skip(1))
        .env("LD_PRELOAD", crate::python::preload_value(&lib))
        .env(PRELOADED_ENV, "1")
        .exec();
    format!(
        "{message}; cannot start the unit host again with LD_PRELOAD={} ({error})",
        lib.display()
    )
}

/// Writes the FMU's messages (forwarded by `fmu-import` to the `log` crate, target `fmu`)
/// into the log ring as they come.
struct RingLogger {
    region: &'static Region,
    prefix: String,
    lock: Mutex<()>,
}

impl log::Log for RingLogger {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.target() == "fmu"
    }
    fn log(&self, record: &log::Record) {
        if record.target() != "fmu" {
            return;
        }
        let text = record.args().to_string();
        let line = text.strip_prefix(&self.prefix).unwrap_or(&text);
        // An FMU may log from several threads: one writer at a time.
        let _one = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        let header = self.region.header();
        let seq = header.log_written.load(Ordering::Relaxed);
        protocol::put_log(self.region.words(), seq, line);
        header
            .log_written
            .store(seq.wrapping_add(1), Ordering::Release);
    }
    fn flush(&self) {}
}

/// Waits for a request other than `seen`: spins a little, then sleeps on the futex,
/// checking now and then that the master is still there.
fn next_request(header: &Header, seen: u32, parent: i32, spinner: &mut shm::Spinner) -> u32 {
    if spinner.spin(|| header.request.load(Ordering::Acquire) != seen) {
        return header.request.load(Ordering::Acquire);
    }
    loop {
        header.host_sleeping.store(1, Ordering::SeqCst);
        let r = header.request.load(Ordering::SeqCst);
        if r != seen {
            header.host_sleeping.store(0, Ordering::Relaxed);
            return r;
        }
        shm::wait(&header.request, r, PARENT_POLL);
        header.host_sleeping.store(0, Ordering::Relaxed);
        let r = header.request.load(Ordering::Acquire);
        if r != seen {
            return r;
        }
        if rustix::process::getppid().map(|p| p.as_raw_nonzero().get()) != Some(parent) {
            std::process::exit(0);
        }
    }
}

/// Answers requests until Quit. Hello is answered with the outcome of loading.
fn serve(region: &Region, loaded: Result<FmuUnit, UnitError>, parent: i32) -> ExitCode {
    let header = region.header();
    let words = region.words();
    let (mut host, load_error) = match loaded {
        Ok(unit) => (Some(Host::new(unit)), None),
        Err(e) => (None, Some(e)),
    };
    let mut seen = 0u32;
    let mut spinner = shm::Spinner::new(HOST_SPIN);
    loop {
        seen = next_request(header, seen, parent, &mut spinner);
        let word = words[0].load(Ordering::Relaxed);
        let outcome = match (Op::from_word(word), host.as_mut()) {
            (None, _) => Err(UnitError::error(format!(
                "unknown request {word} (master and unit host of different versions?)"
            ))),
            (Some(Op::Quit), _) => {
                // fmi2FreeInstance, and the extracted FMU removed, before answering.
                drop(host.take());
                words[0].store(STATUS_OK, Ordering::Relaxed);
                answer(header, seen);
                return ExitCode::SUCCESS;
            }
            (Some(_), None) => Err(UnitError {
                log: Vec::new(),
                ..load_error.clone().unwrap_or_else(|| UnitError {
                    kind: FailureKind::Other,
                    message: String::new(),
                    log: Vec::new(),
                })
            }),
            (Some(op), Some(h)) => {
                let queued = header.queued.load(Ordering::Relaxed) as usize;
                h.run_queue(&words[REQUEST_WORDS..REQUEST_WORDS + QUEUE_WORDS], queued)
                    .and_then(|()| h.handle(op, words))
            }
        };
        match outcome {
            Ok(()) => words[0].store(STATUS_OK, Ordering::Relaxed),
            Err(e) => protocol::put_failure(words, e.kind, &e.message),
        }
        answer(header, seen);
    }
}

/// Publishes the answer to request `seq` and wakes the master if it sleeps.
fn answer(header: &Header, seq: u32) {
    header.reply.store(seq, Ordering::SeqCst);
    if header.master_sleeping.load(Ordering::SeqCst) != 0 {
        shm::wake(&header.reply);
    }
}

/// The loaded FMU and the host's reusable buffers.
struct Host {
    unit: FmuUnit,
    staging: Vec<u8>,
    vrs: Vec<u32>,
    reals: Vec<f64>,
    ints: Vec<i32>,
    bools: Vec<bool>,
}

fn bad_request(what: &str) -> UnitError {
    UnitError::error(format!("bad request from the master: {what}"))
}

impl Host {
    fn new(unit: FmuUnit) -> Self {
        Host {
            unit,
            staging: Vec::new(),
            vrs: Vec::new(),
            reals: Vec::new(),
            ints: Vec::new(),
            bools: Vec::new(),
        }
    }

    /// Reads `n` and the value references of a get/set call (`w[0]` = n, then the value
    /// references) into `self.vrs`; their count.
    fn read_vrs(&mut self, w: &[AtomicU64]) -> Result<usize, UnitError> {
        let n = w[0].load(Ordering::Relaxed) as usize;
        if n > MAX_VALUES || 1 + 2 * n > w.len() {
            return Err(bad_request(&format!("{n} values in one call")));
        }
        self.vrs.clear();
        self.vrs
            .extend(w[1..1 + n].iter().map(|v| v.load(Ordering::Relaxed) as u32));
        Ok(n)
    }

    /// A set call laid out as `w[0]` = n, n value references, n values.
    fn set(&mut self, op: Op, w: &[AtomicU64]) -> Result<(), UnitError> {
        let n = self.read_vrs(w)?;
        let values = &w[1 + n..1 + 2 * n];
        match op {
            Op::SetReal => {
                self.reals.clear();
                self.reals.extend(
                    values
                        .iter()
                        .map(|v| f64::from_bits(v.load(Ordering::Relaxed))),
                );
                self.unit.set_real(&self.vrs, &self.reals)
            }
            Op::SetInteger => {
                self.ints.clear();
                self.ints.extend(
                    values
                        .iter()
                        .map(|v| v.load(Ordering::Relaxed) as u32 as i32),
                );
                self.unit.set_integer(&self.vrs, &self.ints)
            }
            Op::SetBoolean => {
                self.bools.clear();
                self.bools
                    .extend(values.iter().map(|v| v.load(Ordering::Relaxed) != 0));
                self.unit.set_boolean(&self.vrs, &self.bools)
            }
            _ => Err(bad_request("not a set call")),
        }
    }

    /// A get call laid out as `w[0]` = n, n value references, then room for n values.
    fn get(&mut self, op: Op, w: &[AtomicU64]) -> Result<(), UnitError> {
        let n = self.read_vrs(w)?;
        let values = &w[1 + n..1 + 2 * n];
        match op {
            Op::GetReal => {
                self.reals.resize(n, 0.0);
                self.unit.get_real(&self.vrs, &mut self.reals)?;
                for (slot, v) in values.iter().zip(&self.reals) {
                    slot.store(v.to_bits(), Ordering::Relaxed);
                }
            }
            Op::GetInteger => {
                self.ints.resize(n, 0);
                self.unit.get_integer(&self.vrs, &mut self.ints)?;
                for (slot, v) in values.iter().zip(&self.ints) {
                    slot.store(u64::from(*v as u32), Ordering::Relaxed);
                }
            }
            Op::GetBoolean => {
                self.bools.resize(n, false);
                self.unit.get_boolean(&self.vrs, &mut self.bools)?;
                for (slot, v) in values.iter().zip(&self.bools) {
                    slot.store(u64::from(*v), Ordering::Relaxed);
                }
            }
            _ => return Err(bad_request("not a get call")),
        }
        Ok(())
    }

    /// Runs the `len` words of queued set calls in order; stops at the first failure.
    fn run_queue(&mut self, queue: &[AtomicU64], len: usize) -> Result<(), UnitError> {
        let mut at = 0;
        while at < len.min(queue.len()) {
            let op = Op::from_word(queue[at].load(Ordering::Relaxed))
                .ok_or_else(|| bad_request("unknown queued call"))?;
            let n = queue
                .get(at + 1)
                .map_or(0, |w| w.load(Ordering::Relaxed) as usize);
            let end = (at + 2)
                .checked_add(n.saturating_mul(2))
                .filter(|end| *end <= queue.len())
                .ok_or_else(|| bad_request("queued call out of bounds"))?;
            self.set(op, &queue[at + 1..end])?;
            at = end;
        }
        Ok(())
    }

    /// After a step: the gets the master asked to have done with it, three get blocks
    /// (Real, Integer, Boolean) from w3; w1 says which succeeded.
    fn prefetch(&mut self, w: &[AtomicU64]) {
        let mut done = 0u64;
        let mut at = PREFETCH;
        for (k, op) in [Op::GetReal, Op::GetInteger, Op::GetBoolean]
            .into_iter()
            .enumerate()
        {
            let n = w[at].load(Ordering::Relaxed) as usize;
            let Some(block) = w.get(at..(at + 1 + 2 * n).min(REQUEST_WORDS)) else {
                break;
            };
            if n > 0 && self.get(op, block).is_ok() {
                done |= 1 << k;
            }
            at += 1 + 2 * n;
        }
        w[1].store(done, Ordering::Relaxed);
    }

    fn handle(&mut self, op: Op, w: &[AtomicU64]) -> Result<(), UnitError> {
        let word = |i: usize| w[i].load(Ordering::Relaxed);
        let real = |i: usize| f64::from_bits(w[i].load(Ordering::Relaxed));
        match op {
            Op::Hello => {
                let file = self.unit.fmu().dir().join("modelDescription.xml");
                self.staging = std::fs::read(&file).map_err(|e| {
                    UnitError::error(format!("cannot read {}: {e}", file.display()))
                })?;
                w[1].store(self.staging.len() as u64, Ordering::Relaxed);
                Ok(())
            }
            Op::Setup => {
                let stop = (word(2) != 0).then(|| real(3));
                let tolerance = (word(4) != 0).then(|| real(5));
                self.unit.setup_experiment(real(1), stop, tolerance)
            }
            Op::EnterInit => self.unit.enter_initialization(),
            Op::ExitInit => self.unit.exit_initialization(),
            Op::SetReal | Op::SetInteger | Op::SetBoolean => self.set(op, &w[1..REQUEST_WORDS]),
            Op::GetReal | Op::GetInteger | Op::GetBoolean => self.get(op, &w[1..REQUEST_WORDS]),
            Op::SetString => {
                let n = self.read_vrs(&w[1..REQUEST_WORDS])?;
                let strings = split_strings(&self.staging, n)
                    .ok_or_else(|| bad_request("malformed strings"))?;
                self.unit.set_string(&self.vrs, &strings)
            }
            Op::DoStep => {
                self.unit.do_step(real(1), real(2))?;
                self.prefetch(w);
                Ok(())
            }
            Op::Terminated => {
                let t = self.unit.terminated();
                w[1].store(u64::from(t.is_some()), Ordering::Relaxed);
                w[2].store(t.unwrap_or(f64::NAN).to_bits(), Ordering::Relaxed);
                Ok(())
            }
            Op::SaveState => self.unit.save_state(),
            Op::RestoreState => self.unit.restore_state(),
            Op::Serialize => {
                self.staging = self.unit.serialize_state()?;
                w[1].store(self.staging.len() as u64, Ordering::Relaxed);
                Ok(())
            }
            Op::Deserialize => self.unit.deserialize_state(&self.staging),
            Op::ReadStaging => {
                let (at, len) = (word(1) as usize, word(2) as usize);
                let bytes = self
                    .staging
                    .get(at..at.saturating_add(len))
                    .filter(|_| len <= MAX_CHUNK)
                    .ok_or_else(|| bad_request("staging read out of bounds"))?;
                protocol::put_bytes(w, 3, bytes);
                Ok(())
            }
            Op::WriteStaging => {
                let (at, len) = (word(1) as usize, word(2) as usize);
                if at > self.staging.len() || len > MAX_CHUNK {
                    return Err(bad_request("staging write out of bounds"));
                }
                self.staging.truncate(at);
                protocol::get_bytes(w, 3, len, &mut self.staging);
                Ok(())
            }
            Op::Reset => self.unit.reset(),
            Op::Terminate => self.unit.terminate(),
            Op::Quit | Op::Flush => Ok(()),
        }
    }
}

/// `n` strings, each a little-endian u32 length and its bytes.
fn split_strings(mut bytes: &[u8], n: usize) -> Option<Vec<&str>> {
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let (len, rest) = bytes.split_first_chunk::<4>()?;
        let len = u32::from_le_bytes(*len) as usize;
        let (s, rest) = (rest.get(..len)?, rest.get(len..)?);
        out.push(std::str::from_utf8(s).ok()?);
        bytes = rest;
    }
    Some(out)
}

/// `strings` as [`split_strings`] reads them.
pub(crate) fn join_strings(strings: &[&str]) -> Vec<u8> {
    let mut out = Vec::new();
    for s in strings {
        out.extend_from_slice(&(s.len() as u32).to_le_bytes());
        out.extend_from_slice(s.as_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn strings_round_trip() {
        let bytes = super::join_strings(&["segfault", "", "é"]);
        assert_eq!(
            super::split_strings(&bytes, 3).unwrap(),
            ["segfault", "", "é"]
        );
        assert!(super::split_strings(&bytes[..5], 3).is_none());
    }
}
