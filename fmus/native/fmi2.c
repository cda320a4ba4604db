/* The FMI 2.0 co-simulation functions: each FMU's binaries/linux64/<id>.so. Instantiation
   decodes the resource URI and makes sure of a Python, then loads pythonfmu's binary (the
   libpythonfmu-export.so next to this file) and forwards every call to it. */
#define _GNU_SOURCE
#include "native.h"

#include <dlfcn.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define WHAT "pythonfmu's binary"

#define BACKEND(X) \
    X(GetTypesPlatform) X(GetVersion) X(SetDebugLogging) X(Instantiate) X(FreeInstance) \
    X(SetupExperiment) X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate) X(Reset) \
    X(GetReal) X(GetInteger) X(GetBoolean) X(GetString) X(SetReal) X(SetInteger) X(SetBoolean) \
    X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate) X(SerializedFMUstateSize) \
    X(SerializeFMUstate) X(DeSerializeFMUstate) X(GetDirectionalDerivative) \
    X(SetRealInputDerivatives) X(GetRealOutputDerivatives) X(DoStep) X(CancelStep) X(GetStatus) \
    X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)

#define FIELD(name) fmi2##name##TYPE *name;
typedef struct {
    BACKEND(FIELD)
} Backend;
static Backend be;

typedef struct {
    fmi2Component inner;
    int fd; /* the resources folder held open when the backend is given /proc/self/fd/N */
    fmi2CallbackFunctions host, relay; /* the host's callbacks; the backend's, logging via relay() */
    IwmLogging logging;                /* what the host asked for */
} Instance;

static void report(const fmi2CallbackFunctions *cb, fmi2String name, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static void report(const fmi2CallbackFunctions *cb, fmi2String name, const char *fmt, ...) {
    char msg[4096];
    va_list args;
    va_start(args, fmt);
    vsnprintf(msg, sizeof msg, fmt, args);
    va_end(args);
    if (cb && cb->logger)
        cb->logger(cb->componentEnvironment, name ? name : "", fmi2Error, "logStatusError", "%s", msg);
    else
        fprintf(stderr, "%s: %s\n", name ? name : "fmi2Instantiate", msg);
}

/* pythonfmu's binary drops every message, errors too, while debug logging is off (or outside
   the categories set), so a host that did not ask for logging would never learn why a call
   failed. The backend therefore always logs everything, to this relay, which passes on warnings
   and errors always and the rest as the host asked. pythonfmu passes the finished text as the
   format (no arguments), so it is forwarded as data, never formatted: a '%' in a Python
   exception or an instance name stays a '%'. */
static void relay(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                  fmi2String text, ...) {
    Instance *inst = env;
    if (!inst->host.logger || !iwm_logging_wanted(&inst->logging, status, category)) return;
    inst->host.logger(inst->host.componentEnvironment, name ? name : "", status, category ? category : "", "%s",
                      text ? text : "");
}

/* pythonfmu's binary (backend.c loads it from this binary's own folder); NULL once it has every
   function, else the first one it lacks. */
static const char *resolve(void *lib) {
    Backend loaded = {0};
    const char *missing = NULL;
#define LOAD(name) \
    if (!(loaded.name = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name))) missing = "fmi2" #name;
    BACKEND(LOAD)
    if (!missing) be = loaded; /* only a complete backend is ever used */
    return missing;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    char msg[3072];
    const char *why = NULL;
    char *path = iwm_uri_to_path(location, &why);
    if (!path) {
        report(cb, name, "fmuResourceLocation \"%s\" names no local folder: %s", location ? location : "(null)",
               why);
        return NULL;
    }
    struct stat st;
    errno = 0;
    if (stat(path, &st) != 0 || !S_ISDIR(st.st_mode)) {
        report(cb, name, "fmuResourceLocation \"%s\": %s is not a folder (%s)", location, path,
               errno ? strerror(errno) : "not a directory");
        free(path);
        return NULL;
    }
    if (iwm_python_ready(path, msg, sizeof msg) != 0) {
        report(cb, name, "%s", msg);
        free(path);
        return NULL;
    }
    if (iwm_backend_enter(WHAT, resolve, msg, sizeof msg) != 0) {
        report(cb, name, "%s", msg);
        free(path);
        return NULL;
    }
    Instance *inst = calloc(1, sizeof *inst);
    if (!inst) {
        report(cb, name, "out of memory");
        free(path);
        iwm_backend_leave();
        return NULL;
    }
    /* pythonfmu reads the location as "file://" + path with only %20 decoded, so it gets the
       decoded path, or, for a path that it would misread, the same folder by descriptor. */
    char by_fd[64];
    if (cb) inst->host = *cb;
    inst->relay = inst->host;
    inst->relay.logger = relay;
    inst->relay.componentEnvironment = inst;
    inst->logging.on = logging == fmi2True;
    const char *given = iwm_backend_path(path, by_fd, sizeof by_fd, &inst->fd);
    inst->inner = be.Instantiate(name, type, guid, given, &inst->relay, visible, fmi2True);
    free(path);
    if (!inst->inner) {
        report(cb, name,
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

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = c;
    if (!inst) return;
    be.FreeInstance(inst->inner);
    if (inst->fd >= 0) close(inst->fd);
    iwm_logging_clear(&inst->logging);
    free(inst);
    iwm_backend_leave();
}

/* Everything else is forwarded; a NULL instance is an error, as the backend cannot log it. */
#define INNER(c) \
    if (!(c)) return fmi2Error; \
    fmi2Component inner = ((Instance *)(c))->inner

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    INNER(c);
    Instance *inst = c;
    const char *why = iwm_logging_set(&inst->logging, on == fmi2True, n, categories);
    if (why) {
        char text[128];
        snprintf(text, sizeof text, "fmi2SetDebugLogging: %s", why);
        relay(inst, "", fmi2Error, "logStatusError", text);
        return fmi2Error;
    }
    return be.SetDebugLogging(inner, fmi2True, 0, NULL); /* the backend logs everything to relay() */
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_defined, fmi2Real stop) {
    INNER(c);
    return be.SetupExperiment(inner, tol_defined, tol, start, stop_defined, stop);
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    INNER(c);
    return be.EnterInitializationMode(inner);
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    INNER(c);
    return be.ExitInitializationMode(inner);
}
fmi2Status fmi2Terminate(fmi2Component c) {
    INNER(c);
    return be.Terminate(inner);
}
fmi2Status fmi2Reset(fmi2Component c) {
    INNER(c);
    return be.Reset(inner);
}

#define GET_SET(T, name)                                                                      \
    fmi2Status fmi2Get##name(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) { \
        INNER(c);                                                                             \
        return be.Get##name(inner, vr, n, v);                                                 \
    }                                                                                         \
    fmi2Status fmi2Set##name(fmi2Component c, const fmi2ValueReference vr[], size_t n, const T v[]) { \
        INNER(c);                                                                             \
        return be.Set##name(inner, vr, n, v);                                                 \
    }
