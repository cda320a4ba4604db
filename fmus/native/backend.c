/* What the FMI 2.0 and FMI 3.0 layers share about their backend, pythonfmu's or pythonfmu3's
   binary (libpythonfmu-export.so beside the layer): loading it from the layer's own folder, the
   exit-time clean-up of its Python state, the folder path it is handed, and which of its log
   messages reach the host. Both backends have the same flaws here (docs/design.md, "The native
   layer"). */
#define _GNU_SOURCE
#include "native.h"

#include <dlfcn.h>
#include <fcntl.h>
#include <libgen.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static void *lib;                /* the backend, once complete */
static void (*finalize)(void);   /* its exit-time destructor's body, exported */
static int live;                 /* instances of this FMU in the process */

/* The backend from this binary's own folder (dladdr of a static function: never an interposed
   symbol of another FMU). */
static int load(const char *what, iwm_resolve_fn resolve, char *msg, size_t size) {
    Dl_info info;
    if (!dladdr((void *)&load, &info) || !info.dli_fname) {
        snprintf(msg, size, "cannot tell where this FMU binary is (dladdr failed)");
        return 1;
    }
    char *self = strdup(info.dli_fname);
    if (!self) return snprintf(msg, size, "out of memory"), 1;
    size_t n = strlen(self) + sizeof IWM_BACKEND_FILE + 2;
    char *path = malloc(n);
    if (!path) return free(self), snprintf(msg, size, "out of memory"), 1;
    snprintf(path, n, "%s/%s", dirname(self), IWM_BACKEND_FILE);
    free(self);
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        snprintf(msg, size, "cannot load %s %s: %s", what, path, dlerror());
        free(path);
        return 1;
    }
    const char *missing = resolve(handle);
    if (missing) {
        snprintf(msg, size, "%s %s has no %s", what, path, missing);
        dlclose(handle);
        free(path);
        return 1;
    }
    free(path);
    finalize = (void (*)(void))dlsym(handle, "finalizePythonInterpreter");
    lib = handle;
    return 0;
}

/* Both backends free their Python-state object in two exit-time destructors (a static one and
   the library's __attribute__((destructor))), the second time freed memory: an abort at exit.
   Emptying it whenever no instance is left, and at exit before either destructor runs, makes both
   no-ops. Exit handlers run in the reverse order of their registration, and the backend registers
   its static destructor when it is loaded: so at_exit is registered after the backend is loaded,
   to run before it. */
static void at_exit(void) {
    if (finalize) finalize();
}

static void register_at_exit(void) { atexit(at_exit); }

int iwm_backend_enter(const char *what, iwm_resolve_fn resolve, char *msg, size_t size) {
    static pthread_once_t once = PTHREAD_ONCE_INIT;
    pthread_mutex_lock(&lock);
    int failed = lib ? 0 : load(what, resolve, msg, size);
    if (!failed) {
        pthread_once(&once, register_at_exit);
        ++live;
    }
    pthread_mutex_unlock(&lock);
    return failed;
}

void iwm_backend_leave(void) {
    pthread_mutex_lock(&lock);
    if (--live == 0 && finalize) finalize();
    pthread_mutex_unlock(&lock);
}

/* Paths that the backend reads correctly: valid UTF-8 (it makes a Python str of it) without "%20"
   or "file://" (which it rewrites: "%20" to a space, "file://" removed). */
static int can_read(const char *path) {
    if (strstr(path, "%20") || strstr(path, "file://")) return 0;
    for (const unsigned char *c = (const unsigned char *)path; *c;) {
        int extra = *c < 0x80 ? 0 : (*c & 0xE0) == 0xC0 ? 1 : (*c & 0xF0) == 0xE0 ? 2 : (*c & 0xF8) == 0xF0 ? 3 : -1;
        if (extra < 0 || (extra == 1 && *c < 0xC2)) return 0;
        ++c;
        for (int k = 0; k < extra; ++k, ++c)
            if ((*c & 0xC0) != 0x80) return 0;
    }
    return 1;
}

const char *iwm_backend_path(const char *path, char *buf, size_t size, int *fd) {
    *fd = -1;
    if (can_read(path)) return path;
    *fd = open(path, O_PATH | O_DIRECTORY | O_CLOEXEC);
    if (*fd < 0) return path; /* (the folder was there a moment ago: the backend will say) */
    snprintf(buf, size, "/proc/self/fd/%d", *fd);
    return buf;
}

int iwm_logging_wanted(const IwmLogging *logging, int status, const char *category) {
    if (status >= 1 && status <= 4) return 1;
    if (!logging->on) return 0;
    for (size_t k = 0; k < logging->ncategories; ++k)
        if (category && !strcmp(category, logging->categories[k])) return 1;
    return logging->ncategories == 0;
}

void iwm_logging_clear(IwmLogging *logging) {
    for (size_t k = 0; k < logging->ncategories; ++k) free(logging->categories[k]);
    logging->ncategories = 0;
}

const char *iwm_logging_set(IwmLogging *logging, int on, size_t n, const char *const categories[]) {
    if (n > IWM_MAX_CATEGORIES || (n > 0 && !categories))
        return "at most 16 categories, as a non-NULL array, can be set";
    char *copies[IWM_MAX_CATEGORIES];
    for (size_t k = 0; k < n; ++k) {
        if (!categories[k] || !(copies[k] = strdup(categories[k]))) {
            for (size_t j = 0; j < k; ++j) free(copies[j]);
            return categories[k] ? "out of memory" : "a category is NULL";
        }
    }
    iwm_logging_clear(logging);
    for (size_t k = 0; k < n; ++k) logging->categories[k] = copies[k];
    logging->ncategories = n;
    logging->on = on;
    return NULL;
}
