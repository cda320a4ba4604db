/* iwm-cosim's native FMI 2.0 layer: the binary a host loads, in front of pythonfmu's binary.
   It decodes the resource URI (uri.c), makes sure the process has a Python (python.c), and
   forwards the FMI calls (fmi2.c). Linux; no Python headers needed: the Python C API is looked up
   at run time. */
#ifndef IWM_NATIVE_H
#define IWM_NATIVE_H

#include <stddef.h>

/* The local path that a file URI names (RFC 8089: file:///p, file:/p, file://localhost/p,
   percent-escapes decoded), newly allocated; NULL with *why set when it names none. */
char *iwm_uri_to_path(const char *uri, const char **why);

/* 0 when the process has an initialised Python (the host's, or the one recorded in the FMU's
   resources/iwm_native/python.txt, or IWM_COSIM_PYTHON's); otherwise 1 and why in msg. */
int iwm_python_ready(const char *resources, char *msg, size_t size);

/* The environment variable that points an FMU at another Python executable. */
#define IWM_PYTHON_ENV "IWM_COSIM_PYTHON"
/* Where, under the resources folder, the record and the script that writes it are. */
#define IWM_RECORD "iwm_native/python.txt"
#define IWM_PYINFO "iwm_native/pyinfo.py"

#endif
