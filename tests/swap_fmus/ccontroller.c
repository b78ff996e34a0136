/* CController: the cascaded PID of Fig. 4 (Eqs. 22-23) written again in C, an FMI 2.0 (or, with
 * -DFMI_VERSION=1, FMI 1.0) co-simulation FMU built by gcc (ccontroller.py writes its modelDescription);
 * -DDEGREES takes phi, theta, psi, psi_ref and gives the set-points in degrees, to test unit conversion. Not our Python
 * core: the same law from its description (docs/controller-gains.md), to fly in the Controller's
 * place. Real variables by value reference: inputs 0-21, parameters 22-38, outputs 39-48;
 * com_feedforward is Boolean 0. The output for the inputs at t is held over the step to t + h.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define EXPORT __attribute__((visibility("default")))
#ifdef DEGREES /* the attitude angles in and the set-points out in degrees: its modelDescription says so */
#define ANGLE (M_PI / 180.0)
#else
#define ANGLE 1.0
#endif
enum { OK = 0, ERROR = 3 };
enum { N_IN = 22, N_PAR = 17, N_OUT = 10, N_REAL = N_IN + N_PAR + N_OUT };
enum { X, Y, Z, VX, VY, VZ, PHI, THETA, PSI, P, Q, R, XR, YR, ZR, PSIR, VXR, VYR, VZR, RR, CX, CY };
enum { KPT = N_IN, KIT, KDT, KPR, KIR, KDR, MASS, IXX, IYY, IZZ, G, KL, KD, ARM, WMIN, WMAX, TILT };
enum { W1 = N_IN + N_PAR, W2, W3, W4, THRUST, TX, TY, TZ, PHISP, THETASP };

static const double DEFAULTS[N_PAR] = {25.0, 8.0, 110.0, 2.0, 0.1, 5.0, 40.47, 12.5298, 1.6518, 14.0937,
                                       9.80665, 1.2, 0.083, 0.5, 0.0, 13.0, 0.52359877559829882};

typedef struct {
    double v[N_REAL];
    int feedforward;
    double integral[6];
    double sp[2], sp_rate[2], sp_time;
    double start;
    int initialized, stepped;
} Ctl;

static double wrap(double a) {
    double w = fmod(a, 2.0 * M_PI);
    if (w > M_PI) w -= 2.0 * M_PI;
    else if (w <= -M_PI) w += 2.0 * M_PI;
    return w;
}

/* omega^2 of the four rotors for a wrench (rotor 1 front-right CCW, 2 front-left CW, 3 rear-left CCW,
 * 4 rear-right CW; thrust k w^2 along body z, reaction torque h w^2 against the spin) */
static void mix(const double* v, double t, double tx, double ty, double tz, double s[4]) {
    double k = v[KL], d = v[ARM] / sqrt(2.0);
    double a = t / k, b = tx / (k * d), c = -ty / (k * d), e = tz / v[KD];
    s[0] = (a - b + c - e) / 4.0;
    s[1] = (a + b + c + e) / 4.0;
    s[2] = (a + b - c - e) / 4.0;
    s[3] = (a - b - c + e) / 4.0;
}

