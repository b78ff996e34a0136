/* CME: four small model-exchange models in C, exported as FMI 2.0 or 3.0 (-DFMI_VERSION=2 or 3)
 * and chosen with -DMODEL=1..4 (written for these tests, after the models the FMI Reference FMUs
 * are named after):
 *
 *   1 Dahlquist      x' = k x + u                       (x(t) = x0 exp(k t) for u = 0)
 *   2 BouncingBall   h' = v, v' = g; event indicator h; at h = 0 falling: v = -e v, and below
 *                    v_min the ball rests (v = 0, v' = 0)
 *   3 VanDerPol      x0' = x1, x1' = mu (1 - x0^2) x1 - x0
 *   4 Stair          no state; counter (an Integer) starts at 1 and counts up by the Integer input
 *                    increment (default 1) at each whole second (time events); from t_stop on the
 *                    FMU ends the simulation (terminateSimulation at the event); increment, a
 *                    discrete input, cannot be set in continuous-time mode (FMI)
 *
 * Every Real lives in r[] at its value reference, Stair's Integers in counter and increment. The states take
 * their start values (initial="exact"); derivatives and outputs are computed whenever read.
 * The types are written out instead of taking FMI's headers: only the ABI matters. Every function
 * fmpy looks up is exported: those the models do not define are fmi_stubs.c's (an error status).
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#if FMI_VERSION == 2
#define F(name) fmi2##name
#else
#define F(name) fmi3##name
#endif
#define EXPORT __attribute__((visibility("default")))

enum { OK = 0, DISCARD = 2, ERROR = 3 };

#if MODEL == 1
enum { V_TIME, V_X, V_DER_X, V_K, V_U, NR };
#define NX 1
#define NZ 0
static const int STATES[] = {V_X}, DERIVATIVES[] = {V_DER_X};
#elif MODEL == 2
enum { V_TIME, V_H, V_DER_H, V_V, V_DER_V, V_G, V_E, V_V_MIN, NR };
#define NX 2
#define NZ 1
static const int STATES[] = {V_H, V_V}, DERIVATIVES[] = {V_DER_H, V_DER_V};
#elif MODEL == 3
enum { V_TIME, V_X0, V_DER_X0, V_X1, V_DER_X1, V_MU, NR };
#define NX 2
#define NZ 0
static const int STATES[] = {V_X0, V_X1}, DERIVATIVES[] = {V_DER_X0, V_DER_X1};
#else
enum { V_TIME, V_T_STOP, NR };
#define NX 0
#define NZ 0
static const int STATES[] = {-1}, DERIVATIVES[] = {-1};
#endif
#define V_COUNTER NR /* the Integers' value references */
#define V_INCREMENT (NR + 1)

typedef struct {
    double r[NR];
    int counter, increment;
    bool terminate;       /* Stair: t_stop reached */
    bool resting;         /* BouncingBall: the ball has come to rest */
    bool initializing;    /* in initialisation mode */
    bool continuous;      /* in continuous-time mode, where a discrete input cannot be set (FMI) */
    double next_event;    /* Stair: the next time event */
    bool values_changed;  /* the last event changed the continuous states */
} Model;

static Model* create(void) {
    Model* m = calloc(1, sizeof(Model));
    if (m == NULL) return NULL;
#if MODEL == 1
    m->r[V_X] = 1.0;
    m->r[V_K] = -1.0;
#elif MODEL == 2
    m->r[V_H] = 1.0;
    m->r[V_G] = -9.81;
    m->r[V_E] = 0.7;
    m->r[V_V_MIN] = 0.1;
#elif MODEL == 3
    m->r[V_X0] = 2.0;
    m->r[V_MU] = 1.0;
#else
    m->counter = 1;
    m->increment = 1;
    m->r[V_T_STOP] = 1e300;
#endif
    return m;
}

