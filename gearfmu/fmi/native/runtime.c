/*
 * Run-time support of numba-compiled kernels inside a native gearfmu FMU (no Python).
 *
 * A numba cfunc's object code references (1) numba's run-time allocator (NRT) and (2) the
 * Python error path of the cfunc wrapper. Here (1) is malloc/free with numba's MemInfo
 * layout (numba/core/runtime/nrt.cpp: refct, dtor, dtor_info, data, size,
 * external_allocator; data follows the MemInfo in the same block, aligned), and (2) only
 * sets a per-thread flag: kernels report errors through their return codes, and the C
 * layer turns a raised flag into fmi2Error "internal error". Nothing here is exported
 * (linux64: the version script exports fmi2* only, and -Bsymbolic binds the kernels to
 * these; win64: a DLL exports only what is marked __declspec(dllexport), the fmi2*
 * functions of fmi2Functions.h, and PE imports are bound at link time).
 *
 * The per-thread flag: glibc TLS (__thread) on linux64; on win64 a Win32 TLS slot
 * (KERNEL32's TlsAlloc, made in DllMain), since mingw's __thread is emulated TLS that
 * may need libwinpthread-1.dll.
 */
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <stdint.h>
#include <sys/types.h>

#ifdef _WIN32
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
#define HIDDEN

static DWORD gf_tls = TLS_OUT_OF_INDEXES;
static int gf_error_no_tls;            /* used only if TlsAlloc failed (never seen) */

BOOL WINAPI DllMain(HINSTANCE dll, DWORD reason, LPVOID reserved) {
    (void)dll; (void)reserved;
    if (reason == DLL_PROCESS_ATTACH) gf_tls = TlsAlloc();
    else if (reason == DLL_PROCESS_DETACH && gf_tls != TLS_OUT_OF_INDEXES) TlsFree(gf_tls);
    return TRUE;
}

static void gf_raise(void) {
    if (gf_tls != TLS_OUT_OF_INDEXES) TlsSetValue(gf_tls, (LPVOID)1);
    else gf_error_no_tls = 1;
}

static int gf_raised(void) {
    return gf_tls != TLS_OUT_OF_INDEXES ? TlsGetValue(gf_tls) != NULL : gf_error_no_tls;
}

HIDDEN int gf_take_python_error(void) {
    int e = gf_raised();
    if (gf_tls != TLS_OUT_OF_INDEXES) TlsSetValue(gf_tls, NULL);
    else gf_error_no_tls = 0;
    return e;
}
#else
#define HIDDEN __attribute__((visibility("hidden")))

static __thread int gf_python_error;   /* per thread: set by the error path, read by the C layer */

static void gf_raise(void) { gf_python_error = 1; }
static int gf_raised(void) { return gf_python_error; }
HIDDEN int gf_take_python_error(void) { int e = gf_python_error; gf_python_error = 0; return e; }
#endif

typedef void (*gf_dtor)(void *data, size_t size, void *info);
typedef struct {
    size_t refct;       /* NRT_incref / NRT_decref of the kernels: plain adds (compile.py
                           plain_reference_counts: a kernel's arrays stay on its thread) */
    gf_dtor dtor;
    void *dtor_info;
    void *data;
    size_t size;
    void *external_allocator;
} GfMemInfo;

static GfMemInfo *gf_alloc(size_t size, unsigned align) {
    char *base, *data;
    size_t rem;
    GfMemInfo *mi;
    if (align == 0) align = 1;
    base = (char *)malloc(sizeof(GfMemInfo) + size + 2 * (size_t)align);
    if (!base) { gf_raise(); return NULL; }
    mi = (GfMemInfo *)base;
    data = base + sizeof(GfMemInfo);
    rem = (size_t)(uintptr_t)data % align;
    if (rem) data += align - rem;
    mi->refct = 1;
    mi->dtor = NULL;
    mi->dtor_info = NULL;
    mi->data = data;
    mi->size = size;
    mi->external_allocator = NULL;
    return mi;
}

void *NRT_MemInfo_alloc_aligned(size_t size, unsigned align) { return gf_alloc(size, align); }
void *NRT_MemInfo_alloc_safe_aligned(size_t size, unsigned align) { return gf_alloc(size, align); }
void *NRT_Allocate(size_t size) { return malloc(size); }
void NRT_Free(void *ptr) { free(ptr); }
void NRT_MemInfo_call_dtor(GfMemInfo *mi) {
    if (mi->dtor) mi->dtor(mi->data, mi->size, mi->dtor_info);
    free(mi);
}
void NRT_MemInfo_destroy(GfMemInfo *mi) { free(mi); }

/* ---- the cfunc wrapper's Python error path: raise the flag, never touch Python ---- */
static char gf_dummy_object[64];
void *PyExc_RuntimeError = gf_dummy_object;
void *PyExc_StopIteration = gf_dummy_object;
void *PyExc_SystemError = gf_dummy_object;
void *PyExc_ZeroDivisionError = gf_dummy_object;
void *PyExc_MemoryError = gf_dummy_object;
void PyErr_SetString(void *type, const char *msg) { (void)type; (void)msg; gf_raise(); }
void PyErr_SetNone(void *type) { (void)type; gf_raise(); }
void PyErr_Clear(void) {}
void PyErr_WriteUnraisable(void *obj) { (void)obj; gf_raise(); }
void PyErr_Fetch(void **a, void **b, void **c) { *a = *b = *c = NULL; }
void *PyErr_Occurred(void) { return gf_raised() ? gf_dummy_object : NULL; }
void *PyUnicode_FromString(const char *s) { (void)s; return gf_dummy_object; }
void *PyBytes_FromStringAndSize(const char *s, ssize_t n) { (void)s; (void)n; return gf_dummy_object; }
void Py_DecRef(void *o) { (void)o; }
void Py_IncRef(void *o) { (void)o; }
int numba_gil_ensure(void) { return 0; }
void numba_gil_release(int *state) { (void)state; }
void numba_do_raise(void *exc) { (void)exc; gf_raise(); }
void *numba_runtime_build_excinfo_struct(void *a, void *b) { (void)a; (void)b; return gf_dummy_object; }
void *numba_unpickle(const char *d, int n, const char *h) { (void)d; (void)n; (void)h; return gf_dummy_object; }
double numba_nextafter(double a, double b) { return nextafter(a, b); }
