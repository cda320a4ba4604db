/* A Python for the FMU: the host's if it has one, else the one recorded in the FMU at build time
   (resources/iwm_native/python.txt) or named by IWM_COSIM_PYTHON, loaded and started here. */
#define _GNU_SOURCE
#include "native.h"

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <wchar.h>

extern char **environ;

#define RECORD_MAX (256 * 1024)
#define MAX_PATHS 64

typedef struct {
    char *text; /* the record, split in place into the fields below */
    const char *executable, *libpython, *stdlib, *error;
    const char *paths[MAX_PATHS];
    int npaths;
} Record;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static int ready;
static char failure[3072]; /* once Python was started without its site folders: for good */

static int fail(char *msg, size_t size, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    vsnprintf(msg, size, fmt, args);
    va_end(args);
    return 1;
}

static char *join(const char *dir, const char *name) {
    size_t n = strlen(dir) + strlen(name) + 2;
    char *s = malloc(n);
    if (s) snprintf(s, n, "%s%s%s", dir, dir[0] && dir[strlen(dir) - 1] == '/' ? "" : "/", name);
    return s;
}

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    char *text = malloc(RECORD_MAX + 1);
    size_t n = text ? fread(text, 1, RECORD_MAX, f) : 0;
    fclose(f);
    if (text) text[n] = '\0';
    return text;
}

