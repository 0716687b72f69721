/* `tvsim tire FILE.tir [--fz N,N,...] [--kappa A:STEP:B] [--alpha A:STEP:B]
 * [--format csv|json]`: the forces of a Magic Formula tyre from a .tir file
 * over a grid of loads and slips, the way tyre engineers look at a fit
 * (README "tvsim tire", docs/tyres.md). One row per combination, fz
 * outermost, then kappa, then alpha; TYDEX ISO-W signs. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cmd_common.h"
#include "cmd_tire.h"
#include "tvsim/json.h"
#include "tvsim/tir.h"

#define EXIT_INVALID 2
#define MAX_FZ       1000
#define MAX_POINTS   100000  /* values in one slip range */
#define MAX_ROWS     2000000 /* rows in one run */
#define MAX_KAPPA    10.0    /* |kappa|, 1 */
#define MAX_ALPHA    1.5     /* |alpha|, rad: tan(alpha) stays finite */
#define MAX_FZ_N     1e6     /* N */

typedef struct range {
    double a, step;
    long n;
} range;

/* The k-th value of a range; a value within rounding of zero is zero, so that
 * -0.3:0.05:0.3 has an exact pure-slip row. */
static double range_value(const range *r, long k)
{
    double v = r->a + (double)k * r->step;
    return fabs(v) < 1e-9 * r->step ? 0.0 : v;
}

static int parse_double(const char *s, double *v)
{
    char *end;
    *v = strtod(s, &end);
    return end != s && *end == '\0' && isfinite(*v) ? 0 : -1;
}

/* "A" or "A:STEP:B" (STEP > 0, A <= B, both ends included). */
static int parse_range(const char *opt, const char *s, double limit, range *r)
{
    char buf[128];
    if (strlen(s) >= sizeof buf) goto bad;
    snprintf(buf, sizeof buf, "%s", s);
    char *c1 = strchr(buf, ':');
    double a, step = 1.0, b;
    if (!c1) {
        if (parse_double(buf, &a)) goto bad;
        b = a;
    } else {
        char *c2 = strchr(c1 + 1, ':');
        if (!c2) goto bad;
        *c1 = *c2 = '\0';
        if (parse_double(buf, &a) || parse_double(c1 + 1, &step) || parse_double(c2 + 1, &b))
            goto bad;
        if (!(step > 0.0) || b < a) {
            fprintf(stderr, "tvsim: %s %s: STEP must be > 0 and A <= B\n", opt, s);
            return -1;
        }
    }
    if (fabs(a) > limit || fabs(b) > limit) {
        fprintf(stderr, "tvsim: %s %s: values must be within +-%g\n", opt, s, limit);
        return -1;
    }
    double count = floor((b - a) / step + 1e-9) + 1.0;
    if (count > MAX_POINTS) {
        fprintf(stderr, "tvsim: %s %s: more than %d values\n", opt, s, MAX_POINTS);
        return -1;
    }
    r->a = a;
    r->step = step;
    r->n = (long)count;
    return 0;
bad:
    fprintf(stderr, "tvsim: %s must be A or A:STEP:B (numbers), got \"%s\"\n", opt, s);
    return -1;
}

static int parse_fz(const char *s, double *fz, int *n)
{
    char buf[16384];
    if (strlen(s) >= sizeof buf) {
        fprintf(stderr, "tvsim: --fz list too long\n");
        return -1;
    }
    snprintf(buf, sizeof buf, "%s", s);
    *n = 0;
    char *save = NULL;
    for (char *tok = strtok_r(buf, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
        double v;
        if (parse_double(tok, &v) || !(v > 0.0) || v > MAX_FZ_N) {
            fprintf(stderr, "tvsim: --fz values must be numbers in (0, %g] N, got \"%s\"\n",
                    MAX_FZ_N, tok);
            return -1;
        }
        if (*n >= MAX_FZ) {
            fprintf(stderr, "tvsim: --fz takes at most %d loads\n", MAX_FZ);
            return -1;
        }
        fz[(*n)++] = v;
    }
    if (*n == 0) {
        fprintf(stderr, "tvsim: --fz needs at least one load\n");
        return -1;
    }
    return 0;
}

static void json_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            fprintf(f, "\\%c", c);
        else if (c < 0x20)
            fprintf(f, "\\u%04x", c);
        else
            fputc(c, f);
    }
    fputc('"', f);
}

/* A number that reads back as the same double (docs/outputs.md "Numbers"):
 * what a fit is checked against must be what the tyre computed. In JSON a
 * non-finite value is null; in CSV it is 0, as every CSV of TVSim writes it. */
static void put_number(FILE *f, double v, int json)
{
    char num[32];
    if (json && !isfinite(v)) {
        fputs("null", f);
        return;
    }
    fwrite(num, 1, tvsim_format_double(num, sizeof num, v), f);
}

/* One row of fz, kappa, alpha, fx, fy: a JSON array or a CSV line. */
static void put_row(FILE *f, const double *v, int json)
{
    if (json) fputc('[', f);
    for (int i = 0; i < 5; i++) {
        if (i) fputc(',', f);
        put_number(f, v[i], json);
    }
    fputs(json ? "]" : "\n", f);
}