/* derivatives (and so every output) from time and states */
static void equations(Model* m) {
#if MODEL == 1
    m->r[V_DER_X] = m->r[V_K] * m->r[V_X] + m->r[V_U];
#elif MODEL == 2
    m->r[V_DER_H] = m->r[V_V];
    m->r[V_DER_V] = m->resting ? 0.0 : m->r[V_G];
#elif MODEL == 3
    double x0 = m->r[V_X0], x1 = m->r[V_X1];
    m->r[V_DER_X0] = x1;
    m->r[V_DER_X1] = m->r[V_MU] * (1.0 - x0 * x0) * x1 - x0;
#endif
}

static void indicators(const Model* m, double z[]) {
#if MODEL == 2
    z[0] = m->resting ? 1.0 : m->r[V_H];
#endif
}

/* the discrete update of an event at the current time; true if a time event follows */
static bool event(Model* m) {
    m->values_changed = false;
#if MODEL == 2
    if (!m->resting && m->r[V_H] <= 0.0 && m->r[V_V] < 0.0) {
        m->r[V_H] = 0.0;
        m->r[V_V] = -m->r[V_E] * m->r[V_V];
        if (m->r[V_V] < m->r[V_V_MIN]) {
            m->r[V_V] = 0.0;
            m->resting = true;
        }
        m->values_changed = true;
    }
#elif MODEL == 4
    double t = m->r[V_TIME];
    if (t >= m->next_event - 1e-12 && m->next_event > 0.0) m->counter += m->increment;
    m->next_event = floor(t + 1e-12) + 1.0;
    m->terminate = t >= m->r[V_T_STOP] - 1e-12;
    return true;
#endif
    return false;
}

static int get_reals(Model* m, const unsigned int vr[], size_t n, double value[]) {
    equations(m);
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NR) return ERROR;
        value[k] = m->r[vr[k]];
    }
    return OK;
}

static int set_reals(Model* m, const unsigned int vr[], size_t n, const double value[]) {
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NR || vr[k] == V_TIME) return ERROR;
        m->r[vr[k]] = value[k];
    }
    return OK;
}

static int* integer_slot(Model* m, unsigned int vr) {
    return vr == V_COUNTER ? &m->counter : vr == V_INCREMENT ? &m->increment : NULL;
}

static int get_integers(Model* m, const unsigned int vr[], size_t n, int32_t value[]) {
    for (size_t k = 0; k < n; k++) {
        int* slot = integer_slot(m, vr[k]);
        if (slot == NULL) return ERROR;
        value[k] = *slot;
    }
    return OK;
}

static int set_integers(Model* m, const unsigned int vr[], size_t n, const int32_t value[]) {
    if (m->continuous) return ERROR;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != V_INCREMENT) return ERROR;
        m->increment = value[k];
    }
    return OK;
}

static int set_states(Model* m, const double x[], size_t nx) {
    if (nx != NX) return ERROR;
    for (size_t k = 0; k < nx; k++) m->r[STATES[k]] = x[k];
    return OK;
}

static int get_states(Model* m, double x[], size_t nx) {
    if (nx != NX) return ERROR;
    for (size_t k = 0; k < nx; k++) x[k] = m->r[STATES[k]];
    return OK;
}

static int get_derivatives(Model* m, double dx[], size_t nx) {
    if (nx != NX) return ERROR;
    equations(m);
    for (size_t k = 0; k < nx; k++) dx[k] = m->r[DERIVATIVES[k]];
    return OK;
}

static int get_indicators(Model* m, double z[], size_t nz) {
    if (nz != NZ) return ERROR;
    indicators(m, z);
    return OK;
}

static int get_nominals(Model* m, double x[], size_t nx) {
    if (nx != NX) return ERROR;
    for (size_t k = 0; k < nx; k++) x[k] = 1.0;
    return OK;
}

/* FMU states: a copy of the whole Model (it holds no pointers) */
static int get_state(Model* m, void** state) {
    if (*state == NULL) *state = malloc(sizeof(Model));
    if (*state == NULL) return ERROR;
    memcpy(*state, m, sizeof(Model));
    return OK;
}

