/* CToy: one small co-simulation model in C, exported as FMI 1.0, 2.0 or 3.0 (-DFMI_VERSION=1, 2, 3).
 *
 * x' = u + v from x(t0) = x0 (exact for inputs held over a step), y = k x, j = i + 1, c = not b.
 * Outputs are computed when initialisation ends and after each step. From the step that ends at
 * or after t_end the FMU ends the simulation: FMI 2.0 fmi2Discard with fmi2Terminated (the step
 * completed: fmi2LastSuccessfulTime is its end), FMI 3.0 terminateSimulation; FMI 1.0 has no
 * such thing and goes on; t_end is tunable in FMI 2.0 and 3.0. Like some exporters (a 20-sim FMU
 * seen in issue 14), the FMI 2.0 build resets k to 0 in fmi2SetupExperiment: a value set before
 * that call is lost. An FMU ending the process: if the environment variable CTOY_EXIT is
 * "VERSION:TIME", the build of that FMI version calls exit(VERSION) in the step starting at or after TIME.
 * FMI 3.0 declares j as Int64 and adds yf = y as Float32, so that the master's staging arrays
 * are exercised, and the independent variable time that FMI 3.0 requires; FMI 1.0's Boolean is a char.
 *
 * The types are written out (double, int, char, bool) instead of taking FMI's headers: only the
 * ABI matters, and these are the types the headers name. Every function fmpy looks up is
 * exported; those the toy does not support return an error status.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if FMI_VERSION == 1
#define F(name) CToy1_fmi##name
#elif FMI_VERSION == 2
#define F(name) fmi2##name
#else
#define F(name) fmi3##name
#endif
#define EXPORT __attribute__((visibility("default")))

enum { OK = 0, DISCARD = 2, ERROR = 3 };
enum { VR_U, VR_V, VR_K, VR_X0, VR_X, VR_Y, VR_T_END, VR_I, VR_J, VR_B, VR_C, VR_YF, VR_TIME };

typedef struct {
    double time, u, v, k, x0, x, y, t_end;
    int i, j, b, c;
    int terminated;
} Toy;

static void outputs(Toy* toy) {
    toy->y = toy->k * toy->x;
    toy->j = toy->i + 1;
    toy->c = !toy->b;
}

static Toy* create(void) {
    Toy* toy = calloc(1, sizeof(Toy));
    if (toy != NULL) {
        toy->k = 1.0;
        toy->t_end = 1e300;
    }
    return toy;
}

static void finish_initialization(Toy* toy) {
    toy->x = toy->x0;
    outputs(toy);
}

static int step(Toy* toy, double t, double h) {
    const char* exit_at = getenv("CTOY_EXIT");
    if (exit_at != NULL && atoi(exit_at) == FMI_VERSION && strchr(exit_at, ':') != NULL &&
        t >= atof(strchr(exit_at, ':') + 1) - 1e-12)
        exit(FMI_VERSION);
    toy->x += h * (toy->u + toy->v);
    toy->time = t + h;
    outputs(toy);
    toy->terminated = toy->time >= toy->t_end - 1e-12;
    return toy->terminated;
}

static double* real_slot(Toy* toy, unsigned int vr) {
    switch (vr) {
        case VR_U: return &toy->u;
        case VR_V: return &toy->v;
        case VR_K: return &toy->k;
        case VR_X0: return &toy->x0;
        case VR_X: return &toy->x;
        case VR_Y: return &toy->y;
        case VR_T_END: return &toy->t_end;
        case VR_TIME: return &toy->time;
        default: return NULL;
    }
}

static int* int_slot(Toy* toy, unsigned int vr) {
    switch (vr) {
        case VR_I: return &toy->i;
        case VR_J: return &toy->j;
        case VR_B: return &toy->b;
        case VR_C: return &toy->c;
        default: return NULL;
    }
}

static int get_reals(Toy* toy, const unsigned int vr[], size_t n, double value[]) {
    for (size_t k = 0; k < n; k++) {
        double* slot = real_slot(toy, vr[k]);
        if (slot == NULL) return ERROR;
        value[k] = *slot;
    }
    return OK;
}

static int set_reals(Toy* toy, const unsigned int vr[], size_t n, const double value[]) {
    for (size_t k = 0; k < n; k++) {
        double* slot = real_slot(toy, vr[k]);
        if (slot == NULL || vr[k] == VR_X || vr[k] == VR_Y || vr[k] == VR_TIME) return ERROR;
        *slot = value[k];
    }
    return OK;
}

/* Integers and Booleans of every width go through these two with a converter per type. */
#define GET_INTS(type)                                                          \
    for (size_t k = 0; k < n; k++) {                                            \
        int* slot = int_slot((Toy*)c, vr[k]);                                   \
        if (slot == NULL) return ERROR;                                         \
        value[k] = (type)*slot;                                                 \
    }                                                                           \
    return OK;
#define SET_INTS()                                                              \
    for (size_t k = 0; k < n; k++) {                                            \
        int* slot = int_slot((Toy*)c, vr[k]);                                   \
        if (slot == NULL || vr[k] == VR_J || vr[k] == VR_C) return ERROR;       \
        *slot = (int)value[k];                                                  \
    }                                                                           \
    return OK;

