/* RFC 8089 file URIs to local paths. */
#include "native.h"

#include <stdlib.h>
#include <string.h>
#include <strings.h>

static int hex(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

char *iwm_uri_to_path(const char *uri, const char **why) {
    if (!uri || !*uri) {
        *why = "no resource location was given";
        return NULL;
    }
    const char *p = uri;
    if (strncasecmp(p, "file:", 5) == 0) {
        p += 5;
        if (p[0] == '/' && p[1] == '/') { /* an authority: empty or localhost */
            p += 2;
            if (strncasecmp(p, "localhost", 9) == 0 && (p[9] == '/' || p[9] == '\0'))
                p += 9;
            else if (*p != '/') {
                *why = "it names another host (only local files can be resources)";
                return NULL;
            }
        }
    } else if (*p == '/') { /* a bare absolute path, as some hosts pass: taken as it is */
        char *path = strdup(p);
        if (!path) *why = "out of memory";
        return path;
    } else {
        *why = "it is neither a file URI nor an absolute path";
        return NULL;
    }
    if (*p != '/') {
        *why = "the file URI's path is not absolute";
        return NULL;
    }
    char *path = malloc(strlen(p) + 1), *q = path;
    if (!path) {
        *why = "out of memory";
        return NULL;
    }
    /* A resource URI has no query or fragment, so a raw '?' or '#' is part of the path; a '%'
       that begins no escape is kept as it is (a host that did not encode a folder "100%"). */
    for (; *p; ++p) {
        int hi, lo;
        if (*p == '%' && (hi = hex(p[1])) >= 0 && (lo = hex(p[2])) >= 0) {
            if (hi == 0 && lo == 0) {
                free(path);
                *why = "it holds %00, which no path can";
                return NULL;
            }
            *q++ = (char)(hi * 16 + lo);
            p += 2;
        } else {
            *q++ = *p;
        }
    }
    *q = '\0';
    return path;
}
