/* CFault: a minimal FMI 2.0 co-simulation FMU in C that fails on purpose, for the master's tests.
 *
 * y = t (the time at the end of the last step); from the step that starts at t >= t_fail on,
 * `mode` picks the failure: 1 doStep returns fmi2Error (after logging why), 2 doStep returns
 * fmi2Discard, 3 doStep returns fmi2Fatal, 4 fmi2GetReal returns fmi2Error, 5 y becomes NaN,
 * 6 fmi2EnterInitializationMode returns fmi2Error, 7 doStep sleeps 30 s (a step that does not return
 * soon; a signal must still stop the run), 8 doStep calls exit(0), 9 doStep starts a thread that
 * calls exit(7) and waits for it, 10 doStep calls _exit(0) (an FMU ending the process), 11 doStep
 * keeps its library loaded, registers an exit handler calling _exit(0) and fails (an FMU changing
 * the process's exit status). fmi2Instantiate refuses a GUID other than its own, as
 * C FMUs made from generated code do. If the environment variable CFAULT_LOG names
 * a file, every instantiate, terminate and free is appended to it with the instance name, so a
 * test can check that each instance is freed (and, after fmi2Fatal, that it is not).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define GUID "{5c0d9a1e-cfa0-4000-8000-000000000001}"

enum { VR_Y = 0, VR_U = 1, VR_T_FAIL = 2, VR_MODE = 3 };

typedef struct {
    char name[256];
    const fmi2CallbackFunctions* callbacks;
    double time, y, u, t_fail;
    int mode;
    int failed;
} Instance;

static void record(const Instance* instance, const char* what) {
    const char* path = getenv("CFAULT_LOG");
    if (path == NULL || path[0] == '\0') return;
    FILE* file = fopen(path, "a");
    if (file == NULL) return;
    fprintf(file, "%s %s\n", what, instance->name);
    fclose(file);
}

static void say(const Instance* instance, fmi2Status status, const char* text) {
    if (instance->callbacks != NULL && instance->callbacks->logger != NULL)
        instance->callbacks->logger(instance->callbacks->componentEnvironment, instance->name, status,
                                    "logStatusError", text);
}

static int failing(const Instance* instance) { return instance->time >= instance->t_fail - 1e-12; }

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions* callbacks, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    if (guid == NULL || strcmp(guid, GUID) != 0) {
        if (callbacks != NULL && callbacks->logger != NULL)
            callbacks->logger(callbacks->componentEnvironment, name, fmi2Error, "logStatusError",
                              "CFault: wrong GUID, this binary is " GUID);
        return NULL;
    }
    Instance* instance = calloc(1, sizeof(Instance));
    if (instance == NULL) return NULL;
    snprintf(instance->name, sizeof instance->name, "%s", name ? name : "?");
    instance->callbacks = callbacks;
    instance->t_fail = 1e300;
    record(instance, "instantiate");
    return instance;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance* instance = c;
    if (instance == NULL) return;
    record(instance, "free");
    free(instance);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    ((Instance*)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance* instance = c;
    if (instance->mode == 6) {
        say(instance, fmi2Error, "CFault refuses to initialise (mode 6)");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ((Instance*)c)->y = ((Instance*)c)->time;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    record(c, "terminate");
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) { return fmi2Error; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance* instance = c;
    if (instance->mode == 4 && instance->failed) {
        say(instance, fmi2Error, "CFault cannot tell its outputs (mode 4)");
        return fmi2Error;
    }
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case VR_Y: value[i] = instance->y; break;
            case VR_U: value[i] = instance->u; break;
            case VR_T_FAIL: value[i] = instance->t_fail; break;
            default: return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_MODE) return fmi2Error;
        value[i] = ((Instance*)c)->mode;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    return n == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    return n == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance* instance = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
            case VR_U: instance->u = value[i]; break;
            case VR_T_FAIL: instance->t_fail = value[i]; break;
            default: return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer value[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_MODE) return fmi2Error;
        ((Instance*)c)->mode = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean value[]) {
    return n == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    return n == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate* state) {
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t nu,
                                        const fmi2ValueReference known[], size_t nk, const fmi2Real dk[],
                                        fmi2Real du[]) {
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    return fmi2Error;
}

static void* exit_seven(void* unused) { exit(7); }
static void exit_zero(void) { _exit(0); }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior_state) {
    Instance* instance = c;
    instance->time = t;
    if (failing(instance)) {
        instance->failed = 1;
        switch (instance->mode) {
            case 1: say(instance, fmi2Error, "CFault refuses the step (mode 1)"); return fmi2Error;
            case 2: say(instance, fmi2Warning, "CFault discards the step (mode 2)"); return fmi2Discard;
            case 3: say(instance, fmi2Fatal, "CFault is beyond repair (mode 3)"); return fmi2Fatal;
            case 5: instance->y = NAN; instance->time = t + h; return fmi2OK;
            case 7: {
                struct timespec pause = {30, 0};
                while (nanosleep(&pause, &pause) == -1 && errno == EINTR) continue; /* signals do not end it */
                break;
            }
            case 8: exit(0);
            case 9: {
                pthread_t thread;
                if (pthread_create(&thread, NULL, exit_seven, NULL) == 0) pthread_join(thread, NULL);
                break;
            }
            case 10: _exit(0);
            case 11: { /* kept loaded (no unloading runs the handler early), then fails as mode 1 */
                Dl_info self;
                if (dladdr((void*)exit_zero, &self) && self.dli_fname != NULL)
                    dlopen(self.dli_fname, RTLD_NOW | RTLD_NODELETE);
                atexit(exit_zero);
                say(instance, fmi2Error, "CFault refuses the step (mode 11)");
                return fmi2Error;
            }
            default: break;
        }
    }
    instance->time = t + h;
    instance->y = instance->time;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
    return fmi2Error;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
    return fmi2Error;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
    return fmi2Error;
}