/* The getters and setters FMI 1.0 and 2.0 share; `boolean` is their Boolean's C type. */
#define SCALAR_IO(boolean)                                                                       \
    EXPORT int F(GetReal)(void* c, const unsigned int vr[], size_t n, double value[]) {          \
        return get_reals(c, vr, n, value);                                                       \
    }                                                                                            \
    EXPORT int F(SetReal)(void* c, const unsigned int vr[], size_t n, const double value[]) {    \
        return set_reals(c, vr, n, value);                                                       \
    }                                                                                            \
    EXPORT int F(GetInteger)(void* c, const unsigned int vr[], size_t n, int value[]) {          \
        GET_INTS(int)                                                                            \
    }                                                                                            \
    EXPORT int F(SetInteger)(void* c, const unsigned int vr[], size_t n, const int value[]) {    \
        SET_INTS()                                                                               \
    }                                                                                            \
    EXPORT int F(GetBoolean)(void* c, const unsigned int vr[], size_t n, boolean value[]) {      \
        GET_INTS(boolean)                                                                        \
    }                                                                                            \
    EXPORT int F(SetBoolean)(void* c, const unsigned int vr[], size_t n, const boolean value[]) { \
        SET_INTS()                                                                               \
    }

#define STUB(name) \
    EXPORT int F(name)(void) { return ERROR; }

#if FMI_VERSION == 1
/* ---------------------------------------------------------------- FMI 1.0 co-simulation */
typedef struct {
    void* logger;
    void* allocate;
    void* free;
    void* step_finished;
} Callbacks1;

EXPORT const char* F(GetTypesPlatform)(void) { return "standard32"; }
EXPORT const char* F(GetVersion)(void) { return "1.0"; }
EXPORT int F(SetDebugLogging)(void* c, char on) { return OK; }
EXPORT void* F(InstantiateSlave)(const char* name, const char* guid, const char* location, const char* mime,
                                double timeout, char visible, char interactive, Callbacks1 functions,
                                char logging) {
    return create();
}
EXPORT int F(InitializeSlave)(void* c, double start, char stop_defined, double stop) {
    ((Toy*)c)->time = start;
    finish_initialization(c);
    return OK;
}
EXPORT int F(TerminateSlave)(void* c) { return OK; }
EXPORT int F(ResetSlave)(void* c) { return ERROR; }
EXPORT void F(FreeSlaveInstance)(void* c) { free(c); }
SCALAR_IO(char)
EXPORT int F(DoStep)(void* c, double t, double h, char new_step) {
    step(c, t, h);
    return OK;
}
STUB(GetString)
STUB(SetString)
STUB(SetRealInputDerivatives)
STUB(GetRealOutputDerivatives)
STUB(CancelStep)
STUB(GetStatus)
STUB(GetRealStatus)
STUB(GetIntegerStatus)
STUB(GetBooleanStatus)
STUB(GetStringStatus)

#elif FMI_VERSION == 2
/* ---------------------------------------------------------------- FMI 2.0 co-simulation */
EXPORT const char* F(GetTypesPlatform)(void) { return "default"; }
EXPORT const char* F(GetVersion)(void) { return "2.0"; }
EXPORT void* F(Instantiate)(const char* name, int type, const char* guid, const char* resources,
                            const void* callbacks, int visible, int logging) {
    return create();
}
EXPORT void F(FreeInstance)(void* c) { free(c); }
EXPORT int F(SetupExperiment)(void* c, int tolerance_defined, double tolerance, double start,
                              int stop_defined, double stop) {
    Toy* toy = c;
    toy->time = start;
    toy->k = 0.0; /* the reset some exporters do here */
    return OK;
}
EXPORT int F(EnterInitializationMode)(void* c) { return OK; }
EXPORT int F(ExitInitializationMode)(void* c) {
    finish_initialization(c);
    return OK;
}
EXPORT int F(Terminate)(void* c) { return OK; }
EXPORT int F(SetDebugLogging)(void* c, int on, size_t n, const char* const categories[]) { return OK; }
SCALAR_IO(int)
EXPORT int F(DoStep)(void* c, double t, double h, int no_prior_state) { return step(c, t, h) ? DISCARD : OK; }
EXPORT int F(GetBooleanStatus)(void* c, int kind, int* value) {
    if (kind != 3) return DISCARD; /* fmi2Terminated */
    *value = ((Toy*)c)->terminated;
    return OK;
}
EXPORT int F(GetRealStatus)(void* c, int kind, double* value) {
    if (kind != 2) return DISCARD; /* fmi2LastSuccessfulTime */
    *value = ((Toy*)c)->time;
    return OK;
}
STUB(Reset)
STUB(GetString)
STUB(SetString)
STUB(GetFMUstate)
STUB(SetFMUstate)
STUB(FreeFMUstate)
STUB(SerializedFMUstateSize)
STUB(SerializeFMUstate)
STUB(DeSerializeFMUstate)
STUB(GetDirectionalDerivative)
STUB(SetRealInputDerivatives)
STUB(GetRealOutputDerivatives)
STUB(CancelStep)
STUB(GetStatus)
STUB(GetIntegerStatus)
STUB(GetStringStatus)

