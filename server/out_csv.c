/* Traces in memory, channel selection and CSV output (docs/outputs.md). */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "out.h"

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
            snprintf(err, err_size, "--channels: no channel \"%s\" in this scenario", name);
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

/* Exact powers of ten as doubles: 10^k for k <= 22 needs at most 53 bits. */
static const double pow10_exact[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                       1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                       1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* d * 10^q as strtod would read it: exact when d < 2^53 and |q| <= 22, because
 * d and 10^|q| are then exact doubles and one IEEE multiply or divide rounds
 * correctly (Clinger's fast path). */
static double decimal_value(uint64_t d, int q)
{
    return q >= 0 ? (double)d * pow10_exact[q] : (double)d / pow10_exact[-q];
}

#if LDBL_MANT_DIG >= 64
/* Exact powers of ten as long doubles: 5^27 < 2^64. */
static long double pow10_long(int k)
{
    long double r = 1.0L;
    for (; k >= 4; k -= 4)
        r *= 1e4L;
    for (; k > 0; k--)
        r *= 10.0L;
    return r;
}
#endif

static void write_decimal(char *out, int negative, uint64_t d, int q);

/* 16 or 17 digits, above 2^53: the candidates are scaled and checked in the
 * 64-bit long double, and accepted only when the decimal lies clearly inside
 * half the smaller gap to v's neighbours, so the long double rounding cannot
 * hide a wrong result. Returns 0 when nothing was accepted. */
static int long_decimal(char *buf, double v, int p, int q)
{
#if LDBL_MANT_DIG >= 64
    double a = fabs(v);
    if (p < 16 || q > 27 || q < -27) return 0;
    long double scale = pow10_long(q < 0 ? -q : q);
    long double s = q <= 0 ? (long double)a * scale : (long double)a / scale;
    if (!(s < 1.8e19L)) return 0;
    uint64_t d = (uint64_t)nearbyintl(s);
    double gap = fmin(a - nextafter(a, 0.0), nextafter(a, INFINITY) - a);
    uint64_t cand[3] = {d, d - 1, d + 1};
    for (int i = 0; i < 3; i++) {
        if (cand[i] == 0 || cand[i] > 99999999999999999ull) continue;
        long double x = q >= 0 ? (long double)cand[i] * scale : (long double)cand[i] / scale;
        if (fabsl(x - (long double)a) < 0.49L * (long double)gap) {
            write_decimal(buf, v < 0, cand[i], q);
            return 1;
        }
    }
#else
    (void)buf;
    (void)v;
    (void)p;
    (void)q;
#endif
    return 0;
}

/* Writes d * 10^q (d > 0) as %.*g would with precision max(digits, 15):
 * fixed for decimal exponents -4 .. precision-1, else d.ddde+XX. */
static void write_decimal(char *out, int negative, uint64_t d, int q)
{
    while (d % 10 == 0) {
        d /= 10;
        q++;
    }
    char digits[24];
    int n = 0;
    for (uint64_t t = d; t; t /= 10)
        digits[n++] = (char)('0' + t % 10);
    for (int i = 0; i < n / 2; i++) { /* most significant first */
        char c = digits[i];
        digits[i] = digits[n - 1 - i];
        digits[n - 1 - i] = c;
    }
    int x = q + n - 1; /* decimal exponent of the first digit */
    int precision = n > 15 ? n : 15;
    char *p = out;
    if (negative) *p++ = '-';
    if (x < -4 || x >= precision) {
        *p++ = digits[0];
        if (n > 1) {
            *p++ = '.';
            memcpy(p, digits + 1, (size_t)(n - 1));
            p += n - 1;
        }
        *p++ = 'e';
        *p++ = x < 0 ? '-' : '+';
        int ax = x < 0 ? -x : x;
        if (ax >= 100) *p++ = (char)('0' + ax / 100);
        *p++ = (char)('0' + ax / 10 % 10);
        *p++ = (char)('0' + ax % 10);
    } else if (x < 0) {
        *p++ = '0';
        *p++ = '.';
        for (int i = -1; i > x; i--)
            *p++ = '0';
        memcpy(p, digits, (size_t)n);
        p += n;
    } else if (n <= x + 1) {
        memcpy(p, digits, (size_t)n);
        p += n;
        for (int i = n; i <= x; i++)
            *p++ = '0';
    } else {
        memcpy(p, digits, (size_t)(x + 1));
        p += x + 1;
        *p++ = '.';
        memcpy(p, digits + x + 1, (size_t)(n - x - 1));
        p += n - x - 1;
    }
    *p = '\0';
}

/* The shortest decimal that reads back as v: for each number of digits p from
 * 1, the p-digit neighbours of v (scaled in one correctly rounded operation, so
 * off by at most one unit) are checked exactly with decimal_value(). Values the
 * fast path cannot check exactly (beyond 10^+-22 of scale, or 17 digits above
 * 2^53) fall back to the shortest of %.15g, %.16g, %.17g that reads back. */
void tvsim__format_double(char *buf, size_t size, double v)
{
    if (!isfinite(v)) v = 0.0; /* as the CLI always wrote them */
    if (v == 0.0) {
        snprintf(buf, size, "%s", signbit(v) ? "-0" : "0");
        return;
    }
    double a = fabs(v);
    if (size >= 32 && a >= 1e-22 && a < 1e22) {
        /* Decimal exponent of the first digit; log10 may be one off near a power
         * of ten, which only shifts the digit counts tried (every result is checked). */
        int k = (int)floor(log10(a));
        if (k + 1 >= 0 && k + 1 <= 22 && a >= pow10_exact[k + 1]) k++;
        if (k >= 0 && k <= 22 && a < pow10_exact[k]) k--;
        for (int p = 1; p <= 17; p++) {
            int q = k - p + 1; /* the last digit's power of ten */
            if (q > 22 || q < -22) break;
            double s = q <= 0 ? a * pow10_exact[-q] : a / pow10_exact[q];
            if (s < 9007199254740992.0) { /* 2^53: checked exactly */
                uint64_t d = (uint64_t)nearbyint(s);
                uint64_t cand[3] = {d, d - 1, d + 1};
                for (int i = 0; i < 3; i++)
                    if (cand[i] > 0 && cand[i] < 9007199254740992ull &&
                        decimal_value(cand[i], q) == a) {
                        write_decimal(buf, v < 0, cand[i], q);
                        return;
                    }
            } else if (long_decimal(buf, v, p, q)) {
                return;
            }
        }
    }
    /* Subnormals carry fewer digits, so their shortest form may be under 15. */
    for (int prec = a < DBL_MIN ? 1 : 15; prec <= 17; prec++) {
        snprintf(buf, size, "%.*g", prec, v);
        if (strtod(buf, NULL) == v) return;
    }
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
    char num[32];
    for (size_t i = 0; i < n; i++) {
        tvsim__format_double(num, sizeof num, row[i]);
        if (i) fputc(',', f);
        fputs(num, f);
    }
    fputc('\n', f);
}
