/* MAT-files through libmatio (Debian's libmatio-dev): MAT 5 by default, 7.3
 * (HDF5) when this libmatio was built with HDF5. docs/outputs.md. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "out.h"

void tvsim__mat_name(char *buf, size_t size, const char *s)
{
    /* MATLAB names: a letter, then letters, digits or '_'; namelengthmax is 63. */
    size_t max = size - 1 < 63 ? size - 1 : 63, n = 0;
    while (s && *s == '/')
        s++; /* a JSON pointer "/driver/steer" becomes driver_steer */
    if (!s || !isalpha((unsigned char)s[0])) {
        const char *lead = "x";
        for (; *lead && n < max; lead++)
            buf[n++] = *lead;
    }
    for (const char *p = s ? s : ""; *p && n < max; p++) {
        unsigned char c = (unsigned char)*p;
        buf[n++] = (char)(c < 128 && (isalnum(c) || c == '_') ? c : '_');
    }
    buf[n] = '\0';
}

#ifdef TVSIM_HAVE_MATIO
#include <matio.h>

/* names[i] made valid and unique among themselves and the reserved names: a
 * clash gets _2, _3, ... (63 characters at most, as MATLAB wants). */
static int unique_names(char (*out)[64], const char *const *names, size_t n,
                        const char *const *reserved, size_t n_reserved)
{
    for (size_t i = 0; i < n; i++) {
        char base[64];
        tvsim__mat_name(base, sizeof base, names[i]);
        for (int k = 1;; k++) {
            if (k == 1)
                snprintf(out[i], 64, "%s", base);
            else {
                char suffix[16];
                int sl = snprintf(suffix, sizeof suffix, "_%d", k);
                snprintf(out[i], 64, "%.*s%s", 63 - sl, base, suffix);
            }
            int clash = 0;
            for (size_t j = 0; j < i && !clash; j++)
                clash = strcmp(out[j], out[i]) == 0;
            for (size_t j = 0; j < n_reserved && !clash; j++)
                clash = strcmp(reserved[j], out[i]) == 0;
            if (!clash) break;
            if (k > 100000) return -1;
        }
    }
    return 0;
}

int tvsim__mat_available(void)
{
    return 1;
}

static enum mat_ft file_version(int version)
{
    return version == 73 ? MAT_FT_MAT73 : MAT_FT_MAT5;
}

static mat_t *create(const char *path, int version)
{
    return Mat_CreateVer(path, "MATLAB 5.0 MAT-file, written by TVSim", file_version(version));
}

int tvsim__mat_version_supported(int version)
{
    if (version == 5) return 1;
    if (version != 73) return 0;
    /* Mat_CreateVer refuses 7.3 when libmatio has no HDF5: try it once. */
    char path[] = "/tmp/tvsim-mat73-XXXXXX";
    int fd = mkstemp(path);
    if (fd < 0) return 0;
    close(fd);
    unlink(path);
    mat_t *m = create(path, 73);
    if (m) Mat_Close(m);
    unlink(path);
    return m != NULL;
}

static matvar_t *char_var(const char *name, const char *text)
{
    size_t dims[2] = {1, strlen(text)};
    return Mat_VarCreate(name, MAT_C_CHAR, MAT_T_UTF8, 2, dims, (void *)text, 0);
}

static matvar_t *double_var(const char *name, const double *v, size_t rows, size_t cols, int copy)
{
    size_t dims[2] = {rows, cols};
    return Mat_VarCreate(name, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, (void *)v,
                         copy ? 0 : MAT_F_DONT_COPY_DATA);
}

static int write_var(mat_t *m, matvar_t *v, int version, char *err, size_t err_size)
{
    if (!v) {
        snprintf(err, err_size, "out of memory building a MAT variable");
        return TVSIM_ENOMEM;
    }
    int rc = Mat_VarWrite(m, v, version == 73 ? MAT_COMPRESSION_NONE : MAT_COMPRESSION_ZLIB);
    if (rc) snprintf(err, err_size, "libmatio could not write variable \"%s\"", v->name);
    Mat_VarFree(v);
    return rc ? TVSIM_EIO : TVSIM_OK;
}