/* The output of `python pyinfo.py`, or NULL with the reason in msg. */
static char *run_pyinfo(const char *python, const char *script, char *msg, size_t size) {
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) /* no child of another host thread may hold the write end */ return fail(msg, size, "cannot make a pipe: %s", strerror(errno)), NULL;
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    char *argv[] = {(char *)python, (char *)script, NULL};
    pid_t pid;
    int rc = posix_spawn(&pid, python, &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    if (rc != 0) {
        close(fds[0]);
        fail(msg, size, "%s=%s cannot be run: %s", IWM_PYTHON_ENV, python, strerror(rc));
        return NULL;
    }
    char *text = malloc(RECORD_MAX + 1);
    size_t n = 0;
    ssize_t got;
    while (text && n < RECORD_MAX && (got = read(fds[0], text + n, RECORD_MAX - n)) != 0) {
        if (got < 0 && errno == EINTR) continue;
        if (got < 0) break;
        n += (size_t)got;
    }
    close(fds[0]);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    /* ECHILD (a host that ignores SIGCHLD) leaves status 0: the output decides */
    if (!text || !WIFEXITED(status) || WEXITSTATUS(status) != 0 || n == 0) {
        free(text);
        fail(msg, size, "%s=%s is not a Python that can run %s (exit status %d)", IWM_PYTHON_ENV, python,
             script, WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        return NULL;
    }
    text[n] = '\0';
    return text;
}

/* "key=value" lines; path may repeat. */
static void parse(Record *r) {
    char *state = NULL;
    for (char *line = strtok_r(r->text, "\n", &state); line; line = strtok_r(NULL, "\n", &state)) {
        char *eq = strchr(line, '=');
        if (!eq) continue;
        *eq = '\0';
        const char *value = eq + 1;
        if (!strcmp(line, "executable")) r->executable = value;
        else if (!strcmp(line, "libpython")) r->libpython = value;
        else if (!strcmp(line, "stdlib")) r->stdlib = value;
        else if (!strcmp(line, "error")) r->error = value;
        else if (!strcmp(line, "path") && r->npaths < MAX_PATHS) r->paths[r->npaths++] = value;
    }
}

/* Python source that adds the record's paths as site folders (hex-encoded: any bytes, no quoting). */
static char *bootstrap(const Record *r) {
    size_t n = 128;
    for (int k = 0; k < r->npaths; ++k) n += 2 * strlen(r->paths[k]) + 8;
    char *code = malloc(n), *q = code;
    if (!code) return NULL;
    q += sprintf(q, "import site\nfor _p in (");
    for (int k = 0; k < r->npaths; ++k) {
        *q++ = '\'';
        for (const unsigned char *c = (const unsigned char *)r->paths[k]; *c; ++c) q += sprintf(q, "%02x", *c);
        q += sprintf(q, "',");
    }
    sprintf(q, "):\n    site.addsitedir(bytes.fromhex(_p).decode('utf-8', 'surrogateescape'))\ndel _p\n");
    return code;
}

static int start(const char *resources, char *msg, size_t size) {
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (is_initialized && is_initialized()) return 0; /* the host's Python */

    const char *override = getenv(IWM_PYTHON_ENV);
    Record r = {0};
    char *where = NULL;
    if (override && *override) {
        char *script = join(resources, IWM_PYINFO);
        r.text = script ? run_pyinfo(override, script, msg, size) : NULL;
        free(script);
        if (!r.text) return 1;
        where = strdup(override);
    } else {
        where = join(resources, IWM_RECORD);
        r.text = where ? read_file(where) : NULL;
        if (!r.text) {
            fail(msg, size, "this FMU's Python record %s cannot be read (%s); set %s to a Python executable",
                 where ? where : IWM_RECORD, strerror(errno), IWM_PYTHON_ENV);
            free(where);
            return 1;
        }
    }
    parse(&r);
    int rc = 1;
    const char *hint = override && *override ? "point " IWM_PYTHON_ENV " at another Python executable"
                                             : "set " IWM_PYTHON_ENV " to a Python executable";
    struct stat st;
    char *os_py = r.stdlib ? join(r.stdlib, "os.py") : NULL;
    if (r.error) {
        fail(msg, size, "the Python of %s cannot be embedded: %s; %s", where, r.error, hint);
    } else if (!r.libpython || !r.executable || !r.stdlib) {
        fail(msg, size, "%s names no libpython, executable or stdlib; %s", where, hint);
    } else if (!os_py || stat(os_py, &st) != 0) {
        fail(msg, size, "the Python of %s has no standard library at %s; %s", where, r.stdlib, hint);
    } else {
        void *lib = dlopen(r.libpython, RTLD_NOW | RTLD_GLOBAL);
        if (!lib) {
            fail(msg, size, "no usable Python: cannot load %s (named by %s): %s; %s", r.libpython, where,
                 dlerror(), hint);
        } else {
            is_initialized = (int (*)(void))dlsym(lib, "Py_IsInitialized");
            void (*initialize)(int) = (void (*)(int))dlsym(lib, "Py_InitializeEx");
            int (*run)(const char *) = (int (*)(const char *))dlsym(lib, "PyRun_SimpleString");
            void *(*save_thread)(void) = (void *(*)(void))dlsym(lib, "PyEval_SaveThread");
            wchar_t *(*decode)(const char *, size_t *) =
                (wchar_t * (*)(const char *, size_t *)) dlsym(lib, "Py_DecodeLocale");
            void (*set_program)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(lib, "Py_SetProgramName");
            char *code = bootstrap(&r);
            if (!is_initialized || !initialize || !run || !save_thread || !code) {
                fail(msg, size, "%s is not a Python 3 library (no Py_InitializeEx); %s", r.libpython, hint);
            } else if (is_initialized()) {
                rc = 0;
            } else {
                /* The program name is the recorded executable: a virtual environment's python makes
                   the interpreter find its pyvenv.cfg, standard library and site-packages. Python
                   keeps the name, so it is never freed. */
                if (decode && set_program) {
                    wchar_t *name = decode(r.executable, NULL);
                    if (name) set_program(name);
                }
                initialize(0); /* 0: the host keeps its signal handlers */
                if (run(code) != 0)
                    snprintf(failure, sizeof failure,
                             "the Python of %s started but could not add its site folders (see stderr); %s", where,
                             hint);
                else
                    rc = 0;
                save_thread(); /* release the GIL: pythonfmu takes it per call, from any thread */
            }
            free(code);
        }
    }
    free(os_py);
    free(where);
    free(r.text);
    return rc;
}

int iwm_python_ready(const char *resources, char *msg, size_t size) {
    pthread_mutex_lock(&lock);
    if (!ready && !failure[0]) ready = start(resources, msg, size) == 0;
    if (failure[0]) snprintf(msg, size, "%s", failure);
    int rc = ready ? 0 : 1;
    pthread_mutex_unlock(&lock);
    return rc;
}

/* The probe of iwm_python_import_slave: the module imported as pythonfmu3 imports it (its folder
   first on sys.path), the exception's text kept in _why and its traceback printed; sys.path is
   left as it was (the backend inserts the folder again). */
static const char PROBE[] =
    "import sys, traceback\n"
    "_folder = bytes.fromhex('%s').decode('utf-8', 'surrogateescape')\n"
    "_why = ''\n"
    "sys.path.insert(0, _folder)\n"
    "try:\n"
    "    __import__(bytes.fromhex('%s').decode('utf-8', 'surrogateescape'))\n"
    "except BaseException as e:\n"
    "    traceback.print_exc()\n"
    "    _why = f'{type(e).__name__}: {e}'\n"
    "finally:\n"
    "    sys.path.remove(_folder)\n";

static char *hex_of(const char *s) {
    char *out = malloc(2 * strlen(s) + 1), *q = out;
    if (out)
        for (const unsigned char *c = (const unsigned char *)s; *c; ++c) q += sprintf(q, "%02x", *c);
    if (out) *q = '\0';
    return out;
}

int iwm_python_import_slave(const char *folder, char *msg, size_t size) {
    void *(*ensure)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    void (*release)(void *) = (void (*)(void *))dlsym(RTLD_DEFAULT, "PyGILState_Release");
    void *(*dict_new)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyDict_New");
    void *(*dict_get)(void *, const char *) = (void *(*)(void *, const char *))dlsym(RTLD_DEFAULT, "PyDict_GetItemString");
    void *(*run)(const char *, int, void *, void *, void *) =
        (void *(*)(const char *, int, void *, void *, void *))dlsym(RTLD_DEFAULT, "PyRun_StringFlags");
    const char *(*utf8)(void *) = (const char *(*)(void *))dlsym(RTLD_DEFAULT, "PyUnicode_AsUTF8");
    void (*decref)(void *) = (void (*)(void *))dlsym(RTLD_DEFAULT, "Py_DecRef");
    void (*print)(void) = (void (*)(void))dlsym(RTLD_DEFAULT, "PyErr_Print");
    if (!ensure || !release || !dict_new || !dict_get || !run || !utf8 || !decref || !print)
        return 0; /* (no Python API in sight: the backend will not find it either, and says so) */

    char *file = join(folder, "slavemodule.txt");
    char *module = file ? read_file(file) : NULL;
    if (!module || !*module) {
        fail(msg, size, "the FMU's Python code did not start: %s %s", file ? file : "slavemodule.txt",
             module ? "is empty" : "cannot be read");
        free(file);
        free(module);
        return 1;
    }
    free(file);
    module[strcspn(module, "\n")] = '\0'; /* its first line, as pythonfmu3 reads it */
    char *folder_hex = hex_of(folder), *module_hex = hex_of(module);
    size_t n = sizeof PROBE + (folder_hex ? strlen(folder_hex) : 0) + (module_hex ? strlen(module_hex) : 0);
    char *code = folder_hex && module_hex ? malloc(n) : NULL;
    int rc = 0;
    if (!code) {
        rc = fail(msg, size, "out of memory");
    } else {
        snprintf(code, n, PROBE, folder_hex, module_hex);
        void *gil = ensure();
        void *scope = dict_new();
        void *done = scope ? run(code, 257 /* Py_file_input */, scope, scope, NULL) : NULL;
        void *why = done ? dict_get(scope, "_why") : NULL; /* (borrowed) */
        const char *text = why ? utf8(why) : NULL;
        if (!done) {
            print(); /* the probe itself failed: its traceback on stderr */
            rc = fail(msg, size, "the FMU's Python code did not start: probing %s failed (see stderr)", module);
        } else if (!text) {
            print();
        } else if (*text) {
            rc = fail(msg, size, "the FMU's Python code did not start: importing %s raised %s", module, text);
        }
        if (done) decref(done);
        if (scope) decref(scope);
        release(gil);
    }
    free(code);
    free(folder_hex);
    free(module_hex);
    free(module);
    return rc;
}
