/*
 * A minimal FMI 2.0 co-simulation host in plain C, for tests/test_fmu_c_host.py, (built
 * with mingw-w64, run under Wine) tests/test_win64.py and (built with aarch64-linux-gnu-gcc,
 * run under qemu-aarch64) tests/test_aarch64.py.
 *
 *   host BINARY.so|BINARY.dll RESOURCE_URI GUID COMMAND...
 *
 * dlopens the FMU binary (RTLD_NOW | RTLD_LOCAL, as simulation tools do; LoadLibrary on
 * Windows) and runs the
 * commands in order, one FMU instance at a time. Each command may end in "=S" to expect
 * status S (0 OK .. 4 Fatal); without it, OK or Warning is expected. The host prints one
 * line per command and per log message, and exits with 0 if every status was as expected
 * and every value read was finite, else 1 (2 for usage or loading errors).
 *
 *   inst:NAME            fmi2Instantiate (co-simulation, logging on)
 *   setup:T0             fmi2SetupExperiment (no tolerance, no stop time)
 *   enter | exit         fmi2Enter/ExitInitializationMode
 *   sr:VR:VALUE          fmi2SetReal       si:VR:VALUE   fmi2SetInteger
 *   gr:VR                fmi2GetReal, prints "gr VR VALUE"
 *   grx:VR               fmi2GetReal, prints "grx VR HEX" (C99 %a: every bit of the double)
 *   step:T:H             fmi2DoStep
 *   ramp:N:H:VIN:VOUT:U0:DU
 *                        N steps of size H from the current time; before step k the
 *                        input VIN is set to U0 + k DU; after it prints
 *                        "ramp T_END U VALUE_OF_VOUT"
 *   steps:N:H            N steps of size H from the current time (grid t0 + n H)
 *   save:FILE            fmi2GetFMUstate + fmi2SerializeFMUstate, the bytes to FILE
 *   load:FILE            fmi2DeSerializeFMUstate of FILE's bytes + fmi2SetFMUstate; the
 *                        host's time from fmi2GetRealStatus(fmi2LastSuccessfulTime)
 *   term | free          fmi2Terminate, fmi2FreeInstance
 * (FILE: a relative name, since ':' separates the arguments.)
 */
#include "library.h"
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *env, const char *name, fmi2Status status, const char *category,
                   const char *message, ...) {
    char buffer[4096];
    va_list args;
    (void)env;
    va_start(args, message);
    vsnprintf(buffer, sizeof buffer, message, args);
    va_end(args);
    printf("log %s %d %s: %s\n", name, (int)status, category ? category : "", buffer);
}

#define LOAD(var, name) \
    if (!(*(void **)&var = LIBRARY_SYMBOL(lib, name))) { fprintf(stderr, "missing %s\n", name); return 2; }

static void *read_file(const char *path, size_t *n) {
    FILE *f = fopen(path, "rb");
    char *buf;
    long size;
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    buf = malloc(size > 0 ? (size_t)size : 1);
    *n = buf ? fread(buf, 1, (size_t)size, f) : 0;
    fclose(f);
    return buf;
}