static const char HELP_TIRE[] =
    "usage: tvsim tire FILE.tir [--fz N,N,...] [--kappa A:STEP:B] [--alpha A:STEP:B]\n"
    "                           [--format csv|json]\n"
    "\n"
    "Evaluate a Magic Formula tyre from a TNO/TYDEX .tir file (docs/tyres.md): one row\n"
    "per (fz, kappa, alpha) with the forces fx, fy in ISO-W signs, CSV by default.\n"
    "\n"
    "  -z, --fz LIST        vertical loads, N, comma-separated (default: FNOMIN)\n"
    "  -k, --kappa A:STEP:B longitudinal slip from A to B (default 0)\n"
    "  -a, --alpha A:STEP:B slip angle from A to B, rad (default 0)\n"
    "  -f, --format FMT     csv (default) or json (with the file's version and the\n"
    "                       optional keywords that took defaults)\n"
    "  -h, --help           this help\n"
    "\n"
    "examples:\n"
    "  tvsim tire scenarios/tyres/passenger_205_55r16.tir --alpha=-0.2:0.01:0.2\n"
    "  tvsim tire T.tir --fz 2000,4000,6000 --kappa -0.3:0.01:0.3 --format json\n";

static void usage(void)
{
    fputs("usage: tvsim tire FILE.tir [--fz N,N,...] [--kappa A:STEP:B] [--alpha A:STEP:B]\n"
          "                            [--format csv|json]   (tvsim tire --help)\n",
          stderr);
}

int tvsim__cmd_tire(int argc, char **argv)
{
    const char *file = NULL;
    static double fz[MAX_FZ];
    int n_fz = 0, json = 0;
    range kappa = {0.0, 1.0, 1}, alpha = {0.0, 1.0, 1};
    static const struct option longopts[] = {
        {"fz", required_argument, NULL, 'z'},    {"kappa", required_argument, NULL, 'k'},
        {"alpha", required_argument, NULL, 'a'}, {"format", required_argument, NULL, 'f'},
        {"help", no_argument, NULL, 'h'},        {NULL, 0, NULL, 0}};
    tvsim__cli_reset();
    int c;
    while ((c = tvsim__cli_next("tire", argc, argv, "z:k:a:f:h", longopts)) != -1) {
        switch (c) {
        case 'z':
            if (parse_fz(optarg, fz, &n_fz)) return EXIT_INVALID;
            break;
        case 'k':
            if (parse_range("--kappa", optarg, MAX_KAPPA, &kappa)) return EXIT_INVALID;
            break;
        case 'a':
            if (parse_range("--alpha", optarg, MAX_ALPHA, &alpha)) return EXIT_INVALID;
            break;
        case 'f':
            if (strcmp(optarg, "csv") == 0)
                json = 0;
            else if (strcmp(optarg, "json") == 0)
                json = 1;
            else {
                fprintf(stderr, "tvsim tire: --format must be csv or json, got \"%s\"\n", optarg);
                return EXIT_INVALID;
            }
            break;
        case 'h':
            fputs(HELP_TIRE, stdout);
            return 0;
        default:
            return EXIT_INVALID;
        }
    }
    for (int i = optind; i < argc; i++) {
        if (!file) {
            file = argv[i];
        } else {
            fprintf(stderr, "tvsim tire: unexpected argument \"%s\"\n", argv[i]);
            usage();
            return EXIT_INVALID;
        }
    }
    if (!file) {
        fprintf(stderr, "tvsim: tire needs a .tir file\n");
        usage();
        return EXIT_INVALID;
    }
    if ((double)(n_fz ? n_fz : 1) * (double)kappa.n * (double)alpha.n > MAX_ROWS) {
        fprintf(stderr, "tvsim: more than %d rows; use coarser steps\n", MAX_ROWS);
        return EXIT_INVALID;
    }
    tvsim_mf_tire *tire = malloc(sizeof *tire);
    if (!tire) return EXIT_INVALID;
    tvsim_error err = {0};
    if (tvsim_tir_load(file, tire, &err) != TVSIM_OK) {
        fprintf(stderr, "tvsim: %s\n", err.message);
        free(tire);
        return EXIT_INVALID;
    }
    if (n_fz == 0) fz[n_fz++] = tire->fnomin; /* default: the nominal load */
    if (json) {
        fputs("{\"tyre\": {\"file\": ", stdout);
        json_string(stdout, file);
        printf(", \"version\": \"%s\", \"fittyp\": %d, \"fnomin\": ",
               tvsim_mf_version_name(tire->version), tire->fittyp);
        put_number(stdout, tire->fnomin, 1);
        fputs(", \"unloaded_radius\": ", stdout);
        put_number(stdout, tire->unloaded_radius, 1);
        fputs(", \"defaulted\": [", stdout);
        for (int i = 0; i < tire->n_defaulted; i++)
            printf("%s\"%s\"", i ? ", " : "", tire->defaulted[i]);
        fputs("]},\n \"columns\": [\"fz\", \"kappa\", \"alpha\", \"fx\", \"fy\"],\n"
              " \"units\": [\"N\", \"1\", \"rad\", \"N\", \"N\"],\n \"data\": [",
              stdout);
    } else {
        fputs("fz,kappa,alpha,fx,fy\n", stdout);
    }
    long row = 0;
    for (int i = 0; i < n_fz; i++) {
        for (long k = 0; k < kappa.n; k++) {
            double kp = range_value(&kappa, k);
            for (long j = 0; j < alpha.n; j++) {
                double al = range_value(&alpha, j);
                /* Pure slip on the axes, combined slip off them. */
                tvsim_tire_force f = kp == 0.0 || al == 0.0
                                         ? tvsim_mf_forces_pure(tire, kp, al, 0.0, fz[i], 1.0)
                                         : tvsim_mf_forces(tire, kp, al, 0.0, fz[i], 1.0);
                const double v[5] = {fz[i], kp, al, f.fx, f.fy};
                if (json) fputs(row ? ",\n  " : "\n  ", stdout);
                put_row(stdout, v, json);
                row++;
            }
        }
    }
    if (json) fputs("\n ]}\n", stdout);
    free(tire);
    if (fflush(stdout) != 0) {
        fprintf(stderr, "tvsim: error writing the output\n");
        return EXIT_INVALID;
    }
    return 0;
}