static int set_state(Model* m, const void* state) {
    memcpy(m, state, sizeof(Model));
    return OK;
}

static int free_state(void** state) {
    free(*state);
    *state = NULL;
    return OK;
}

static int serialized_size(size_t* size) {
    *size = sizeof(Model);
    return OK;
}

static int serialize(const void* state, char bytes[], size_t size) {
    if (size != sizeof(Model)) return ERROR;
    memcpy(bytes, state, size);
    return OK;
}

static int deserialize(const char bytes[], size_t size, void** state) {
    if (size != sizeof(Model)) return ERROR;
    *state = malloc(sizeof(Model));
    if (*state == NULL) return ERROR;
    memcpy(*state, bytes, size);
    return OK;
}

static void start(Model* m, double t) {
    m->r[V_TIME] = t;
    m->initializing = true;
}


EXPORT void F(FreeInstance)(void* c) { free(c); }
EXPORT int F(ExitInitializationMode)(void* c) {
    ((Model*)c)->initializing = false;
    return OK;
}
EXPORT int F(Terminate)(void* c) { return OK; }
EXPORT int F(EnterEventMode)(void* c) {
    ((Model*)c)->continuous = false;
    return OK;
}
EXPORT int F(EnterContinuousTimeMode)(void* c) {
    ((Model*)c)->continuous = true;
    return OK;
}
EXPORT int F(SetTime)(void* c, double t) {
    ((Model*)c)->r[V_TIME] = t;
    return OK;
}
EXPORT int F(SetContinuousStates)(void* c, const double x[], size_t nx) { return set_states(c, x, nx); }
EXPORT int F(GetContinuousStates)(void* c, double x[], size_t nx) { return get_states(c, x, nx); }
EXPORT int F(GetEventIndicators)(void* c, double z[], size_t nz) { return get_indicators(c, z, nz); }
EXPORT int F(GetNominalsOfContinuousStates)(void* c, double x[], size_t nx) { return get_nominals(c, x, nx); }
#if FMI_VERSION == 2
#define STATE(verb, tail) F(verb##FMUstate##tail)
#define DESERIALIZE F(DeSerializeFMUstate)
#else
#define STATE(verb, tail) F(verb##FMUState##tail)
#define DESERIALIZE F(DeserializeFMUState)
#endif
EXPORT int STATE(Get, )(void* c, void** state) { return get_state(c, state); }
EXPORT int STATE(Set, )(void* c, void* state) { return set_state(c, state); }
EXPORT int STATE(Free, )(void* c, void** state) { return free_state(state); }
EXPORT int STATE(Serialized, Size)(void* c, void* state, size_t* size) { return serialized_size(size); }
EXPORT int STATE(Serialize, )(void* c, void* state, char bytes[], size_t size) {
    return serialize(state, bytes, size);
}
EXPORT int DESERIALIZE(void* c, const char bytes[], size_t size, void** state) {
    return deserialize(bytes, size, state);
}

#if FMI_VERSION == 2
/* ---------------------------------------------------------------- FMI 2.0 model exchange */
typedef struct {
    int new_discrete_states_needed, terminate_simulation, nominals_changed, values_changed;
    int next_event_time_defined;
    double next_event_time;
} EventInfo2;

