//! Ctrl-C and SIGTERM. The first one asks the verb to stop at the next step (it then
//! writes what it computed, marks its folder interrupted and exits 130). A second one
//! (Ctrl-C again, or `timeout`, which signals proper and then its process group) stops
//! now, but never at the cost of a half-written folder: the verb gets [`GRACE`] to reach
//! its final writes by itself, and those are let finish; a verb still stuck after that
//! (a doStep that does not return) has its files finished by the hook it registered
//! ([`on_stop_now`]) and the process exits 130.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Exit code of an interrupted run (128 + SIGINT, as shells report it).
pub const EXIT_INTERRUPTED: u8 = 130;

/// How long a second signal waits for the verb to reach its final writes by itself.
/// A step of an in-process unit is well below it; an isolated unit gets
/// `isolation::client::INTERRUPT_GRACE` (less) to answer before it is killed.
pub const GRACE: Duration = Duration::from_secs(3);

/// What the main thread and the handler share: the hook that finishes the verb's files,
/// taken by whichever of the two gets there first.
struct Stop {
    hook: Option<Box<dyn FnOnce() + Send>>,
    /// The main thread is writing its final files: a second signal lets it.
    finishing: bool,
    /// The handler gave up waiting: it finishes the files and ends the process.
    stopping_now: bool,
}

static STOP: Mutex<Stop> = Mutex::new(Stop {
    hook: None,
    finishing: false,
    stopping_now: false,
});

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();

fn stop() -> std::sync::MutexGuard<'static, Stop> {
    STOP.lock().unwrap_or_else(|p| p.into_inner())
}

/// Installs the handler (once) and returns the flag it sets.
pub fn flag() -> Arc<AtomicBool> {
    Arc::clone(FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let set = Arc::clone(&flag);
        let installed = ctrlc::set_handler(move || handle(&set));
        if let Err(e) = installed {
            eprintln!("warning: cannot handle Ctrl-C ({e}); an interrupt loses the results");
        }
        flag
    }))
}

/// Whether an interrupt came (false when no handler was installed).
pub fn is_set() -> bool {
    FLAG.get().is_some_and(|f| f.load(Ordering::SeqCst))
}

/// Registers what a second signal does if the verb does not reach [`finishing`] within
/// [`GRACE`]: finish its files (commit what was streamed, mark the folder interrupted).
/// It runs on the handler's thread while the main thread may still be inside a step.
pub fn on_stop_now(hook: Box<dyn FnOnce() + Send>) {
    stop().hook = Some(hook);
}

/// Called by the main thread before its final writes: a second signal now lets them
/// finish. If the handler has already taken the hook (it is finishing the files and
/// will end the process), this never returns, so the two never write at once.
pub fn finishing() {
    let stopping_now = {
        let mut s = stop();
        s.finishing = true;
        s.hook = None;
        s.stopping_now
    };
    if stopping_now {
        loop {
            std::thread::park();
        }
    }
}

fn handle(flag: &AtomicBool) {
    isolation::client::interrupt();
    if !flag.swap(true, Ordering::SeqCst) {
        eprintln!(
            "\ninterrupted: stopping at the next step and writing the results so far (again to stop now)"
        );
        return;
    }
    eprintln!("\ninterrupted again: stopping now");
    let until = Instant::now() + GRACE;
    let hook = loop {
        {
            let mut s = stop();
            if s.finishing {
                // The verb is writing its files; it exits when done.
                return;
            }
            if Instant::now() >= until {
                s.stopping_now = true;
                break s.hook.take();
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    if let Some(hook) = hook {
        hook();
    }
    remove_own_extractions();
    std::process::exit(i32::from(EXIT_INTERRUPTED));
}

/// The FMUs' extraction folders of this process (`proper-fmu-<pid>-*` in TMPDIR): the
/// main thread, stuck in a step, will not drop them before the process exits.
fn remove_own_extractions() {
    let prefix = format!("{}{}-", fmu_import::EXTRACTION_PREFIX, std::process::id());
    let root = std::env::temp_dir();
    let Ok(entries) = std::fs::read_dir(&root) else {
        return;
    };
    for entry in entries.flatten() {
        if entry.file_name().to_string_lossy().starts_with(&prefix)
            && entry.file_type().is_ok_and(|t| t.is_dir())
        {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// An error of a verb that an interrupt cut short becomes the interrupt (exit 130).
pub fn as_interrupt(f: crate::common::Failure) -> crate::common::Failure {
    if is_set() && f.code != EXIT_INTERRUPTED {
        crate::common::Failure {
            code: EXIT_INTERRUPTED,
            message: format!("interrupted: {}", f.message),
        }
    } else {
        f
    }
}

/// Runs `work`, a verb whose runs stop at a Ctrl-C (the reducer's), in the prepared
/// folder `dir` under its marker ([`crate::output::marked_with`]): an interrupt marks
/// the folder `interrupted` and the verb exits 130; a second one that finds the verb
/// stuck marks it so from the handler.
pub fn marked<T>(
    dir: &std::path::Path,
    command: &str,
    work: impl FnOnce() -> Result<T, crate::common::Failure>,
) -> Result<T, crate::common::Failure> {
    use crate::output::{self, Status};
    let (d, c) = (dir.to_path_buf(), command.to_string());
    on_stop_now(Box::new(move || {
        let _ = output::write_marker(
            &d,
            &c,
            Status::Interrupted,
            Some("stopped by a second interrupt"),
        );
        let _ = std::fs::remove_file(d.join(output::LOCK_FILE));
    }));
    output::marked_with(
        dir,
        command,
        || {
            let outcome = work();
            finishing();
            outcome.map_err(as_interrupt).map_err(|f| {
                if f.code == EXIT_INTERRUPTED {
                    crate::common::Failure {
                        message: format!("{}\n{} is marked interrupted", f.message, dir.display()),
                        ..f
                    }
                } else {
                    f
                }
            })
        },
        |f| f.code == EXIT_INTERRUPTED,
    )
}