static int open_file(const char *path, int version, mat_t **m, char *err, size_t err_size)
{
    if (version != 5 && version != 73) {
        snprintf(err, err_size, "MAT-file version must be 5 or 7.3");
        return TVSIM__MAT_ENOVER;
    }
    *m = create(path, version);
    if (!*m) {
        if (version == 73 && !tvsim__mat_version_supported(73)) {
            snprintf(err, err_size, "this libmatio cannot write MAT 7.3 (it has no HDF5)");
            return TVSIM__MAT_ENOVER;
        }
        snprintf(err, err_size, "cannot create %s: %s", path, strerror(errno));
        return TVSIM_EIO;
    }
    return TVSIM_OK;
}

static int close_file(mat_t *m, const char *path, int rc, char *err, size_t err_size)
{
    if (Mat_Close(m) != 0 && rc == TVSIM_OK) {
        snprintf(err, err_size, "error writing %s", path);
        rc = TVSIM_EIO;
    }
    if (rc != TVSIM_OK) unlink(path); /* no half-written file */
    return rc;
}

int tvsim__mat_write_run(const char *path, int version, const tvsim__trace *tr,
                         const char *scenario_json, char *err, size_t err_size)
{
    size_t n = tr->n_channels;
    char(*names)[64] = calloc(n ? n : 1, 64);
    if (!names) {
        snprintf(err, err_size, "out of memory");
        return TVSIM_ENOMEM;
    }
    static const char *const reserved[] = {"units", "scenario"};
    if (unique_names(names, (const char *const *)tr->names, n, reserved, 2)) {
        free(names);
        snprintf(err, err_size, "cannot name the MAT variables");
        return TVSIM_EINVAL;
    }
    mat_t *m = NULL;
    int rc = open_file(path, version, &m, err, err_size);
    if (rc) {
        free(names);
        return rc;
    }
    for (size_t c = 0; c < n && rc == TVSIM_OK; c++)
        rc = write_var(m, double_var(names[c], tr->rows ? tr->cols[c] : NULL, tr->rows, 1, 0),
                       version, err, err_size);
    if (rc == TVSIM_OK) {
        const char **fields = malloc(sizeof(char *) * (n ? n : 1));
        size_t dims[2] = {1, 1};
        matvar_t *u = NULL;
        if (fields) {
            for (size_t c = 0; c < n; c++)
                fields[c] = names[c];
            u = Mat_VarCreateStruct("units", 2, dims, fields, (unsigned)n);
            for (size_t c = 0; u && c < n; c++)
                Mat_VarSetStructFieldByName(u, names[c], 0, char_var(names[c], tr->units[c]));
        }
        free(fields);
        rc = write_var(m, u, version, err, err_size);
    }
    if (rc == TVSIM_OK)
        rc = write_var(m, char_var("scenario", scenario_json ? scenario_json : ""), version, err,
                       err_size);
    free(names);
    return close_file(m, path, rc, err, err_size);
}

/* ---- JSON -> MAT ---------------------------------------------------------- */

static matvar_t *json_var(const char *name, const cJSON *j, int depth);

static int numeric_array(const cJSON *a)
{
    const cJSON *e;
    cJSON_ArrayForEach(e, a) if (!cJSON_IsNumber(e) && !cJSON_IsNull(e)) return 0;
    return 1;
}

static int object_array(const cJSON *a)
{
    const cJSON *e;
    cJSON_ArrayForEach(e, a) if (!cJSON_IsObject(e)) return 0;
    return cJSON_GetArraySize(a) > 0;
}

