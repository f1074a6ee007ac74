/*
 * A minimal FMI 3.0 co-simulation host in plain C, for tests/test_aarch64.py (built with gcc
 * and with aarch64-linux-gnu-gcc, the latter run under qemu-aarch64) and tests/test_win64.py
 * (built with mingw-w64, run under Wine).
 *
 *   host3 BINARY.so|BINARY.dll TOKEN N H EARLY VR,VR,...
 *
 * loads the FMU binary (dlopen RTLD_NOW | RTLD_LOCAL; LoadLibrary on Windows), instantiates
 * it for co-simulation (earlyReturnAllowed = EARLY, 0 or 1), initialises at t = 0 and takes N communication steps
 * to t_k = (k + 1) H; with EARLY, every early return is resumed towards t_k. After every step
 * it prints "k HEX..." (C99 %a: every bit) of the Float64 variables VR, and at the end
 * "early COUNT". Exit 0 when every call returned fmi3OK, else 1 (2: usage, loading).
 */
#include "library.h"
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi3Instance;
typedef unsigned int fmi3ValueReference;
typedef int fmi3Status;     /* fmi3OK = 0 */
typedef void (*Logger)(void *, fmi3Status, const char *, const char *);

static void logger(void *env, fmi3Status status, const char *category, const char *message) {
    (void)env;
    if (status != 0) printf("log %d %s: %s\n", status, category ? category : "", message);
}

#define LOAD(var, name) \
    if (!(*(void **)&var = LIBRARY_SYMBOL(lib, name))) { fprintf(stderr, "missing %s\n", name); return 2; }

int main(int argc, char **argv) {
    void *lib;
    fmi3Instance (*instantiate)(const char *, const char *, const char *, bool, bool, bool,
                                bool, const fmi3ValueReference *, size_t, void *, Logger,
                                void *);
    fmi3Status (*enter)(fmi3Instance, bool, double, double, bool, double);
    fmi3Status (*exit_init)(fmi3Instance), (*terminate)(fmi3Instance);
    fmi3Status (*get)(fmi3Instance, const fmi3ValueReference *, size_t, double *, size_t);
    fmi3Status (*do_step)(fmi3Instance, double, double, bool, bool *, bool *, bool *, double *);
    void (*free_instance)(fmi3Instance);
    fmi3ValueReference vr[256];
    double values[256], t = 0.0, h;
    size_t nvr = 0;
    long n, k, early_count = 0;
    int early, ok = 1;
    char *p;
    fmi3Instance c;

    if (argc != 7) {
        fprintf(stderr, "usage: %s BINARY.so TOKEN N H EARLY VR,VR,...\n", argv[0]);
        return 2;
    }
    n = strtol(argv[3], NULL, 10);
    h = strtod(argv[4], NULL);
    early = atoi(argv[5]);
    for (p = strtok(argv[6], ","); p && nvr < 256; p = strtok(NULL, ","))
        vr[nvr++] = (fmi3ValueReference)strtoul(p, NULL, 10);
    lib = OPEN_LIBRARY(argv[1]);
    if (!lib) { fprintf(stderr, "loading %s failed: %s\n", argv[1], LIBRARY_ERROR()); return 2; }
    LOAD(instantiate, "fmi3InstantiateCoSimulation");
    LOAD(enter, "fmi3EnterInitializationMode");
    LOAD(exit_init, "fmi3ExitInitializationMode");
    LOAD(terminate, "fmi3Terminate");
    LOAD(get, "fmi3GetFloat64");
    LOAD(do_step, "fmi3DoStep");
    LOAD(free_instance, "fmi3FreeInstance");
    c = instantiate("host3", argv[2], "", false, false, false, early != 0, NULL, 0, NULL,
                    logger, NULL);
    if (!c) { fprintf(stderr, "fmi3InstantiateCoSimulation failed\n"); return 1; }
    ok &= enter(c, false, 0.0, 0.0, false, 0.0) == 0;
    ok &= exit_init(c) == 0;
    for (k = 0; k < n && ok; ++k) {
        double t_k = (double)(k + 1) * h;
        for (;;) {
            bool event = false, stop = false, returned = false;
            double last = t;
            ok &= do_step(c, t, t_k - t, true, &event, &stop, &returned, &last) == 0;
            if (!ok || !returned) break;
            ++early_count;
            t = last;
        }
        t = t_k;
        ok &= get(c, vr, nvr, values, nvr) == 0;
        printf("%ld", k);
        for (size_t i = 0; i < nvr; ++i) printf(" %a", values[i]);
        printf("\n");
    }
    printf("early %ld\n", early_count);
    ok &= terminate(c) == 0;
    free_instance(c);
    CLOSE_LIBRARY(lib);
    return ok ? 0 : 1;
}