int main(int argc, char **argv) {
    void *lib;
    fmi2Component (*instantiate)(const char *, int, const char *, const char *,
                                 const fmi2CallbackFunctions *, int, int);
    fmi2Status (*setup)(fmi2Component, int, double, double, int, double);
    fmi2Status (*enter)(fmi2Component), (*exit_init)(fmi2Component), (*terminate)(fmi2Component);
    fmi2Status (*set_real)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
    fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference *, size_t, double *);
    fmi2Status (*set_integer)(fmi2Component, const fmi2ValueReference *, size_t, const int *);
    fmi2Status (*do_step)(fmi2Component, double, double, int);
    void (*free_instance)(fmi2Component);
    fmi2Status (*get_state)(fmi2Component, void **), (*set_state)(fmi2Component, void *);
    fmi2Status (*free_state)(fmi2Component, void **);
    fmi2Status (*state_size)(fmi2Component, void *, size_t *);
    fmi2Status (*serialize)(fmi2Component, void *, char *, size_t);
    fmi2Status (*deserialize)(fmi2Component, const char *, size_t, void **);
    fmi2Status (*real_status)(fmi2Component, int, double *);
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = NULL;
    double t = 0.0;
    int ok = 1, i;

    if (argc < 4) {
        fprintf(stderr, "usage: %s BINARY.so RESOURCE_URI GUID COMMAND...\n", argv[0]);
        return 2;
    }
    lib = OPEN_LIBRARY(argv[1]);
    if (!lib) { fprintf(stderr, "loading %s failed: %s\n", argv[1], LIBRARY_ERROR()); return 2; }
    LOAD(instantiate, "fmi2Instantiate"); LOAD(setup, "fmi2SetupExperiment");
    LOAD(enter, "fmi2EnterInitializationMode"); LOAD(exit_init, "fmi2ExitInitializationMode");
    LOAD(terminate, "fmi2Terminate"); LOAD(set_real, "fmi2SetReal"); LOAD(get_real, "fmi2GetReal");
    LOAD(set_integer, "fmi2SetInteger"); LOAD(do_step, "fmi2DoStep");
    LOAD(free_instance, "fmi2FreeInstance");
    LOAD(get_state, "fmi2GetFMUstate"); LOAD(set_state, "fmi2SetFMUstate");
    LOAD(free_state, "fmi2FreeFMUstate"); LOAD(state_size, "fmi2SerializedFMUstateSize");
    LOAD(serialize, "fmi2SerializeFMUstate"); LOAD(deserialize, "fmi2DeSerializeFMUstate");
    LOAD(real_status, "fmi2GetRealStatus");

    for (i = 4; i < argc; ++i) {
        char cmd[512], *expect, *arg[8] = {0};
        int n = 0, want = -1;
        fmi2Status st = fmi2OK;
        strncpy(cmd, argv[i], sizeof cmd - 1);
        cmd[sizeof cmd - 1] = '\0';
        if ((expect = strchr(cmd, '='))) { *expect = '\0'; want = atoi(expect + 1); }
        for (arg[n] = strtok(cmd, ":"); arg[n] && n < 7; arg[++n] = strtok(NULL, ":")) {}
        if (!strcmp(arg[0], "inst")) {
            c = instantiate(arg[1], 1, argv[3], argv[2], &callbacks, 0, 1);
            st = c ? fmi2OK : fmi2Fatal;
        } else if (!strcmp(arg[0], "setup")) {
            t = atof(arg[1]);
            st = setup(c, 0, 0.0, t, 0, 0.0);
        } else if (!strcmp(arg[0], "enter")) {
            st = enter(c);
        } else if (!strcmp(arg[0], "exit")) {
            st = exit_init(c);
        } else if (!strcmp(arg[0], "sr")) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(arg[1]);
            double v = atof(arg[2]);
            st = set_real(c, &vr, 1, &v);
        } else if (!strcmp(arg[0], "si")) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(arg[1]);
            int v = atoi(arg[2]);
            st = set_integer(c, &vr, 1, &v);
        } else if (!strcmp(arg[0], "gr") || !strcmp(arg[0], "grx")) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(arg[1]);
            double v = NAN;
            st = get_real(c, &vr, 1, &v);
            if (arg[0][2]) printf("grx %u %a\n", vr, v);
            else printf("gr %u %.17g\n", vr, v);
            if (!isfinite(v) && want < 0) ok = 0;
        } else if (!strcmp(arg[0], "step")) {
            st = do_step(c, atof(arg[1]), atof(arg[2]), 1);
            if (st <= fmi2Warning) t = atof(arg[1]) + atof(arg[2]);
        } else if (!strcmp(arg[0], "ramp")) {
            int k, steps = atoi(arg[1]);
            double h = atof(arg[2]), u0 = atof(arg[5]), du = atof(arg[6]), t0 = t;
            fmi2ValueReference vin = (fmi2ValueReference)atoi(arg[3]);
            fmi2ValueReference vout = (fmi2ValueReference)atoi(arg[4]);
            for (k = 0; k < steps && st <= fmi2Warning; ++k) {
                double u = u0 + k * du, y = NAN;
                st = set_real(c, &vin, 1, &u);
                if (st <= fmi2Warning) st = do_step(c, t, h, 1);
                t = t0 + (k + 1) * h; /* the grid as t0 + n h, never t += h */
                if (st <= fmi2Warning) st = get_real(c, &vout, 1, &y);
                printf("ramp %.17g %.17g %.17g\n", t, u, y);
                if (!isfinite(y)) ok = 0;
            }
        } else if (!strcmp(arg[0], "steps")) {
            int k, steps = atoi(arg[1]);
            double h = atof(arg[2]), t0 = t;
            for (k = 0; k < steps && st <= fmi2Warning; ++k) {
                st = do_step(c, t, h, 0);
                if (st <= fmi2Warning) t = t0 + (k + 1) * h;
            }
            printf("steps %d t %.17g\n", k, t);
        } else if (!strcmp(arg[0], "save")) {
            void *s = NULL;
            size_t n = 0;
            char *buf = NULL;
            FILE *f;
            st = get_state(c, &s);
            if (st <= fmi2Warning) st = state_size(c, s, &n);
            if (st <= fmi2Warning && !(buf = malloc(n))) st = fmi2Fatal;
            if (st <= fmi2Warning) st = serialize(c, s, buf, n);
            if (st <= fmi2Warning) {
                if (!(f = fopen(arg[1], "wb")) || fwrite(buf, 1, n, f) != n) st = fmi2Fatal;
                if (f) fclose(f);
            }
            if (s) free_state(c, &s);
            free(buf);
            printf("saved %zu bytes\n", n);
        } else if (!strcmp(arg[0], "load")) {
            void *s = NULL;
            size_t n = 0;
            char *buf = read_file(arg[1], &n);
            if (!buf) st = fmi2Fatal;
            else st = deserialize(c, buf, n, &s);
            if (st <= fmi2Warning) st = set_state(c, s);
            if (st <= fmi2Warning) st = real_status(c, 2 /* fmi2LastSuccessfulTime */, &t);
            if (s) free_state(c, &s);
            free(buf);
            printf("loaded %zu bytes t %.17g\n", n, t);
        } else if (!strcmp(arg[0], "term")) {
            st = terminate(c);
        } else if (!strcmp(arg[0], "free")) {
            free_instance(c);
            c = NULL;
        } else {
            fprintf(stderr, "unknown command %s\n", argv[i]);
            return 2;
        }
        printf("cmd %s status %d\n", argv[i], (int)st);
        if (want >= 0 ? (int)st != want : st > fmi2Warning) {
            printf("unexpected status %d for %s\n", (int)st, argv[i]);
            ok = 0;
            if (st >= fmi2Error && want < 0) break;
        }
        fflush(stdout);
    }
    CLOSE_LIBRARY(lib);
    return ok ? 0 : 1;
}
