/*
 * gearfmu FMI 2.0 co-simulation shim: the binary of every gearfmu FMU on linux64.
 *
 * It stands in front of pythonfmu's export library (shipped next to it as
 * PYTHONFMU_INNER) and fixes four things pythonfmu 0.7.0 cannot do itself:
 *
 * 1. C hosts. pythonfmu's library is not linked against libpython (undefined Py* symbols)
 *    and hosts dlopen FMUs RTLD_LOCAL, so numpy's extension modules would not find the
 *    interpreter. Before loading the inner library the shim dlopens libpython with
 *    RTLD_GLOBAL (unless the host process already provides Python, e.g. fmpy).
 *    The path of the build interpreter's libpython is compiled in (GEARFMU_LIBPYTHON),
 *    with its soname as fallback (GEARFMU_LIBPYTHON_SONAME).
 * 2. Statuses. pythonfmu maps every Python exception to fmi2Fatal and then frees the Python
 *    slave, so a slave cannot return fmi2Error. The shim gives the inner library its own
 *    logger, records the worst status logged during each call and returns
 *    max(inner status, worst logged status). The Python slave logs with status fmi2Error
 *    (or fmi2Discard / fmi2Warning) and returns normally; the host sees that status.
 * 3. Logging. The inner library logs only while debug logging is on, so errors were lost
 *    with loggingOn = fmi2False. The inner library always logs to the shim; the shim passes
 *    on every message with status != fmi2OK, and fmi2OK messages when the host enabled debug
 *    logging for their category. Messages are escaped ('%' -> "%%") because FMI loggers
 *    treat the message as a printf format.
 * 4. Exit. pythonfmu's library corrupts the heap when it is unloaded (see at_exit below),
 *    which made processes abort at exit. The shim never unloads it and releases its state
 *    at exit in an order that works.
 *
 * 5. Resource URIs. The host's resource location is decoded (RFC 3986 percent-decoding of
 *    every %XX, UTF-8 paths kept as bytes) and handed to the inner library as
 *    "file://<decoded path>", which is what pythonfmu expects; a resources folder without
 *    pythonfmu's slavemodule.txt is refused with a message instead of a crash.
 * 6. Handles. fmi2Component and fmi2FMUstate values given to the host are opaque ids from a
 *    registry of live handles (ids are never reused in a process). A call with a freed or
 *    unknown instance returns fmi2Error (message on stderr: there is no logger left to use);
 *    a state freed twice, or a freed state set or serialized, gives fmi2Error with a message.
 * 7. States. fmi2DeSerializeFMUstate checks the frame (magic, layout version, lengths,
 *    checksum) and that the state's GUID is this instance's before the inner library sees
 *    the bytes; a refused state gives fmi2Error naming the reason. Two frames: the kernel
 *    FMUs' "GFMUSTAT" (gearfmu.fmi.kernel_state, the native layer's layout, FNV-1a) and
 *    "GEARFMUS" (gearfmu.state_format, CRC-32) of slaves written in Python.
 *
 * After the inner library returned fmi2Fatal its Python objects are gone: the shim refuses
 * further calls on that instance and does not call the inner fmi2FreeInstance (which would
 * release them a second time).
 *
 * The inner library, libpython and the shim itself stay loaded until the process exits:
 * finalising and re-initialising an embedded Python with numpy loaded is not supported, and
 * a host may load an FMU many times.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef GEARFMU_LIBPYTHON
#define GEARFMU_LIBPYTHON ""
#endif
#ifndef GEARFMU_LIBPYTHON_SONAME
#define GEARFMU_LIBPYTHON_SONAME ""
#endif
#ifndef PYTHONFMU_INNER
#define PYTHONFMU_INNER "libpythonfmu-export.so"
#endif

#define EXPORT __attribute__((visibility("default")))

/* ---- FMI 2.0 types (fmi2TypesPlatform.h, fmi2FunctionTypes.h; ABI is plain C) ---- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ---- one instance ---- */
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions inner_cb; /* given to the inner library: our logger, env = this */
    fmi2CallbackFunctions host_cb;  /* copy of the host's callbacks */
    char *name;
    int logging_on;
    size_t n_categories;
    char **categories;
    fmi2Status worst; /* worst status logged during the current call */
    int dead;         /* inner library returned fmi2Fatal */
    char *guid;       /* the GUID the host instantiated with */
    void *handle;     /* the id the host holds for this instance */
} Shim;

