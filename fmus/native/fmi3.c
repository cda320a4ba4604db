/* The FMI 3.0 co-simulation functions: each FMU's binaries/x86_64-linux/<id>.so. Instantiation
   checks the resource path and makes sure of a Python, then loads pythonfmu3's binary (the
   libpythonfmu-export.so next to this file, backend.c) and forwards the calls to it, except those
   that the backend would answer by aborting the process. */
#define _GNU_SOURCE
#include "native.h"

#include <dlfcn.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fmi3Functions.h"

#define WHAT "pythonfmu3's binary"

/* The functions forwarded to the backend: co-simulation without event mode, on the variable
   types our FMUs have (Float64, Int32, Boolean). The others that fmi3Functions.h declares are
   answered here (see "Answered here" below): pythonfmu3 0.3.4 aborts the process on 30 of them (a
   C++ exception thrown out of its extern "C" function), crashes or returns fmi3Fatal on the model
   exchange ones (a Python exception, or a NULL result used), and would silently accept others
   (fmi3SetTime sets the independent variable; event and configuration modes that the FMU does not
   declare). */
#define BACKEND(X) \
    X(SetDebugLogging) X(InstantiateCoSimulation) X(FreeInstance) X(EnterInitializationMode) \
    X(ExitInitializationMode) X(Terminate) X(Reset) X(GetFloat64) X(GetInt32) X(GetBoolean) X(SetFloat64) \
    X(SetInt32) X(SetBoolean) X(GetFMUState) X(SetFMUState) X(FreeFMUState) X(SerializedFMUStateSize) \
    X(SerializeFMUState) X(DeserializeFMUState) X(DoStep)

#define FIELD(name) fmi3##name##TYPE *name;
typedef struct {
    BACKEND(FIELD)
} Backend;
static Backend be;

typedef struct {
    fmi3Instance inner;
    int fd;                                /* the resources folder held open for /proc/self/fd/N */
    fmi3InstanceEnvironment env;           /* the host's */
    fmi3LogMessageCallback log;            /* the host's logger; the backend's is relay() */
    fmi3IntermediateUpdateCallback update; /* the host's; the backend's is intermediate() */
    IwmLogging logging;                    /* what the host asked for */
    unsigned long errors;                  /* error messages the backend has logged */
} Instance;