EXPORT const char* F(GetTypesPlatform)(void) { return "default"; }
EXPORT const char* F(GetVersion)(void) { return "2.0"; }
EXPORT void* F(Instantiate)(const char* name, int type, const char* guid, const char* resources,
                            const void* callbacks, int visible, int logging) {
    return type == 0 ? create() : NULL; /* fmi2ModelExchange only */
}
EXPORT int F(SetupExperiment)(void* c, int tolerance_defined, double tolerance, double t0, int stop_defined,
                              double stop) {
    start(c, t0);
    return OK;
}
EXPORT int F(EnterInitializationMode)(void* c) { return OK; }
EXPORT int F(SetDebugLogging)(void* c, int on, size_t n, const char* const categories[]) { return OK; }
EXPORT int F(GetReal)(void* c, const unsigned int vr[], size_t n, double value[]) {
    return get_reals(c, vr, n, value);
}
EXPORT int F(SetReal)(void* c, const unsigned int vr[], size_t n, const double value[]) {
    return set_reals(c, vr, n, value);
}
EXPORT int F(GetInteger)(void* c, const unsigned int vr[], size_t n, int value[]) {
    return get_integers(c, vr, n, value);
}
EXPORT int F(NewDiscreteStates)(void* c, EventInfo2* info) {
    Model* m = c;
    bool timed = event(m);
    info->new_discrete_states_needed = 0;
    info->terminate_simulation = m->terminate;
    info->nominals_changed = 0;
    info->values_changed = m->values_changed;
    info->next_event_time_defined = timed;
    info->next_event_time = m->next_event;
    return OK;
}
EXPORT int F(CompletedIntegratorStep)(void* c, int no_prior, int* enter_event_mode, int* terminate) {
    *enter_event_mode = 0;
    *terminate = 0;
    return OK;
}
EXPORT int F(SetInteger)(void* c, const unsigned int vr[], size_t n, const int value[]) {
    return set_integers(c, vr, n, value);
}
EXPORT int F(GetDerivatives)(void* c, double dx[], size_t nx) { return get_derivatives(c, dx, nx); }

#else
/* ---------------------------------------------------------------- FMI 3.0 model exchange */
EXPORT const char* F(GetVersion)(void) { return "3.0"; }
EXPORT int F(SetDebugLogging)(void* c, bool on, size_t n, const char* const categories[]) { return OK; }
EXPORT void* F(InstantiateModelExchange)(const char* name, const char* token, const char* resources,
                                         bool visible, bool logging, void* environment, void* log) {
    return create();
}
EXPORT int F(EnterInitializationMode)(void* c, bool tolerance_defined, double tolerance, double t0,
                                      bool stop_defined, double stop) {
    start(c, t0);
    return OK;
}
EXPORT int F(GetFloat64)(void* c, const unsigned int vr[], size_t n, double value[], size_t n_values) {
    return get_reals(c, vr, n, value);
}
EXPORT int F(SetFloat64)(void* c, const unsigned int vr[], size_t n, const double value[], size_t n_values) {
    return set_reals(c, vr, n, value);
}
EXPORT int F(GetInt32)(void* c, const unsigned int vr[], size_t n, int32_t value[], size_t n_values) {
    return get_integers(c, vr, n, value);
}
EXPORT int F(SetInt32)(void* c, const unsigned int vr[], size_t n, const int32_t value[], size_t n_values) {
    return set_integers(c, vr, n, value);
}
EXPORT int F(UpdateDiscreteStates)(void* c, bool* update_again, bool* terminate, bool* nominals_changed,
                                   bool* values_changed, bool* next_defined, double* next_time) {
    Model* m = c;
    bool timed = event(m);
    *update_again = false;
    *terminate = m->terminate;
    *nominals_changed = false;
    *values_changed = m->values_changed;
    *next_defined = timed;
    *next_time = m->next_event;
    return OK;
}
EXPORT int F(CompletedIntegratorStep)(void* c, bool no_prior, bool* enter_event_mode, bool* terminate) {
    *enter_event_mode = false;
    *terminate = false;
    return OK;
}
EXPORT int F(GetContinuousStateDerivatives)(void* c, double dx[], size_t nx) { return get_derivatives(c, dx, nx); }
EXPORT int F(GetNumberOfEventIndicators)(void* c, size_t* n) {
    *n = NZ;
    return OK;
}
EXPORT int F(GetNumberOfContinuousStates)(void* c, size_t* n) {
    *n = NX;
    return OK;
}
#endif
