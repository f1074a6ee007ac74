/*
 * gearfmu native FMU: the FMU state (fmi2GetFMUstate ... fmi2DeSerializeFMUstate, and FMI
 * 3.0's fmi3GetFMUState ... fmi3DeserializeFMUState: the faces call the gf_* functions at
 * the end, one format for both), and the checks every state passes before an instance
 * takes its values (docs/fmu-state.md).
 *
 * FMU state bytes (fmi2SerializeFMUstate; also the in-memory fmi2FMUstate), little-endian,
 * layout version 1:
 *   0  char[8]  magic "GFMUSTAT"
 *   8  uint32   layout version (GF_LAYOUT_VERSION)
 *   12 uint32   header size (96)
 *   16 char[40] GUID of the FMU, NUL padded
 *   56 uint64   payload size in bytes
 *   64 uint64   FNV-1a 64-bit checksum of the payload
 *   72 uint32   NV, 76 uint32 NW
 *   80 uint32[4] reserved (0)
 *   96 payload: double time, start_time, stop_time; int32 mode, stop_defined;
 *      double r[NV]; int32 i[NV] (then 4 bytes of 0 if NV is odd); double w[NW]
 * The checksum detects corruption, not a forged state: nothing read is trusted. A state is
 * restored (validate) into a scratch copy of the instance, and the instance takes its
 * values only when every check passed:
 *   1. the header: magic, version, sizes, GUID, checksum (check_state);
 *   2. the FMI state: a mode the call sequence can reach and restore (instantiated,
 *      initialization mode, step mode, terminated; not the error state), time, start and
 *      stop time finite with start <= time <= stop (check_times);
 *   3. every variable as fmi2SetReal/SetInteger/SetBoolean would check it, with the same
 *      messages: frozen parameters at their value, Booleans 0 or 1, and once initialised
 *      (step mode, terminated) every Real finite and every value in its declared range
 *      (check_values);
 *   4. the work array: before initialisation it holds no derived value yet (set to 0);
 *      after, the kernel `restore` recomputes every derived value from the parameters (the
 *      init code paths, the same rule checks and messages) and checks what cannot be
 *      recomputed (the integrator state, the step size, counts and flags); then the outputs
 *      with direct feedthrough (calc) and no non-finite output.
 */
#include "layer.h"

#define GF_LAYOUT_VERSION 1u
#define HEADER_SIZE 96u
#define TIME_SLACK(x) (1e-9 * fmax(1.0, fabs(x)))   /* fmi2DoStep's communication-point slack */

#define PAYLOAD_SIZE (3 * 8 + 2 * 4 + 8 * NV + 4 * NV + ((NV % 2) ? 4 : 0) + 8 * NW)
#define STATE_BYTES (HEADER_SIZE + PAYLOAD_SIZE)

INTERNAL uint64_t fnv1a(const unsigned char *p, size_t n) {
    uint64_t h = 1469598103934665603ULL;
    size_t k;
    for (k = 0; k < n; ++k) { h ^= p[k]; h *= 1099511628211ULL; }
    return h;
}

INTERNAL void put(unsigned char **p, const void *src, size_t n) { memcpy(*p, src, n); *p += n; }
INTERNAL void get(const unsigned char **p, void *dst, size_t n) { memcpy(dst, *p, n); *p += n; }

INTERNAL void write_state(const Instance *c, unsigned char *out) {
    unsigned char *p = out + HEADER_SIZE;
    uint32_t u;
    uint64_t q;
    int32_t m = c->mode, sd = c->stop_defined, zero = 0;
    char guid[40] = {0};
    put(&p, &c->time, 8); put(&p, &c->start_time, 8); put(&p, &c->stop_time, 8);
    put(&p, &m, 4); put(&p, &sd, 4);
    put(&p, c->r, 8 * NV);
    put(&p, c->iv, 4 * NV);
    if (NV % 2) put(&p, &zero, 4);
    put(&p, c->w, 8 * NW);
    p = out;
    memcpy(p, "GFMUSTAT", 8); p += 8;
    u = GF_LAYOUT_VERSION; put(&p, &u, 4);
    u = HEADER_SIZE; put(&p, &u, 4);
    strncpy(guid, MODEL_GUID, sizeof guid - 1); put(&p, guid, 40);
    q = PAYLOAD_SIZE; put(&p, &q, 8);
    q = fnv1a(out + HEADER_SIZE, PAYLOAD_SIZE); put(&p, &q, 8);
    u = NV; put(&p, &u, 4);
    u = NW; put(&p, &u, 4);
    memset(p, 0, 16);
}