/* The field names of objects (the union over all of them, first seen first). */
static const char **collect_fields(const cJSON *const *objs, size_t n_objs, size_t *n)
{
    size_t cap = 16, count = 0;
    const char **f = malloc(sizeof(char *) * cap);
    for (size_t i = 0; f && i < n_objs; i++) {
        const cJSON *c;
        cJSON_ArrayForEach(c, objs[i])
        {
            int seen = 0;
            for (size_t k = 0; k < count && !seen; k++)
                seen = strcmp(f[k], c->string) == 0;
            if (seen) continue;
            if (count == cap) {
                const char **g = realloc(f, sizeof(char *) * (cap *= 2));
                if (!g) {
                    free(f);
                    return NULL;
                }
                f = g;
            }
            f[count++] = c->string;
        }
    }
    *n = count;
    return f;
}

static matvar_t *struct_var(const char *name, const cJSON *const *objs, size_t n_objs, int depth)
{
    size_t nf = 0;
    const char **keys = collect_fields(objs, n_objs, &nf);
    char(*names)[64] = calloc(nf ? nf : 1, 64);
    const char **fields = calloc(nf ? nf : 1, sizeof(char *));
    matvar_t *v = NULL;
    if (!keys || !names || !fields || unique_names(names, keys, nf, NULL, 0)) goto out;
    for (size_t k = 0; k < nf; k++)
        fields[k] = names[k];
    size_t dims[2] = {1, n_objs};
    v = Mat_VarCreateStruct(name, 2, dims, fields, (unsigned)nf);
    for (size_t i = 0; v && i < n_objs; i++)
        for (size_t k = 0; k < nf; k++) {
            const cJSON *m = cJSON_GetObjectItemCaseSensitive(objs[i], keys[k]);
            matvar_t *fv = json_var(names[k], m, depth + 1);
            if (!fv) continue; /* out of memory: the field stays empty */
            matvar_t *old = Mat_VarSetStructFieldByName(v, names[k], i, fv);
            if (old) Mat_VarFree(old);
        }
out:
    free(keys);
    free(names);
    free(fields);
    return v;
}

static matvar_t *json_var(const char *name, const cJSON *j, int depth)
{
    if (depth > 32 || !j || cJSON_IsNull(j)) return double_var(name, NULL, 0, 0, 1);
    if (cJSON_IsNumber(j)) return double_var(name, &j->valuedouble, 1, 1, 1);
    if (cJSON_IsBool(j)) {
        unsigned char b = cJSON_IsTrue(j) ? 1 : 0;
        size_t dims[2] = {1, 1};
        return Mat_VarCreate(name, MAT_C_UINT8, MAT_T_UINT8, 2, dims, &b, MAT_F_LOGICAL);
    }
    if (cJSON_IsString(j)) return char_var(name, j->valuestring);
    if (cJSON_IsObject(j)) return struct_var(name, &j, 1, depth);
    size_t n = (size_t)cJSON_GetArraySize(j);
    if (numeric_array(j)) {
        double *v = malloc(sizeof(double) * (n ? n : 1));
        if (!v) return NULL;
        size_t i = 0;
        const cJSON *e;
        cJSON_ArrayForEach(e, j) v[i++] = cJSON_IsNumber(e) ? e->valuedouble : NAN;
        matvar_t *m = double_var(name, v, n, n ? 1 : 0, 1);
        free(v);
        return m;
    }
    if (object_array(j)) {
        const cJSON **objs = malloc(sizeof(cJSON *) * n);
        if (!objs) return NULL;
        size_t i = 0;
        const cJSON *e;
        cJSON_ArrayForEach(e, j) objs[i++] = e;
        matvar_t *m = struct_var(name, objs, n, depth);
        free(objs);
        return m;
    }
    /* Anything else (strings, mixed): a cell array, n x 1. */
    matvar_t **cells = calloc(n + 1, sizeof(matvar_t *));
    if (!cells) return NULL;
    size_t i = 0;
    const cJSON *e;
    cJSON_ArrayForEach(e, j)
    {
        cells[i] = json_var(NULL, e, depth + 1);
        if (!cells[i]) cells[i] = double_var(NULL, NULL, 0, 0, 1);
        i++;
    }
    size_t dims[2] = {n, 1};
    matvar_t *m = Mat_VarCreate(name, MAT_C_CELL, MAT_T_CELL, 2, dims, cells, 0);
    if (!m) {
        for (size_t k = 0; k < n; k++)
            Mat_VarFree(cells[k]);
        free(cells);
    }
    return m; /* the cell variable owns cells now */
}

