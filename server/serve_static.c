/* The dashboard's static files under the web root. Refuses anything that leaves
 * the root: ".." segments (lws has already percent-decoded the path, so encoded
 * forms arrive here decoded) and symlinks that resolve outside it (realpath).
 * And the compiled-in documentation at /docs/NAME.md. */
#include "serve_docs.h"
#include "serve_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

int tvsim__serve_static_resolve(const tvsim__serve_server *srv, const char *url_path, char *out,
                                size_t out_cap)
{
    if (!srv->web_root[0]) return 404;
    if (url_path[0] != '/' || strchr(url_path, '\\') || strstr(url_path, "%00")) return 403;
    /* Any ".." segment is an attempt to climb, whatever it would resolve to. */
    for (const char *p = url_path; (p = strstr(p, "..")) != NULL; p += 2) {
        int start = p == url_path || p[-1] == '/';
        int end = p[2] == '\0' || p[2] == '/';
        if (start && end) return 403;
    }
    /* Percent signs left after lws decoded once mean double encoding: refuse. */
    if (strchr(url_path, '%')) return 403;
    char want[PATH_MAX];
    size_t ul = strlen(url_path);
    int n = snprintf(want, sizeof want, "%s%s%s", srv->web_root, url_path,
                     url_path[ul - 1] == '/' ? "index.html" : "");
    if (n < 0 || (size_t)n >= sizeof want) return 404;
    char *real = realpath(want, NULL);
    if (!real) return 404;
    size_t rl = strlen(srv->web_root);
    int inside = !strncmp(real, srv->web_root, rl) && (real[rl] == '/' || real[rl] == '\0');
    struct stat st;
    int ok = inside && stat(real, &st) == 0;
    if (ok && S_ISDIR(st.st_mode)) {
        /* A directory without the slash: serve its index. */
        char idx[PATH_MAX];
        snprintf(idx, sizeof idx, "%.*s/index.html", (int)(sizeof idx - 12), real);
        free(real);
        real = realpath(idx, NULL);
        if (!real) return 404;
        inside = !strncmp(real, srv->web_root, rl) && real[rl] == '/';
        ok = inside && stat(real, &st) == 0;
    }
    if (!inside) {
        free(real);
        return 403;
    }
    if (!ok || !S_ISREG(st.st_mode) || strlen(real) >= out_cap) {
        free(real);
        return 404;
    }
    snprintf(out, out_cap, "%s", real);
    free(real);
    return 200;
}

const char *tvsim__serve_static_mime(const char *path)
{
    static const struct {
        const char *ext, *mime;
    } types[] = {
        {".html", "text/html; charset=utf-8"},
        {".htm", "text/html; charset=utf-8"},
        {".js", "text/javascript; charset=utf-8"},
        {".mjs", "text/javascript; charset=utf-8"},
        {".css", "text/css; charset=utf-8"},
        {".json", "application/json"},
        {".map", "application/json"},
        {".svg", "image/svg+xml"},
        {".png", "image/png"},
        {".jpg", "image/jpeg"},
        {".ico", "image/x-icon"},
        {".wasm", "application/wasm"},
        {".txt", "text/plain; charset=utf-8"},
        {".woff2", "font/woff2"},
    };
    size_t pl = strlen(path);
    for (size_t i = 0; i < sizeof types / sizeof types[0]; i++) {
        size_t el = strlen(types[i].ext);
        if (pl > el && !strcmp(path + pl - el, types[i].ext)) return types[i].mime;
    }
    return "application/octet-stream";
}

int tvsim__serve_doc_lookup(const char *url_path, const unsigned char **text, size_t *len)
{
    if (strncmp(url_path, "/docs/", 6)) return 0;
    /* A name from the compiled-in table, exactly: nothing is read from the disk, so
     * no path can leave the documents. */
    const char *name = url_path + 6;
    for (size_t i = 0; i < tvsim__docs_count; i++) {
        if (strcmp(name, tvsim__docs[i].name)) continue;
        *text = tvsim__docs[i].text;
        *len = *tvsim__docs[i].len;
        return 200;
    }
    return 404;
}
