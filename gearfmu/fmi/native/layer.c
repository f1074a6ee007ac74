/*
 * gearfmu native FMU: the core of the generic co-simulation layer (one file for every FMU
 * and both FMI versions; the FMU state is in state.c, the FMI 2.0 and FMI 3.0 functions in
 * fmi2_layer.c and fmi3_layer.c). What the layer's files share, the kernel ABI and the
 * instance, are described in layer.h.
 */
#include "layer.h"

const char *const GF_MODE_NAME[] = {"instantiated", "initialization mode", "step mode",
                                    "terminated", "error state"};
#define MODE_NAME GF_MODE_NAME
#define TYPE_NAME c->face->type

const Face GF_FACE2 = {2, "fmi2", {"Real", "Integer", "Boolean", "String"}, "FMUstate",
                       "DeSerialize", sizeof(fmi2Boolean)};
const Face GF_FACE3 = {3, "fmi3", {"Float64", "Int32", "Boolean", "String"}, "FMUState",
                       "Deserialize", sizeof(fmi3Boolean)};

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

/* Every message with a status other than OK reaches the host (as with the pythonfmu
 * backend). FMI 2: '%' is doubled because FMI 2 loggers treat the message as a printf
 * format; FMI 3's logMessage takes the message as it is. */
void log_msg(const Instance *c, fmi2Status status, const char *fmt, ...) {
    char msg[2048], esc[4100];
    const char *category = status_category(status);
    size_t i, j = 0;
    va_list ap;
    if (!c || !(c->face->version == 3 ? c->logger3 != NULL : c->cb.logger != NULL)) return;
    if (status == fmi2OK && !category_enabled(c, category)) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (c->face->version == 3) {
        c->logger3(c->env3, (fmi3Status)status, category, msg);
        return;
    }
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
                 "%sExitInitializationMode", VAR_WHAT[v], MODE_NAME[c->mode], c->face->fmi);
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

/* ------------------------------------------------------------------ instance */
/* A new instance in the instantiated state (NULL when out of memory); `cb`: FMI 2's memory
 * and logger callbacks, NULL for FMI 3 (the face sets its logger). */
Instance *gf_new_instance(const Face *face, const char *name, int logging_on,
                          const fmi2CallbackFunctions *cb) {
    Instance *c = (Instance *)mem_alloc(NULL, cb, sizeof(Instance));
    size_t n = strlen(name ? name : "") + 1;
    if (!c) return NULL;
    memset(c, 0, sizeof *c);
    c->face = face;
    if (cb) c->cb = *cb;
    c->name = (char *)mem_alloc(c, NULL, n);
    if (!c->name) { mem_free(c, c); return NULL; }
    memcpy(c->name, name ? name : "", n);
    c->logging_on = logging_on ? 1 : 0;
    c->any_category = 1;
    c->mode = M_INSTANTIATED;
    set_start_values(c);
    c->magic = INSTANCE_MAGIC;
    return c;
}