int tvsim__mat_write_json(const char *path, int version, const cJSON *doc, char *err,
                          size_t err_size)
{
    if (!cJSON_IsObject(doc)) {
        snprintf(err, err_size, "a MAT-file is written from a JSON object");
        return TVSIM_EINVAL;
    }
    size_t n = 0;
    const char **keys = collect_fields(&doc, 1, &n);
    char(*names)[64] = calloc(n ? n : 1, 64);
    if (!keys || !names || unique_names(names, keys, n, NULL, 0)) {
        free(keys);
        free(names);
        snprintf(err, err_size, "out of memory");
        return TVSIM_ENOMEM;
    }
    mat_t *m = NULL;
    int rc = open_file(path, version, &m, err, err_size);
    for (size_t i = 0; i < n && rc == TVSIM_OK; i++)
        rc = write_var(m, json_var(names[i], cJSON_GetObjectItemCaseSensitive(doc, keys[i]), 0),
                       version, err, err_size);
    free(keys);
    free(names);
    return m ? close_file(m, path, rc, err, err_size) : rc;
}

#else /* no libmatio */

int tvsim__mat_available(void)
{
    return 0;
}

int tvsim__mat_version_supported(int version)
{
    return 0;
}

int tvsim__mat_write_run(const char *path, int version, const tvsim__trace *tr,
                         const char *scenario_json, char *err, size_t err_size)
{
    snprintf(err, err_size, "this build has no MAT-file support (libmatio was not found)");
    return TVSIM__MAT_ENOTBUILT;
}

int tvsim__mat_write_json(const char *path, int version, const cJSON *doc, char *err,
                          size_t err_size)
{
    snprintf(err, err_size, "this build has no MAT-file support (libmatio was not found)");
    return TVSIM__MAT_ENOTBUILT;
}
#endif

int tvsim__mat_json_bytes(int version, const cJSON *doc, char **data, size_t *len, char *err,
                          size_t err_size)
{
    *data = NULL;
    *len = 0;
    const char *dir = getenv("TMPDIR");
    char path[512];
    snprintf(path, sizeof path, "%s/tvsim-mat-XXXXXX", dir && *dir ? dir : "/tmp");
    int fd = mkstemp(path);
    if (fd < 0) {
        snprintf(err, err_size, "cannot create a temporary file: %s", strerror(errno));
        return TVSIM_EIO;
    }
    close(fd);
    int rc = tvsim__mat_write_json(path, version, doc, err, err_size);
    FILE *f = rc == TVSIM_OK ? fopen(path, "rb") : NULL;
    if (rc == TVSIM_OK && !f) {
        snprintf(err, err_size, "cannot read back %s", path);
        rc = TVSIM_EIO;
    }
    if (f) {
        fseek(f, 0, SEEK_END);
        long size = ftell(f);
        fseek(f, 0, SEEK_SET);
        *data = size >= 0 ? malloc((size_t)size + 1) : NULL;
        if (!*data || fread(*data, 1, (size_t)size, f) != (size_t)size) {
            free(*data);
            *data = NULL;
            snprintf(err, err_size, "cannot read back %s", path);
            rc = TVSIM_EIO;
        } else
            *len = (size_t)size;
        fclose(f);
    }
    unlink(path);
    return rc;
}
