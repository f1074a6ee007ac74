/*
 * gearfmu native FMU: the generic FMI 2.0 co-simulation layer (one file for every FMU; the
 * FMU state is in fmi2_state.c). What the layer's files share, the kernel ABI and the
 * instance, are described in fmi2_layer.h.
 */
#include "fmi2_layer.h"

const char *const GF_MODE_NAME[] = {"instantiated", "initialization mode", "step mode",
                                    "terminated", "error state"};
#define MODE_NAME GF_MODE_NAME
static const char *const TYPE_NAME[] = {"Real", "Integer", "Boolean", "String"};

/* ------------------------------------------------------------------ memory */
void *mem_alloc(const Instance *c, const fmi2CallbackFunctions *cb, size_t n) {
    const fmi2CallbackFunctions *f = c ? &c->cb : cb;
    if (f && f->allocateMemory) return f->allocateMemory(1, n);
    return calloc(1, n);
}

void mem_free(const Instance *c, void *p) {
    if (!p) return;
    if (c && c->cb.freeMemory) c->cb.freeMemory(p);
    else free(p);
}

/* ------------------------------------------------------------------ logging */
INTERNAL const char *status_category(fmi2Status s) {
    switch (s) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

INTERNAL int category_enabled(const Instance *c, const char *category) {
    int k;
    if (!c->logging_on) return 0;
    if (c->any_category) return 1;
    for (k = 0; k < N_CATEGORIES; ++k)
        if (c->cat_on[k] && (strcmp(CATEGORIES[k], "logAll") == 0 ||
                             strcmp(CATEGORIES[k], category) == 0))
            return 1;
    return 0;
}

/* Every message with a status other than fmi2OK reaches the host (as with the pythonfmu
 * backend); '%' is doubled because FMI loggers treat the message as a printf format. */
void log_msg(const Instance *c, fmi2Status status, const char *fmt, ...) {
    char msg[2048], esc[4100];
    const char *category = status_category(status);
    size_t i, j = 0;
    va_list ap;
    if (!c || !c->cb.logger) return;
    if (status == fmi2OK && !category_enabled(c, category)) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    for (i = 0; msg[i] && j + 2 < sizeof esc; ++i) {
        if (msg[i] == '%') esc[j++] = '%';
        esc[j++] = msg[i];
    }
    esc[j] = '\0';
    c->cb.logger(c->cb.componentEnvironment, c->name ? c->name : "", status, category, esc);
}

/* A double written like Python's repr(float): the shortest digits that read back exactly,
 * fixed notation for decimal exponents -4..15 (with ".0" when integral), else 1.5e-05. */
void py_repr(double x, char *out, size_t n) {
    char e[40];
    int p, exp10;
    if (isnan(x)) { snprintf(out, n, "nan"); return; }
    if (isinf(x)) { snprintf(out, n, x > 0 ? "inf" : "-inf"); return; }
    if (x == 0.0) { snprintf(out, n, signbit(x) ? "-0.0" : "0.0"); return; }
    for (p = 0; p < 17; ++p) {
        snprintf(e, sizeof e, "%.*e", p, x);
        if (strtod(e, NULL) == x) break;
    }
    exp10 = atoi(strchr(e, 'e') + 1);
    if (exp10 >= -4 && exp10 < 16) {
        int decimals = p - exp10;
        if (decimals < 0) decimals = 0;
        snprintf(out, n, "%.*f", decimals, x);
        if (!strchr(out, '.')) strncat(out, ".0", n - strlen(out) - 1);
    } else {
        snprintf(out, n, "%s", e);
    }
}

/* Expand a kernel message template with info[1..] (see the file comment). */
INTERNAL void format_template(const char *t, const double *args, int nargs, char *out, size_t n) {
    size_t j = 0;
    while (*t && j + 1 < n) {
        if (*t == '{') {
            const char *end = strchr(t, '}');
            char spec[32] = "", buf[64];
            int k;
            if (!end) break;
            k = atoi(t + 1);
            {
                const char *colon = memchr(t, ':', (size_t)(end - t));
                if (colon && (size_t)(end - colon) < sizeof spec)
                    memcpy(spec, colon + 1, (size_t)(end - colon - 1)), spec[end - colon - 1] = 0;
            }
            if (k < 0 || k >= nargs) snprintf(buf, sizeof buf, "?");
            else if (!spec[0]) py_repr(args[k], buf, sizeof buf);
            else if (strcmp(spec, "d") == 0) snprintf(buf, sizeof buf, "%lld", (long long)args[k]);
            else {
                char f[40];
                snprintf(f, sizeof f, "%%%s", spec);
                snprintf(buf, sizeof buf, f, args[k]);
            }
            {
                size_t L = strlen(buf);
                if (j + L >= n) L = n - j - 1;
                memcpy(out + j, buf, L);
                j += L;
            }
            t = end + 1;
        } else {
            out[j++] = *t++;
        }
    }
    out[j] = '\0';
}

void kernel_message(const Instance *c, char *out, size_t n) {
    int id = (int)c->info[0];
    if (id < 0 || id >= N_MESSAGES) { snprintf(out, n, "kernel message %d", id); return; }
    format_template(MSG_TEMPLATES[id], c->info + 1, NINFO - 1, out, n);
}

/* ------------------------------------------------------------------ helpers */
Instance *checked(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c || c->magic != INSTANCE_MAGIC) return NULL;
    return c;
}