static void update(Ctl* c, double t, double h) {
    double* v = c->v;
    double m = v[MASS], g = v[G], *in = c->integral;
    double ex = v[XR] - v[X], ey = v[YR] - v[Y], ez = v[ZR] - v[Z];
    double ax = (v[KPT] * ex + v[KIT] * in[0] + v[KDT] * (v[VXR] - v[VX])) / m;
    double ay = (v[KPT] * ey + v[KIT] * in[1] + v[KDT] * (v[VYR] - v[VY])) / m;
    double fz = g + (v[KPT] * ez + v[KIT] * in[2] + v[KDT] * (v[VZR] - v[VZ])) / m;
    double vertical = fz > 0.0 ? fz : 0.0, horizontal = sqrt(ax * ax + ay * ay);
    int tilt_limited = horizontal > vertical * tan(v[TILT]);
    if (tilt_limited) {
        double scale = vertical * tan(v[TILT]) / horizontal;
        ax *= scale;
        ay *= scale;
    }
    double phi = v[PHI] * ANGLE, theta = v[THETA] * ANGLE, psi = v[PSI] * ANGLE;
    double forward = ax * cos(psi) + ay * sin(psi), left = -ax * sin(psi) + ay * cos(psi);
    double theta_sp = atan2(forward, vertical);
    double phi_sp = atan2(-left, sqrt(forward * forward + vertical * vertical));
    double interval = t - c->sp_time;
    if (interval >= 1e-9 && isfinite(interval)) {
        c->sp_rate[0] = (phi_sp - c->sp[0]) / interval;
        c->sp_rate[1] = (theta_sp - c->sp[1]) / interval;
    }
    if (interval != 0.0) {
        c->sp[0] = phi_sp;
        c->sp[1] = theta_sp;
        c->sp_time = t;
    }
    double cphi = cos(phi), sphi = sin(phi), ctheta = cos(theta);
    double tilt = cphi * ctheta > cos(v[TILT]) ? cphi * ctheta : cos(v[TILT]);
    double thrust = m * fz / tilt;
    double qr = v[Q] * sphi + v[R] * cphi;
    double phi_rate = v[P] + qr * tan(theta), theta_rate = v[Q] * cphi - v[R] * sphi, psi_rate = qr / ctheta;
    double ephi = phi_sp - phi, etheta = theta_sp - theta, epsi = wrap(v[PSIR] * ANGLE - psi);
    double tau_x = v[IXX] * (v[KPR] * ephi + v[KIR] * in[3] + v[KDR] * (c->sp_rate[0] - phi_rate));
    double tau_y = v[IYY] * (v[KPR] * etheta + v[KIR] * in[4] + v[KDR] * (c->sp_rate[1] - theta_rate));
    double tau_z = v[IZZ] * (v[KPR] * epsi + v[KIR] * in[5] + v[KDR] * (v[RR] - psi_rate));
    double rx = tau_x, ry = tau_y;
    if (c->feedforward) {
        rx = tau_x + v[CY] * thrust;
        ry = tau_y - v[CX] * thrust;
    }
    /* allocation within [omega_min, omega_max]: roll/pitch first, then thrust, then yaw */
    double lo = v[WMIN] * v[WMIN], hi = v[WMAX] * v[WMAX], col[4], b[4], y[4];
    mix(v, thrust, 0, 0, 0, col);
    mix(v, 0, rx, ry, 0, b);
    mix(v, 0, 0, 0, tau_z, y);
    double blo = fmin(fmin(b[0], b[1]), fmin(b[2], b[3])), bhi = fmax(fmax(b[0], b[1]), fmax(b[2], b[3]));
    double att = 1.0;
    if (bhi - blo > hi - lo) {
        att = (hi - lo) / (bhi - blo);
        for (int i = 0; i < 4; i++) b[i] *= att;
        blo *= att;
        bhi *= att;
    }
    double delivered = fmin(fmax(col[0], lo - blo), hi - bhi), yaw = 1.0;
    for (int i = 0; i < 4; i++) {
        double base = delivered + b[i];
        if (y[i] > 0.0 && base + y[i] * yaw > hi) yaw = (hi - base) / y[i];
        else if (y[i] < 0.0 && base + y[i] * yaw < lo) yaw = (lo - base) / y[i];
    }
    yaw = fmax(yaw, 0.0);
    for (int i = 0; i < 4; i++) v[W1 + i] = sqrt(fmax(delivered + b[i] + yaw * y[i], 0.0));
    double given = delivered == col[0] ? thrust : 4.0 * v[KL] * delivered;
#ifdef NO_ANTI_WINDUP /* a broken build for the kit's tests: every integrator integrates, limited or not */
    tilt_limited = 0;
    att = yaw = 1.0;
    given = thrust;
#endif
    if (h > 0.0) { /* anti-windup: an integrator stops while its channel is limited and pushed further */
        if (!(tilt_limited && ex * ax > 0.0)) in[0] += ex * h;
        if (!(tilt_limited && ey * ay > 0.0)) in[1] += ey * h;
        if (!((given < thrust && ez > 0.0) || (given > thrust && ez < 0.0))) in[2] += ez * h;
        if (!(att < 1.0 && ephi * tau_x > 0.0)) in[3] += ephi * h;
        if (!(att < 1.0 && etheta * tau_y > 0.0)) in[4] += etheta * h;
        if (!(yaw < 1.0 && epsi * tau_z > 0.0)) in[5] += epsi * h;
    }
    v[THRUST] = given;
    v[TX] = att * rx;
    v[TY] = att * ry;
    v[TZ] = yaw * tau_z;
    v[PHISP] = phi_sp / ANGLE;
    v[THETASP] = theta_sp / ANGLE;
}

static void reset(Ctl* c, double t) {
    memset(c->integral, 0, sizeof c->integral);
    c->sp_time = -INFINITY;
    c->sp_rate[0] = c->sp_rate[1] = 0.0;
    update(c, t, 0.0);
}

#if FMI_VERSION == 1
#define F(name) CController1_fmi##name
#else
#define F(name) fmi2##name
#endif

static int get_reals(Ctl* c, const unsigned int vr[], size_t n, double value[]) {
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REAL) return ERROR;
        value[k] = c->v[vr[k]];
    }
    return OK;
}