/* Checks a serialized state; the reason in why (0 when usable). */
INTERNAL int check_state(const unsigned char *b, size_t n, char *why, size_t nw) {
    uint32_t version, hsize, nv, nw_;
    uint64_t psize, sum;
    char guid[41] = {0};
    const unsigned char *p = b + 8;
    if (n < 8 || memcmp(b, "GFMUSTAT", 8) != 0) {
        snprintf(why, nw, "not a gearfmu native FMU state (no GFMUSTAT header; %zu bytes)", n);
        return 1;
    }
    if (n < HEADER_SIZE) {
        snprintf(why, nw, "truncated: %zu bytes, shorter than the %u-byte header", n, HEADER_SIZE);
        return 1;
    }
    get(&p, &version, 4); get(&p, &hsize, 4); get(&p, guid, 40);
    get(&p, &psize, 8); get(&p, &sum, 8); get(&p, &nv, 4); get(&p, &nw_, 4);
    if (version != GF_LAYOUT_VERSION || hsize != HEADER_SIZE) {
        snprintf(why, nw, "state layout version %u (header %u bytes); this FMU reads version %u",
                 version, hsize, GF_LAYOUT_VERSION);
        return 1;
    }
    if (strcmp(guid, MODEL_GUID) != 0) {
        snprintf(why, nw, "the state belongs to another FMU (GUID %s), not to %s (GUID %s)",
                 guid, MODEL_IDENTIFIER, MODEL_GUID);
        return 1;
    }
    if (nv != NV || nw_ != NW || psize != PAYLOAD_SIZE) {
        snprintf(why, nw, "inconsistent sizes in the header (%u variables, %u work values, "
                 "%llu bytes)", nv, nw_, (unsigned long long)psize);
        return 1;
    }
    if (n != STATE_BYTES) {
        snprintf(why, nw, "%s: %zu bytes, expected %u", n < STATE_BYTES ? "truncated" : "too long",
                 n, (unsigned)STATE_BYTES);
        return 1;
    }
    if (fnv1a(b + HEADER_SIZE, PAYLOAD_SIZE) != sum) {
        snprintf(why, nw, "checksum mismatch: the state is corrupted");
        return 1;
    }
    return 0;
}

INTERNAL void read_state(Instance *c, const unsigned char *b) {
    const unsigned char *p = b + HEADER_SIZE;
    int32_t m, sd, zero;
    get(&p, &c->time, 8); get(&p, &c->start_time, 8); get(&p, &c->stop_time, 8);
    get(&p, &m, 4); get(&p, &sd, 4);
    c->mode = m;
    c->stop_defined = sd;
    get(&p, c->r, 8 * NV);
    get(&p, c->iv, 4 * NV);
    if (NV % 2) get(&p, &zero, 4);
    get(&p, c->w, 8 * NW);
}

/* 2. the FMI state of the restored instance s. */
INTERNAL int check_times(const Instance *s, char *why, size_t nw) {
    char a[40], b[40];
    if (s->mode < M_INSTANTIATED || s->mode > M_TERMINATED) {
        snprintf(why, nw, "mode = %d is invalid; valid range: 0 (instantiated), 1 "
                 "(initialization mode), 2 (step mode), 3 (terminated)%s", s->mode,
                 s->mode == M_ERROR ? ": a state taken in the error state cannot be restored" : "");
        return 1;
    }
    if (s->stop_defined != 0 && s->stop_defined != 1) {
        snprintf(why, nw, "stop_defined = %d is invalid; valid range: 0 or 1", s->stop_defined);
        return 1;
    }
    if (!isfinite(s->start_time)) {
        py_repr(s->start_time, a, sizeof a);
        snprintf(why, nw, "start_time = %s s is invalid; valid range: finite", a);
        return 1;
    }
    if (s->stop_defined && !(s->stop_time >= s->start_time && isfinite(s->stop_time))) {
        py_repr(s->stop_time, a, sizeof a), py_repr(s->start_time, b, sizeof b);
        snprintf(why, nw, "stop_time = %s s is invalid; valid range: finite, >= start_time = "
                 "%s s", a, b);
        return 1;
    }
    if (!(isfinite(s->time) && s->time >= s->start_time - TIME_SLACK(s->start_time) &&
          (!s->stop_defined || s->time <= s->stop_time + TIME_SLACK(s->stop_time)))) {
        py_repr(s->time, a, sizeof a), py_repr(s->start_time, b, sizeof b);
        snprintf(why, nw, "time = %s s is invalid; valid range: start_time = %s s <= time%s",
                 a, b, s->stop_defined ? " <= stop_time" : "");
        if (s->stop_defined) {
            py_repr(s->stop_time, a, sizeof a);
            snprintf(why + strlen(why), nw - strlen(why), " = %s s", a);
        }
        return 1;
    }
    return 0;
}

