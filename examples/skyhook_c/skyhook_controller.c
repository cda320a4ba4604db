/* A skyhook active-suspension controller for iwm-cosim's controller slot, as an FMI 2.0
   co-simulation FMU written in plain C99: the law, variables and step semantics of the Python
   example examples/skyhook/skyhook_controller.py, variable for variable (same names, value
   references, causality, variability, start values and descriptions; see modelDescription.xml).

       v_b   = vzc - x_i * pitch_rate + y_i * roll_rate     (x_i ahead of, y_i left of the CG)
       f_act = clip(-c_sky * v_b, -u_max, u_max)            (positive pushes the body up)

   The forces are computed in fmi2DoStep from the inputs of that communication point and held
   over the step (no direct feedthrough; 0 until the first step). Only vzc, pitch_rate and
   roll_rate are read: the other inputs are there so that the FMU fits the slot's connections.

   Built by examples/skyhook_c/build.py against the FMI 2.0 headers that ship with fmpy. Every
   error path returns an FMI status and says why through the logger. */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_GUID "{182a914f-6a4b-4d29-83ac-9af56de11152}" /* = guid in modelDescription.xml */

/* Value references, in the order of modelDescription.xml (and of the Python example) */
enum {
    C_SKY, U_MAX, A, B, TRACK_FRONT, TRACK_REAR,    /* parameters, fixed */
    ZC, VZC, PITCH, PITCH_RATE, ROLL, ROLL_RATE,     /* inputs: body ...  */
    AX, AY,
    FIRST_CORNER_INPUT,                              /* zs, vzs, zr, vzr, zg, f_uef x fl fr rl rr */
    F_ACT = FIRST_CORNER_INPUT + 6 * 4,              /* outputs f_act_fl, _fr, _rl, _rr */
    N_VARS = F_ACT + 4
};

static const fmi2Real START[F_ACT] = {1500.0, 2000.0, 0.795, 0.975, 1.33, 1.33}; /* inputs 0 */

typedef enum { INSTANTIATED, INITIALIZATION, STEP_COMPLETE, TERMINATED } Mode;
static const char *const MODE_NAME[] = {"instantiated", "initialization mode", "step complete",
                                        "terminated"};

/* Everything an FMU state holds */
typedef struct {
    unsigned magic;
    Mode mode;
    fmi2Real time;
    fmi2Real v[N_VARS];
} Data;
#define MAGIC 0x536b7943u /* "SkyC" */

typedef struct {
    Data d;
    fmi2CallbackFunctions cb;
    const char *name; /* points to name_storage, or to the caller's string before allocation */
    char name_storage[];
} Instance;

#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static fmi2Status fail(const Instance *inst, const char *format, ...) {
    char message[512];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    if (inst->cb.logger != NULL)
        inst->cb.logger(inst->cb.componentEnvironment, inst->name, fmi2Error, "logStatusError", "%s",
                        message);
    return fmi2Error;
}

/* NULL instance: nothing to log through */
#define CHECK_INSTANCE(c) \
    if ((c) == NULL) return fmi2Error; \
    Instance *inst = (Instance *)(c)

static fmi2Status check_mode(const Instance *inst, const char *function, unsigned allowed) {
    if (allowed & (1u << inst->d.mode)) return fmi2OK;
    return fail(inst, "%s: not allowed when the instance is %s", function, MODE_NAME[inst->d.mode]);
}
#define ONLY(m) (1u << (m))
#define INITIALIZED (ONLY(INITIALIZATION) | ONLY(STEP_COMPLETE) | ONLY(TERMINATED))

static void reset_values(Instance *inst) {
    memset(&inst->d, 0, sizeof inst->d);
    inst->d.magic = MAGIC;
    inst->d.mode = INSTANTIATED;
    memcpy(inst->d.v, START, sizeof START);
}

/* -- the law ------------------------------------------------------------------------------- */
static void skyhook(fmi2Real v[N_VARS]) {
    const fmi2Real half_f = 0.5 * v[TRACK_FRONT], half_r = 0.5 * v[TRACK_REAR];
    const fmi2Real x[4] = {v[A], v[A], -v[B], -v[B]};
    const fmi2Real y[4] = {half_f, -half_f, half_r, -half_r};
    for (int i = 0; i < 4; i++) {
        const fmi2Real v_body = v[VZC] - x[i] * v[PITCH_RATE] + y[i] * v[ROLL_RATE];
        const fmi2Real force = -v[C_SKY] * v_body;
        /* max(-u_max, min(u_max, force)) with Python's semantics (first argument kept unless the
           second is strictly smaller/greater), so that even NaN goes the same way */
        const fmi2Real upper = force < v[U_MAX] ? force : v[U_MAX];
        v[F_ACT + i] = upper > -v[U_MAX] ? upper : -v[U_MAX];
    }
}

