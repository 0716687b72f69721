/* Traces in memory, channel selection and CSV output (docs/outputs.md). */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "out.h"
#include "tvsim/json.h"

static char *dup_str(const char *s)
{
    size_t n = strlen(s ? s : "") + 1;
    char *d = malloc(n);
    if (d) memcpy(d, s ? s : "", n);
    return d;
}

int tvsim__trace_init(tvsim__trace *tr, size_t n, const char *const *names,
                      const char *const *units)
{
    memset(tr, 0, sizeof *tr);
    tr->names = calloc(n ? n : 1, sizeof(char *));
    tr->units = calloc(n ? n : 1, sizeof(char *));
    tr->cols = calloc(n ? n : 1, sizeof(double *));
    if (!tr->names || !tr->units || !tr->cols) goto oom;
    tr->n_channels = n;
    for (size_t i = 0; i < n; i++) {
        tr->names[i] = dup_str(names[i]);
        tr->units[i] = dup_str(units ? units[i] : "");
        if (!tr->names[i] || !tr->units[i]) goto oom;
    }
    return TVSIM_OK;
oom:
    tvsim__trace_free(tr);
    return TVSIM_ENOMEM;
}

int tvsim__trace_append(tvsim__trace *tr, const double *row)
{
    if (tr->rows == tr->cap) {
        size_t cap = tr->cap ? tr->cap * 2 : 1024;
        for (size_t c = 0; c < tr->n_channels; c++) {
            double *col = realloc(tr->cols[c], cap * sizeof(double));
            if (!col) return TVSIM_ENOMEM; /* the columns grown so far stay valid */
            tr->cols[c] = col;
        }
        tr->cap = cap;
    }
    for (size_t c = 0; c < tr->n_channels; c++)
        tr->cols[c][tr->rows] = isfinite(row[c]) ? row[c] : 0.0; /* as the CSV writes them */
    tr->rows++;
    return TVSIM_OK;
}

void tvsim__trace_free(tvsim__trace *tr)
{
    for (size_t c = 0; c < tr->n_channels; c++) {
        if (tr->names) free(tr->names[c]);
        if (tr->units) free(tr->units[c]);
        if (tr->cols) free(tr->cols[c]);
    }
    free(tr->names);
    free(tr->units);
    free(tr->cols);
    memset(tr, 0, sizeof *tr);
}

const char *tvsim__channel_suggest(const tvsim_session *s, const char *name)
{
    size_t total = tvsim_session_channel_count(s);
    const char **known = malloc(sizeof(char *) * (total + 1));
    if (!known) return NULL;
    for (size_t i = 0; i < total; i++)
        known[i] = tvsim_session_channel_name(s, i);
    known[total] = NULL;
    const char *best = tvsim_json_suggest(name, known); /* within two edits */
    free(known);
    return best;
}

int tvsim__select_channels(const tvsim_session *s, const char *list, size_t **idx, size_t *n,
                           char *err, size_t err_size)
{
    size_t total = tvsim_session_channel_count(s);
    *idx = NULL;
    *n = 0;
    size_t *v = malloc(sizeof(size_t) * (total ? total : 1));
    if (!v) {
        snprintf(err, err_size, "out of memory");
        return TVSIM_ENOMEM;
    }
    if (!list || !*list) {
        for (size_t i = 0; i < total; i++)
            v[i] = i;
        *idx = v;
        *n = total;
        return TVSIM_OK;
    }
    size_t count = 0;
    const char *p = list;
    for (;;) {
        const char *comma = strchr(p, ',');
        size_t len = comma ? (size_t)(comma - p) : strlen(p);
        char name[128];
        if (len == 0 || len >= sizeof name) {
            snprintf(err, err_size, "--channels: empty or overlong channel name in \"%.80s\"",
                     list);
            free(v);
            return TVSIM_EINVAL;
        }
        memcpy(name, p, len);
        name[len] = '\0';
        int c = tvsim_session_channel_index(s, name);
        if (c < 0) {
            const char *best = tvsim__channel_suggest(s, name);
            snprintf(err, err_size, "--channels: no channel \"%s\" in this scenario%s%s%s", name,
                     best ? " (did you mean \"" : "", best ? best : "", best ? "\"?)" : "");
            free(v);
            return TVSIM_EINVAL;
        }
        int dup = 0;
        for (size_t k = 0; k < count; k++)
            dup |= v[k] == (size_t)c;
        if (!dup && count < total) v[count++] = (size_t)c; /* a repeated name is listed once */
        if (!comma) break;
        p = comma + 1;
    }
    *idx = v;
    *n = count;
    return TVSIM_OK;
}

int tvsim__csv_formula(const char *s)
{
    if (!s[0] || !strchr("=+-@\t\r", s[0])) return 0;
    char *end = NULL;
    (void)strtod(s, &end);
    return !(end && end != s && *end == '\0'); /* "-5" and "+1e3" are numbers, kept */
}

static void csv_cell(FILE *f, const char *s)
{
    int formula = tvsim__csv_formula(s);
    if (!formula && !strpbrk(s, ",\"\n\r")) {
        fputs(s, f);
        return;
    }
    fputc('"', f);
    if (formula) fputc('\'', f);
    for (const char *p = s; *p; p++) {
        if (*p == '"') fputc('"', f);
        fputc(*p, f);
    }
    fputc('"', f);
}

void tvsim__csv_header(FILE *f, const tvsim__trace *tr, int units_row)
{
    for (size_t i = 0; i < tr->n_channels; i++) {
        if (i) fputc(',', f);
        csv_cell(f, tr->names[i]);
    }
    fputc('\n', f);
    if (!units_row) return;
    for (size_t i = 0; i < tr->n_channels; i++) {
        if (i) fputc(',', f);
        csv_cell(f, tr->units[i]);
    }
    fputc('\n', f);
}

void tvsim__csv_row(FILE *f, const double *row, size_t n)
{
    /* One write a row: the formatter writes into the line, no stdio per value. */
    char line[4096];
    size_t len = 0;
    for (size_t i = 0; i < n; i++) {
        if (len + 40 > sizeof line) {
            fwrite(line, 1, len, f);
            len = 0;
        }
        if (i) line[len++] = ',';
        len += tvsim_format_double(line + len, 32, row[i]);
    }
    line[len++] = '\n';
    fwrite(line, 1, len, f);
}