/* 3. every variable as fmi2Set* checks it (layer.c: set_check; the range check of
 * fmi2ExitInitializationMode), and every Real finite once initialised. */
INTERNAL int check_values(const Instance *s, char *why, size_t nw) {
    int v, initialised = s->mode == M_STEP || s->mode == M_TERMINATED;
    for (v = 0; v < NV; ++v) {
        if (problem_frozen(v, s->r[v], s->iv[v], why, nw)) return 1;
        if (VAR_TYPE[v] == T_REAL) {
            if (initialised && problem_real(v, s->r[v], why, nw)) return 1;
        } else if (VAR_TYPE[v] == T_INTEGER) {
            if (initialised && problem_int(v, s->iv[v], why, nw)) return 1;
        } else if (VAR_TYPE[v] == T_BOOLEAN && s->iv[v] != 0 && s->iv[v] != 1) {
            snprintf(why, nw, "%s '%s' = %d is invalid; valid range: 0 (false) or 1 (true)",
                     VAR_CAUSALITY[v], VAR_NAME[v], (int)s->iv[v]);
            return 1;
        }
    }
    return 0;
}

/* 4. the work array and the outputs. */
INTERNAL int restore_work(Instance *s, char *why, size_t nw) {
    char msg[1024], val[40];
    int st = 0, v;
    if (s->mode == M_INSTANTIATED || s->mode == M_INIT) {
        memset(s->w, 0, sizeof s->w);     /* as set_start_values: nothing derived yet */
        return 0;
    }
    for (v = 0; v < NV; ++v)          /* the input derivatives set since the last step */
        if (VAR_DU_SLOT[v] >= 0 && !isfinite(s->w[VAR_DU_SLOT[v]])) {
            py_repr(s->w[VAR_DU_SLOT[v]], val, sizeof val);
            snprintf(why, nw, "derivative of input '%s' = %s is invalid; valid range: finite",
                     VAR_NAME[v], val);
            return 1;
        }
    memset(s->info, 0, sizeof s->info);
    s->info[1] = s->time;
    s->info[2] = s->start_time;
    s->info[3] = s->stop_defined ? s->stop_time : INFINITY;
#if HAS_RESTORE
    gf_take_python_error();
    st = KERNEL_RESTORE(s->r, s->iv, s->w, s->info);
    if (gf_take_python_error()) st = KERNEL_INTERNAL;
#endif
    if (st == 0) st = run_calc(s);
    if (st == KERNEL_INTERNAL) {
        snprintf(why, nw, "internal error in the restore kernel");
        return 1;
    }
    if (st != 0) {
        kernel_message(s, why, nw);
        return 1;
    }
    if (nonfinite_outputs(s, msg, sizeof msg)) {
        snprintf(why, nw, "non-finite outputs %s", msg);
        return 1;
    }
    return 0;
}

/* Validates state bytes b for instance c into the scratch instance s (a copy of c with the
 * state's values); 0 when every check passed, else 1 and the reason in why. */
INTERNAL int validate(const Instance *c, Instance *s, const unsigned char *b, size_t n,
                      char *why, size_t nw) {
    if (check_state(b, n, why, nw)) return 1;
    memcpy(s, c, sizeof *s);
    read_state(s, b);
    return check_times(s, why, nw) || check_values(s, why, nw) || restore_work(s, why, nw);
}

/* validate, and when `commit`, c takes the values of the state (else c is unchanged). */
INTERNAL fmi2Status restore(Instance *c, const char *fn, const unsigned char *b, size_t n,
                            int commit) {
    char why[1200];
    Instance *s = (Instance *)mem_alloc(c, NULL, sizeof(Instance));
    if (!s) {
        log_msg(c, fmi2Error, "%s: out of memory", fn);
        return fmi2Error;
    }
    if (validate(c, s, b, n, why, sizeof why)) {
        mem_free(c, s);
        log_msg(c, fmi2Error, "%s: %s", fn, why);
        return fmi2Error;
    }
    if (commit) {
        c->mode = s->mode;
        c->time = s->time;
        c->start_time = s->start_time;
        c->stop_time = s->stop_time;
        c->stop_defined = s->stop_defined;
        memcpy(c->r, s->r, sizeof c->r);
        memcpy(c->iv, s->iv, sizeof c->iv);
        memcpy(c->w, s->w, sizeof c->w);
    }
    mem_free(c, s);
    return fmi2OK;
}

