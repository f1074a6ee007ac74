/* Loading an FMU binary in the test hosts host.c (FMI 2.0) and host3.c (FMI 3.0): dlopen
 * with RTLD_NOW | RTLD_LOCAL as simulation tools do, LoadLibrary on Windows. */
#ifndef GEARFMU_TEST_LIBRARY_H
#define GEARFMU_TEST_LIBRARY_H
#ifdef _WIN32
#include <windows.h>
#define OPEN_LIBRARY(path) ((void *)LoadLibraryA(path))
#define LIBRARY_SYMBOL(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#define CLOSE_LIBRARY(lib) FreeLibrary((HMODULE)(lib))
#define LIBRARY_ERROR() "LoadLibrary failed"
#else
#include <dlfcn.h>
#define OPEN_LIBRARY(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define LIBRARY_SYMBOL(lib, name) dlsym(lib, name)
#define CLOSE_LIBRARY(lib) dlclose(lib)
#define LIBRARY_ERROR() dlerror()
#endif
#endif