INTERNAL void set_start_values(Instance *c) {
    int v;
    for (v = 0; v < NV; ++v) {
        c->r[v] = VAR_START_R[v];
        c->iv[v] = VAR_START_I[v];
    }
    memset(c->w, 0, sizeof c->w);
}

/* Why `value` is invalid for variable v (like gearfmu.fmi.variables.Variable.problem), or
 * 0 when valid; the text goes to out. */
int problem_real(int v, double x, char *out, size_t n) {
    int ok = isfinite(x);
    char val[64];
    if (ok && VAR_HAS_MIN[v]) ok = VAR_MIN_OPEN[v] ? x > VAR_MIN[v] : x >= VAR_MIN[v];
    if (ok && VAR_HAS_MAX[v]) ok = VAR_MAX_OPEN[v] ? x < VAR_MAX[v] : x <= VAR_MAX[v];
    if (ok) return 0;
    py_repr(x, val, sizeof val);
    snprintf(out, n, "%s '%s' = %s%s%s is invalid; valid range: %s", VAR_CAUSALITY[v],
             VAR_NAME[v], val, VAR_UNIT[v][0] ? " " : "", VAR_UNIT[v], VAR_RANGE[v]);
    return 1;
}

int problem_int(int v, int x, char *out, size_t n) {
    int ok = 1;
    if (VAR_HAS_MIN[v]) ok = VAR_MIN_OPEN[v] ? x > VAR_MIN[v] : x >= VAR_MIN[v];
    if (ok && VAR_HAS_MAX[v]) ok = VAR_MAX_OPEN[v] ? x < VAR_MAX[v] : x <= VAR_MAX[v];
    if (ok) return 0;
    snprintf(out, n, "%s '%s' = %d is invalid; valid range: %s", VAR_CAUSALITY[v],
             VAR_NAME[v], x, VAR_RANGE[v]);
    return 1;
}

/* Why `value` is refused for a parameter the native build fixes (VAR_FROZEN), or 0. */
int problem_frozen(int v, double xr, int xi, char *out, size_t n) {
    char val[64], start[64];
    if (!VAR_FROZEN[v]) return 0;
    if (VAR_TYPE[v] == T_REAL) {
        if (xr == VAR_START_R[v]) return 0;
        py_repr(xr, val, sizeof val), py_repr(VAR_START_R[v], start, sizeof start);
    } else {
        if (xi == VAR_START_I[v]) return 0;
        snprintf(val, sizeof val, "%d", xi), snprintf(start, sizeof start, "%d", VAR_START_I[v]);
    }
    snprintf(out, n, "parameter '%s' = %s: it is fixed at %s in the native build of %s (%s); "
             "build the FMU with --backend pythonfmu to change it", VAR_NAME[v], val, start,
             MODEL_IDENTIFIER, FROZEN_REASON);
    return 1;
}

INTERNAL int problem_of(int v, const double *r, const int32_t *iv, char *out, size_t n) {
    if (VAR_TYPE[v] == T_REAL) return problem_real(v, r[v], out, n);
    if (VAR_TYPE[v] == T_INTEGER) return problem_int(v, iv[v], out, n);
    return 0;
}

