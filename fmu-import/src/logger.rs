//! Receiving the FMU's log messages.
//!
//! The FMI 2.0 logger is C-variadic, so the callback handed to the FMU is the C function
//! `proper_fmi2_logger` (src/logger_shim.c), which formats the message and calls
//! [`proper_log_sink`] here with the finished text. The sink appends `category: message`
//! to the instance's bounded [`LogState`] (the `componentEnvironment` pointer) and
//! forwards the message to the `log` crate under target `fmu`.

use std::collections::VecDeque;
use std::ffi::{CStr, c_char, c_int, c_void};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use fmi2_sys::{fmi2ComponentEnvironment, fmi2Status, fmi2String};

/// How many messages an instance keeps (older ones are dropped).
pub const LOG_CAPACITY: usize = 64;
/// Longest message kept in the buffer, in bytes; longer ones are cut (the `log` crate
/// still receives the whole text).
const MAX_KEPT_MESSAGE: usize = 16 * 1024;
/// How many earlier messages an error carries when the failing call itself logged nothing.
const CONTEXT_WHEN_SILENT: usize = 5;

unsafe extern "C" {
    /// The C shim (logger_shim.c): formats `message` with the variadic arguments and calls
    /// `proper_log_sink`.
    pub(crate) fn proper_fmi2_logger(
        component_environment: fmi2ComponentEnvironment,
        instance_name: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    );
}

/// The log of one instance; `componentEnvironment` points at it (it lives in a `Box`
/// owned by the instance, so its address is stable until `fmi2FreeInstance` returned).
pub(crate) struct LogState {
    instance: String,
    lines: Mutex<VecDeque<(u64, String)>>,
    received: AtomicU64,
}

impl LogState {
    pub(crate) fn new(instance: &str) -> Self {
        LogState {
            instance: instance.to_owned(),
            lines: Mutex::new(VecDeque::with_capacity(LOG_CAPACITY)),
            received: AtomicU64::new(0),
        }
    }

    /// Number of messages received so far; pass it to [`LogState::since`] after a call.
    #[inline]
    pub(crate) fn mark(&self) -> u64 {
        self.received.load(Ordering::Acquire)
    }

    fn push(&self, line: String) {
        let mut lines = self
            .lines
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let seq = self.received.load(Ordering::Relaxed);
        if lines.len() == LOG_CAPACITY {
            lines.pop_front();
        }
        lines.push_back((seq, line));
        self.received.store(seq + 1, Ordering::Release);
    }

    /// All kept messages, oldest first.
    pub(crate) fn snapshot(&self) -> Vec<String> {
        let lines = self
            .lines
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        lines.iter().map(|(_, line)| line.clone()).collect()
    }

    /// The messages logged since `mark`; if there are none, the last few before it
    /// (so that an error always carries what the FMU last said). `since(u64::MAX)` is
    /// just the last few.
    pub(crate) fn since(&self, mark: u64) -> Vec<String> {
        let lines = self
            .lines
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let recent: Vec<String> = lines
            .iter()
            .filter(|(seq, _)| *seq >= mark)
            .map(|(_, l)| l.clone())
            .collect();
        if !recent.is_empty() {
            return recent;
        }
        let skip = lines.len().saturating_sub(CONTEXT_WHEN_SILENT);
        lines.iter().skip(skip).map(|(_, l)| l.clone()).collect()
    }
}