GET_SET(fmi2Real, Real)
GET_SET(fmi2Integer, Integer)
GET_SET(fmi2Boolean, Boolean)
GET_SET(fmi2String, String)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    INNER(c);
    return be.GetFMUstate(inner, state);
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    INNER(c);
    return be.SetFMUstate(inner, state);
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    INNER(c);
    return be.FreeFMUstate(inner, state);
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    INNER(c);
    return be.SerializedFMUstateSize(inner, state, size);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    INNER(c);
    return be.SerializeFMUstate(inner, state, bytes, size);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    INNER(c);
    return be.DeSerializeFMUstate(inner, bytes, size, state);
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t nu,
                                        const fmi2ValueReference known[], size_t nk, const fmi2Real dv_known[],
                                        fmi2Real dv_unknown[]) {
    INNER(c);
    return be.GetDirectionalDerivative(inner, unknown, nu, known, nk, dv_known, dv_unknown);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    INNER(c);
    return be.SetRealInputDerivatives(inner, vr, n, order, value);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    INNER(c);
    return be.GetRealOutputDerivatives(inner, vr, n, order, value);
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior_state) {
    INNER(c);
    return be.DoStep(inner, t, h, no_prior_state);
}
fmi2Status fmi2CancelStep(fmi2Component c) {
    INNER(c);
    return be.CancelStep(inner);
}

#define STATUS(T, name)                                                         \
    fmi2Status fmi2Get##name##Status(fmi2Component c, const fmi2StatusKind s, T *v) { \
        INNER(c);                                                               \
        return be.Get##name##Status(inner, s, v);                               \
    }
STATUS(fmi2Status, )
STATUS(fmi2Real, Real)
STATUS(fmi2Integer, Integer)
STATUS(fmi2Boolean, Boolean)
STATUS(fmi2String, String)
