/* CArray3: an FMI 3.0 co-simulation FMU in C with array variables (issue 25), written for these tests.
 *
 *   N  structural parameter (UInt64, start 3, at most 8; set in configuration mode): the size of z
 *   K  parameter, Float64 [2,2] (start 1 2 3 4, row-major)
 *   u  input, Float64 [2] (start 1 2)
 *   y  output, Float64 [2] = K u (the inputs of the step's start)
 *   z  output, Float64 [N]: z[i] = (i + 1) t
 *   M  output, Float64 [2,3]: M[i,j] = t (10 (i + 1) + j + 1)
 *   n  output, Int32 [2]: the steps done, and twice that
 *
 * Arrays move as FMI 3.0 says: one value reference, nValues counting the elements, row-major.
 * The types are written out instead of taking FMI's headers: only the ABI matters. Every function
 * fmpy looks up is exported: those the toy does not define are fmi_stubs.c's (an error status).
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#define F(name) fmi3##name
#define EXPORT __attribute__((visibility("default")))
#define MAX_N 8

enum { OK = 0, ERROR = 3 };
enum { VR_TIME, VR_N, VR_K, VR_U, VR_Y, VR_Z, VR_M, VR_STEPS };

typedef struct {
    double time, k[4], u[2], y[2], z[MAX_N], m[6];
    uint64_t n;
    int32_t steps[2];
    bool configuring; /* in configuration mode: only then N may change (FMI 3.0) */
} Toy;

static void outputs(Toy* toy) {
    toy->y[0] = toy->k[0] * toy->u[0] + toy->k[1] * toy->u[1];
    toy->y[1] = toy->k[2] * toy->u[0] + toy->k[3] * toy->u[1];
    for (uint64_t i = 0; i < toy->n; i++) toy->z[i] = (double)(i + 1) * toy->time;
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 3; j++) toy->m[3 * i + j] = toy->time * (10.0 * (i + 1) + j + 1);
}

/* the Float64 values of `vr` and how many */
static double* floats(Toy* toy, unsigned int vr, size_t* count) {
    switch (vr) {
        case VR_TIME: *count = 1; return &toy->time;
        case VR_K: *count = 4; return toy->k;
        case VR_U: *count = 2; return toy->u;
        case VR_Y: *count = 2; return toy->y;
        case VR_Z: *count = toy->n; return toy->z;
        case VR_M: *count = 6; return toy->m;
        default: return NULL;
    }
}

EXPORT const char* F(GetVersion)(void) { return "3.0"; }
EXPORT int F(SetDebugLogging)(void* c, bool on, size_t n, const char* const categories[]) { return OK; }
EXPORT void* F(InstantiateCoSimulation)(const char* name, const char* token, const char* resources,
                                        bool visible, bool logging, bool event_mode, bool early_return,
                                        const unsigned int required[], size_t n_required, void* environment,
                                        void* log, void* intermediate_update) {
    Toy* toy = calloc(1, sizeof(Toy));
    if (toy == NULL) return NULL;
    toy->n = 3;
    for (int i = 0; i < 4; i++) toy->k[i] = i + 1;
    toy->u[0] = 1.0;
    toy->u[1] = 2.0;
    return toy;
}
EXPORT void F(FreeInstance)(void* c) { free(c); }
EXPORT int F(EnterInitializationMode)(void* c, bool tolerance_defined, double tolerance, double start,
                                      bool stop_defined, double stop) {
    ((Toy*)c)->time = start;
    outputs(c);
    return OK;
}
EXPORT int F(ExitInitializationMode)(void* c) {
    outputs(c);
    return OK;
}
EXPORT int F(Terminate)(void* c) { return OK; }
EXPORT int F(EnterConfigurationMode)(void* c) {
    ((Toy*)c)->configuring = true;
    return OK;
}
EXPORT int F(ExitConfigurationMode)(void* c) {
    ((Toy*)c)->configuring = false;
    return OK;
}
EXPORT int F(GetFloat64)(void* c, const unsigned int vr[], size_t nvr, double value[], size_t n_values) {
    size_t k = 0;
    outputs(c);
    for (size_t r = 0; r < nvr; r++) {
        size_t count;
        const double* slot = floats(c, vr[r], &count);
        if (slot == NULL || k + count > n_values) return ERROR;
        for (size_t i = 0; i < count; i++) value[k++] = slot[i];
    }
    return k == n_values ? OK : ERROR;
}
EXPORT int F(SetFloat64)(void* c, const unsigned int vr[], size_t nvr, const double value[], size_t n_values) {
    size_t k = 0;
    for (size_t r = 0; r < nvr; r++) {
        size_t count;
        double* slot = floats(c, vr[r], &count);
        if (slot == NULL || (vr[r] != VR_K && vr[r] != VR_U) || k + count > n_values) return ERROR;
        for (size_t i = 0; i < count; i++) slot[i] = value[k++];
    }
    return k == n_values ? OK : ERROR;
}
EXPORT int F(GetUInt64)(void* c, const unsigned int vr[], size_t nvr, uint64_t value[], size_t n_values) {
    if (nvr != 1 || vr[0] != VR_N || n_values != 1) return ERROR;
    value[0] = ((Toy*)c)->n;
    return OK;
}
EXPORT int F(SetUInt64)(void* c, const unsigned int vr[], size_t nvr, const uint64_t value[], size_t n_values) {
    if (nvr != 1 || vr[0] != VR_N || n_values != 1 || value[0] > MAX_N || !((Toy*)c)->configuring) return ERROR;
    ((Toy*)c)->n = value[0];
    return OK;
}
EXPORT int F(GetInt32)(void* c, const unsigned int vr[], size_t nvr, int32_t value[], size_t n_values) {
    if (nvr != 1 || vr[0] != VR_STEPS || n_values != 2) return ERROR;
    value[0] = ((Toy*)c)->steps[0];
    value[1] = ((Toy*)c)->steps[1];
    return OK;
}
EXPORT int F(DoStep)(void* c, double t, double h, bool no_prior_state, bool* event, bool* terminate,
                     bool* early, double* last) {
    Toy* toy = c;
    outputs(toy); /* y from the inputs at the step's start */
    toy->time = t + h;
    toy->steps[0] += 1;
    toy->steps[1] = 2 * toy->steps[0];
    for (uint64_t i = 0; i < toy->n; i++) toy->z[i] = (double)(i + 1) * toy->time;
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 3; j++) toy->m[3 * i + j] = toy->time * (10.0 * (i + 1) + j + 1);
    *event = false;
    *terminate = false;
    *early = false;
    *last = toy->time;
    return OK;
}

