/* The user documentation docs/ (every NAME.md), compiled in by server/serve.cmake
 * (cmake/embed.cmake, NUL-terminated; *len excludes the NUL) and served read-only
 * at /docs/NAME.md (serve_static.c). */
#ifndef TVSIM_SERVE_DOCS_H
#define TVSIM_SERVE_DOCS_H

#include <stddef.h>

typedef struct tvsim__embedded_doc {
    const char *name; /* "physics.md" */
    const unsigned char *text;
    const size_t *len;
} tvsim__embedded_doc;

extern const tvsim__embedded_doc tvsim__docs[];
extern const size_t tvsim__docs_count;

#endif