void gf_free_instance(Instance *c) {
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

fmi2Status gf_set_debug_logging(Instance *c, int on, size_t n, const char *const categories[]) {
    size_t k;
    int j;
    c->logging_on = on ? 1 : 0;
    memset(c->cat_on, 0, sizeof c->cat_on);
    c->any_category = n == 0;
    for (k = 0; k < n; ++k) {
        int found = 0;
        for (j = 0; j < N_CATEGORIES; ++j)
            if (categories[k] && strcmp(categories[k], CATEGORIES[j]) == 0) c->cat_on[j] = 1, found = 1;
        if (!found) {
            log_msg(c, fmi2Error, "%sSetDebugLogging: unknown log category '%s'", c->face->fmi,
                    categories[k] ? categories[k] : "(null)");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ initialisation */
fmi2Status gf_setup_experiment(Instance *c, const char *fn, double startTime,
                               int stopTimeDefined, double stopTime) {
    if (c->mode != M_INSTANTIATED) {
        log_msg(c, fmi2Error, "%s is not allowed in %s", fn, MODE_NAME[c->mode]);
        return fmi2Error;
    }
    if (!isfinite(startTime)) {
        log_msg(c, fmi2Error, "%s: startTime = %g is not finite", fn, startTime);
        return fmi2Error;
    }
    if (stopTimeDefined && !(stopTime >= startTime && isfinite(stopTime))) {
        log_msg(c, fmi2Error, "%s: stopTime = %g is not finite and >= startTime = %g", fn,
                stopTime, startTime);
        return fmi2Error;
    }
    c->start_time = startTime;
    c->time = startTime;
    c->stop_defined = stopTimeDefined ? 1 : 0;
    c->stop_time = stopTime;
    return fmi2OK;
}

fmi2Status gf_enter_initialization(Instance *c, const char *fn) {
    if (c->mode != M_INSTANTIATED) {
        log_msg(c, fmi2Error, "%s is not allowed in %s", fn, MODE_NAME[c->mode]);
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

fmi2Status gf_exit_initialization(Instance *c, const char *fn) {
    char msg[1024], bad[1024];
    int v, problems = 0, st = 0;
    if (c->mode != M_INIT) {
        log_msg(c, fmi2Error, "%s is not allowed in %s", fn, MODE_NAME[c->mode]);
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

fmi2Status gf_terminate(Instance *c) {
    c->mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status gf_reset(Instance *c) {
    c->mode = M_INSTANTIATED;
    c->time = c->start_time = c->stop_time = 0.0;
    c->stop_defined = 0;
    set_start_values(c);
    return fmi2OK;
}

/* ------------------------------------------------------------------ get / set */
INTERNAL fmi2Status bad_vr(Instance *c, const char *fn, int type, unsigned int vr) {
    log_msg(c, fmi2Error, "%s%s%s: no %s variable with value reference %u", c->face->fmi, fn,
            TYPE_NAME[type], TYPE_NAME[type], vr);
    return fmi2Error;
}

/* The face's Boolean k of array p (fmi2Boolean: int; fmi3Boolean: bool) */
INTERNAL int get_boolean(const Instance *c, const void *p, size_t k) {
    if (c->face->boolean_size == sizeof(fmi3Boolean)) return ((const fmi3Boolean *)p)[k] ? 1 : 0;
    return ((const fmi2Boolean *)p)[k] ? 1 : 0;
}

INTERNAL void put_boolean(const Instance *c, void *p, size_t k, int x) {
    if (c->face->boolean_size == sizeof(fmi3Boolean)) ((fmi3Boolean *)p)[k] = x ? true : false;
    else ((fmi2Boolean *)p)[k] = x ? fmi2True : fmi2False;
}

fmi2Status gf_get(Instance *c, int type, const unsigned int vr[], size_t nvr, void *values) {
    size_t k;
    fmi2Status status = fmi2OK;
    if (nvr && (!vr || !values)) return fmi2Error;
#if HAS_CALC
    if (type == T_REAL && run_calc(c) == KERNEL_INTERNAL) {
        log_msg(c, fmi2Error, "%sGet%s: internal error in the output kernel", c->face->fmi,
                TYPE_NAME[T_REAL]);
        status = fmi2Error;
    }
#endif
    for (k = 0; k < nvr; ++k) {
        int ok = vr[k] < NV && VAR_TYPE[vr[k]] == type;
        if (type == T_REAL && vr[k] == VR_TIME && c->face->version == 3) {
            /* FMI 3's independent variable (in intermediate update: the update's time) */
            ((double *)values)[k] = c->in_update ? c->update_time : c->time;
            continue;
        }
        if (ok && c->in_update && !(VAR_INTERMEDIATE[vr[k]] && c->required[vr[k]])) {
            log_msg(c, fmi2Error, "%sGet%s in intermediate update mode: '%s' is not %s", c->face->fmi,
                    TYPE_NAME[type], VAR_NAME[vr[k]], VAR_INTERMEDIATE[vr[k]]
                    ? "in requiredIntermediateVariables" : "an intermediate variable");
            status = fmi2Error;
            if (type == T_REAL) ((double *)values)[k] = NAN;
            else if (type == T_INTEGER) ((int32_t *)values)[k] = 0;
            else put_boolean(c, values, k, 0);
            continue;
        }
        if (!ok) status = bad_vr(c, "Get", type, vr[k]);
        if (type == T_REAL) ((double *)values)[k] = ok ? c->r[vr[k]] : NAN;
        else if (type == T_INTEGER) ((int32_t *)values)[k] = ok ? c->iv[vr[k]] : 0;
        else put_boolean(c, values, k, ok ? c->iv[vr[k]] : 0);
    }
    return status;
}

fmi2Status gf_get_string(Instance *c, const unsigned int vr[], size_t nvr, const char *values[]) {
    size_t k;
    for (k = 0; k < nvr; ++k) {
        if (values) values[k] = "";
        bad_vr(c, "Get", T_STRING, vr ? vr[k] : 0);   /* these FMUs have no String variables */
    }
    return nvr ? fmi2Error : fmi2OK;
}

/* The checks every Set makes before changing anything (all or nothing). */
INTERNAL int set_check(Instance *c, int type, unsigned int vr, double xr, int xi) {
    char why[1024];
    const char *fmi = c->face->fmi, *fn = TYPE_NAME[type];
    int v = (int)vr;
    if (vr >= NV || VAR_TYPE[v] != type) {
        log_msg(c, fmi2Error, "%sSet%s refused: no %s variable with value reference %u", fmi, fn,
                TYPE_NAME[type], vr);
        return 1;
    }
    if (!settable(c, v)) {
        log_msg(c, fmi2Error, "%sSet%s refused: %s", fmi, fn, why_not_settable(c, v, why, sizeof why));
        return 1;
    }
    if (problem_frozen(v, xr, xi, why, sizeof why)) {
        log_msg(c, fmi2Error, "%sSet%s refused: %s", fmi, fn, why);
        return 1;
    }
    if (c->mode == M_STEP) {
        if ((type == T_REAL && problem_real(v, xr, why, sizeof why)) ||
            (type == T_INTEGER && problem_int(v, xi, why, sizeof why))) {
            log_msg(c, fmi2Error, "%sSet%s refused: %s", fmi, fn, why);
            return 1;
        }
    }
    return 0;
}

fmi2Status gf_set(Instance *c, int type, const unsigned int vr[], size_t nvr, const void *values) {
    size_t k;
    int bad = 0;
    if (nvr && (!vr || !values)) return fmi2Error;
    if (nvr && c->in_update) {
        log_msg(c, fmi2Error, "%sSet%s refused in intermediate update mode: this FMU has no "
                "intermediate inputs", c->face->fmi, TYPE_NAME[type]);
        return fmi2Error;
    }
    for (k = 0; k < nvr; ++k) {
        if (type == T_REAL) bad |= set_check(c, type, vr[k], ((const double *)values)[k], 0);
        else if (type == T_INTEGER) bad |= set_check(c, type, vr[k], 0.0, ((const int32_t *)values)[k]);
        else bad |= set_check(c, type, vr[k], 0.0, get_boolean(c, values, k));
    }
    if (bad) return fmi2Error;
    for (k = 0; k < nvr; ++k) {
        if (type == T_REAL) c->r[vr[k]] = ((const double *)values)[k];
        else if (type == T_INTEGER) c->iv[vr[k]] = ((const int32_t *)values)[k];
        else c->iv[vr[k]] = get_boolean(c, values, k);
    }
    return fmi2OK;
}

fmi2Status gf_set_string(Instance *c, const unsigned int vr[], size_t nvr) {
    size_t k;
    for (k = 0; k < nvr; ++k)
        log_msg(c, fmi2Error, "%sSetString refused: no String variable with value reference %u",
                c->face->fmi, vr ? vr[k] : 0);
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

/* The step from t to t + h (the face's DoStep): OK, Discard (the instance stays at t) or
 * Error (the error state). With early return allowed (FMI 3.0) an OK step may end at an
 * event of the model before t + h: returned_early, the instance's time the event's. */
fmi2Status gf_do_step(Instance *c, double t, double h) {
    char msg[1024], ts[40], hs[40], now[40], event[512];
    const char *fmi = c->face->fmi;
    double t_event = t + h;      /* where the step ends: t + h, or an event's time */
    int st = 0;
    if (c->mode != M_STEP || c->in_update) {
        log_msg(c, fmi2Error, "%sDoStep is not allowed in %s", fmi,
                c->in_update ? "intermediate update mode" : MODE_NAME[c->mode]);
        return fmi2Error;
    }
    /* the times as Python writes them, for messages only (formatting costs microseconds) */
#define FORMAT_TIMES() (py_repr(t, ts, sizeof ts), py_repr(h, hs, sizeof hs), \
                        py_repr(c->time, now, sizeof now))
    if (!(isfinite(h) && h > 0.0)) {
        FORMAT_TIMES();
        log_msg(c, fmi2Error, "%sDoStep: communication step size %s must be > 0", fmi, hs);
        return fmi2Error;
    }
    /* written so that a NaN communication point is refused too */
    if (!(fabs(t - c->time) <= 1e-9 * fmax(1.0, fabs(c->time)))) {
        FORMAT_TIMES();
        log_msg(c, fmi2Error, "%sDoStep: currentCommunicationPoint = %s s but the FMU is at "
                "t = %s s (set an FMU state to go back)", fmi, ts, now);
        return fmi2Error;
    }
    if (!(t + h > t)) {
        FORMAT_TIMES();
        log_msg(c, fmi2Error, "%sDoStep: step size %s s is below the resolution of the time "
                "t = %s s", fmi, hs, ts);
        return fmi2Error;
    }
    memcpy(c->r_save, c->r, sizeof c->r);
    memcpy(c->iv_save, c->iv, sizeof c->iv);
    memcpy(c->w_save, c->w, sizeof c->w);
    memset(c->info, 0, sizeof c->info);
    c->returned_early = 0;
    c->n_crossings = 0;
    c->info[1] = c->step_flags;
#if HAS_STEP
    gf_take_python_error();
    st = KERNEL_STEP(c->r, c->iv, c->w, t, h, c->info);
    if (gf_take_python_error()) st = KERNEL_INTERNAL;
#endif
    if (c->step_flags & STEP_SECTIONS) {
        c->n_crossings = (int)c->info[14];
        c->t_crossing = c->info[15];
    }
    if (st == KERNEL_EARLY) {
        /* stopped at an event of the model at t_event = info[1] in (t, t + h) */
        t_event = c->info[1];
        if (!(t_event >= t && t_event <= t + h)) {
            st = KERNEL_INTERNAL;
        } else {
            kernel_message(c, event, sizeof event);
            c->returned_early = 1;
            st = 0;
        }
    }
    if (st == 0) advance_inputs(c, c->returned_early ? t_event - t : h);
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
    c->time = t_event;
    if (c->returned_early) log_msg(c, fmi2OK, "%s: %s", MODEL_IDENTIFIER, event);
    return fmi2OK;
#undef FORMAT_TIMES
}

/* Output derivatives (order 1) of the outputs VAR_HAS_DY by the deriv kernel, at the
 * current state, in step mode. */
fmi2Status gf_output_derivatives(Instance *c, const char *fn, const unsigned int vr[],
                                 size_t nvr, const int32_t order[], double value[]) {
    double d[NV];
    char msg[1024];
    size_t k;
    int st = 0;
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
