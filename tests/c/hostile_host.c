/* A hostile FMI 2.0 co-simulation host (issue 13): loads one FMU's shared library and
 * drives it through illegal call sequences, integers outside the enums, null pointers,
 * NaN, corrupt serialized states and stop-time violations. For every call it prints
 *
 *     CHECK <name> <status> <messages logged during the call> <last message>
 *
 * and the Rust test (tests/tests/c_host.rs) asserts the status and that a message arrived.
 * The logger is a real C-variadic function, as the standard defines it.
 *
 * usage: hostile_host <library.so> <guid> <resource-uri> <boolean-parameter-vr or -1>
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Byte;
typedef const char *fmi2String;
typedef int fmi2Status; /* received as an int: the FMU may return anything */

typedef struct {
    void (*logger)(void *, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static int messages = 0;
static char last[2048] = "";

static void logger(void *env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String format, ...) {
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    va_list args;
    va_start(args, format);
    vsnprintf(last, sizeof last, format, args);
    va_end(args);
    for (char *p = last; *p; p++) {
        if (*p == '\n') *p = ' ';
    }
    messages++;
}

static void *lib;
static void *sym(const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        printf("MISSING %s\n", name);
        exit(2);
    }
    return f;
}

static int before;
static void start(void) {
    before = messages;
    last[0] = '\0';
}
static void check(const char *name, int status) {
    printf("CHECK %s %d %d %s\n", name, status, messages - before, last);
    fflush(stdout);
}

#define CALL(name, expr) \
    do {                 \
        start();         \
        int s_ = (expr); \
        check(name, s_); \
    } while (0)

typedef fmi2Component (*Instantiate)(fmi2String, int, fmi2String, fmi2String,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef void (*Free)(fmi2Component);
typedef fmi2Status (*Setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*Only)(fmi2Component);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Boolean *);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetStatus)(fmi2Component, int, fmi2Status *);
typedef fmi2Status (*GetRealStatus)(fmi2Component, int, fmi2Real *);
typedef fmi2Status (*GetBooleanStatus)(fmi2Component, int, fmi2Boolean *);
typedef fmi2Status (*GetState)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SetState)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*StateSize)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*Serialize)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
typedef fmi2Status (*Deserialize)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *);

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: %s <library.so> <guid> <resource-uri> <boolean-vr>\n", argv[0]);
        return 2;
    }
    const char *guid = argv[2], *uri = argv[3];
    int boolean_vr = atoi(argv[4]);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("DLOPEN %s\n", dlerror());
        return 2;
    }
    Instantiate instantiate = (Instantiate)sym("fmi2Instantiate");
    Free free_instance = (Free)sym("fmi2FreeInstance");
    Setup setup = (Setup)sym("fmi2SetupExperiment");
    Only enter = (Only)sym("fmi2EnterInitializationMode");
    Only exit_init = (Only)sym("fmi2ExitInitializationMode");
    Only cancel = (Only)sym("fmi2CancelStep");
    GetReal get_real = (GetReal)sym("fmi2GetReal");
    SetReal set_real = (SetReal)sym("fmi2SetReal");
    SetBoolean set_boolean = (SetBoolean)sym("fmi2SetBoolean");
    DoStep do_step = (DoStep)sym("fmi2DoStep");
    GetStatus get_status = (GetStatus)sym("fmi2GetStatus");
    GetRealStatus get_real_status = (GetRealStatus)sym("fmi2GetRealStatus");
    GetBooleanStatus get_boolean_status = (GetBooleanStatus)sym("fmi2GetBooleanStatus");
    GetState get_state = (GetState)sym("fmi2GetFMUstate");
    SetState set_state = (SetState)sym("fmi2SetFMUstate");
    StateSize state_size = (StateSize)sym("fmi2SerializedFMUstateSize");
    Serialize serialize = (Serialize)sym("fmi2SerializeFMUstate");
    Deserialize deserialize = (Deserialize)sym("fmi2DeSerializeFMUstate");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};

    /* fmuType outside fmi2Type: refused with a message, no instance. */
    start();
    fmi2Component bad = instantiate("hostile", 7, guid, uri, &cb, 0, 1);
    check("instantiate_type_7", bad == NULL ? 3 : 0);
    start();
    bad = instantiate("hostile", -1, guid, uri, &cb, 0, 1);
    check("instantiate_type_minus_1", bad == NULL ? 3 : 0);
    if (bad) free_instance(bad);

    /* No resource location (FMI 2.0 section 2.1.5: fmuResourceLocation may be NULL): an
     * FMU that needs its resources must say that they are missing. */
    start();
    bad = instantiate("hostile", 1, guid, NULL, &cb, 0, 1);
    check("instantiate_null_resources", bad == NULL ? 3 : 0);
    if (bad) free_instance(bad);

    fmi2Component c = instantiate("hostile", 1, guid, uri, &cb, 0, 1);
    if (!c) {
        printf("INSTANTIATE failed: %s\n", last);
        return 2;
    }
    fmi2ValueReference vr0 = 0;
    fmi2Real x = 0.0;

    /* Illegal sequences. */
    CALL("do_step_before_init", do_step(c, 0.0, 1e-3, 1));
    CALL("exit_before_enter", exit_init(c));
    CALL("get_status_instantiated", get_status(c, 0, &(fmi2Status){0}));
    /* Null pointers. */
    CALL("set_real_null_value", set_real(c, &vr0, 1, NULL));
    CALL("get_state_null", get_state(c, NULL));
    CALL("do_step_null_instance", do_step(NULL, 0.0, 1e-3, 1));
    /* fmi2Boolean other than fmi2True/fmi2False. */
    if (boolean_vr >= 0) {
        fmi2ValueReference bvr = (fmi2ValueReference)boolean_vr;
        fmi2Boolean two = 2;
        CALL("set_boolean_2", set_boolean(c, &bvr, 1, &two));
    }
    /* A stop time, then steps past it and NaN. */
    CALL("setup_stop_nan", setup(c, 0, 0.0, 0.0, 1, NAN));
    CALL("setup", setup(c, 0, 0.0, 0.0, 1, 0.005));
    CALL("enter", enter(c));
    CALL("exit", exit_init(c));
    CALL("get_real_null_vr", get_real(c, NULL, 1, &x));
    CALL("do_step_nan_time", do_step(c, NAN, 1e-3, 1));
    CALL("do_step_nan_step", do_step(c, 0.0, NAN, 1));
    CALL("do_step_past_stop", do_step(c, 0.0, 0.01, 1));
    CALL("do_step", do_step(c, 0.0, 1e-3, 1));
    CALL("cancel_step", cancel(c));
    /* Status kinds outside fmi2StatusKind. */
    fmi2Status st;
    fmi2Real r;
    fmi2Boolean b;
    CALL("get_status_kind_4", get_status(c, 4, &st));
    CALL("get_status_kind_99", get_status(c, 99, &st));
    CALL("get_real_status_kind_99", get_real_status(c, 99, &r));
    CALL("get_boolean_status_kind_minus_1", get_boolean_status(c, -1, &b));
    CALL("get_real_status_last_time", get_real_status(c, 2, &r));
    printf("TIME %.17g\n", r);

    /* Corrupt serialized states. */
    fmi2FMUstate s = NULL;
    CALL("get_state", get_state(c, &s));
    size_t size = 0;
    CALL("state_size", state_size(c, s, &size));
    fmi2Byte *bytes = calloc(size + 16, 1);
    CALL("serialize_short_buffer", serialize(c, s, bytes, size - 1));
    CALL("serialize", serialize(c, s, bytes, size));
    fmi2FMUstate t = NULL;
    CALL("deserialize_trailing", deserialize(c, bytes, size + 16, &t));
    CALL("deserialize_truncated", deserialize(c, bytes, size / 2, &t));
    int flips_accepted = 0;
    for (size_t bit = 0; bit < size * 8; bit++) {
        bytes[bit / 8] ^= (fmi2Byte)(1 << (bit % 8));
        fmi2FMUstate u = NULL;
        start();
        if (deserialize(c, bytes, size, &u) != 3 || messages == before) flips_accepted++;
        bytes[bit / 8] ^= (fmi2Byte)(1 << (bit % 8));
    }
    printf("FLIPS_ACCEPTED %d\n", flips_accepted);
    CALL("deserialize", deserialize(c, bytes, size, &t));
    CALL("set_state_foreign", set_state(c, (fmi2FMUstate)bytes));
    CALL("set_state", set_state(c, t));
    free(bytes);

    /* A second instance without a stop time: one enormous step is refused at once. */
    fmi2Component d = instantiate("hostile2", 1, guid, uri, &cb, 0, 1);
    setup(d, 0, 0.0, 0.0, 0, 0.0);
    enter(d);
    exit_init(d);
    CALL("do_step_1e6", do_step(d, 0.0, 1e6, 1));
    free_instance(d);

    free_instance(c);
    printf("DONE\n");
    return 0;
}
