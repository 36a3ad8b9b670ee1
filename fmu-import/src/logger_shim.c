/*
 * The FMI 2.0 logger callback is C-variadic (printf-style message plus arguments).
 * Stable Rust cannot define a variadic function, so this shim receives the call,
 * formats the message with vsnprintf and hands the finished text to Rust's
 * proper_log_sink (fmu-import/src/logger.rs).
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

/* Defined in Rust (logger.rs). `message` is the fully formatted, NUL-terminated text. */
extern void proper_log_sink(void *env, const char *instance, int status,
                            const char *category, const char *message);

void proper_fmi2_logger(void *env, const char *instance, int status,
                        const char *category, const char *message, ...) {
    char small[1024];
    va_list args;
    va_list retry;
    int needed;

    if (message == NULL) {
        proper_log_sink(env, instance, status, category, NULL);
        return;
    }

    va_start(args, message);
    va_copy(retry, args);
    needed = vsnprintf(small, sizeof small, message, args);
    va_end(args);

    if (needed < 0) {
        /* Invalid format: pass the raw format string rather than lose the message. */
        proper_log_sink(env, instance, status, category, message);
    } else if ((size_t)needed < sizeof small) {
        proper_log_sink(env, instance, status, category, small);
    } else {
        /* Too long for the stack buffer: a second pass into an exact-size heap buffer. */
        char *large = malloc((size_t)needed + 1);
        if (large != NULL) {
            vsnprintf(large, (size_t)needed + 1, message, retry);
            proper_log_sink(env, instance, status, category, large);
            free(large);
        } else {
            /* Out of memory: the truncated text is better than nothing. */
            proper_log_sink(env, instance, status, category, small);
        }
    }
    va_end(retry);
}