#else
/* ---------------------------------------------------------------- FMI 3.0 co-simulation */
EXPORT const char* F(GetVersion)(void) { return "3.0"; }
EXPORT int F(SetDebugLogging)(void* c, bool on, size_t n, const char* const categories[]) { return OK; }
EXPORT void* F(InstantiateCoSimulation)(const char* name, const char* token, const char* resources,
                                        bool visible, bool logging, bool event_mode, bool early_return,
                                        const unsigned int required[], size_t n_required, void* environment,
                                        void* log, void* intermediate_update) {
    return create();
}
EXPORT void F(FreeInstance)(void* c) { free(c); }
EXPORT int F(EnterInitializationMode)(void* c, bool tolerance_defined, double tolerance, double start,
                                      bool stop_defined, double stop) {
    ((Toy*)c)->time = start;
    return OK;
}
EXPORT int F(ExitInitializationMode)(void* c) {
    finish_initialization(c);
    return OK;
}
EXPORT int F(Terminate)(void* c) { return OK; }
EXPORT int F(GetFloat64)(void* c, const unsigned int vr[], size_t n, double value[], size_t n_values) {
    return get_reals(c, vr, n, value);
}
EXPORT int F(SetFloat64)(void* c, const unsigned int vr[], size_t n, const double value[], size_t n_values) {
    return set_reals(c, vr, n, value);
}
EXPORT int F(GetFloat32)(void* c, const unsigned int vr[], size_t n, float value[], size_t n_values) {
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != VR_YF) return ERROR;
        value[k] = (float)((Toy*)c)->y;
    }
    return OK;
}
EXPORT int F(GetInt32)(void* c, const unsigned int vr[], size_t n, int32_t value[], size_t n_values) {
    GET_INTS(int32_t)
}
EXPORT int F(SetInt32)(void* c, const unsigned int vr[], size_t n, const int32_t value[], size_t n_values) {
    SET_INTS()
}
EXPORT int F(GetInt64)(void* c, const unsigned int vr[], size_t n, int64_t value[], size_t n_values) {
    GET_INTS(int64_t)
}
EXPORT int F(GetBoolean)(void* c, const unsigned int vr[], size_t n, bool value[], size_t n_values) {
    GET_INTS(bool)
}
EXPORT int F(SetBoolean)(void* c, const unsigned int vr[], size_t n, const bool value[], size_t n_values) {
    SET_INTS()
}
EXPORT int F(DoStep)(void* c, double t, double h, bool no_prior_state, bool* event, bool* terminate,
                     bool* early, double* last) {
    *event = false;
    *early = false;
    *terminate = step(c, t, h);
    *last = ((Toy*)c)->time;
    return OK;
}
STUB(InstantiateModelExchange)
STUB(InstantiateScheduledExecution)
STUB(EnterEventMode)
STUB(Reset)
STUB(GetInt8)
STUB(GetUInt8)
STUB(GetInt16)
STUB(GetUInt16)
STUB(GetUInt32)
STUB(GetUInt64)
STUB(GetString)
STUB(GetBinary)
STUB(GetClock)
STUB(SetFloat32)
STUB(SetInt8)
STUB(SetUInt8)
STUB(SetInt16)
STUB(SetUInt16)
STUB(SetUInt32)
STUB(SetInt64)
STUB(SetUInt64)
STUB(SetString)
STUB(SetBinary)
STUB(SetClock)
STUB(GetNumberOfVariableDependencies)
STUB(GetVariableDependencies)
STUB(GetFMUState)
STUB(SetFMUState)
STUB(FreeFMUState)
STUB(SerializedFMUStateSize)
STUB(SerializeFMUState)
STUB(DeserializeFMUState)
STUB(GetDirectionalDerivative)
STUB(GetAdjointDerivative)
STUB(EnterConfigurationMode)
STUB(ExitConfigurationMode)
STUB(GetIntervalDecimal)
STUB(GetIntervalFraction)
STUB(GetShiftDecimal)
STUB(GetShiftFraction)
STUB(SetIntervalDecimal)
STUB(SetIntervalFraction)
STUB(SetShiftDecimal)
STUB(SetShiftFraction)
STUB(EvaluateDiscreteStates)
STUB(UpdateDiscreteStates)
STUB(EnterContinuousTimeMode)
STUB(CompletedIntegratorStep)
STUB(SetTime)
STUB(SetContinuousStates)
STUB(GetContinuousStateDerivatives)
STUB(GetEventIndicators)
STUB(GetContinuousStates)
STUB(GetNominalsOfContinuousStates)
STUB(GetNumberOfEventIndicators)
STUB(GetNumberOfContinuousStates)
STUB(EnterStepMode)
STUB(GetOutputDerivatives)
STUB(ActivateModelPartition)
#endif