/* ---- the forwarded functions: name, parameters, arguments for the inner call ---- */
#define COMP fmi2Component c
#define FORWARDED(X) \
    X(fmi2SetupExperiment, (COMP, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef, fmi2Real t1), (s->inner, tolDef, tol, t0, stopDef, t1)) \
    X(fmi2EnterInitializationMode, (COMP), (s->inner)) \
    X(fmi2ExitInitializationMode, (COMP), (s->inner)) \
    X(fmi2Terminate, (COMP), (s->inner)) \
    X(fmi2Reset, (COMP), (s->inner)) \
    X(fmi2GetReal, (COMP, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (s->inner, vr, n, v)) \
    X(fmi2GetInteger, (COMP, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (s->inner, vr, n, v)) \
    X(fmi2GetBoolean, (COMP, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (s->inner, vr, n, v)) \
    X(fmi2GetString, (COMP, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (s->inner, vr, n, v)) \
    X(fmi2SetReal, (COMP, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (s->inner, vr, n, v)) \
    X(fmi2SetInteger, (COMP, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]), (s->inner, vr, n, v)) \
    X(fmi2SetBoolean, (COMP, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]), (s->inner, vr, n, v)) \
    X(fmi2SetString, (COMP, const fmi2ValueReference vr[], size_t n, const fmi2String v[]), (s->inner, vr, n, v)) \
    X(fmi2GetDirectionalDerivative, (COMP, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dz[], fmi2Real dv[]), (s->inner, u, nu, z, nz, dz, dv)) \
    X(fmi2SetRealInputDerivatives, (COMP, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real v[]), (s->inner, vr, n, order, v)) \
    X(fmi2GetRealOutputDerivatives, (COMP, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real v[]), (s->inner, vr, n, order, v)) \
    X(fmi2DoStep, (COMP, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior), (s->inner, t, h, noSetPrior)) \
    X(fmi2CancelStep, (COMP), (s->inner)) \
    X(fmi2GetStatus, (COMP, const fmi2StatusKind k, fmi2Status *v), (s->inner, k, v)) \
    X(fmi2GetRealStatus, (COMP, const fmi2StatusKind k, fmi2Real *v), (s->inner, k, v)) \
    X(fmi2GetIntegerStatus, (COMP, const fmi2StatusKind k, fmi2Integer *v), (s->inner, k, v)) \
    X(fmi2GetBooleanStatus, (COMP, const fmi2StatusKind k, fmi2Boolean *v), (s->inner, k, v)) \
    X(fmi2GetStringStatus, (COMP, const fmi2StatusKind k, fmi2String *v), (s->inner, k, v))

/* the functions on FMU states: pointers loaded like the others, wrappers written out */
#define STATEFUL(X) \
    X(fmi2GetFMUstate, (COMP, fmi2FMUstate *st), ()) \
    X(fmi2SetFMUstate, (COMP, fmi2FMUstate st), ()) \
    X(fmi2FreeFMUstate, (COMP, fmi2FMUstate *st), ()) \
    X(fmi2SerializedFMUstateSize, (COMP, fmi2FMUstate st, size_t *size), ()) \
    X(fmi2SerializeFMUstate, (COMP, fmi2FMUstate st, fmi2Byte b[], size_t size), ()) \
    X(fmi2DeSerializeFMUstate, (COMP, const fmi2Byte b[], size_t size, fmi2FMUstate *st), ())

#define DECLARE_POINTER(name, params, args) static fmi2Status (*p_##name) params;
FORWARDED(DECLARE_POINTER)
STATEFUL(DECLARE_POINTER)
static fmi2Component (*p_fmi2Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                          const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
static void (*p_fmi2FreeInstance)(fmi2Component);
static void (*p_finalize)(void); /* pythonfmu's finalizePythonInterpreter */

/* fmi2SetRealInputDerivatives / fmi2GetRealOutputDerivatives: pythonfmu does not pass them
 * on, so they reach the slave as fmi2SetReal / fmi2GetReal of tagged value references
 * 0x80000000 | order << 24 | vr, decoded by gearfmu.fmi.shell (DERIV_TAG). */
static fmi2ValueReference *tag(const fmi2ValueReference vr[], const fmi2Integer order[], size_t n) {
    fmi2ValueReference *t = malloc((n ? n : 1) * sizeof *t);
    size_t k;
    for (k = 0; t && k < n; ++k)   /* out of range: vr 2^24 - 1, order 127 (no such input) */
        t[k] = 0x80000000u | ((vr[k] < (1u << 24) && order[k] >= 0 && order[k] < 128)
                              ? (fmi2ValueReference)order[k] << 24 | vr[k] : 0x7FFFFFFFu);
    return t;
}
static fmi2Status tag_set(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer order[], const fmi2Real v[]) {
    fmi2ValueReference *t = (n && (!vr || !order || !v)) ? NULL : tag(vr, order, n);
    fmi2Status st = t ? p_fmi2SetReal(c, t, n, v) : fmi2Error;
    return free(t), st;
}
static fmi2Status tag_get(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer order[], fmi2Real v[]) {
    fmi2ValueReference *t = (n && (!vr || !order || !v)) ? NULL : tag(vr, order, n);
    fmi2Status st = t ? p_fmi2GetReal(c, t, n, v) : fmi2Error;
    return free(t), st;
}

/* ---- loading (once per process and shim copy) ---- */
static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static int loaded = 0;
static char load_error[2048] = "";

static int try_load(const char *path) {
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    const char *missing = NULL;
    if (!h) {
        snprintf(load_error, sizeof load_error, "cannot load %s: %s", path, dlerror());
        return 0;
    }
#define LOAD_POINTER(name, params, args) \
    if (!(p_##name = (fmi2Status(*) params)dlsym(h, #name))) missing = #name;
    FORWARDED(LOAD_POINTER)
    STATEFUL(LOAD_POINTER)
    p_fmi2Instantiate = dlsym(h, "fmi2Instantiate");
    p_fmi2FreeInstance = dlsym(h, "fmi2FreeInstance");
    if (!p_fmi2Instantiate) missing = "fmi2Instantiate";
    if (!p_fmi2FreeInstance) missing = "fmi2FreeInstance";
    if (missing) {
        snprintf(load_error, sizeof load_error, "%s does not export %s", path, missing);
        return 0; /* keep h loaded: unloading a half-initialised Python library is worse */
    }
    p_fmi2SetRealInputDerivatives = tag_set;
    p_fmi2GetRealOutputDerivatives = tag_get;
    *(void **)&p_finalize = dlsym(h, "finalizePythonInterpreter");
    return 1;
}

/* pythonfmu 0.7.0 keeps its interpreter state in a global std::shared_ptr that a static
 * destructor releases at exit, and then its library destructor assigns to that destroyed
 * shared_ptr again (use after free, seen with valgrind): the heap is corrupted and the host
 * aborts later at exit ("corrupted double-linked list", "free(): corrupted unsorted
 * chunks"), or at every unload of the library. So: never unload it, and at exit release the
 * state through pythonfmu's own finalizePythonInterpreter() while the shared_ptr is still
 * alive. This handler is registered after the inner library was loaded, so it runs before
 * that library's static destructors. */
static void at_exit(void) {
    if (p_finalize) p_finalize();
}

/* Keep this shim mapped after the host's dlclose (RTLD_NODELETE): the at_exit handler must
 * stay callable, and a reload of the same FMU then reuses the loaded libraries. */
static void pin_self(void) {
    Dl_info info;
    if (dladdr((void *)&pin_self, &info) && info.dli_fname)
        dlopen(info.dli_fname, RTLD_LAZY | RTLD_NOLOAD | RTLD_NODELETE);
}

static void load_python(void) {
    /* A Python host (fmpy, a Python master) already has the interpreter in its global
     * scope: loading a second libpython would be wrong. */
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) return;
    if (GEARFMU_LIBPYTHON[0] && dlopen(GEARFMU_LIBPYTHON, RTLD_NOW | RTLD_GLOBAL)) return;
    if (GEARFMU_LIBPYTHON_SONAME[0] && dlopen(GEARFMU_LIBPYTHON_SONAME, RTLD_NOW | RTLD_GLOBAL)) return;
    /* Not fatal here: loading the inner library then reports the undefined Py* symbols. */
}

/* Directory of this shared library, with a trailing '/', or "" if unknown. */
static void own_directory(char *out, size_t size) {
    Dl_info info;
    out[0] = '\0';
    if (dladdr((void *)&own_directory, &info) && info.dli_fname) {
        char *real = realpath(info.dli_fname, NULL);
        const char *p = real ? real : info.dli_fname;
        const char *slash = strrchr(p, '/');
        if (slash && (size_t)(slash - p + 2) <= size) {
            memcpy(out, p, (size_t)(slash - p + 1));
            out[slash - p + 1] = '\0';
        }
        free(real);
    }
}

static int hex_value(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* Resource location URI -> local path: "file:///x", "file://localhost/x" or "file:/x", every
 * "%XX" decoded (RFC 3986 section 2.1; the bytes are UTF-8 as produced by the host, kept
 * as they are). Returns 0 if the path does not fit or a '%' is not followed by two hex
 * digits (then the rest is copied verbatim). */
static int uri_to_path(const char *uri, char *out, size_t size) {
    const char *p = uri ? uri : "";
    size_t n = 0;
    int ok = 1;
    if (strncmp(p, "file://localhost/", 17) == 0) p += 16;
    else if (strncmp(p, "file://", 7) == 0) p += 7;
    else if (strncmp(p, "file:", 5) == 0) p += 5;
    for (; *p; ++p) {
        int hi, lo;
        if (n + 1 >= size) { ok = 0; break; }
        if (p[0] == '%' && (hi = hex_value(p[1])) >= 0 && (lo = hex_value(p[2])) >= 0) {
            out[n++] = (char)(hi * 16 + lo);
            p += 2;
        } else {
            if (p[0] == '%') ok = 0;
            out[n++] = *p;
        }
    }
    out[n] = '\0';
    return ok;
}

static int ensure_loaded(const char *resource_uri) {
    char path[8192], dir[4096];
    pthread_mutex_lock(&load_lock);
    if (!loaded) {
        load_python();
        own_directory(dir, sizeof dir);
        snprintf(path, sizeof path, "%s%s", dir, PYTHONFMU_INNER);
        loaded = try_load(path);
        if (!loaded) {
            /* The host may have copied the binary elsewhere: use the extracted FMU. */
            uri_to_path(resource_uri, dir, sizeof dir);
            snprintf(path, sizeof path, "%s/../binaries/linux64/%s", dir, PYTHONFMU_INNER);
            loaded = try_load(path);
        }
        if (loaded) {
            pin_self();
            atexit(at_exit);
        }
    }
    pthread_mutex_unlock(&load_lock);
    return loaded;
}

/* ---- logging ---- */
static const char *default_category(fmi2Status status) {
    static const char *names[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                  "logStatusError", "logStatusFatal", "logAll"};
    return (status >= fmi2OK && status <= fmi2Pending) ? names[status] : "logAll";
}

static int category_enabled(const Shim *s, const char *category) {
    size_t i;
    if (!s->logging_on) return 0;
    if (s->n_categories == 0) return 1;
    for (i = 0; i < s->n_categories; ++i)
        if (strcmp(s->categories[i], "logAll") == 0 || (category && strcmp(s->categories[i], category) == 0))
            return 1;
    return 0;
}

static void host_log(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status,
                     const char *category, const char *message) {
    size_t n = strlen(message), i, j = 0;
    char *escaped;
    if (!cb || !cb->logger) return;
    escaped = malloc(2 * n + 1);
    if (!escaped) return;
    for (i = 0; i < n; ++i) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    cb->logger(cb->componentEnvironment, name ? name : "", status,
               (category && category[0]) ? category : default_category(status), escaped);
    free(escaped);
}

/* The logger the inner library calls: pythonfmu passes the message as the format string
 * with no arguments, so it is used verbatim. */
static void shim_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim *s = (Shim *)env;
    (void)instance;
    if (!s || !message) return;
    if (status > s->worst && status <= fmi2Fatal) s->worst = status;
    if (status == fmi2OK && !category_enabled(s, category)) return;
    host_log(&s->host_cb, s->name, status, category, message);
}

static int call_begin(Shim *s, const char *function) {
    if (!s) return 0;
    if (s->dead) {
        char msg[256];
        snprintf(msg, sizeof msg, "%s: the instance is unusable after an earlier fatal error;"
                 " only fmi2FreeInstance is allowed", function);
        host_log(&s->host_cb, s->name, fmi2Fatal, "logStatusFatal", msg);
        return 0;
    }
    s->worst = fmi2OK;
    return 1;
}

static fmi2Status call_end(Shim *s, fmi2Status status) {
    if (status == fmi2Fatal) s->dead = 1;
    return (s->worst > status && status != fmi2Pending) ? s->worst : status;
}

/* ---- registry of live handles (instances and states) ---- */
enum { KIND_INSTANCE = 1, KIND_STATE = 2 };
typedef struct {
    uintptr_t id;
    int kind;
    void *ptr;    /* Shim* or the inner library's state */
    Shim *owner;  /* the instance a state was made by */
} Handle;
static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
static Handle *registry = NULL;
static size_t n_registry = 0, cap_registry = 0;
static uintptr_t next_id = 0;

/* A new id: never 0, never reused in this process, distinct between shim copies. */
static void *register_handle(int kind, void *ptr, Shim *owner) {
    void *id = NULL;
    pthread_mutex_lock(&registry_lock);
    if (n_registry == cap_registry) {
        size_t cap = cap_registry ? 2 * cap_registry : 64;
        Handle *grown = realloc(registry, cap * sizeof *grown);
        if (!grown) goto done;
        registry = grown;
        cap_registry = cap;
    }
    ++next_id;
    registry[n_registry].id = ((uintptr_t)&next_id << 20) + (next_id << 1) + 1;
    registry[n_registry].kind = kind;
    registry[n_registry].ptr = ptr;
    registry[n_registry].owner = owner;
    id = (void *)registry[n_registry].id;
    ++n_registry;
done:
    pthread_mutex_unlock(&registry_lock);
    return id;
}

/* The live entry of `id` (copied into *out), or 0. */
static int lookup_handle(void *id, int kind, Handle *out) {
    size_t i;
    int found = 0;
    if (!id) return 0;
    pthread_mutex_lock(&registry_lock);
    for (i = 0; i < n_registry; ++i)
        if (registry[i].id == (uintptr_t)id && registry[i].kind == kind) {
            if (out) *out = registry[i];
            found = 1;
            break;
        }
    pthread_mutex_unlock(&registry_lock);
    return found;
}

static void update_handle(void *id, void *ptr) {
    size_t i;
    pthread_mutex_lock(&registry_lock);
    for (i = 0; i < n_registry; ++i)
        if (registry[i].id == (uintptr_t)id) { registry[i].ptr = ptr; break; }
    pthread_mutex_unlock(&registry_lock);
}

/* Remove `id`, or with id == NULL every state owned by `owner`. */
static void unregister(void *id, Shim *owner) {
    size_t i = 0;
    pthread_mutex_lock(&registry_lock);
    while (i < n_registry) {
        if ((id && registry[i].id == (uintptr_t)id)
            || (!id && registry[i].kind == KIND_STATE && registry[i].owner == owner))
            registry[i] = registry[--n_registry];
        else
            ++i;
    }
    pthread_mutex_unlock(&registry_lock);
}

/* The live instance of a host handle, or NULL (then a message on stderr). */
static Shim *instance_of(fmi2Component c, const char *function) {
    Handle h;
    if (c && lookup_handle(c, KIND_INSTANCE, &h)) return (Shim *)h.ptr;
    fprintf(stderr, "gearfmu FMU: %s called with %s instance handle %p (freed, or not made by "
            "fmi2Instantiate of this FMU); returning fmi2Error\n", function,
            c ? "an unknown" : "a NULL", c);
    return NULL;
}

static void log_error(Shim *s, const char *msg) {
    if (s->worst < fmi2Error) s->worst = fmi2Error;
    host_log(&s->host_cb, s->name, fmi2Error, "logStatusError", msg);
}

/* The inner state of a host state handle, or NULL after logging why. */
static fmi2FMUstate inner_state(Shim *s, fmi2FMUstate st, const char *function) {
    Handle h;
    char msg[320];
    if (st && lookup_handle(st, KIND_STATE, &h)) return h.ptr;
    snprintf(msg, sizeof msg, "%s: FMU state handle %p is not a live state of this FMU (%s)",
             function, st, st ? "freed already, or never returned by fmi2GetFMUstate / "
             "fmi2DeSerializeFMUstate" : "NULL");
    log_error(s, msg);
    return NULL;
}

/* ---- the state frame of gearfmu.state_format (checked before the inner library) ---- */
static uint32_t crc32_update(uint32_t crc, const unsigned char *p, size_t n) {
    size_t i;
    int k;
    crc = ~crc;
    for (i = 0; i < n; ++i) {
        crc ^= p[i];
        for (k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static uint64_t le(const unsigned char *p, int n) {
    uint64_t v = 0;
    int i;
    for (i = n - 1; i >= 0; --i) v = (v << 8) | p[i];
    return v;
}

/* The kernel FMUs' frame (gearfmu.fmi.kernel_state, the native layer's GFMUSTAT layout):
 * 1 if its header, size, checksum and GUID are right, else 0 and the reason in why (the
 * words of the native layer's check_state; the variable and work-array sizes are checked
 * by the Python shell at fmi2SetFMUstate). */
static int check_kernel_frame(const unsigned char *b, size_t size, const char *guid, char *why,
                              size_t why_size) {
    char g[41] = {0};
    uint64_t h = 1469598103934665603ULL, psize;
    size_t k;
    if (size < 96) {
        snprintf(why, why_size, "truncated: %zu bytes, shorter than the 96-byte header", size);
        return 0;
    }
    if (le(b + 8, 4) != 1 || le(b + 12, 4) != 96) {
        snprintf(why, why_size, "state layout version %u (header %u bytes); this FMU reads "
                 "version 1", (unsigned)le(b + 8, 4), (unsigned)le(b + 12, 4));
        return 0;
    }
    memcpy(g, b + 16, 40);
    if (guid && guid[0] && strcmp(g, guid) != 0) {
        snprintf(why, why_size, "the state belongs to another FMU (GUID %s), not to this FMU "
                 "(GUID %s)", g, guid);
        return 0;
    }
    psize = le(b + 56, 8);
    if (psize != size - 96) {
        snprintf(why, why_size, "%s: %zu bytes, expected %llu", size - 96 < psize ? "truncated"
                 : "too long", size, (unsigned long long)(psize + 96));
        return 0;
    }
    for (k = 96; k < size; ++k) { h ^= b[k]; h *= 1099511628211ULL; }
    if (h != le(b + 64, 8)) {
        snprintf(why, why_size, "checksum mismatch: the state is corrupted");
        return 0;
    }
    return 1;
}

/* "" if `b` is a well-formed frame whose GUID (after the last ';' of the identity, if any)
 * is `guid`, else the reason (written to why). */
static int check_frame(const unsigned char *b, size_t size, const char *guid, char *why,
                       size_t why_size) {
    uint64_t n, m;
    const unsigned char *ident, *semi = NULL;
    size_t i, glen;
    if (b && size >= 8 && memcmp(b, "GFMUSTAT", 8) == 0)
        return check_kernel_frame(b, size, guid, why, why_size);
    if (!b || size < 16) {
        snprintf(why, why_size, "truncated: %zu bytes, shorter than the header", size);
        return 0;
    }
    if (memcmp(b, "GEARFMUS", 8) != 0) {
        snprintf(why, why_size, "not a gearfmu FMU state (wrong magic)");
        return 0;
    }
    if (le(b + 8, 2) != 1) {
        snprintf(why, why_size, "layout version %u; this FMU reads 1", (unsigned)le(b + 8, 2));
        return 0;
    }
    n = le(b + 12, 4);
    if (n > size || size - n < 28) {
        snprintf(why, why_size, "truncated: %zu bytes, the header needs more", size);
        return 0;
    }
    m = le(b + 16 + n, 8);
    if (m != size - 16 - n - 12) {
        snprintf(why, why_size, "truncated or extended: payload of %zu bytes, header says %llu",
                 (size_t)(size - 16 - n - 12), (unsigned long long)m);
        return 0;
    }
    if (crc32_update(crc32_update(0, b, 16 + n + 8), b + 16 + n + 12, m)
        != (uint32_t)le(b + 16 + n + 8, 4)) {
        snprintf(why, why_size, "checksum mismatch: the state was altered or damaged");
        return 0;
    }
    ident = b + 16;
    for (i = 0; i < n; ++i)
        if (ident[i] == ';') semi = ident + i;
    glen = guid ? strlen(guid) : 0;
    if (semi && glen && (size_t)(ident + n - semi - 1) > 0
        && ((size_t)(ident + n - semi - 1) != glen || memcmp(semi + 1, guid, glen) != 0)) {
        snprintf(why, why_size, "foreign state: it belongs to the FMU %.*s, not to this FMU "
                 "(GUID %s)", (int)n, (const char *)ident, guid);
        return 0;
    }
    return 1;
}

/* ---- exported FMI 2.0 functions ---- */
#define DEFINE_FORWARD(name, params, args) \
    EXPORT fmi2Status name params { \
        Shim *s = instance_of(c, #name); \
        if (!s) return fmi2Error; \
        if (!call_begin(s, #name)) return fmi2Fatal; \
        return call_end(s, p_##name args); \
    }
FORWARDED(DEFINE_FORWARD)

/* A new inner state from `make` stored under *st (a fresh id, or the live id *st names:
 * FMI lets the host pass an existing state to overwrite). */
static fmi2Status store_state(Shim *s, fmi2FMUstate *st, fmi2FMUstate inner, fmi2Status status,
                              fmi2FMUstate old_id) {
    if (status > fmi2Warning || !inner) {
        if (old_id) { unregister(old_id, NULL); *st = NULL; } /* its inner state is gone */
        return call_end(s, status > fmi2Warning ? status : fmi2Error);
    }
    if (old_id) {
        update_handle(old_id, inner);
        *st = old_id;
    } else {
        *st = register_handle(KIND_STATE, inner, s);
        if (!*st) {
            log_error(s, "out of memory for the FMU state handle");
            p_fmi2FreeFMUstate(s->inner, &inner);
            return call_end(s, fmi2Error);
        }
    }
    return call_end(s, status);
}

/* Before writing a new state into *st: if it names a live state, free its inner state and
 * return its id to reuse; if it is NULL return NULL; otherwise log and set *bad. */
static fmi2FMUstate reuse_state(Shim *s, fmi2FMUstate *st, const char *function, int *bad) {
    fmi2FMUstate old;
    *bad = 0;
    if (!st) {
        char msg[160];
        snprintf(msg, sizeof msg, "%s: the FMUstate argument is NULL", function);
        log_error(s, msg);
        *bad = 1;
        return NULL;
    }
    if (!*st) return NULL;
    old = inner_state(s, *st, function);
    if (!old) { *bad = 1; return NULL; }
    p_fmi2FreeFMUstate(s->inner, &old);
    return *st;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) {
    Shim *s = instance_of(c, "fmi2GetFMUstate");
    fmi2FMUstate inner = NULL, old;
    int bad;
    if (!s) return fmi2Error;
    if (!call_begin(s, "fmi2GetFMUstate")) return fmi2Fatal;
    old = reuse_state(s, st, "fmi2GetFMUstate", &bad);
    if (bad) return call_end(s, fmi2Error);
    return store_state(s, st, inner, p_fmi2GetFMUstate(s->inner, &inner), old);
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size,
                                          fmi2FMUstate *st) {
    Shim *s = instance_of(c, "fmi2DeSerializeFMUstate");
    fmi2FMUstate inner = NULL, old;
    char why[512], msg[700];
    int bad;
    if (!s) return fmi2Error;
    if (!call_begin(s, "fmi2DeSerializeFMUstate")) return fmi2Fatal;
    if (!check_frame((const unsigned char *)b, size, s->guid, why, sizeof why)) {
        snprintf(msg, sizeof msg, "fmi2DeSerializeFMUstate: state of %zu bytes refused: %s; the "
                 "instance is unchanged", size, why);
        log_error(s, msg);
        return call_end(s, fmi2Error);
    }
    old = reuse_state(s, st, "fmi2DeSerializeFMUstate", &bad);
    if (bad) return call_end(s, fmi2Error);
    return store_state(s, st, inner, p_fmi2DeSerializeFMUstate(s->inner, b, size, &inner), old);
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) {
    Shim *s = instance_of(c, "fmi2SetFMUstate");
    fmi2FMUstate inner;
    if (!s) return fmi2Error;
    if (!call_begin(s, "fmi2SetFMUstate")) return fmi2Fatal;
    if (!(inner = inner_state(s, st, "fmi2SetFMUstate"))) return call_end(s, fmi2Error);
    return call_end(s, p_fmi2SetFMUstate(s->inner, inner));
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) {
    Shim *s = instance_of(c, "fmi2FreeFMUstate");
    fmi2FMUstate inner;
    fmi2Status status;
    if (!s) return fmi2Error;
    if (!call_begin(s, "fmi2FreeFMUstate")) return fmi2Fatal;
    if (!st || !*st) return call_end(s, fmi2OK); /* freeing nothing is allowed */
    if (!(inner = inner_state(s, *st, "fmi2FreeFMUstate"))) return call_end(s, fmi2Error);
    unregister(*st, NULL);
    status = p_fmi2FreeFMUstate(s->inner, &inner);
    *st = NULL;
    return call_end(s, status);
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *size) {
    Shim *s = instance_of(c, "fmi2SerializedFMUstateSize");
    fmi2FMUstate inner;
    if (!s) return fmi2Error;
    if (!call_begin(s, "fmi2SerializedFMUstateSize")) return fmi2Fatal;
    if (!(inner = inner_state(s, st, "fmi2SerializedFMUstateSize"))) return call_end(s, fmi2Error);
    return call_end(s, p_fmi2SerializedFMUstateSize(s->inner, inner, size));
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[],
                                        size_t size) {
    Shim *s = instance_of(c, "fmi2SerializeFMUstate");
    fmi2FMUstate inner;
    if (!s) return fmi2Error;
    if (!call_begin(s, "fmi2SerializeFMUstate")) return fmi2Fatal;
    if (!(inner = inner_state(s, st, "fmi2SerializeFMUstate"))) return call_end(s, fmi2Error);
    return call_end(s, p_fmi2SerializeFMUstate(s->inner, inner, b, size));
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    Shim *s;
    static char path[8192], uri[8200], check[8300], msg[8400];
    static pthread_mutex_t inst_lock = PTHREAD_MUTEX_INITIALIZER;
    FILE *f;
    if (!ensure_loaded(resources)) {
        host_log(functions, name, fmi2Fatal, "logStatusFatal", load_error);
        return NULL;
    }
    pthread_mutex_lock(&inst_lock);
    if (!uri_to_path(resources, path, sizeof path)) {
        snprintf(msg, sizeof msg, "fmi2Instantiate: resource location %s is not a valid "
                 "file URI (too long, or a '%%' not followed by two hex digits)",
                 resources ? resources : "(NULL)");
        pthread_mutex_unlock(&inst_lock);
        host_log(functions, name, fmi2Error, "logStatusError", msg);
        return NULL;
    }
    snprintf(check, sizeof check, "%s/slavemodule.txt", path);
    if (!(f = fopen(check, "rb"))) {
        snprintf(msg, sizeof msg, "fmi2Instantiate: resources folder %s (from the resource "
                 "location %s) has no slavemodule.txt: not this FMU's extracted resources",
                 path, resources ? resources : "(NULL)");
        pthread_mutex_unlock(&inst_lock);
        host_log(functions, name, fmi2Error, "logStatusError", msg);
        return NULL;
    }
    fclose(f);
    snprintf(uri, sizeof uri, "file://%s", path);
    s = calloc(1, sizeof *s);
    if (!s) { pthread_mutex_unlock(&inst_lock); return NULL; }
    if (functions) s->host_cb = *functions;
    s->guid = strdup(guid ? guid : "");
    s->name = strdup(name ? name : "");
    s->logging_on = loggingOn;
    s->inner_cb.logger = shim_logger;
    s->inner_cb.allocateMemory = s->host_cb.allocateMemory;
    s->inner_cb.freeMemory = s->host_cb.freeMemory;
    s->inner_cb.stepFinished = NULL; /* not asynchronous */
    s->inner_cb.componentEnvironment = s;
    /* The inner library always logs to us; we filter (see the header comment). */
    s->inner = p_fmi2Instantiate(name, type, guid, uri, &s->inner_cb, visible, fmi2True);
    pthread_mutex_unlock(&inst_lock);
    if (!s->inner || !(s->handle = register_handle(KIND_INSTANCE, s, NULL))) {
        if (s->inner) p_fmi2FreeInstance(s->inner);
        free(s->name);
        free(s->guid);
        free(s);
        return NULL;
    }
    return s->handle;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Shim *s;
    size_t i;
    if (!c) return;
    if (!(s = instance_of(c, "fmi2FreeInstance"))) return;
    unregister(c, NULL);
    unregister(NULL, s); /* its states die with it (the inner library releases them) */
    if (!s->dead) p_fmi2FreeInstance(s->inner);
    for (i = 0; i < s->n_categories; ++i) free(s->categories[i]);
    free(s->categories);
    free(s->name);
    free(s->guid);
    free(s);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                                      const fmi2String categories[]) {
    Shim *s = instance_of(c, "fmi2SetDebugLogging");
    size_t i;
    if (!s) return fmi2Error;
    for (i = 0; i < s->n_categories; ++i) free(s->categories[i]);
    free(s->categories);
    s->categories = NULL;
    s->n_categories = 0;
    s->logging_on = loggingOn;
    if (n > 0 && categories) {
        s->categories = calloc(n, sizeof *s->categories);
        if (!s->categories) return fmi2Error;
        for (i = 0; i < n; ++i) s->categories[i] = strdup(categories[i] ? categories[i] : "");
        s->n_categories = n;
    }
    return fmi2OK;
}