/// Called by the C shim with the formatted message.
///
/// # Safety
/// `env` is null or the `LogState` this crate handed to `fmi2Instantiate`; each string is
/// null or NUL-terminated and valid for the duration of the call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn proper_log_sink(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    // A panic must not unwind into the FMU's C code; losing one message is the lesser evil.
    let _ = std::panic::catch_unwind(|| {
        let text = |ptr: *const c_char| {
            (!ptr.is_null()).then(|| {
                // SAFETY: the strings are null (excluded here) or valid NUL-terminated
                // strings (caller contract).
                unsafe { CStr::from_ptr(ptr) }.to_string_lossy()
            })
        };
        // SAFETY: `env` is null or points to a live `LogState` (caller contract): the
        // instance owning it frees the FMU instance before dropping it.
        let state = unsafe { env.cast::<LogState>().cast_const().as_ref() };
        let category = text(category);
        let category = category.as_deref().unwrap_or("(no category)");
        let message = text(message);
        let message = message.as_deref().unwrap_or("(null message)");
        let instance = text(instance);
        let instance = instance
            .as_deref()
            .or(state.map(|s| s.instance.as_str()))
            .unwrap_or("(unknown instance)");

        let level = match fmi2Status::from_raw(status) {
            Some(fmi2Status::fmi2OK) => log::Level::Info,
            Some(fmi2Status::fmi2Warning | fmi2Status::fmi2Discard) => log::Level::Warn,
            Some(fmi2Status::fmi2Pending) => log::Level::Debug,
            Some(fmi2Status::fmi2Error | fmi2Status::fmi2Fatal) | None => log::Level::Error,
        };
        log::log!(target: "fmu", level, "[{instance}] {category}: {message}");

        if let Some(state) = state {
            let mut line = format!("{category}: {message}");
            if line.len() > MAX_KEPT_MESSAGE {
                let mut cut = MAX_KEPT_MESSAGE;
                while !line.is_char_boundary(cut) {
                    cut -= 1;
                }
                let dropped = line.len() - cut;
                line.truncate(cut);
                line.push_str(&format!("... ({dropped} more bytes)"));
            }
            state.push(line);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CString;

    fn send(state: &LogState, category: &str, message: &str) {
        let category = CString::new(category).unwrap();
        let message = CString::new(message).unwrap();
        // SAFETY: valid state and strings for the duration of the call.
        unsafe {
            proper_log_sink(
                std::ptr::from_ref(state).cast_mut().cast(),
                std::ptr::null(),
                0,
                category.as_ptr(),
                message.as_ptr(),
            )
        };
    }

    #[test]
    fn the_buffer_keeps_the_last_messages_in_order() {
        let state = LogState::new("a");
        for i in 0..100 {
            send(&state, "logEvents", &format!("m{i}"));
        }
        let lines = state.snapshot();
        assert_eq!(lines.len(), LOG_CAPACITY);
        assert_eq!(
            lines.first().unwrap(),
            &format!("logEvents: m{}", 100 - LOG_CAPACITY)
        );
        assert_eq!(lines.last().unwrap(), "logEvents: m99");
    }

    #[test]
    fn since_returns_the_calls_own_messages_or_recent_context() {
        let state = LogState::new("a");
        for i in 0..10 {
            send(&state, "c", &format!("old{i}"));
        }
        let mark = state.mark();
        assert_eq!(
            state.since(mark),
            ["c: old5", "c: old6", "c: old7", "c: old8", "c: old9"]
        );
        send(&state, "c", "new");
        assert_eq!(state.since(mark), ["c: new"]);
    }

    #[test]
    fn the_c_shim_formats_variadic_arguments() {
        let state = LogState::new("shim");
        let category = CString::new("logEvents").unwrap();
        let format = CString::new("%s has %d items, x = %.3f").unwrap();
        let word = CString::new("list").unwrap();
        // SAFETY: the format matches the arguments (char*, int, double); the state lives
        // for the call.
        unsafe {
            proper_fmi2_logger(
                std::ptr::from_ref(&state).cast_mut().cast(),
                std::ptr::null(),
                fmi2Status::fmi2OK,
                category.as_ptr(),
                format.as_ptr(),
                word.as_ptr(),
                3 as c_int,
                1.5f64,
            )
        };
        let long = "y".repeat(5000);
        let long_c = CString::new(long.clone()).unwrap();
        let format = CString::new("<%s>").unwrap();
        // SAFETY: as above, one char* argument.
        unsafe {
            proper_fmi2_logger(
                std::ptr::from_ref(&state).cast_mut().cast(),
                std::ptr::null(),
                fmi2Status::fmi2Warning,
                category.as_ptr(),
                format.as_ptr(),
                long_c.as_ptr(),
            )
        };
        let lines = state.snapshot();
        assert_eq!(lines[0], "logEvents: list has 3 items, x = 1.500");
        assert_eq!(lines[1], format!("logEvents: <{long}>"));
    }
}
