/* iwm-cosim's native FMI layer: the binary a host loads, in front of pythonfmu's binary (FMI 2.0,
   fmi2.c) or pythonfmu3's (FMI 3.0, fmi3.c). It decodes the resource URI (uri.c, FMI 2.0), makes
   sure the process has a Python (python.c), loads the backend and keeps it alive and quiet at exit
   (backend.c), and forwards the FMI calls. Linux; no Python headers needed: the Python C API is
   looked up at run time. */
#ifndef IWM_NATIVE_H
#define IWM_NATIVE_H

#include <stddef.h>

/* The local path that a file URI names (RFC 8089: file:///p, file:/p, file://localhost/p,
   percent-escapes decoded), newly allocated; NULL with *why set when it names none. */
char *iwm_uri_to_path(const char *uri, const char **why);

/* 0 when the process has an initialised Python (the host's, or the one recorded in the FMU's
   resources/iwm_native/python.txt, or IWM_COSIM_PYTHON's); otherwise 1 and why in msg. */
int iwm_python_ready(const char *resources, char *msg, size_t size);

/* 0 when the slave module that folder/slavemodule.txt names imports, with folder first on
   sys.path (as pythonfmu3 imports it); otherwise 1 and why in msg (its traceback on stderr).
   pythonfmu3 itself, when that import fails, goes on with a NULL module and crashes. */
int iwm_python_import_slave(const char *folder, char *msg, size_t size);

/* The environment variable that points an FMU at another Python executable. */
#define IWM_PYTHON_ENV "IWM_COSIM_PYTHON"
/* Where, under the resources folder, the record and the script that writes it are. */
#define IWM_RECORD "iwm_native/python.txt"
#define IWM_PYINFO "iwm_native/pyinfo.py"

/* The backend (backend.c): pythonfmu's or pythonfmu3's binary, this file beside the layer. */
#define IWM_BACKEND_FILE "libpythonfmu-export.so"

/* Looks up the backend's functions in lib; returns the name of the first one it lacks, or NULL
   once it has kept them all (only a complete set is ever kept). */
typedef const char *(*iwm_resolve_fn)(void *lib);

/* One more instance of this FMU: loads the backend first if it is not loaded (what names it in
   messages; resolve takes its functions), and arranges its exit-time clean-up. 0, or 1 with why
   in msg and nothing counted. */
int iwm_backend_enter(const char *what, iwm_resolve_fn resolve, char *msg, size_t size);

/* One instance fewer (after iwm_backend_enter succeeded): when none is left, the backend's Python
   state is emptied (its exported finalizePythonInterpreter). */
void iwm_backend_leave(void);

/* The folder path to hand the backend for the folder `path`: path itself when the backend reads
   it right, else "/proc/self/fd/N" (written into buf) of an O_PATH descriptor of it, returned in
   *fd for the instance to close (-1: none opened, path itself is handed over). */
const char *iwm_backend_path(const char *path, char *buf, size_t size, int *fd);

/* Which of the backend's messages reach the host: what the host set by loggingOn and
   SetDebugLogging. Statuses are numbered as in FMI 2.0 and 3.0 alike (1..4: warning to fatal). */
#define IWM_MAX_CATEGORIES 16
typedef struct {
    int on;                                /* the host's loggingOn */
    char *categories[IWM_MAX_CATEGORIES]; /* the host's SetDebugLogging categories (none: all) */
    size_t ncategories;
} IwmLogging;

/* 1 when a message of this status and category is for the host: warnings, discards, errors and
   fatal errors always, the rest when logging is on and the category is one set (or none is). */
int iwm_logging_wanted(const IwmLogging *logging, int status, const char *category);

/* Sets what the host asked for; NULL on success, else why not (nothing changed). */
const char *iwm_logging_set(IwmLogging *logging, int on, size_t n, const char *const categories[]);

void iwm_logging_clear(IwmLogging *logging);

#endif
