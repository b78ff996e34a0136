/* Jacobi communication steps of FMI 2.0 co-simulation FMUs, compiled: master/compiled_loop.py.
 *
 * For each communication point in turn: route the outputs at t into the inputs (a copy, or
 * factor * value + offset for a Real route with a linear transformation), set every connected
 * input (fmi2SetReal, fmi2SetInteger, fmi2SetBoolean), step every FMU from t to the point
 * (fmi2DoStep), read their outputs, check that every Real output is finite, and copy the
 * recorded outputs into the recorder's row. The same calls in the same order on the same values
 * as the Python loop (master/algorithms.py: Jacobi, FlatStep; master/execution.py: _loop), so
 * the same results to the bit; built without floating-point contraction (pyproject.toml), so
 * factor * value + offset is rounded twice, as numpy rounds it.
 *
 * It stops at the first status worse than fmi2Warning and at the first non-finite output, and
 * says where: the caller finishes that point in Python, where every status is handled.
 * Plain C, no Python API: loaded with ctypes. A C library rather than Cython or cffi: it is one
 * loop over function pointers, and ctypes (in the standard library) loads it.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#if defined(__unix__) || defined(__APPLE__)
#include <time.h>
#endif

#if defined(_WIN32)
#define VK_EXPORT __declspec(dllexport)
#else
#define VK_EXPORT __attribute__((visibility("default")))
#endif

typedef int (*fmi2_transfer)(void *component, const unsigned int *references, size_t count, void *values);
typedef int (*fmi2_do_step)(void *component, double t, double h, int no_set_fmu_state_prior);

/* One FMI call: a get or set (references, count, values) or a doStep (function, component). */
typedef struct {
    void *function;
    void *component;
    const unsigned int *references;
    size_t count;
    void *values;
} vk_call;

enum { VK_COPY_REAL = 0, VK_AFFINE_REAL = 1, VK_COPY_INT32 = 2 };

/* The routes of one signal type: target[k] = source[k], or factor[k] * source[k] + offset[k]. */
typedef struct {
    int kind;
    const void *outputs;
    void *inputs;
    const intptr_t *source;
    const intptr_t *target;
    const double *factor;
    const double *offset;
    size_t count;
} vk_routes;

/* One block of the recorder: row r gets source[gather[j]] (or source[j]) for j < count. */
typedef struct {
    const void *source;
    const intptr_t *gather; /* NULL: in order */
    size_t count;
    size_t item; /* bytes of one value: 8 (Real) or 4 (Integer, Boolean) */
    void *block;
} vk_copy;

typedef struct {
    const vk_routes *routes;
    int n_routes;
    const vk_call *calls; /* the sets, then the doSteps, then the gets */
    int n_sets;
    int n_steps;
    int n_gets;
    const double *real_outputs;
    size_t n_real_outputs;
    const vk_copy *copies;
    int n_copies;
    double *times;     /* the recorder's time column */
    intptr_t *written; /* the rows written so far, for a close from another thread while this runs */
} vk_plan;

enum { VK_DONE = 0, VK_STATUS = 1, VK_NOT_FINITE = 2 };

/* Where a run of points stopped (`points`: the points completed before it) and the time it took. */
typedef struct {
    int points;
    int call;
    int status;
    double fmi_seconds;
    double routing_seconds;
} vk_outcome;

static double vk_clock(void)
{
#if defined(CLOCK_MONOTONIC)
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
#else
    return 0.0;
#endif
}

static void vk_route(const vk_routes *r)
{
    size_t k;
    if (r->kind == VK_COPY_INT32) {
        const int32_t *out = (const int32_t *)r->outputs;
        int32_t *in = (int32_t *)r->inputs;
        for (k = 0; k < r->count; ++k)
            in[r->target[k]] = out[r->source[k]];
    } else if (r->kind == VK_AFFINE_REAL) {
        const double *out = (const double *)r->outputs;
        double *in = (double *)r->inputs;
        for (k = 0; k < r->count; ++k) {
            double scaled = r->factor[k] * out[r->source[k]];
            in[r->target[k]] = scaled + r->offset[k];
        }
    } else {
        const double *out = (const double *)r->outputs;
        double *in = (double *)r->inputs;
        for (k = 0; k < r->count; ++k)
            in[r->target[k]] = out[r->source[k]];
    }
}

static void vk_record(const vk_copy *c, int row)
{
    char *to = (char *)c->block + (size_t)row * c->count * c->item;
    const char *from = (const char *)c->source;
    size_t j;
    if (c->gather == NULL) {
        memcpy(to, from, c->count * c->item);
        return;
    }
    for (j = 0; j < c->count; ++j)
        memcpy(to + j * c->item, from + (size_t)c->gather[j] * c->item, c->item);
}

/* The row count after the row itself: another thread that sees the count sees the row. */
static void vk_publish(intptr_t *written, intptr_t rows)
{
#if defined(__GNUC__) || defined(__clang__)
    __atomic_store_n(written, rows, __ATOMIC_RELEASE);
#else
    *(volatile intptr_t *)written = rows;
#endif
}

static int vk_all_finite(const double *values, size_t n)
{
    size_t k;
    for (k = 0; k < n; ++k)
        if (!isfinite(values[k]))
            return 0;
    return 1;
}

/* Fly from t through points[0 .. n_points - 1]; record point p in row first_row + p (no
 * recording if first_row < 0). Returns VK_DONE, VK_STATUS (call `call` of point `points`
 * returned `status`: the calls before it were made) or VK_NOT_FINITE (point `points` was
 * stepped and read, not recorded). */
VK_EXPORT int vk_fly(const vk_plan *plan, double t, const double *points, int n_points, int first_row,
                     vk_outcome *outcome)
{
    const int n_calls = plan->n_sets + plan->n_steps + plan->n_gets;
    const int steps_end = plan->n_sets + plan->n_steps;
    int p, i, j, status;
    outcome->points = 0;
    outcome->call = -1;
    outcome->status = 0;
    outcome->fmi_seconds = 0.0;
    outcome->routing_seconds = 0.0;
    for (p = 0; p < n_points; ++p) {
        const double t_next = points[p];
        const double h = t_next - t;
        double started = vk_clock(), routed;
        for (i = 0; i < plan->n_routes; ++i)
            vk_route(&plan->routes[i]);
        routed = vk_clock();
        outcome->routing_seconds += routed - started;
        for (i = 0; i < n_calls; ++i) {
            const vk_call *c = &plan->calls[i];
            if (i >= plan->n_sets && i < steps_end)
                status = ((fmi2_do_step)c->function)(c->component, t, h, 1);
            else
                status = ((fmi2_transfer)c->function)(c->component, c->references, c->count, c->values);
            if (status > 1) {
                outcome->fmi_seconds += vk_clock() - routed;
                outcome->points = p;
                outcome->call = i;
                outcome->status = status;
                return VK_STATUS;
            }
        }
        outcome->fmi_seconds += vk_clock() - routed;
        if (!vk_all_finite(plan->real_outputs, plan->n_real_outputs)) {
            outcome->points = p;
            return VK_NOT_FINITE;
        }
        if (first_row >= 0) {
            plan->times[first_row + p] = t_next;
            for (j = 0; j < plan->n_copies; ++j)
                vk_record(&plan->copies[j], first_row + p);
            vk_publish(plan->written, (intptr_t)(first_row + p + 1));
        }
        t = t_next;
    }
    outcome->points = n_points;
    return VK_DONE;
}
