/* Return codes and error messages. */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "internal.h"

const char *tvsim_strerror(int code)
{
    switch (code) {
    case TVSIM_OK:
        return "TVSIM_OK: success";
    case TVSIM_EINVAL:
        return "TVSIM_EINVAL: invalid argument";
    case TVSIM_ESCENARIO:
        return "TVSIM_ESCENARIO: invalid scenario";
    case TVSIM_ENOMEM:
        return "TVSIM_ENOMEM: out of memory";
    case TVSIM_ESOLVER:
        return "TVSIM_ESOLVER: simulation failed";
    case TVSIM_ENOINPUT:
        return "TVSIM_ENOINPUT: no such input";
    case TVSIM_ESTATE:
        return "TVSIM_ESTATE: session is in error";
    case TVSIM_EIO:
        return "TVSIM_EIO: file could not be read";
    case TVSIM_ERANGE:
        return "TVSIM_ERANGE: value out of range";
    default:
        return "TVSIM_E?: unknown error code";
    }
}

int tvsim__fail(tvsim_error *err, int code, const char *path, const char *fmt, ...)
{
    if (!err) return code;
    err->code = code;
    snprintf(err->path, sizeof err->path, "%s", path ? path : "");
    char text[sizeof err->message];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    if (path && *path)
        snprintf(err->message, sizeof err->message, "%.200s: %.300s", path, text);
    else
        snprintf(err->message, sizeof err->message, "%s", text);
    return code;
}
