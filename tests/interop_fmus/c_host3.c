/* A minimal FMI 3.0 co-simulation host with no Python in it, the FMI 3.0 counterpart of c_host.c:
 * it loads an unpacked FMU's binary, initialises it at t = 0 with its start values, steps with a
 * fixed step and prints the requested Float64 values after each step.
 *
 *   c_host3 BINARY RESOURCE_PATH INSTANTIATION_TOKEN STEPS STEP_SIZE [vr ...]
 *
 * The FMI 3.0 types are declared here, as the standard defines them, to keep the host one file.
 */
#include <dlfcn.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *fmi3Instance;
typedef int fmi3Status;
typedef unsigned int fmi3ValueReference;
typedef void (*fmi3LogMessageCallback)(void *, fmi3Status, const char *, const char *);

typedef fmi3Instance (*Instantiate)(const char *, const char *, const char *, bool, bool, bool, bool,
                                    const fmi3ValueReference *, size_t, void *, fmi3LogMessageCallback,
                                    void *);
typedef fmi3Status (*EnterInitialization)(fmi3Instance, bool, double, double, bool, double);
typedef fmi3Status (*ModeChange)(fmi3Instance);
typedef fmi3Status (*GetFloat64)(fmi3Instance, const fmi3ValueReference *, size_t, double *, size_t);
typedef fmi3Status (*DoStep)(fmi3Instance, double, double, bool, bool *, bool *, bool *, double *);
typedef void (*FreeInstance)(fmi3Instance);

static void log_message(void *env, fmi3Status status, const char *category, const char *message) {
    (void)env;
    fprintf(stderr, "status %d %s: %s\n", status, category, message);
}

static void *symbol(void *library, const char *name) {
    void *found = dlsym(library, name);
    if (!found) {
        fprintf(stderr, "c_host3: %s missing: %s\n", name, dlerror());
        exit(3);
    }
    return found;
}

#define CHECK(call)                                                  \
    if ((call) > 1) {                                                \
        fprintf(stderr, "c_host3: %s failed\n", #call);              \
        return 4;                                                    \
    }

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: c_host3 BINARY RESOURCE_PATH INSTANTIATION_TOKEN STEPS STEP_SIZE [vr ...]\n");
        return 2;
    }
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "c_host3: cannot load the FMU: %s\n", dlerror());
        return 1;
    }
    Instantiate instantiate = (Instantiate)symbol(library, "fmi3InstantiateCoSimulation");
    EnterInitialization enter = (EnterInitialization)symbol(library, "fmi3EnterInitializationMode");
    ModeChange leave = (ModeChange)symbol(library, "fmi3ExitInitializationMode");
    ModeChange terminate = (ModeChange)symbol(library, "fmi3Terminate");
    GetFloat64 get_float64 = (GetFloat64)symbol(library, "fmi3GetFloat64");
    DoStep do_step = (DoStep)symbol(library, "fmi3DoStep");
    FreeInstance free_instance = (FreeInstance)symbol(library, "fmi3FreeInstance");

    fmi3Instance instance = instantiate("c_host3", argv[3], argv[2], false, false, false, false, NULL, 0,
                                        NULL, log_message, NULL);
    if (!instance) {
        fprintf(stderr, "c_host3: fmi3InstantiateCoSimulation failed\n");
        return 4;
    }
    long steps = atol(argv[4]);
    double h = atof(argv[5]);
    CHECK(enter(instance, false, 0.0, 0.0, false, 0.0));
    CHECK(leave(instance));
    for (long n = 0; n < steps; ++n) {
        bool event_handling_needed, terminate_simulation, early_return;
        double last_successful_time;
        CHECK(do_step(instance, n * h, h, true, &event_handling_needed, &terminate_simulation,
                      &early_return, &last_successful_time));
        printf("%.17g", (n + 1) * h);
        for (int out = 6; out < argc; ++out) {
            fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[out], NULL, 10);
            double value;
            CHECK(get_float64(instance, &vr, 1, &value, 1));
            printf(",%.17g", value);
        }
        putchar('\n');
    }
    CHECK(terminate(instance));
    free_instance(instance);
    return 0;
}