INTERNAL State *new_state(Instance *c) {
    State *s;
    if (c->n_states >= MAX_STATES) {
        log_msg(c, fmi2Error, "more than %d FMU states are alive: free some with %sFree%s",
                MAX_STATES, c->face->fmi, c->face->state);
        return NULL;
    }
    if (c->n_states == c->cap_states) {
        size_t cap = c->cap_states ? 2 * c->cap_states : 8;
        State **a = (State **)mem_alloc(c, NULL, cap * sizeof *a);
        if (!a) return NULL;
        if (c->states) memcpy(a, c->states, c->n_states * sizeof *a);
        mem_free(c, c->states);
        c->states = a;
        c->cap_states = cap;
    }
    s = (State *)mem_alloc(c, NULL, sizeof(State) + STATE_BYTES);
    if (!s) return NULL;
    s->magic = STATE_MAGIC;
    s->owner = c;
    s->size = STATE_BYTES;
    c->states[c->n_states++] = s;
    return s;
}

INTERNAL long find_state(const Instance *c, const void *s) {
    size_t k;
    for (k = 0; k < c->n_states; ++k)
        if (c->states[k] == s) return (long)k;
    return -1;
}

void free_state(Instance *c, State *s) {
    long k = find_state(c, s);
    if (k < 0) return;
    c->states[k] = c->states[--c->n_states];
    s->magic = 0;
    mem_free(c, s);
}

/* The face's names for messages: "fmi2GetFMUstate" / "fmi3GetFMUState" */
#define FN(c, buf, verb) (snprintf(buf, sizeof buf, "%s%s%s", (c)->face->fmi, verb, \
                                   (c)->face->state), buf)

fmi2Status gf_get_state(Instance *c, void **FMUstate) {
    char fn[64];
    State *s;
    if (!FMUstate) return fmi2Error;
    s = (State *)*FMUstate;
    if (s) {
        if (find_state(c, s) < 0) {
            log_msg(c, fmi2Error, "%s: *%s is not a live state of this instance (pass NULL to "
                    "get a new one)", FN(c, fn, "Get"), c->face->state);
            return fmi2Error;
        }
    } else {
        s = new_state(c);
        if (!s) return fmi2Error;
    }
    write_state(c, s->data);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status gf_set_state(Instance *c, void *FMUstate) {
    char fn[64];
    State *s = (State *)FMUstate;
    if (!s || find_state(c, s) < 0 || s->magic != STATE_MAGIC) {
        log_msg(c, fmi2Error, "%s: not a live FMU state of this instance (freed, or of another "
                "instance: deserialize it into this one)", FN(c, fn, "Set"));
        return fmi2Error;
    }
    return restore(c, FN(c, fn, "Set"), s->data, s->size, 1);
}

fmi2Status gf_free_state(Instance *c, void **FMUstate) {
    char fn[64];
    if (!FMUstate || !*FMUstate) return fmi2OK;
    if (find_state(c, *FMUstate) < 0) {
        log_msg(c, fmi2Error, "%s: not a live FMU state of this instance (already freed?)",
                FN(c, fn, "Free"));
        return fmi2Error;
    }
    free_state(c, (State *)*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status gf_serialized_size(Instance *c, void *FMUstate, size_t *size) {
    char fn[64];
    if (!size || find_state(c, FMUstate) < 0) {
        log_msg(c, fmi2Error, "%sSize: not a live FMU state of this instance",
                FN(c, fn, "Serialized"));
        return fmi2Error;
    }
    *size = ((State *)FMUstate)->size;
    return fmi2OK;
}

fmi2Status gf_serialize(Instance *c, void *FMUstate, unsigned char out[], size_t size) {
    char fn[64];
    State *s = (State *)FMUstate;
    if (!out || find_state(c, s) < 0) {
        log_msg(c, fmi2Error, "%s: not a live FMU state of this instance", FN(c, fn, "Serialize"));
        return fmi2Error;
    }
    if (size < s->size) {
        log_msg(c, fmi2Error, "%s: buffer of %zu bytes, %zu needed", FN(c, fn, "Serialize"),
                size, s->size);
        return fmi2Error;
    }
    memcpy(out, s->data, s->size);
    return fmi2OK;
}

fmi2Status gf_deserialize(Instance *c, const unsigned char in[], size_t size, void **FMUstate) {
    char fn[64];
    State *s;
    if (!FMUstate || (!in && size)) return fmi2Error;
    if (restore(c, FN(c, fn, c->face->deserialize), in, size, 0)) return fmi2Error;
    s = new_state(c);
    if (!s) return fmi2Error;
    memcpy(s->data, in, size);
    *FMUstate = s;
    return fmi2OK;
}
