/* Small helpers: growable buffers, JSON output, clocks, ids, UTF-8, JSON pointers. */
#include "serve_internal.h"

#include <tvsim/json.h>

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

void tvsim__serve_buf_init(tvsim__serve_buf *b, size_t headroom)
{
    b->data = NULL;
    b->len = 0;
    b->cap = 0;
    b->oom = 0;
    if (headroom) {
        b->data = malloc(headroom + 256);
        if (!b->data) {
            b->oom = 1;
            return;
        }
        b->cap = headroom + 256;
        b->len = headroom;
    }
}

void tvsim__serve_buf_free(tvsim__serve_buf *b)
{
    free(b->data);
    b->data = NULL;
    b->len = b->cap = 0;
}

static int tvsim__buf_reserve(tvsim__serve_buf *b, size_t extra)
{
    if (b->oom) return -1;
    if (b->len + extra + 1 <= b->cap) return 0;
    size_t cap = b->cap ? b->cap : 256;
    while (cap < b->len + extra + 1)
        cap *= 2;
    char *d = realloc(b->data, cap);
    if (!d) {
        b->oom = 1;
        return -1;
    }
    b->data = d;
    b->cap = cap;
    return 0;
}

void tvsim__serve_buf_add(tvsim__serve_buf *b, const char *s, size_t n)
{
    if (tvsim__buf_reserve(b, n)) return;
    memcpy(b->data + b->len, s, n);
    b->len += n;
    b->data[b->len] = '\0';
}

void tvsim__serve_buf_str(tvsim__serve_buf *b, const char *s)
{
    tvsim__serve_buf_add(b, s, strlen(s));
}

void tvsim__serve_buf_printf(tvsim__serve_buf *b, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    char small[256];
    int n = vsnprintf(small, sizeof small, fmt, ap);
    va_end(ap);
    if (n < 0) return;
    if ((size_t)n < sizeof small) {
        tvsim__serve_buf_add(b, small, (size_t)n);
        return;
    }
    if (tvsim__buf_reserve(b, (size_t)n)) return;
    va_start(ap, fmt);
    vsnprintf(b->data + b->len, (size_t)n + 1, fmt, ap);
    va_end(ap);
    b->len += (size_t)n;
}

/* Formats v with 9 significant digits, trailing zeros dropped, without printf for
 * the common range (frames are mostly numbers: printf's exact conversion was a
 * third of the service thread's time). Returns the length. */
int tvsim__serve_fmt_double(char *out, double v)
{
    static const double p10[] = {1e0, 1e1, 1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};
    if (v == 0.0) {
        out[0] = '0';
        out[1] = '\0';
        return 1;
    }
    double a = fabs(v);
    if (!(a >= 1e-5 && a < 1e15)) return snprintf(out, 32, "%.9g", v);
    int e = (int)floor(log10(a)); /* a in [10^e, 10^(e+1)) */
    uint64_t m = 0;
    for (int pass = 0; pass < 2; pass++) {
        int k = 8 - e;
        double scaled = k >= 0 ? a * p10[k] : a / p10[-k];
        m = (uint64_t)llround(scaled);
        if (m >= 1000000000u) { /* rounded up to 10^9, or log10 was one low */
            e++;
            continue;
        }
        if (m < 100000000u) { /* log10 was one high */
            e--;
            continue;
        }
        break;
    }
    if (m >= 1000000000u) m /= 10;
    if (m < 100000000u) return snprintf(out, 32, "%.9g", v);
    char d[9];
    for (int i = 8; i >= 0; i--) {
        d[i] = (char)('0' + m % 10);
        m /= 10;
    }
    int nd = 9;
    while (nd > 1 && d[nd - 1] == '0')
        nd--;
    int n = 0;
    if (v < 0) out[n++] = '-';
    if (e >= 0) {
        int ip = e + 1; /* digits before the point */
        for (int i = 0; i < ip; i++)
            out[n++] = i < nd ? d[i] : '0';
        if (nd > ip) {
            out[n++] = '.';
            for (int i = ip; i < nd; i++)
                out[n++] = d[i];
        }
    } else {
        out[n++] = '0';
        out[n++] = '.';
        for (int i = 0; i < -e - 1; i++)
            out[n++] = '0';
        for (int i = 0; i < nd; i++)
            out[n++] = d[i];
    }
    out[n] = '\0';
    return n;
}

void tvsim__serve_buf_double(tvsim__serve_buf *b, double v)
{
    if (!isfinite(v)) {
        tvsim__serve_buf_add(b, "null", 4);
        return;
    }
    char s[40];
    size_t n = tvsim_format_double(s, sizeof s, v);
    tvsim__serve_buf_add(b, s, n);
}