INTERNAL const char *why_not_settable(const Instance *c, int v, char *out, size_t n) {
    if (c->mode == M_TERMINATED || c->mode == M_ERROR)
        snprintf(out, n, "%s: no variable can be set in %s", VAR_WHAT[v], MODE_NAME[c->mode]);
    else if (VAR_FIXED_PARAMETER[v])
        snprintf(out, n, "%s cannot be set in %s; fixed parameters can only be set before "
                 "fmi2ExitInitializationMode", VAR_WHAT[v], MODE_NAME[c->mode]);
    else
        snprintf(out, n, "%s cannot be set in %s", VAR_WHAT[v], MODE_NAME[c->mode]);
    return out;
}

INTERNAL int settable(const Instance *c, int v) {
    if (c->mode > M_STEP) return 0;
    return VAR_SETTABLE[c->mode][v];
}

/* Non-finite Real outputs: their names, comma separated, in out; 0 if none. */
int nonfinite_outputs(const Instance *c, char *out, size_t n) {
    int v, bad = 0;
    size_t j = 0;
    out[0] = 0;
    for (v = 0; v < NV; ++v) {
        if (VAR_TYPE[v] == T_REAL && VAR_IS_OUTPUT[v] && !isfinite(c->r[v])) {
            char val[40];
            py_repr(c->r[v], val, sizeof val);
            j += (size_t)snprintf(out + j, j < n ? n - j : 0, "%s'%s': %s", bad ? ", " : "{",
                                  VAR_NAME[v], val);
            bad = 1;
            if (j >= n) break;
        }
    }
    if (bad && j + 2 < n) strcat(out, "}");
    return bad;
}

/* Calls a kernel; returns its code, or KERNEL_INTERNAL for an error raised on numba's error path. */
int run_calc(Instance *c) {
#if HAS_CALC
    int st;
    gf_take_python_error();
    st = KERNEL_CALC(c->r, c->iv, c->w, c->info);
    if (gf_take_python_error()) return KERNEL_INTERNAL;
    return st;
#else
    (void)c;
    return 0;
#endif
}

