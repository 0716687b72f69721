/* Batch results as MAT-files and as long-form trace CSV (docs/rest.md,
 * GET /api/v1/batches/{id}/results). */
#include <stdlib.h>
#include <string.h>

#include "out.h"

typedef struct sbuf {
    char *data;
    size_t len, cap;
    int oom;
} sbuf;

static void sadd(sbuf *b, const char *s)
{
    size_t n = strlen(s);
    if (b->oom) return;
    if (b->len + n + 1 > b->cap) {
        size_t cap = b->cap ? b->cap * 2 : 65536;
        while (cap < b->len + n + 1)
            cap *= 2;
        char *d = realloc(b->data, cap);
        if (!d) {
            b->oom = 1;
            return;
        }
        b->data = d;
        b->cap = cap;
    }
    memcpy(b->data + b->len, s, n + 1);
    b->len += n;
}

static void scell(sbuf *b, const char *s)
{
    int formula = tvsim__csv_formula(s);
    if (!formula && !strpbrk(s, ",\"\n\r")) {
        sadd(b, s);
        return;
    }
    sadd(b, formula ? "\"'" : "\"");
    for (const char *p = s; *p; p++)
        sadd(b, *p == '"' ? "\"\"" : (char[]){*p, 0});
    sadd(b, "\"");
}

char *tvsim__results_traces_csv(size_t n, const long *index, const char *const *result_json)
{
    /* Columns: run, then every traced channel (t first), the union over runs. */
    cJSON **docs = calloc(n ? n : 1, sizeof(cJSON *));
    size_t n_cols = 0, cap = 16;
    const char **cols = malloc(sizeof(char *) * cap);
    sbuf b = {0};
    if (!docs || !cols) goto out;
    for (size_t i = 0; i < n; i++) {
        docs[i] = result_json[i] ? cJSON_Parse(result_json[i]) : NULL;
        const cJSON *tr = cJSON_GetObjectItemCaseSensitive(docs[i], "traces"), *c;
        cJSON_ArrayForEach(c, tr)
        {
            int seen = 0;
            for (size_t k = 0; k < n_cols && !seen; k++)
                seen = strcmp(cols[k], c->string) == 0;
            if (seen) continue;
            if (n_cols == cap) {
                const char **g = realloc(cols, sizeof(char *) * (cap *= 2));
                if (!g) goto out;
                cols = g;
            }
            cols[n_cols++] = c->string;
        }
    }
    for (size_t k = 1; k < n_cols; k++)
        if (strcmp(cols[k], "t") == 0) {
            memmove(&cols[1], &cols[0], sizeof(char *) * k);
            cols[0] = "t";
        }
    sadd(&b, "run");
    for (size_t k = 0; k < n_cols; k++) {
        sadd(&b, ",");
        scell(&b, cols[k]);
    }
    sadd(&b, "\n");
    for (size_t i = 0; i < n; i++) {
        const cJSON *tr = cJSON_GetObjectItemCaseSensitive(docs[i], "traces");
        if (!tr) continue;
        const cJSON **arr = calloc(n_cols ? n_cols : 1, sizeof(cJSON *));
        if (!arr) {
            b.oom = 1;
            break;
        }
        int rows = 0;
        for (size_t k = 0; k < n_cols; k++) {
            arr[k] = cJSON_GetObjectItemCaseSensitive(tr, cols[k]);
            int len = cJSON_GetArraySize(arr[k]);
            if (len > rows) rows = len;
            arr[k] = arr[k] ? arr[k]->child : NULL;
        }
        char num[40];
        for (int r = 0; r < rows && !b.oom; r++) {
            snprintf(num, sizeof num, "%ld", index[i]);
            sadd(&b, num);
            for (size_t k = 0; k < n_cols; k++) {
                sadd(&b, ",");
                if (arr[k] && cJSON_IsNumber(arr[k])) {
                    tvsim_format_double(num, sizeof num, arr[k]->valuedouble);
                    sadd(&b, num);
                }
                if (arr[k]) arr[k] = arr[k]->next;
            }
            sadd(&b, "\n");
        }
        free(arr);
    }
out:
    for (size_t i = 0; docs && i < n; i++)
        cJSON_Delete(docs[i]);
    free(docs);
    free(cols);
    if (b.oom || !b.data) {
        free(b.data);
        return NULL;
    }
    return b.data;
}

int tvsim__results_mat(const char *json_text, int version, char **data, size_t *len, char *err,
                       size_t err_size)
{
    cJSON *doc = cJSON_Parse(json_text);
    if (!doc) {
        snprintf(err, err_size, "out of memory");
        return TVSIM_ENOMEM;
    }
    int rc = tvsim__mat_json_bytes(version, doc, data, len, err, err_size);
    cJSON_Delete(doc);
    return rc;
}
