/* What a small C host of FMI 2.0 FMUs needs around dlopen: load an extracted FMU's linux64
 * library, look up its functions, format a logger's message. Used by fmus/native/harness.c and
 * tests/fmus/exit_host.c (compiled with -I fmus/native); not part of any FMU.
 *
 * Every failure is said on stderr, naming the file or the symbol.
 */
#pragma once

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

/* The library DIR/binaries/linux64/ID.so of the FMU extracted to DIR (dlopen RTLD_NOW |
 * RTLD_LOCAL), or NULL when it cannot be loaded. */
static inline void *rcs_host_open(const char *dir, const char *id) {
    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "dlopen %s: %s\n", path, dlerror());
    }
    return lib;
}

/* The function NAME of LIB; a library without it ends the host (exit status 1). */
static inline void *rcs_host_sym(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (p == NULL) {
        fprintf(stderr, "missing symbol %s: %s\n", name, dlerror());
        exit(1);
    }
    return p;
}

/* The FMI 2.0 function fmi2NAME of LIB, with its type: RCS_HOST_FN(lib, DoStep). */
#define RCS_HOST_FN(lib, name) ((fmi2##name##TYPE *)rcs_host_sym(lib, "fmi2" #name))

/* In an FMI logger (..., fmi2String message, ...): the message formatted with its arguments
 * into the char array TEXT (cut to its size). */
#define RCS_HOST_FORMAT(text, message)                                                             \
    do {                                                                                           \
        va_list rcs_ap_;                                                                           \
        va_start(rcs_ap_, message);                                                                \
        vsnprintf(text, sizeof text, message, rcs_ap_);                                            \
        va_end(rcs_ap_);                                                                           \
    } while (0)