/* A failed instantiation's one message: to the host's logger, or stderr if it gave none. */
static void report(fmi3LogMessageCallback log, fmi3InstanceEnvironment env, fmi3String name, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static void report(fmi3LogMessageCallback log, fmi3InstanceEnvironment env, fmi3String name, const char *fmt, ...) {
    char msg[4096];
    va_list args;
    va_start(args, fmt);
    vsnprintf(msg, sizeof msg, fmt, args);
    va_end(args);
    if (log)
        log(env, fmi3Error, "logStatusError", msg);
    else
        fprintf(stderr, "%s: %s\n", name ? name : "fmi3Instantiate", msg);
}

/* pythonfmu3's Logger drops every message, errors too, whose category is not among those that
   fmi3SetDebugLogging set, so a host that asked for "logEvents" would never learn why a call
   failed. The backend therefore always logs everything (logging on, no categories), to this
   relay, which passes on warnings and errors always and the rest as the host asked. */
static void relay(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    Instance *inst = env;
    if (status >= fmi3Error) ++inst->errors;
    if (!inst->log || !iwm_logging_wanted(&inst->logging, (int)status, category)) return;
    inst->log(inst->env, status, category ? category : "", message ? message : "");
}

/* (pythonfmu3 never calls it: kept so that, if it did, the host got its own environment) */
static void intermediate(fmi3InstanceEnvironment env, fmi3Float64 time, fmi3Boolean set_requested,
                         fmi3Boolean get_allowed, fmi3Boolean step_finished, fmi3Boolean can_return_early,
                         fmi3Boolean *early_return_requested, fmi3Float64 *early_return_time) {
    Instance *inst = env;
    inst->update(inst->env, time, set_requested, get_allowed, step_finished, can_return_early,
                 early_return_requested, early_return_time);
}

/* pythonfmu3's binary (backend.c loads it from this binary's own folder); NULL once it has every
   function, else the first one it lacks. */
static const char *resolve(void *lib) {
    Backend loaded = {0};
    const char *missing = NULL;
#define LOAD(name) \
    if (!(loaded.name = (fmi3##name##TYPE *)dlsym(lib, "fmi3" #name))) missing = "fmi3" #name;
    BACKEND(LOAD)
    if (!missing) be = loaded; /* only a complete backend is ever used */
    return missing;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean logging, fmi3Boolean event_mode_used,
                                         fmi3Boolean early_return_allowed, const fmi3ValueReference required[],
                                         size_t nrequired, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback update) {
    char msg[3072];
    if (!name) {
        report(log, env, name, "instanceName is NULL; every instance needs a name");
        return NULL;
    }
    /* FMI 3.0 passes a path (with a trailing '/'), no URI; this FMU's Python code is under it */
    if (!resources || !*resources) {
        report(log, env, name, "no fmuResourcePath was given; this FMU needs its resources folder (its Python code)");
        return NULL;
    }
    struct stat st;
    errno = 0;
    if (stat(resources, &st) != 0 || !S_ISDIR(st.st_mode)) {
        report(log, env, name, "fmuResourcePath \"%s\" is not a folder (%s)%s", resources,
               errno ? strerror(errno) : "not a directory",
               strncasecmp(resources, "file:", 5) ? "" : "; FMI 3.0 takes the folder's path, not a file URI");
        return NULL;
    }
    if (iwm_python_ready(resources, msg, sizeof msg) != 0) {
        report(log, env, name, "%s", msg);
        return NULL;
    }
    if (iwm_backend_enter(WHAT, resolve, msg, sizeof msg) != 0) {
        report(log, env, name, "%s", msg);
        return NULL;
    }
    Instance *inst = calloc(1, sizeof *inst);
    if (!inst) {
        report(log, env, name, "out of memory");
        iwm_backend_leave();
        return NULL;
    }
    inst->env = env;
    inst->log = log;
    inst->update = update;
    inst->logging.on = logging == fmi3True;
    /* pythonfmu3 turns "%20" into a space and removes "file://": a path that has either, or that
       is not UTF-8, is handed over as the same folder by descriptor. */
    char by_fd[64];
    const char *given = iwm_backend_path(resources, by_fd, sizeof by_fd, &inst->fd);
    /* pythonfmu3 prints (and so clears) the exception of a slave module that does not import,
       then goes on with a NULL module: a crash. The import is tried here first. */
    if (iwm_python_import_slave(given, msg, sizeof msg) != 0) {
        report(log, env, name, "%s; to run it with another Python, set %s to that Python's executable", msg,
               IWM_PYTHON_ENV);
        if (inst->fd >= 0) close(inst->fd);
        free(inst);
        iwm_backend_leave();
        return NULL;
    }
    inst->inner = be.InstantiateCoSimulation(name, token, given, visible, fmi3True, event_mode_used,
                                             early_return_allowed, required, nrequired, inst, relay,
                                             update ? intermediate : NULL);
    if (!inst->inner) {
        report(log, env, name,
               "the FMU's Python code did not start (the message before says why); "
               "to run it with another Python, set %s to that Python's executable",
               IWM_PYTHON_ENV);
        if (inst->fd >= 0) close(inst->fd);
        free(inst);
        iwm_backend_leave();
        return NULL;
    }
    return inst;
}

void fmi3FreeInstance(fmi3Instance c) {
    Instance *inst = c;
    if (!inst) return;
    be.FreeInstance(inst->inner);
    if (inst->fd >= 0) close(inst->fd);
    iwm_logging_clear(&inst->logging);
    free(inst);
    iwm_backend_leave();
}

/* Our FMUs are for co-simulation only (pythonfmu3's model exchange would run a co-simulation
   slave, and its scheduled execution aborts the process). */
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    (void)token, (void)resources, (void)visible, (void)logging;
    report(log, env, name, "this FMU is for co-simulation only: instantiate it with fmi3InstantiateCoSimulation");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources,
                                               fmi3Boolean visible, fmi3Boolean logging, fmi3InstanceEnvironment env,
                                               fmi3LogMessageCallback log, fmi3ClockUpdateCallback clock_update,
                                               fmi3LockPreemptionCallback lock, fmi3UnlockPreemptionCallback unlock) {
    (void)token, (void)resources, (void)visible, (void)logging, (void)clock_update, (void)lock, (void)unlock;
    report(log, env, name, "this FMU is for co-simulation only: instantiate it with fmi3InstantiateCoSimulation");
    return NULL;
}

/* Everything else is forwarded; a NULL instance is an error, as the backend cannot log it. */
#define INNER(c) \
    if (!(c)) return fmi3Error; \
    fmi3Instance inner = ((Instance *)(c))->inner

/* Our slaves refuse a value, an unknown value reference or a foreign state by logging an error
   (a Python exception would reach pythonfmu3 as fmi3Fatal), and pythonfmu3 then returns fmi3OK.
   A call during which the instance logged an error returns fmi3Error instead. */
#define CHECKED(c, call)                                                     \
    do {                                                                     \
        unsigned long before_ = ((Instance *)(c))->errors;                   \
        fmi3Status status_ = (call);                                         \
        if (status_ <= fmi3Warning && ((Instance *)(c))->errors != before_) \
            status_ = fmi3Error;                                             \
        return status_;                                                      \
    } while (0)

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    INNER(c);
    Instance *inst = c;
    const char *why = iwm_logging_set(&inst->logging, on == fmi3True, n, categories);
    if (why) {
        char text[128];
        snprintf(text, sizeof text, "fmi3SetDebugLogging: %s", why);
        relay(inst, fmi3Error, "logStatusError", text);
        return fmi3Error;
    }
    return be.SetDebugLogging(inner, fmi3True, 0, NULL); /* the backend logs everything to relay() */
}

/* (pythonfmu3 passes none of the experiment to the slave: its start time is 0 whatever is given) */
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tol_defined, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stop_defined, fmi3Float64 stop) {
    INNER(c);
    return be.EnterInitializationMode(inner, tol_defined, tol, start, stop_defined, stop);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    INNER(c);
    CHECKED(c, be.ExitInitializationMode(inner)); /* (invalid parameters are refused here) */
}
fmi3Status fmi3Terminate(fmi3Instance c) {
    INNER(c);
    return be.Terminate(inner);
}
fmi3Status fmi3Reset(fmi3Instance c) {
    INNER(c);
    return be.Reset(inner);
}

/* Every variable is a scalar, so a get or set has one value per value reference (pythonfmu3
   would read past its list, or broadcast one value to several inputs). */
static int scalars(fmi3Instance c, const char *function, size_t nvr, size_t n) {
    if (n == nvr) return 1;
    char text[256];
    snprintf(text, sizeof text, "%s: %zu values for %zu value references; every variable of this FMU is a scalar",
             function, n, nvr);
    relay(c, fmi3Error, "logStatusError", text);
    return 0;
}

#define GET_SET(T, name)                                                                                   \
    fmi3Status fmi3Get##name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T v[], size_t n) {       \
        INNER(c);                                                                                          \
        if (!scalars(c, "fmi3Get" #name, nvr, n)) return fmi3Error;                                        \
        CHECKED(c, be.Get##name(inner, vr, nvr, v, n));                                                    \
    }                                                                                                      \
    fmi3Status fmi3Set##name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T v[], size_t n) { \
        INNER(c);                                                                                          \
        if (!scalars(c, "fmi3Set" #name, nvr, n)) return fmi3Error;                                        \
        CHECKED(c, be.Set##name(inner, vr, nvr, v, n));                                                    \
    }
GET_SET(fmi3Float64, Float64)
GET_SET(fmi3Int32, Int32)
GET_SET(fmi3Boolean, Boolean)

/* pythonfmu3 dereferences a NULL state argument (a crash) or passes a NULL state to Python
   (fmi3Fatal): a missing argument is an error here. */
static int given(fmi3Instance c, const char *function, const void *arg, const char *what) {
    if (arg) return 1;
    char text[256];
    snprintf(text, sizeof text, "%s: %s is NULL", function, what);
    relay(c, fmi3Error, "logStatusError", text);
    return 0;
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    INNER(c);
    if (!given(c, "fmi3GetFMUState", state, "the FMUState argument")) return fmi3Error;
    Instance *inst = c;
    unsigned long before = inst->errors;
    fmi3Status status = be.GetFMUState(inner, state);
    if (status <= fmi3Warning && inst->errors != before) { /* no state was captured: none is handed out */
        if (*state) be.FreeFMUState(inner, state);
        *state = NULL;
        status = fmi3Error;
    }
    return status;
}
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    INNER(c);
    if (!given(c, "fmi3SetFMUState", state, "the FMUState")) return fmi3Error;
    CHECKED(c, be.SetFMUState(inner, state));
}
/* FMI 3.0: a NULL state is ignored, and the freed state's pointer is set to NULL. */
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    INNER(c);
    if (!state || !*state) return fmi3OK;
    fmi3Status status = be.FreeFMUState(inner, state);
    *state = NULL;
    return status;
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    INNER(c);
    if (!given(c, "fmi3SerializedFMUStateSize", state, "the FMUState") ||
        !given(c, "fmi3SerializedFMUStateSize", size, "the size argument"))
        return fmi3Error;
    CHECKED(c, be.SerializedFMUStateSize(inner, state, size));
}
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    INNER(c);
    if (!given(c, "fmi3SerializeFMUState", state, "the FMUState") ||
        !given(c, "fmi3SerializeFMUState", bytes, "the byte buffer"))
        return fmi3Error;
    CHECKED(c, be.SerializeFMUState(inner, state, bytes, size));
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    INNER(c);
    if (!given(c, "fmi3DeserializeFMUState", bytes, "the byte buffer") ||
        !given(c, "fmi3DeserializeFMUState", state, "the FMUState argument"))
        return fmi3Error;
    CHECKED(c, be.DeserializeFMUState(inner, bytes, size, state));
}
/* pythonfmu3 sets a flag only when the slave's do_step/update_discrete_states returns an object
   with that attribute (a plain True sets none): the host would read back what it passed in. The
   flags are cleared here first, as FMI 3.0 wants them set; a NULL flag gets a local one. */
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_prior_state,
                      fmi3Boolean *event_handling_needed, fmi3Boolean *terminate, fmi3Boolean *early_return,
                      fmi3Float64 *last_successful_time) {
    INNER(c);
    fmi3Boolean flags[3];
    fmi3Float64 last;
    if (!event_handling_needed) event_handling_needed = &flags[0];
    if (!terminate) terminate = &flags[1];
    if (!early_return) early_return = &flags[2];
    if (!last_successful_time) last_successful_time = &last;
    *event_handling_needed = *terminate = *early_return = fmi3False;
    *last_successful_time = t; /* (what a failed step leaves: no progress) */
    return be.DoStep(inner, t, h, no_prior_state, event_handling_needed, terminate, early_return,
                     last_successful_time);
}
/* Answered here: what the FMU does not declare or have (see BACKEND above), an error with a
   message. */
static fmi3Status unsupported(fmi3Instance c, const char *function) {
    if (!c) return fmi3Error;
    char text[256];
    snprintf(text, sizeof text,
             "%s is not supported by this FMU (co-simulation without event mode, clocks or derivatives; "
             "Float64, Int32 and Boolean variables)",
             function);
    relay(c, fmi3Error, "logStatusError", text);
    return fmi3Error;
}

#define UNSUPPORTED_GET_SET(T, name)                                                                       \
    fmi3Status fmi3Get##name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T v[], size_t n) {       \
        (void)vr, (void)nvr, (void)v, (void)n;                                                             \
        return unsupported(c, "fmi3Get" #name);                                                            \
    }                                                                                                      \
    fmi3Status fmi3Set##name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T v[], size_t n) { \
        (void)vr, (void)nvr, (void)v, (void)n;                                                             \
        return unsupported(c, "fmi3Set" #name);                                                            \
    }
UNSUPPORTED_GET_SET(fmi3Float32, Float32)
UNSUPPORTED_GET_SET(fmi3Int64, Int64)
UNSUPPORTED_GET_SET(fmi3UInt64, UInt64)
UNSUPPORTED_GET_SET(fmi3String, String)
UNSUPPORTED_GET_SET(fmi3Int8, Int8)
UNSUPPORTED_GET_SET(fmi3UInt8, UInt8)
UNSUPPORTED_GET_SET(fmi3Int16, Int16)
UNSUPPORTED_GET_SET(fmi3UInt16, UInt16)
UNSUPPORTED_GET_SET(fmi3UInt32, UInt32)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                         fmi3Binary v[], size_t n) {
    (void)vr, (void)nvr, (void)sizes, (void)v, (void)n;
    return unsupported(c, "fmi3GetBinary");
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                         const fmi3Binary v[], size_t n) {
    (void)vr, (void)nvr, (void)sizes, (void)v, (void)n;
    return unsupported(c, "fmi3SetBinary");
}
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock v[]) {
    (void)vr, (void)nvr, (void)v;
    return unsupported(c, "fmi3GetClock");
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock v[]) {
    (void)vr, (void)nvr, (void)v;
    return unsupported(c, "fmi3SetClock");
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n) {
    (void)vr, (void)n;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t dependent_indices[],
                                       fmi3ValueReference independents[], size_t independent_indices[],
                                       fmi3DependencyKind kinds[], size_t n) {
    (void)dependent, (void)dependent_indices, (void)independents, (void)independent_indices, (void)kinds, (void)n;
    return unsupported(c, "fmi3GetVariableDependencies");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nunknowns,
                                    const fmi3ValueReference knowns[], size_t nknowns, const fmi3Float64 seed[],
                                    size_t nseed, fmi3Float64 sensitivity[], size_t nsensitivity) {
    (void)unknowns, (void)nunknowns, (void)knowns, (void)nknowns, (void)seed, (void)nseed, (void)sensitivity,
        (void)nsensitivity;
    return unsupported(c, "fmi3GetAdjointDerivative");
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return unsupported(c, "fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return unsupported(c, "fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr, (void)nvr, (void)intervals;
    return unsupported(c, "fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return unsupported(c, "fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return unsupported(c, "fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return unsupported(c, "fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { return unsupported(c, "fmi3EvaluateDiscreteStates"); }
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 time) {
    (void)clock, (void)time;
    return unsupported(c, "fmi3ActivateModelPartition");
}

#define UNSUPPORTED0(name) \
    fmi3Status fmi3##name(fmi3Instance c) { return unsupported(c, "fmi3" #name); }
UNSUPPORTED0(EnterEventMode)
UNSUPPORTED0(EnterConfigurationMode)
UNSUPPORTED0(ExitConfigurationMode)
UNSUPPORTED0(EnterContinuousTimeMode)
UNSUPPORTED0(EnterStepMode)

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nunknowns,
                                        const fmi3ValueReference knowns[], size_t nknowns, const fmi3Float64 seed[],
                                        size_t nseed, fmi3Float64 sensitivity[], size_t nsensitivity) {
    (void)unknowns, (void)nunknowns, (void)knowns, (void)nknowns, (void)seed, (void)nseed, (void)sensitivity,
        (void)nsensitivity;
    return unsupported(c, "fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t n) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)n;
    return unsupported(c, "fmi3GetOutputDerivatives");
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *need_update, fmi3Boolean *terminate,
                                    fmi3Boolean *nominals_changed, fmi3Boolean *values_changed,
                                    fmi3Boolean *next_time_defined, fmi3Float64 *next_time) {
    (void)need_update, (void)terminate, (void)nominals_changed, (void)values_changed, (void)next_time_defined,
        (void)next_time;
    return unsupported(c, "fmi3UpdateDiscreteStates");
}

/* Model exchange's functions (a co-simulation instance has no continuous states) */
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean no_prior_state, fmi3Boolean *enter_event_mode,
                                       fmi3Boolean *terminate) {
    (void)no_prior_state, (void)enter_event_mode, (void)terminate;
    return unsupported(c, "fmi3CompletedIntegratorStep");
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    (void)time;
    return unsupported(c, "fmi3SetTime");
}
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) {
    (void)x, (void)n;
    return unsupported(c, "fmi3SetContinuousStates");
}
#define UNSUPPORTED_ARRAY(name)                                       \
    fmi3Status fmi3##name(fmi3Instance c, fmi3Float64 v[], size_t n) { \
        (void)v, (void)n;                                             \
        return unsupported(c, "fmi3" #name);                          \
    }
UNSUPPORTED_ARRAY(GetContinuousStateDerivatives)
UNSUPPORTED_ARRAY(GetEventIndicators)
UNSUPPORTED_ARRAY(GetContinuousStates)
UNSUPPORTED_ARRAY(GetNominalsOfContinuousStates)
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    (void)n;
    return unsupported(c, "fmi3GetNumberOfEventIndicators");
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    (void)n;
    return unsupported(c, "fmi3GetNumberOfContinuousStates");
}