/* -- life cycle ---------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation, (void)visible, (void)loggingOn; /* no resources, no debug messages */
    if (functions == NULL) return NULL;
    const Instance bare = {.cb = *functions, .name = instanceName ? instanceName : "?"};
    if (instanceName == NULL || instanceName[0] == '\0') {
        fail(&bare, "fmi2Instantiate: no instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        fail(&bare, "fmi2Instantiate: this FMU supports co-simulation only (fmuType %d)", (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        fail(&bare, "fmi2Instantiate: GUID %s does not match this binary's %s",
             fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    if (functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        fail(&bare, "fmi2Instantiate: the allocateMemory and freeMemory callbacks are required");
        return NULL;
    }
    const size_t length = strlen(instanceName) + 1;
    Instance *inst = functions->allocateMemory(1, sizeof *inst + length);
    if (inst == NULL) {
        fail(&bare, "fmi2Instantiate: out of memory");
        return NULL;
    }
    inst->cb = *functions;
    inst->name = memcpy(inst->name_storage, instanceName, length);
    reset_values(inst);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c != NULL) ((Instance *)c)->cb.freeMemory(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    CHECK_INSTANCE(c);
    (void)loggingOn; /* errors are always logged; there are no other messages */
    if (nCategories > 0 && categories == NULL)
        return fail(inst, "fmi2SetDebugLogging: %zu categories but no array", nCategories);
    for (size_t i = 0; i < nCategories; i++)
        if (categories[i] == NULL || strcmp(categories[i], "logStatusError") != 0)
            return fail(inst, "fmi2SetDebugLogging: unknown log category %s (there is logStatusError)",
                        categories[i] ? categories[i] : "(null)");
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    CHECK_INSTANCE(c);
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (check_mode(inst, "fmi2SetupExperiment", ONLY(INSTANTIATED)) != fmi2OK) return fmi2Error;
    inst->d.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK_INSTANCE(c);
    if (check_mode(inst, "fmi2EnterInitializationMode", ONLY(INSTANTIATED)) != fmi2OK) return fmi2Error;
    inst->d.mode = INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK_INSTANCE(c);
    if (check_mode(inst, "fmi2ExitInitializationMode", ONLY(INITIALIZATION)) != fmi2OK) return fmi2Error;
    inst->d.mode = STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK_INSTANCE(c);
    if (check_mode(inst, "fmi2Terminate", ONLY(STEP_COMPLETE)) != fmi2OK) return fmi2Error;
    inst->d.mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK_INSTANCE(c);
    reset_values(inst);
    return fmi2OK;
}

/* -- values ------------------------------------------------------------------------------- */
static fmi2Status check_array(const Instance *inst, const char *function, const void *vr, size_t nvr,
                              const void *value) {
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fail(inst, "%s: %zu value references but a NULL array", function, nvr);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK_INSTANCE(c);
    if (check_mode(inst, "fmi2GetReal", INITIALIZED) != fmi2OK ||
        check_array(inst, "fmi2GetReal", vr, nvr, value) != fmi2OK)
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS)
            return fail(inst, "fmi2GetReal: no Real variable with value reference %u (there are 0 to %d)",
                        (unsigned)vr[i], N_VARS - 1);
        value[i] = inst->d.v[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    CHECK_INSTANCE(c);
    if (check_mode(inst, "fmi2SetReal", ONLY(INSTANTIATED) | ONLY(INITIALIZATION) | ONLY(STEP_COMPLETE)) !=
            fmi2OK ||
        check_array(inst, "fmi2SetReal", vr, nvr, value) != fmi2OK)
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) { /* all checked before any is set */
        if (vr[i] >= N_VARS)
            return fail(inst, "fmi2SetReal: no Real variable with value reference %u (there are 0 to %d)",
                        (unsigned)vr[i], N_VARS - 1);
        if (vr[i] >= F_ACT)
            return fail(inst, "fmi2SetReal: value reference %u is an output, which cannot be set",
                        (unsigned)vr[i]);
        if (vr[i] < ZC && inst->d.mode == STEP_COMPLETE)
            return fail(inst,
                        "fmi2SetReal: value reference %u is a fixed parameter, which cannot be set "
                        "after fmi2ExitInitializationMode",
                        (unsigned)vr[i]);
    }
    for (size_t i = 0; i < nvr; i++) inst->d.v[vr[i]] = value[i];
    return fmi2OK;
}