void tvsim__serve_buf_double9(tvsim__serve_buf *b, double v)
{
    if (!isfinite(v)) {
        tvsim__serve_buf_add(b, "null", 4);
        return;
    }
    char s[40];
    /* 9 significant digits: float-level precision for signals, exact enough for t. */
    int n = tvsim__serve_fmt_double(s, v);
    tvsim__serve_buf_add(b, s, (size_t)n);
}

void tvsim__serve_buf_json_str(tvsim__serve_buf *b, const char *s)
{
    tvsim__serve_buf_add(b, "\"", 1);
    for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
        if (*p == '"' || *p == '\\') {
            char e[2] = {'\\', (char)*p};
            tvsim__serve_buf_add(b, e, 2);
        } else if (*p < 0x20) {
            char e[8];
            snprintf(e, sizeof e, "\\u%04x", *p);
            tvsim__serve_buf_add(b, e, 6);
        } else {
            tvsim__serve_buf_add(b, (const char *)p, 1);
        }
    }
    tvsim__serve_buf_add(b, "\"", 1);
}

int64_t tvsim__serve_mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

double tvsim__serve_wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

int tvsim__serve_random_hex(char *out, size_t hex_digits)
{
    unsigned char raw[64];
    size_t nbytes = (hex_digits + 1) / 2;
    if (nbytes > sizeof raw) return -1;
    size_t got = 0;
    while (got < nbytes) {
        ssize_t r = getrandom(raw + got, nbytes - got, 0);
        if (r < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        got += (size_t)r;
    }
    static const char hex[] = "0123456789abcdef";
    for (size_t i = 0; i < hex_digits; i++)
        out[i] = hex[(raw[i / 2] >> ((i % 2) ? 0 : 4)) & 0xf];
    out[hex_digits] = '\0';
    return 0;
}

int tvsim__serve_utf8_valid(const unsigned char *s, size_t n)
{
    size_t i = 0;
    while (i < n) {
        unsigned char c = s[i];
        if (c < 0x80) {
            i++;
            continue;
        }
        size_t len;
        uint32_t cp;
        if ((c & 0xe0) == 0xc0) {
            len = 2;
            cp = c & 0x1f;
        } else if ((c & 0xf0) == 0xe0) {
            len = 3;
            cp = c & 0x0f;
        } else if ((c & 0xf8) == 0xf0) {
            len = 4;
            cp = c & 0x07;
        } else {
            return 0;
        }
        if (i + len > n) return 0;
        for (size_t k = 1; k < len; k++) {
            if ((s[i + k] & 0xc0) != 0x80) return 0;
            cp = (cp << 6) | (s[i + k] & 0x3f);
        }
        /* Overlong forms, surrogates and values past U+10FFFF are invalid. */
        if ((len == 2 && cp < 0x80) || (len == 3 && cp < 0x800) || (len == 4 && cp < 0x10000) ||
            (cp >= 0xd800 && cp <= 0xdfff) || cp > 0x10ffff)
            return 0;
        i += len;
    }
    return 1;
}

void tvsim__serve_path_push(char *path, size_t cap, const char *token)
{
    size_t len = strlen(path);
    if (len + 1 < cap) path[len++] = '/';
    for (const char *p = token; *p && len + 2 < cap; p++) {
        if (*p == '~') {
            path[len++] = '~';
            path[len++] = '0';
        } else if (*p == '/') {
            path[len++] = '~';
            path[len++] = '1';
        } else {
            path[len++] = *p;
        }
    }
    path[len < cap ? len : cap - 1] = '\0';
}

void tvsim__serve_merge_patch(cJSON *target, const cJSON *patch)
{
    if (!cJSON_IsObject(target) || !cJSON_IsObject(patch)) return;
    const cJSON *p;
    cJSON_ArrayForEach(p, patch)
    {
        if (cJSON_IsNull(p)) {
            cJSON_DeleteItemFromObjectCaseSensitive(target, p->string);
            continue;
        }
        cJSON *t = cJSON_GetObjectItemCaseSensitive(target, p->string);
        if (cJSON_IsObject(p) && cJSON_IsObject(t)) {
            tvsim__serve_merge_patch(t, p);
        } else {
            cJSON *copy = cJSON_Duplicate(p, 1);
            if (!copy) continue;
            if (t)
                cJSON_ReplaceItemInObjectCaseSensitive(target, p->string, copy);
            else
                cJSON_AddItemToObject(target, p->string, copy);
        }
    }
}

/* Decodes one JSON pointer token (~1 -> /, ~0 -> ~) from *pp into tok. */
static int tvsim__pointer_token(const char **pp, char *tok, size_t cap)
{
    const char *p = *pp;
    size_t n = 0;
    while (*p && *p != '/') {
        char c = *p++;
        if (c == '~') {
            if (*p == '0')
                c = '~';
            else if (*p == '1')
                c = '/';
            else
                return -1;
            p++;
        }
        if (n + 1 >= cap) return -1;
        tok[n++] = c;
    }
    tok[n] = '\0';
    *pp = p;
    return 0;
}

int tvsim__serve_json_set_pointer(cJSON *root, const char *pointer, const cJSON *value, char *why,
                                  size_t why_cap)
{
    if (pointer[0] != '/') {
        snprintf(why, why_cap, "must be a JSON pointer starting with '/', got \"%s\"", pointer);
        return -1;
    }
    cJSON *node = root;
    const char *p = pointer;
    char tok[256];
    while (*p == '/') {
        p++;
        if (tvsim__pointer_token(&p, tok, sizeof tok)) {
            snprintf(why, why_cap, "bad JSON pointer \"%s\"", pointer);
            return -1;
        }
        int last = *p == '\0';
        if (cJSON_IsArray(node)) {
            char *end;
            long i = strtol(tok, &end, 10);
            int n = cJSON_GetArraySize(node);
            if (*end || end == tok || i < 0 || i >= n) {
                snprintf(why, why_cap, "\"%s\": no array element \"%s\"", pointer, tok);
                return -1;
            }
            if (last) {
                cJSON *copy = cJSON_Duplicate(value, 1);
                if (!copy) return -1;
                cJSON_ReplaceItemInArray(node, (int)i, copy);
                return 0;
            }
            node = cJSON_GetArrayItem(node, (int)i);
        } else if (cJSON_IsObject(node)) {
            cJSON *child = cJSON_GetObjectItemCaseSensitive(node, tok);
            if (last) {
                cJSON *copy = cJSON_Duplicate(value, 1);
                if (!copy) return -1;
                if (child)
                    cJSON_ReplaceItemInObjectCaseSensitive(node, tok, copy);
                else
                    cJSON_AddItemToObject(node, tok, copy);
                return 0;
            }
            if (!child) {
                child = cJSON_AddObjectToObject(node, tok);
                if (!child) return -1;
            }
            node = child;
        } else {
            snprintf(why, why_cap, "\"%s\": cannot descend into a scalar at \"%s\"", pointer, tok);
            return -1;
        }
    }
    snprintf(why, why_cap, "\"%s\": empty pointer", pointer);
    return -1;
}

char *tvsim__serve_read_file(const char *path, size_t max, size_t *len)
{
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) return NULL;
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode) || (size_t)st.st_size > max) {
        close(fd);
        return NULL;
    }
    char *data = malloc((size_t)st.st_size + 1);
    size_t got = 0;
    while (data && got < (size_t)st.st_size) {
        ssize_t r = read(fd, data + got, (size_t)st.st_size - got);
        if (r <= 0) {
            if (r < 0 && errno == EINTR) continue;
            free(data);
            data = NULL;
            break;
        }
        got += (size_t)r;
    }
    close(fd);
    if (!data) return NULL;
    data[got] = '\0';
    if (len) *len = got;
    return data;
}