static int set_reals(Ctl* c, const unsigned int vr[], size_t n, const double value[]) {
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= W1) return ERROR; /* outputs are not set */
        c->v[vr[k]] = value[k];
    }
    /* FMI 1.0 has no initialisation mode: inputs set after initializeSlave and before the first step
     * are those at the start time, and the outputs there follow them (as they follow the inputs
     * an FMI 2.0 host sets in initialisation mode) */
    if (c->initialized && !c->stepped) reset(c, c->start);
    return OK;
}

static Ctl* create(void) {
    Ctl* c = calloc(1, sizeof(Ctl));
    if (c != NULL) memcpy(c->v + N_IN, DEFAULTS, sizeof DEFAULTS);
    return c;
}

/* The getters and setters FMI 1.0 and 2.0 share; `boolean` is their Boolean's C type. */
#define SCALAR_IO(boolean)                                                                         \
    EXPORT int F(GetReal)(void* c, const unsigned int vr[], size_t n, double value[]) {            \
        return get_reals(c, vr, n, value);                                                         \
    }                                                                                              \
    EXPORT int F(SetReal)(void* c, const unsigned int vr[], size_t n, const double value[]) {      \
        return set_reals(c, vr, n, value);                                                         \
    }                                                                                              \
    EXPORT int F(GetBoolean)(void* c, const unsigned int vr[], size_t n, boolean value[]) {        \
        for (size_t k = 0; k < n; k++) {                                                           \
            if (vr[k] != 0) return ERROR;                                                          \
            value[k] = (boolean)((Ctl*)c)->feedforward;                                            \
        }                                                                                          \
        return OK;                                                                                 \
    }                                                                                              \
    EXPORT int F(SetBoolean)(void* c, const unsigned int vr[], size_t n, const boolean value[]) {  \
        for (size_t k = 0; k < n; k++) {                                                           \
            if (vr[k] != 0) return ERROR;                                                          \
            ((Ctl*)c)->feedforward = value[k] != 0;                                                \
        }                                                                                          \
        return OK;                                                                                 \
    }
#define STUB(name) \
    EXPORT int F(name)(void) { return ERROR; }
/* what neither version of the controller supports (an error if a host calls it) */
STUB(GetInteger)
STUB(SetInteger)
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

#if FMI_VERSION == 1
/* ---------------------------------------------------------------- FMI 1.0 co-simulation */
typedef struct {
    void *logger, *allocate, *free, *step_finished;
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
    Ctl* ctl = c;
    ctl->start = start;
    ctl->initialized = 1;
    reset(ctl, start);
    return OK;
}
EXPORT int F(TerminateSlave)(void* c) { return OK; }
EXPORT int F(ResetSlave)(void* c) { return ERROR; }
EXPORT void F(FreeSlaveInstance)(void* c) { free(c); }
SCALAR_IO(char)
EXPORT int F(DoStep)(void* c, double t, double h, char new_step) {
    ((Ctl*)c)->stepped = 1;
    update(c, t, h); /* the output for the inputs at t, the integrators advanced over [t, t + h] */
    return OK;
}

#else
/* ---------------------------------------------------------------- FMI 2.0 co-simulation */
EXPORT const char* F(GetTypesPlatform)(void) { return "default"; }
EXPORT const char* F(GetVersion)(void) { return "2.0"; }
EXPORT void* F(Instantiate)(const char* name, int type, const char* guid, const char* resources,
                            const void* callbacks, int visible, int logging) {
    return create();
}
EXPORT void F(FreeInstance)(void* c) { free(c); }
EXPORT int F(SetupExperiment)(void* c, int tol_defined, double tol, double start, int stop_defined, double stop) {
    ((Ctl*)c)->sp_time = start;
    return OK;
}
EXPORT int F(EnterInitializationMode)(void* c) { return OK; }
EXPORT int F(ExitInitializationMode)(void* c) {
    reset(c, ((Ctl*)c)->sp_time);
    return OK;
}
EXPORT int F(Terminate)(void* c) { return OK; }
EXPORT int F(Reset)(void* c) { return ERROR; }
EXPORT int F(SetDebugLogging)(void* c, int on, size_t n, const char* const categories[]) { return OK; }
SCALAR_IO(int)
EXPORT int F(DoStep)(void* c, double t, double h, int no_prior_state) {
#ifdef EXIT_IN_STEP /* a hostile build for the kit's tests: the process ends, no error, no verdict */
    if (t >= 1.0) _exit(0);
#endif
    update(c, t, h); /* the output for the inputs at t, the integrators advanced over [t, t + h] */
    return OK;
}
STUB(GetFMUstate)
STUB(SetFMUstate)
STUB(FreeFMUstate)
STUB(SerializedFMUstateSize)
STUB(SerializeFMUstate)
STUB(DeSerializeFMUstate)
STUB(GetDirectionalDerivative)
#endif