/* This FMU has no Integer, Boolean or String variables: any value reference is unknown. */
#define NO_VARIABLES(function, kind, type)                                                       \
    fmi2Status function(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, type value[]) { \
        CHECK_INSTANCE(c);                                                                       \
        if (check_array(inst, #function, vr, nvr, value) != fmi2OK) return fmi2Error;            \
        if (nvr == 0) return fmi2OK;                                                             \
        return fail(inst, "%s: no %s variable with value reference %u (this FMU has Reals only)", \
                    #function, kind, (unsigned)vr[0]);                                           \
    }
NO_VARIABLES(fmi2GetInteger, "Integer", fmi2Integer)
NO_VARIABLES(fmi2GetBoolean, "Boolean", fmi2Boolean)
NO_VARIABLES(fmi2GetString, "String", fmi2String)
NO_VARIABLES(fmi2SetInteger, "Integer", const fmi2Integer)
NO_VARIABLES(fmi2SetBoolean, "Boolean", const fmi2Boolean)
NO_VARIABLES(fmi2SetString, "String", const fmi2String)

/* -- stepping ----------------------------------------------------------------------------- */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    CHECK_INSTANCE(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (check_mode(inst, "fmi2DoStep", ONLY(STEP_COMPLETE)) != fmi2OK) return fmi2Error;
    if (!(communicationStepSize > 0.0))
        return fail(inst, "fmi2DoStep: communication step size %g at t=%g is not positive",
                    communicationStepSize, currentCommunicationPoint);
    skyhook(inst->d.v);
    inst->d.time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK_INSTANCE(c);
    if (s != fmi2LastSuccessfulTime || value == NULL)
        return fail(inst, "fmi2GetRealStatus: only fmi2LastSuccessfulTime, into a non-NULL pointer");
    *value = inst->d.time;
    return fmi2OK;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK_INSTANCE(c);
    if (s != fmi2Terminated || value == NULL)
        return fail(inst, "fmi2GetBooleanStatus: only fmi2Terminated, into a non-NULL pointer");
    *value = fmi2False; /* the slave never asks to end the simulation */
    return fmi2OK;
}

/* Unsupported (modelDescription.xml says so): each returns fmi2Error and says why */
static fmi2Status unsupported(fmi2Component c, const char *function, const char *why) {
    CHECK_INSTANCE(c);
    return fail(inst, "%s: not supported (%s)", function, why);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative=false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs=false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder=0");
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStatus", "fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetIntegerStatus", "there is no Integer status");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStringStatus", "fmi2DoStep never returns fmi2Pending");
}

/* -- FMU state: a copy of Data --------------------------------------------------------------- */
static fmi2Status check_state(const Instance *inst, const char *function, const Data *s) {
    if (s == NULL) return fail(inst, "%s: no FMU state (NULL)", function);
    if (s->magic != MAGIC || (unsigned)s->mode > TERMINATED)
        return fail(inst, "%s: not an FMU state of this FMU", function);
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_INSTANCE(c);
    if (FMUstate == NULL) return fail(inst, "fmi2GetFMUstate: NULL pointer for the state");
    if (*FMUstate == NULL) {
        *FMUstate = inst->cb.allocateMemory(1, sizeof(Data));
        if (*FMUstate == NULL) return fail(inst, "fmi2GetFMUstate: out of memory");
    } else if (check_state(inst, "fmi2GetFMUstate", *FMUstate) != fmi2OK) {
        return fmi2Error;
    }
    memcpy(*FMUstate, &inst->d, sizeof(Data));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK_INSTANCE(c);
    if (check_state(inst, "fmi2SetFMUstate", FMUstate) != fmi2OK) return fmi2Error;
    memcpy(&inst->d, FMUstate, sizeof(Data));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_INSTANCE(c);
    if (FMUstate == NULL) return fail(inst, "fmi2FreeFMUstate: NULL pointer for the state");
    if (*FMUstate != NULL) inst->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    CHECK_INSTANCE(c);
    if (check_state(inst, "fmi2SerializedFMUstateSize", FMUstate) != fmi2OK) return fmi2Error;
    if (size == NULL) return fail(inst, "fmi2SerializedFMUstateSize: NULL pointer for the size");
    *size = sizeof(Data);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    CHECK_INSTANCE(c);
    if (check_state(inst, "fmi2SerializeFMUstate", FMUstate) != fmi2OK) return fmi2Error;
    if (serializedState == NULL || size < sizeof(Data))
        return fail(inst, "fmi2SerializeFMUstate: a buffer of %zu bytes is needed, got %zu", sizeof(Data),
                    serializedState == NULL ? (size_t)0 : size);
    memcpy(serializedState, FMUstate, sizeof(Data));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    CHECK_INSTANCE(c);
    Data data;
    if (serializedState == NULL || size != sizeof data || FMUstate == NULL)
        return fail(inst, "fmi2DeSerializeFMUstate: expected %zu bytes and a pointer for the state, got %zu",
                    sizeof data, serializedState == NULL ? (size_t)0 : size);
    memcpy(&data, serializedState, sizeof data);
    if (check_state(inst, "fmi2DeSerializeFMUstate", &data) != fmi2OK ||
        (*FMUstate != NULL && check_state(inst, "fmi2DeSerializeFMUstate", *FMUstate) != fmi2OK))
        return fmi2Error;
    if (*FMUstate == NULL) *FMUstate = inst->cb.allocateMemory(1, sizeof data);
    if (*FMUstate == NULL) return fail(inst, "fmi2DeSerializeFMUstate: out of memory");
    memcpy(*FMUstate, &data, sizeof data);
    return fmi2OK;
}