/* ------------------------------------------------------------------ FMI: common */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    size_t k;
    int j;
    CHECK_INSTANCE(comp, c);
    c->logging_on = loggingOn ? 1 : 0;
    memset(c->cat_on, 0, sizeof c->cat_on);
    c->any_category = nCategories == 0;
    for (k = 0; k < nCategories; ++k) {
        int found = 0;
        for (j = 0; j < N_CATEGORIES; ++j)
            if (categories[k] && strcmp(categories[k], CATEGORIES[j]) == 0) c->cat_on[j] = 1, found = 1;
        if (!found) {
            log_msg(c, fmi2Error, "fmi2SetDebugLogging: unknown log category '%s'",
                    categories[k] ? categories[k] : "(null)");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance *c;
    size_t n;
    (void)fmuResourceLocation; /* the native FMUs need no resources */
    (void)visible;
    if (!functions) return NULL;
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "",
                              fmi2Error, "logStatusError",
                              MODEL_IDENTIFIER ": only co-simulation is supported");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "",
                              fmi2Error, "logStatusError",
                              MODEL_IDENTIFIER ": wrong GUID %s (this binary is %s)",
                              fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    c = (Instance *)mem_alloc(NULL, functions, sizeof(Instance));
    if (!c) return NULL;
    memset(c, 0, sizeof *c);
    c->cb = *functions;
    n = strlen(instanceName ? instanceName : "") + 1;
    c->name = (char *)mem_alloc(c, NULL, n);
    if (!c->name) { mem_free(c, c); return NULL; }
    memcpy(c->name, instanceName ? instanceName : "", n);
    c->logging_on = loggingOn ? 1 : 0;
    c->any_category = 1;
    c->mode = M_INSTANTIATED;
    set_start_values(c);
    c->magic = INSTANCE_MAGIC;
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = checked(comp);
    size_t k;
    if (!c) return;
    for (k = 0; k < c->n_states; ++k) {
        c->states[k]->magic = 0;
        mem_free(c, c->states[k]);
    }
    mem_free(c, c->states);
    c->magic = 0;                     /* a later call with this pointer is refused */
    mem_free(c, c->name);
    mem_free(c, c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    CHECK_INSTANCE(comp, c);
    (void)toleranceDefined; (void)tolerance;
    if (c->mode != M_INSTANTIATED) {
        log_msg(c, fmi2Error, "fmi2SetupExperiment is not allowed in %s", MODE_NAME[c->mode]);
        return fmi2Error;
    }
    if (!isfinite(startTime)) {
        log_msg(c, fmi2Error, "fmi2SetupExperiment: startTime = %g is not finite", startTime);
        return fmi2Error;
    }
    if (stopTimeDefined && !(stopTime >= startTime && isfinite(stopTime))) {
        log_msg(c, fmi2Error, "fmi2SetupExperiment: stopTime = %g is not finite and >= "
                "startTime = %g", stopTime, startTime);
        return fmi2Error;
    }
    c->start_time = startTime;
    c->time = startTime;
    c->stop_defined = stopTimeDefined ? 1 : 0;
    c->stop_time = stopTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    CHECK_INSTANCE(comp, c);
    if (c->mode != M_INSTANTIATED) {
        log_msg(c, fmi2Error, "fmi2EnterInitializationMode is not allowed in %s",
                MODE_NAME[c->mode]);
        return fmi2Error;
    }
    c->mode = M_INIT;
#if HAS_ENTER
    gf_take_python_error();
    KERNEL_ENTER(c->r, c->iv, c->w, c->info);
    gf_take_python_error();
#endif
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    char msg[1024], bad[1024];
    int v, problems = 0, st = 0;
    CHECK_INSTANCE(comp, c);
    if (c->mode != M_INIT) {
        log_msg(c, fmi2Error, "fmi2ExitInitializationMode is not allowed in %s",
                MODE_NAME[c->mode]);
        return fmi2Error;
    }
    for (v = 0; v < NV; ++v) {
        if (!VAR_CHECKED[v]) continue;
        if (problem_of(v, c->r, c->iv, msg, sizeof msg)) {
            log_msg(c, fmi2Error, "%s: %s", MODEL_IDENTIFIER, msg);
            problems = 1;
        }
    }
    if (problems) { c->mode = M_ERROR; return fmi2Error; }
    memset(c->info, 0, sizeof c->info);
#if HAS_INIT
    gf_take_python_error();
    st = KERNEL_INIT(c->r, c->iv, c->w, c->start_time, c->info);
    if (gf_take_python_error()) st = KERNEL_INTERNAL;
#endif
    if (st == 0) st = run_calc(c);
    if (st == KERNEL_INTERNAL) {
        c->mode = M_ERROR;
        log_msg(c, fmi2Error, "%s: internal error in the initialisation kernel", MODEL_IDENTIFIER);
        return fmi2Error;
    }
    if (st != 0) {
        kernel_message(c, msg, sizeof msg);
        c->mode = M_ERROR;
        log_msg(c, fmi2Error, "%s: %s", MODEL_IDENTIFIER, msg);
        return fmi2Error;
    }
    if (nonfinite_outputs(c, bad, sizeof bad)) {
        c->mode = M_ERROR;
        log_msg(c, fmi2Error, "%s: initialisation gave non-finite outputs %s", MODEL_IDENTIFIER, bad);
        return fmi2Error;
    }
    c->mode = M_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    CHECK_INSTANCE(comp, c);
    c->mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    CHECK_INSTANCE(comp, c);
    c->mode = M_INSTANTIATED;
    c->time = c->start_time = c->stop_time = 0.0;
    c->stop_defined = 0;
    set_start_values(c);
    return fmi2OK;
}

/* ------------------------------------------------------------------ get / set */
INTERNAL fmi2Status bad_vr(Instance *c, const char *fn, int type, fmi2ValueReference vr) {
    log_msg(c, fmi2Error, "fmi2%s%s: no %s variable with value reference %u", fn,
            TYPE_NAME[type], TYPE_NAME[type], vr);
    return fmi2Error;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    size_t k;
    fmi2Status status = fmi2OK;
    CHECK_INSTANCE(comp, c);
    if (nvr && (!vr || !value)) return fmi2Error;
#if HAS_CALC
    if (run_calc(c) == KERNEL_INTERNAL) {
        log_msg(c, fmi2Error, "fmi2GetReal: internal error in the output kernel");
        status = fmi2Error;
    }
#endif
    for (k = 0; k < nvr; ++k) {
        if (vr[k] >= NV || VAR_TYPE[vr[k]] != T_REAL) {
            status = bad_vr(c, "Get", T_REAL, vr[k]);
            value[k] = NAN;
        } else {
            value[k] = c->r[vr[k]];
        }
    }
    return status;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    size_t k;
    fmi2Status status = fmi2OK;
    CHECK_INSTANCE(comp, c);
    if (nvr && (!vr || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k) {
        if (vr[k] >= NV || VAR_TYPE[vr[k]] != T_INTEGER) {
            status = bad_vr(c, "Get", T_INTEGER, vr[k]);
            value[k] = 0;
        } else {
            value[k] = c->iv[vr[k]];
        }
    }
    return status;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    size_t k;
    fmi2Status status = fmi2OK;
    CHECK_INSTANCE(comp, c);
    if (nvr && (!vr || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k) {
        if (vr[k] >= NV || VAR_TYPE[vr[k]] != T_BOOLEAN) {
            status = bad_vr(c, "Get", T_BOOLEAN, vr[k]);
            value[k] = fmi2False;
        } else {
            value[k] = c->iv[vr[k]] ? fmi2True : fmi2False;
        }
    }
    return status;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    size_t k;
    CHECK_INSTANCE(comp, c);
    for (k = 0; k < nvr; ++k) {
        if (value) value[k] = "";
        bad_vr(c, "Get", T_STRING, vr ? vr[k] : 0);   /* these FMUs have no String variables */
    }
    return nvr ? fmi2Error : fmi2OK;
}

/* The checks every fmi2Set* makes before changing anything (all or nothing). */
INTERNAL int set_check(Instance *c, const char *fn, int type, fmi2ValueReference vr,
                       double xr, int xi) {
    char why[1024];
    int v = (int)vr;
    if (vr >= NV || VAR_TYPE[v] != type) {
        log_msg(c, fmi2Error, "fmi2Set%s refused: no %s variable with value reference %u", fn,
                TYPE_NAME[type], vr);
        return 1;
    }
    if (!settable(c, v)) {
        log_msg(c, fmi2Error, "fmi2Set%s refused: %s", fn, why_not_settable(c, v, why, sizeof why));
        return 1;
    }
    if (problem_frozen(v, xr, xi, why, sizeof why)) {
        log_msg(c, fmi2Error, "fmi2Set%s refused: %s", fn, why);
        return 1;
    }
    if (c->mode == M_STEP) {
        if (type == T_REAL && problem_real(v, xr, why, sizeof why)) {
            log_msg(c, fmi2Error, "fmi2Set%s refused: %s", fn, why);
            return 1;
        }
        if (type == T_INTEGER && problem_int(v, xi, why, sizeof why)) {
            log_msg(c, fmi2Error, "fmi2Set%s refused: %s", fn, why);
            return 1;
        }
    }
    return 0;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    size_t k;
    int bad = 0;
    CHECK_INSTANCE(comp, c);
    if (nvr && (!vr || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k) bad |= set_check(c, "Real", T_REAL, vr[k], value[k], 0);
    if (bad) return fmi2Error;
    for (k = 0; k < nvr; ++k) c->r[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    size_t k;
    int bad = 0;
    CHECK_INSTANCE(comp, c);
    if (nvr && (!vr || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k) bad |= set_check(c, "Integer", T_INTEGER, vr[k], 0.0, value[k]);
    if (bad) return fmi2Error;
    for (k = 0; k < nvr; ++k) c->iv[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    size_t k;
    int bad = 0;
    CHECK_INSTANCE(comp, c);
    if (nvr && (!vr || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k) bad |= set_check(c, "Boolean", T_BOOLEAN, vr[k], 0.0, value[k] ? 1 : 0);
    if (bad) return fmi2Error;
    for (k = 0; k < nvr; ++k) c->iv[vr[k]] = value[k] ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    size_t k;
    CHECK_INSTANCE(comp, c);
    (void)value;
    for (k = 0; k < nvr; ++k)
        log_msg(c, fmi2Error, "fmi2SetString refused: no String variable with value reference %u",
                vr ? vr[k] : 0);
    return nvr ? fmi2Error : fmi2OK;
}

/* ------------------------------------------------------------------ co-simulation */
/* The inputs at the end of a step of size h: u + du/dt h for those with a derivative set
 * (the slot 0 leaves the input as it was, bit for bit, -0.0 included). */
INTERNAL void advance_inputs(Instance *c, double h) {
    int v;
    for (v = 0; v < NV; ++v)
        if (VAR_DU_SLOT[v] >= 0 && c->w[VAR_DU_SLOT[v]] != 0.0)
            c->r[v] += c->w[VAR_DU_SLOT[v]] * h;
}

INTERNAL void clear_input_derivatives(Instance *c) {
    int v;
    for (v = 0; v < NV; ++v)
        if (VAR_DU_SLOT[v] >= 0) c->w[VAR_DU_SLOT[v]] = 0.0;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    char msg[1024], ts[40], hs[40], now[40];
    int st = 0;
    CHECK_INSTANCE(comp, c);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c->mode != M_STEP) {
        log_msg(c, fmi2Error, "fmi2DoStep is not allowed in %s", MODE_NAME[c->mode]);
        return fmi2Error;
    }
    /* the times as Python writes them, for messages only (formatting costs microseconds) */
#define FORMAT_TIMES() (py_repr(t, ts, sizeof ts), py_repr(h, hs, sizeof hs), \
                        py_repr(c->time, now, sizeof now))
    if (!(isfinite(h) && h > 0.0)) {
        FORMAT_TIMES();
        log_msg(c, fmi2Error, "fmi2DoStep: communication step size %s must be > 0", hs);
        return fmi2Error;
    }
    /* written so that a NaN communication point is refused too */
    if (!(fabs(t - c->time) <= 1e-9 * fmax(1.0, fabs(c->time)))) {
        FORMAT_TIMES();
        log_msg(c, fmi2Error, "fmi2DoStep: currentCommunicationPoint = %s s but the FMU is at "
                "t = %s s (set an FMU state to go back)", ts, now);
        return fmi2Error;
    }
    if (!(t + h > t)) {
        FORMAT_TIMES();
        log_msg(c, fmi2Error, "fmi2DoStep: step size %s s is below the resolution of the time "
                "t = %s s", hs, ts);
        return fmi2Error;
    }
    memcpy(c->r_save, c->r, sizeof c->r);
    memcpy(c->iv_save, c->iv, sizeof c->iv);
    memcpy(c->w_save, c->w, sizeof c->w);
    memset(c->info, 0, sizeof c->info);
#if HAS_STEP
    gf_take_python_error();
    st = KERNEL_STEP(c->r, c->iv, c->w, t, h, c->info);
    if (gf_take_python_error()) st = KERNEL_INTERNAL;
#endif
    if (st == 0) advance_inputs(c, h);
    if (st == 0) st = run_calc(c);
    if (st != 0) {
        FORMAT_TIMES();
        memcpy(c->r, c->r_save, sizeof c->r);
        memcpy(c->iv, c->iv_save, sizeof c->iv);
        memcpy(c->w, c->w_save, sizeof c->w);
        if (st == 1) {
            kernel_message(c, msg, sizeof msg);
            log_msg(c, fmi2Discard, "%s: step t = %s s, h = %s s discarded, state kept at t = %s s: %s",
                    MODEL_IDENTIFIER, ts, hs, ts, msg);
            return fmi2Discard;
        }
        c->mode = M_ERROR;
        if (st == KERNEL_INTERNAL)
            log_msg(c, fmi2Error, "%s: internal error in the step kernel at t = %s s", MODEL_IDENTIFIER, ts);
        else {
            kernel_message(c, msg, sizeof msg);
            log_msg(c, fmi2Error, "%s: step at t = %s s failed: %s", MODEL_IDENTIFIER, ts, msg);
        }
        return fmi2Error;
    }
    if (nonfinite_outputs(c, msg, sizeof msg)) {
        char bad[1024];
        FORMAT_TIMES();
        snprintf(bad, sizeof bad, "%s", msg);
        memcpy(c->r, c->r_save, sizeof c->r);
        memcpy(c->iv, c->iv_save, sizeof c->iv);
        memcpy(c->w, c->w_save, sizeof c->w);
        log_msg(c, fmi2Discard, "%s: step t = %s s, h = %s s discarded: non-finite outputs %s",
                MODEL_IDENTIFIER, ts, hs, bad);
        return fmi2Discard;
    }
    clear_input_derivatives(c);
    c->time = t + h;
    return fmi2OK;
#undef FORMAT_TIMES
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    CHECK_INSTANCE(comp, c);
    log_msg(c, fmi2Error, "fmi2CancelStep: doStep is synchronous in this FMU");
    return fmi2Error;
}

/* Input derivatives (FMI 2.0 section 4.2.1): first order, into the work-array slot of each
 * interpolating input (VAR_DU_SLOT); all or nothing, in step mode, as fmi2SetReal checks. */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    static const char fn[] = "fmi2SetRealInputDerivatives refused";
    char val[40];
    size_t k;
    int bad = 0;
    CHECK_INSTANCE(comp, c);
    if (nvr && (!vr || !order || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k) {
        int v = (int)vr[k];
        if (vr[k] >= NV || VAR_DU_SLOT[v] < 0)
            log_msg(c, fmi2Error, "%s: no Real input with value reference %u that interpolates"
                    " (canInterpolateInputs)", fn, vr[k]), bad = 1;
        else if (c->mode != M_STEP)
            log_msg(c, fmi2Error, "%s: input derivatives can only be set in step mode, not in "
                    "%s", fn, MODE_NAME[c->mode]), bad = 1;
        else if (order[k] != 1)
            log_msg(c, fmi2Error, "%s: order %d of input '%s': only first derivatives (order 1)",
                    fn, (int)order[k], VAR_NAME[v]), bad = 1;
        else if (!isfinite(value[k]))
            py_repr(value[k], val, sizeof val),
            log_msg(c, fmi2Error, "%s: derivative of input '%s' = %s is not finite", fn,
                    VAR_NAME[v], val), bad = 1;
    }
    if (bad) return fmi2Error;
    for (k = 0; k < nvr; ++k) c->w[VAR_DU_SLOT[vr[k]]] = value[k];
    return fmi2OK;
}

/* Output derivatives (order 1) of the outputs VAR_HAS_DY by the deriv kernel, at the
 * current state, in step mode. */
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    static const char fn[] = "fmi2GetRealOutputDerivatives";
    double d[NV];
    char msg[1024];
    size_t k;
    int st = 0;
    CHECK_INSTANCE(comp, c);
    if (nvr && (!vr || !order || !value)) return fmi2Error;
    if (c->mode != M_STEP) {
        log_msg(c, fmi2Error, "%s is not allowed in %s", fn, MODE_NAME[c->mode]);
        return fmi2Error;
    }
    for (k = 0; k < nvr; ++k) {
        if (vr[k] >= NV || !VAR_HAS_DY[vr[k]]) {
            log_msg(c, fmi2Error, "%s: no Real output with value reference %u that gives "
                    "derivatives", fn, vr[k]);
            return fmi2Error;
        }
        if (order[k] != 1) {
            log_msg(c, fmi2Error, "%s: order %d of output '%s': maxOutputDerivativeOrder is 1",
                    fn, (int)order[k], VAR_NAME[vr[k]]);
            return fmi2Error;
        }
    }
    memset(d, 0, sizeof d);
    memset(c->info, 0, sizeof c->info);
    st = run_calc(c);
#if HAS_DERIV
    if (st == 0) {
        gf_take_python_error();
        st = KERNEL_DERIV(c->r, c->iv, c->w, d, c->info);
        if (gf_take_python_error()) st = KERNEL_INTERNAL;
    }
#endif
    if (st != 0) {
        if (st == KERNEL_INTERNAL) snprintf(msg, sizeof msg, "internal error in the kernel");
        else kernel_message(c, msg, sizeof msg);
        log_msg(c, fmi2Error, "%s: %s: %s", fn, MODEL_IDENTIFIER, msg);
        return fmi2Error;
    }
    for (k = 0; k < nvr; ++k) value[k] = d[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    CHECK_INSTANCE(comp, c);
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    log_msg(c, fmi2Error, "fmi2GetDirectionalDerivative: not provided by this FMU");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    CHECK_INSTANCE(comp, c);
    (void)s; (void)value;
    log_msg(c, fmi2Error, "fmi2GetStatus: doStep is synchronous in this FMU");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    CHECK_INSTANCE(comp, c);
    if (s == fmi2LastSuccessfulTime && value) { *value = c->time; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    CHECK_INSTANCE(comp, c);
    (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK_INSTANCE(comp, c);
    if (s == fmi2Terminated && value) { *value = fmi2False; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    CHECK_INSTANCE(comp, c);
    (void)s; (void)value;
    return fmi2Discard;
}