tvsim__serve_msg *tvsim__serve_msg_new(const char *json, size_t len, uint64_t conn_serial)
{
    tvsim__serve_msg *m = malloc(sizeof *m + LWS_PRE + len + 1);
    if (!m) return NULL;
    m->next = NULL;
    m->conn_serial = conn_serial;
    m->after_seq = 0;
    m->len = len;
    memcpy(m->data + LWS_PRE, json, len);
    m->data[LWS_PRE + len] = '\0';
    return m;
}

void tvsim__serve_hist_add(tvsim__serve_hist *h, int64_t ns)
{
    /* Buckets: 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 25, 50, 100, 250, 1000 ms. */
    static const int64_t edges_us[TVSIM__SERVE_HIST_BUCKETS] = {
        100, 250, 500, 1000, 2500, 5000, 10000, 25000, 50000, 100000, 250000, 1000000};
    int i = 0;
    while (i < TVSIM__SERVE_HIST_BUCKETS && ns > edges_us[i] * 1000)
        i++;
    atomic_fetch_add(&h->count[i], 1);
    atomic_fetch_add(&h->sum_ns, (uint64_t)(ns > 0 ? ns : 0));
}

const char *tvsim__serve_check_fields(const cJSON *obj, const char *path, const char *const *known,
                                      tvsim_error *err)
{
    if (tvsim_json_check_fields(obj, path, known, err) == TVSIM_OK) return NULL;
    if (!cJSON_IsObject(obj)) return "bad_type";
    /* The core's messages name the rule (tvsim/json.h). */
    return strstr(err->message, ": duplicate field '") ? "duplicate_field" : "unknown_field";
}
