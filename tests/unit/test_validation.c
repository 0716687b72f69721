/* Scenario validation, data-driven (docs/scenario.md "Errors").
 *
 * 1. tests/data/bad/: every NNN_name.json is a document that must be rejected.
 *    Its expectation is a line of tests/data/bad/EXPECTED:
 *        NNN_name.json<TAB>/exact/json/pointer<TAB>substring of the message
 *    The document is read with tvsim_scenario_load() and must give
 *    TVSIM_ESCENARIO with err.path equal to the pointer, err.message starting
 *    with the pointer (then ": ") and containing the substring. The same bytes
 *    given to tvsim_scenario_parse() from a buffer of exactly their length (no
 *    NUL after them) must give the same error. Every .json file needs a line
 *    and every line a file, so that no case is skipped silently.
 * 2. tests/data/good/: every .json must parse and build a session; the custom
 *    open differential must run exactly like the built-in one.
 * 3. Generated cases: a table over the point limit, a document over 16 MiB
 *    (by length and by file), deep nesting, every prefix of every example
 *    scenario, and deterministic byte mutations and random garbage. None may
 *    crash; each must return TVSIM_OK or a clean error.
 *
 * Every case runs in a child process, so a crash is reported as a failure of
 * that case and the others still run. Prints "N passed, M failed" last and
 * exits nonzero if any failed. With arguments, only the named bad cases run.
 */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "tvsim/json.h"
#include "tvsim/tvsim.h"

#define BAD_DIR      TVSIM_SOURCE_DIR "/tests/data/bad"
#define GOOD_DIR     TVSIM_SOURCE_DIR "/tests/data/good"
#define SCENARIO_DIR TVSIM_SOURCE_DIR "/scenarios"

static int n_passed, n_failed;

/* ------------------------------------------------------------------------- */
/* Small helpers                                                             */

/* Why the current case failed (written by the child, printed by it). */
static char why[2048];

static int failf(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static int failf(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    return 1;
}

/* What the child is parsing, for a crash report from the signal handler. */
static char current_input[640];

static void set_current_input(const char *bytes, size_t len);

static const char *current_bytes; /* the whole input, saved on a crash */
static size_t current_len;
static char current_label[200]; /* which generated case */
#define CRASH_FILE "tvsim_validation_crash.json"

static void crash_handler(int sig)
{
    static const char head[] = "     crashed while parsing ", saved[] = "     input saved to ";
    if (current_input[0]) {
        (void)!write(1, head, sizeof head - 1);
        (void)!write(1, current_label, strlen(current_label));
        (void)!write(1, current_input, strlen(current_input));
        (void)!write(1, "\n", 1);
    }
    if (current_bytes) {
        int fd = open(CRASH_FILE, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0) {
            (void)!write(fd, current_bytes, current_len);
            close(fd);
            (void)!write(1, saved, sizeof saved - 1);
            (void)!write(1, CRASH_FILE "\n", sizeof CRASH_FILE);
        }
    }
    signal(sig, SIG_DFL);
    raise(sig);
}

/* Run fn(arg) in a child process: 0 is a pass, anything else (or a signal)
 * a failure. Without fork(), run it in this process. */
static void run_case(const char *name, int (*fn)(const void *), const void *arg)
{
    fflush(stdout);
    fflush(stderr);
    pid_t pid = fork();
    int ok;
    if (pid == 0) {
        why[0] = '\0';
        current_input[0] = '\0';
        signal(SIGSEGV, crash_handler);
        signal(SIGBUS, crash_handler);
        signal(SIGABRT, crash_handler);
        signal(SIGFPE, crash_handler);
        int rc = fn(arg);
        if (rc != 0) printf("FAIL %s: %s\n", name, why[0] ? why : "(no detail)");
        fflush(stdout);
        exit(rc != 0 ? 1 : 0); /* exit, not _exit: a leak checker runs at exit */
    } else if (pid > 0) {
        int status = 0;
        while (waitpid(pid, &status, 0) < 0 && errno == EINTR)
            ;
        if (WIFSIGNALED(status)) {
            printf("FAIL %s: crashed with signal %d\n", name, WTERMSIG(status));
            ok = 0;
        } else {
            ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
            if (!ok && !(WIFEXITED(status) && WEXITSTATUS(status) == 1))
                printf("FAIL %s: exited with status %d (a sanitizer's report is above)\n", name,
                       WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        }
    } else {
        why[0] = '\0';
        ok = fn(arg) == 0;
        if (!ok) printf("FAIL %s: %s\n", name, why[0] ? why : "(no detail)");
    }
    if (ok) {
        n_passed++;
        printf("ok   %s\n", name);
    } else {
        n_failed++;
    }
}

static char *read_file(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    size_t cap = 4096, n = 0;
    char *buf = malloc(cap);
    while (buf) {
        if (n == cap) {
            char *nb = realloc(buf, cap *= 2);
            if (!nb) {
                free(buf);
                buf = NULL;
                break;
            }
            buf = nb;
        }
        size_t got = fread(buf + n, 1, cap - n, f);
        n += got;
        if (got == 0) break;
    }
    fclose(f);
    *len = n;
    return buf;
}

/* A printable, shortened form of bytes for failure messages. */
static const char *show(const char *s, size_t len)
{
    static char out[400];
    size_t o = 0;
    for (size_t i = 0; i < len && o + 8 < sizeof out; i++) {
        unsigned char c = (unsigned char)s[i];
        if (c >= 32 && c < 127 && c != '\\')
            out[o++] = (char)c;
        else
            o += (size_t)snprintf(out + o, sizeof out - o, "\\x%02x", c);
    }
    if (o + 8 >= sizeof out) o += (size_t)snprintf(out + o, sizeof out - o, "...");
    out[o < sizeof out ? o : sizeof out - 1] = '\0';
    return out;
}

/* The shape every failure must have: a code, the path first in the message. */
static int check_error_shape(int rc, const tvsim_scenario *sc, const tvsim_error *err)
{
    if (sc) return failf("rc %d but *out is not NULL", rc);
    if (err->code != rc) return failf("rc %d but err.code %d", rc, err->code);
    if (memchr(err->path, '\0', sizeof err->path) == NULL ||
        memchr(err->message, '\0', sizeof err->message) == NULL)
        return failf("err.path or err.message is not NUL-terminated");
    if (!err->message[0]) return failf("empty message (path \"%s\")", err->path);
    if (err->path[0]) {
        if (err->path[0] != '/') return failf("path \"%s\" is not a JSON pointer", err->path);
        size_t n = strlen(err->path);
        if (strncmp(err->message, err->path, n) != 0 || strncmp(err->message + n, ": ", 2) != 0)
            return failf("message \"%s\" does not start with \"%s: \"", err->message, err->path);
    }
    return 0;
}

static void set_current_input(const char *bytes, size_t len)
{
    snprintf(current_input, sizeof current_input, "%zu bytes \"%s\"", len, show(bytes, len));
}

/* Parse len bytes from a buffer of exactly that size (no NUL after them), so
 * that a read past the end is caught by the sanitizers. */
static int parse_exact(const char *bytes, size_t len, tvsim_scenario **out, tvsim_error *err)
{
    char *copy = malloc(len ? len : 1);
    if (!copy) return TVSIM_ENOMEM;
    if (len) memcpy(copy, bytes, len);
    set_current_input(bytes, len);
    current_bytes = bytes;
    current_len = len;
    int rc = tvsim_scenario_parse(copy, len, out, err);
    current_input[0] = '\0';
    current_bytes = NULL;
    free(copy);
    return rc;
}

/* Any input: OK with a scenario, or a well-formed error. */
static int check_clean(const char *bytes, size_t len)
{
    tvsim_scenario *sc = (tvsim_scenario *)(size_t)1; /* must be overwritten */
    tvsim_error err;
    memset(&err, 0x5a, sizeof err);
    int rc = parse_exact(bytes, len, &sc, &err);
    if (rc == TVSIM_OK) {
        if (!sc || sc == (tvsim_scenario *)(size_t)1)
            return failf("TVSIM_OK without a scenario for \"%s\"", show(bytes, len));
        if (!tvsim_scenario_name(sc) || !tvsim_scenario_mode(sc) ||
            !(tvsim_scenario_duration(sc) > 0.0))
            return failf("TVSIM_OK with a broken scenario for \"%s\"", show(bytes, len));
        tvsim_scenario_free(sc);
        return 0;
    }
    if (rc != TVSIM_ESCENARIO && rc != TVSIM_ENOMEM)
        return failf("unexpected rc %d (%s) for \"%s\"", rc, tvsim_strerror(rc), show(bytes, len));
    if (check_error_shape(rc, sc, &err)) {
        char detail[sizeof why];
        snprintf(detail, sizeof detail, "%s", why);
        return failf("%s, for \"%s\"", detail, show(bytes, len));
    }
    return 0;
}

/* ------------------------------------------------------------------------- */
/* 1. The bad corpus                                                         */

typedef struct expectation {
    char file[200];
    char path[256];
    char substring[512];
    int line;
    int seen; /* a file exists for it */
} expectation;

static expectation *expected;
static int n_expected;

static int load_expected(void)
{
    size_t len;
    char *text = read_file(BAD_DIR "/EXPECTED", &len);
    if (!text) {
        printf("FAIL cannot read %s\n", BAD_DIR "/EXPECTED");
        return -1;
    }
    int bad = 0, line = 0;
    size_t pos = 0;
    while (pos < len) {
        size_t end = pos;
        while (end < len && text[end] != '\n')
            end++;
        line++;
        char row[1024];
        size_t n = end - pos;
        if (n >= sizeof row) n = sizeof row - 1;
        memcpy(row, text + pos, n);
        row[n] = '\0';
        if (n > 0 && row[n - 1] == '\r') row[--n] = '\0';
        pos = end + 1;
        if (n == 0 || row[0] == '#') continue;
        char *t1 = strchr(row, '\t'), *t2 = t1 ? strchr(t1 + 1, '\t') : NULL;
        if (!t1 || !t2 || strchr(t2 + 1, '\t')) {
            printf("FAIL EXPECTED:%d: want file<TAB>path<TAB>substring, got \"%s\"\n", line, row);
            bad = 1;
            continue;
        }
        *t1 = *t2 = '\0';
        expectation *grown = realloc(expected, sizeof *expected * (size_t)(n_expected + 1));
        if (!grown) return -1;
        expected = grown;
        expectation *e = &expected[n_expected++];
        memset(e, 0, sizeof *e);
        e->line = line;
        if (strlen(row) >= sizeof e->file || strlen(t1 + 1) >= sizeof e->path ||
            strlen(t2 + 1) >= sizeof e->substring) {
            printf("FAIL EXPECTED:%d: a field is too long\n", line);
            bad = 1;
            n_expected--;
            continue;
        }
        memcpy(e->file, row, strlen(row) + 1);
        memcpy(e->path, t1 + 1, strlen(t1 + 1) + 1);
        memcpy(e->substring, t2 + 1, strlen(t2 + 1) + 1);
        for (int i = 0; i < n_expected - 1; i++)
            if (strcmp(expected[i].file, e->file) == 0) {
                printf("FAIL EXPECTED:%d: %s already has a line (%d)\n", line, e->file,
                       expected[i].line);
                bad = 1;
            }
        if (!e->substring[0]) {
            printf("FAIL EXPECTED:%d: %s has an empty substring\n", line, e->file);
            bad = 1;
        }
    }
    free(text);
    return bad ? -1 : 0;
}

static int bad_case(const void *arg)
{
    const expectation *e = arg;
    char path[512];
    snprintf(path, sizeof path, "%s/%s", BAD_DIR, e->file);
    tvsim_scenario *sc = NULL;
    tvsim_error err;
    memset(&err, 0x5a, sizeof err);
    snprintf(current_input, sizeof current_input, "%s with tvsim_scenario_load()", e->file);
    int rc = tvsim_scenario_load(path, &sc, &err);
    current_input[0] = '\0';
    if (rc == TVSIM_OK) {
        tvsim_scenario_free(sc);
        return failf("accepted; want %s \"%s\"", e->path[0] ? e->path : "(root)", e->substring);
    }
    if (rc != TVSIM_ESCENARIO)
        return failf("rc %d (%s), want TVSIM_ESCENARIO; message \"%s\"", rc, tvsim_strerror(rc),
                     err.message);
    if (strcmp(err.path, e->path) != 0)
        return failf("path \"%s\", want \"%s\" (message \"%s\")", err.path, e->path, err.message);
    if (check_error_shape(rc, sc, &err)) return 1;
    if (!strstr(err.message, e->substring))
        return failf("message \"%s\" does not contain \"%s\"", err.message, e->substring);
    /* The same bytes through tvsim_scenario_parse(), unterminated. */
    size_t len;
    char *bytes = read_file(path, &len);
    if (!bytes) return failf("cannot read %s", path);
    tvsim_error err2;
    int rc2 = parse_exact(bytes, len, &sc, &err2);
    if (rc2 != rc || strcmp(err2.path, err.path) != 0 || strcmp(err2.message, err.message) != 0) {
        tvsim_scenario_free(sc);
        free(bytes);
        return failf("tvsim_scenario_parse gives rc %d \"%s\", tvsim_scenario_load rc %d \"%s\"",
                     rc2, err2.message, rc, err.message);
    }
    /* And without an error struct. */
    rc2 = parse_exact(bytes, len, &sc, NULL);
    free(bytes);
    if (rc2 != rc || sc) {
        tvsim_scenario_free(sc);
        return failf("with err == NULL: rc %d, want %d", rc2, rc);
    }
    return 0;
}

static int has_suffix(const char *s, const char *suffix)
{
    size_t a = strlen(s), b = strlen(suffix);
    return a >= b && strcmp(s + a - b, suffix) == 0;
}

static int compare_names(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Sorted .json file names of a directory (caller frees). */
static char **list_json(const char *dir, int *count)
{
    *count = 0;
    DIR *d = opendir(dir);
    if (!d) return NULL;
    char **names = NULL;
    int n = 0;
    struct dirent *ent;
    while ((ent = readdir(d)) != NULL) {
        if (ent->d_name[0] == '.' || !has_suffix(ent->d_name, ".json")) continue;
        char **grown = realloc(names, sizeof *names * (size_t)(n + 1));
        if (!grown) break;
        names = grown;
        names[n++] = strdup(ent->d_name);
    }
    closedir(d);
    qsort(names, (size_t)n, sizeof *names, compare_names);
    *count = n;
    return names;
}

static void free_list(char **names, int n)
{
    for (int i = 0; i < n; i++)
        free(names[i]);
    free(names);
}

static void run_bad_corpus(int argc, char **argv)
{
    if (load_expected() != 0) {
        n_failed++;
        if (!expected) return;
    }
    int n_files = 0;
    char **files = list_json(BAD_DIR, &n_files);
    if (!files || n_files == 0) {
        printf("FAIL no .json files in %s\n", BAD_DIR);
        n_failed++;
    }
    int missing = 0;
    for (int i = 0; i < n_files; i++) {
        int found = 0;
        for (int k = 0; k < n_expected; k++)
            if (strcmp(expected[k].file, files[i]) == 0) expected[k].seen = found = 1;
        if (!found) {
            printf("FAIL %s has no line in EXPECTED\n", files[i]);
            missing = 1;
        }
    }
    for (int k = 0; k < n_expected; k++)
        if (!expected[k].seen) {
            printf("FAIL EXPECTED:%d names %s, which does not exist\n", expected[k].line,
                   expected[k].file);
            missing = 1;
        }
    if (missing)
        n_failed++;
    else if (argc <= 1)
        n_passed++, printf("ok   every bad case has an expectation (%d files)\n", n_files);
    for (int k = 0; k < n_expected; k++) {
        if (!expected[k].seen) continue;
        int wanted = argc <= 1;
        for (int a = 1; a < argc; a++)
            if (strcmp(argv[a], expected[k].file) == 0) wanted = 1;
        if (!wanted) continue;
        char name[256];
        snprintf(name, sizeof name, "bad/%s", expected[k].file);
        run_case(name, bad_case, &expected[k]);
    }
    free_list(files, n_files);
}

/* ------------------------------------------------------------------------- */
/* 2. Good documents                                                         */

static int good_case(const void *arg)
{
    const char *file = arg;
    char path[512];
    snprintf(path, sizeof path, "%s/%s", GOOD_DIR, file);
    tvsim_scenario *sc = NULL;
    tvsim_error err;
    int rc = tvsim_scenario_load(path, &sc, &err);
    if (rc != TVSIM_OK) return failf("rejected: %s", err.message);
    tvsim_session *s = NULL;
    rc = tvsim_session_create(sc, &s, &err);
    tvsim_scenario_free(sc);
    if (rc != TVSIM_OK) return failf("parsed, but tvsim_session_create failed: %s", err.message);
    if (tvsim_session_channel_count(s) < 2 || strcmp(tvsim_session_channel_name(s, 0), "t") != 0) {
        tvsim_session_free(s);
        return failf("the session has no channels");
    }
    tvsim_session_free(s);
    return 0;
}

/* The minimal document gets the documented defaults. */
static int good_defaults(const void *arg)
{
    tvsim_scenario *sc = NULL;
    tvsim_error err;
    int rc = tvsim_scenario_parse("{}", 2, &sc, &err);
    if (rc != TVSIM_OK) return failf("{} rejected: %s", err.message);
    int bad = strcmp(tvsim_scenario_name(sc), "unnamed") != 0 ||
              strcmp(tvsim_scenario_mode(sc), "vehicle") != 0 ||
              tvsim_scenario_duration(sc) != 10.0;
    tvsim_session *s = NULL;
    if (!bad && tvsim_session_create(sc, &s, &err) == TVSIM_OK) {
        bad = tvsim_session_sample_rate(s) != 100.0;
        double v = -1;
        /* Inputs and their defaults (scenario.md "Inputs"). */
        static const struct {
            const char *name;
            double value;
        } inputs[] = {{"steer", 0.0},       {"drive_torque", 0.0}, {"throttle", 0.0},
                      {"brake", 0.0},       {"mu", 1.0},           {"tv_brake", 0.0},
                      {"k_f", 0.57},        {"k_fl", 0.5},         {"k_rl", 0.5},
                      {"yaw_moment", 0.0},  {"load_left", 0.0},    {"load_right", 0.0},
                      {"input_torque", 0.0}};
        for (size_t i = 0; i < sizeof inputs / sizeof inputs[0] && !bad; i++)
            if (tvsim_session_get_input(s, inputs[i].name, &v) != TVSIM_OK ||
                fabs(v - inputs[i].value) > 1e-12) {
                bad = 1;
                failf("input %s = %g, want %g", inputs[i].name, v, inputs[i].value);
            }
        if (!bad && (tvsim_session_set_input(s, "steer", 1.5) != TVSIM_ERANGE ||
                     tvsim_session_set_input(s, "steer", 0.1) != TVSIM_OK ||
                     tvsim_session_set_input(s, "nope", 0.0) != TVSIM_ENOINPUT)) {
            bad = 1;
            failf("set_input does not check names and ranges");
        }
        tvsim_session_free(s);
    } else if (!bad) {
        bad = 1;
        failf("session: %s", err.message);
    }
    if (bad && !why[0])
        failf("defaults differ: name %s, mode %s, duration %g", tvsim_scenario_name(sc),
              tvsim_scenario_mode(sc), tvsim_scenario_duration(sc));
    tvsim_scenario_free(sc);
    return bad;
}

/* Run a good document for a while; the samples (caller frees) and shape. */
static double *run_file(const char *file, double t_end, tvsim_session **out, size_t *n_samples)
{
    char path[512];
    snprintf(path, sizeof path, "%s/%s", GOOD_DIR, file);
    tvsim_scenario *sc = NULL;
    tvsim_error err;
    *out = NULL;
    if (tvsim_scenario_load(path, &sc, &err) != TVSIM_OK) {
        failf("%s: %s", file, err.message);
        return NULL;
    }
    int rc = tvsim_session_create(sc, out, &err);
    tvsim_scenario_free(sc);
    if (rc != TVSIM_OK) {
        failf("%s: %s", file, err.message);
        return NULL;
    }
    size_t width = tvsim_session_channel_count(*out), cap = 0, n = 0;
    double *all = NULL;
    while (tvsim_session_time(*out) < t_end - 1e-9 || tvsim_session_pending(*out) > 0) {
        if (tvsim_session_pending(*out) == 0 && tvsim_session_advance(*out, t_end) != TVSIM_OK) {
            failf("%s: %s", file,
                  tvsim_session_error(*out) ? tvsim_session_error(*out) : "advance");
            free(all);
            return NULL;
        }
        size_t pending = tvsim_session_pending(*out);
        if (n + pending > cap) {
            cap = (n + pending) * 2;
            double *grown = realloc(all, sizeof(double) * cap * width);
            if (!grown) {
                free(all);
                return NULL;
            }
            all = grown;
        }
        n += tvsim_session_read(*out, all + n * width, pending);
    }
    *n_samples = n;
    return all;
}

/* The custom open differential (links + a bevel row) runs like the built-in. */
static int good_custom_equals_builtin(const void *arg)
{
    tvsim_session *a = NULL, *b = NULL;
    size_t na = 0, nb = 0;
    double *sa = run_file("04_custom_open_differential.json", 2.0, &a, &na);
    double *sb = sa ? run_file("05_builtin_open_differential.json", 2.0, &b, &nb) : NULL;
    int bad = 0;
    if (!sa || !sb)
        bad = 1;
    else if (na != nb || na < 100 ||
             tvsim_session_channel_count(a) != tvsim_session_channel_count(b))
        bad = failf("custom: %zu samples x %zu channels, built-in %zu x %zu", na,
                    tvsim_session_channel_count(a), nb, tvsim_session_channel_count(b));
    /* Channel by channel in order: the names may differ where a name is
     * generated from the custom description (a constraint row's name). */
    size_t width = sa && sb ? tvsim_session_channel_count(a) : 0;
    for (size_t c = 0; !bad && c < width; c++) {
        const char *name = tvsim_session_channel_name(a, c);
        for (size_t k = 0; k < na; k++) {
            double x = sa[k * width + c], y = sb[k * width + c];
            if (!(fabs(x - y) <= 1e-9 * (1.0 + fabs(y)))) {
                bad = failf("channel %zu (custom %s, built-in %s) at sample %zu: custom %.17g, "
                            "built-in %.17g",
                            c, name, tvsim_session_channel_name(b, c), k, x, y);
                break;
            }
        }
    }
    free(sa);
    free(sb);
    tvsim_session_free(a);
    tvsim_session_free(b);
    return bad;
}

static void run_good(void)
{
    int n = 0;
    char **files = list_json(GOOD_DIR, &n);
    if (n == 0) {
        printf("FAIL no .json files in %s\n", GOOD_DIR);
        n_failed++;
    }
    for (int i = 0; i < n; i++) {
        char name[200];
        snprintf(name, sizeof name, "good/%s", files[i]);
        run_case(name, good_case, files[i]);
    }
    free_list(files, n);
    run_case("good: {} gets the documented defaults", good_defaults, NULL);
    run_case("good: custom open differential runs like the built-in", good_custom_equals_builtin,
             NULL);
}

/* ------------------------------------------------------------------------- */
/* 3. Generated cases                                                        */

/* The expected error of a generated document. */
static int expect_error(const char *bytes, size_t len, const char *path, const char *substring)
{
    tvsim_scenario *sc = NULL;
    tvsim_error err;
    int rc = parse_exact(bytes, len, &sc, &err);
    if (rc == TVSIM_OK) {
        tvsim_scenario_free(sc);
        return failf("accepted; want %s \"%s\"", path[0] ? path : "(root)", substring);
    }
    if (rc != TVSIM_ESCENARIO) return failf("rc %d, want TVSIM_ESCENARIO (%s)", rc, err.message);
    if (strcmp(err.path, path) != 0)
        return failf("path \"%s\", want \"%s\" (%s)", err.path, path, err.message);
    if (check_error_shape(rc, sc, &err)) return 1;
    if (!strstr(err.message, substring))
        return failf("message \"%s\" does not contain \"%s\"", err.message, substring);
    return 0;
}

/* {"driver": {"steer": [[0, 0], [1e-05, 0], ...]}} with n points. */
static char *steer_table(size_t n, size_t *len)
{
    size_t cap = 64 + n * 32, o = 0;
    char *buf = malloc(cap);
    if (!buf) return NULL;
    o += (size_t)snprintf(buf + o, cap - o, "{\"driver\": {\"steer\": [");
    for (size_t i = 0; i < n; i++)
        o += (size_t)snprintf(buf + o, cap - o, "%s[%.6f, %.3f]", i ? ", " : "", (double)i * 1e-5,
                              (i % 7) * 1e-3);
    o += (size_t)snprintf(buf + o, cap - o, "]}}");
    *len = o;
    return buf;
}

static int gen_huge_table(const void *arg)
{
    size_t len;
    char *doc = steer_table(100001, &len);
    if (!doc) return failf("out of memory");
    int rc = expect_error(doc, len, "/driver/steer", "100001 points, at most 100000");
    free(doc);
    return rc;
}

static int gen_table_at_limit(const void *arg)
{
    size_t len;
    char *doc = steer_table(100000, &len);
    if (!doc) return failf("out of memory");
    tvsim_scenario *sc = NULL;
    tvsim_error err;
    int rc = parse_exact(doc, len, &sc, &err);
    free(doc);
    tvsim_scenario_free(sc);
    return rc == TVSIM_OK ? 0
                          : failf("a table of exactly 100000 points is rejected: %s", err.message);
}

/* "{" + spaces + "}" of len bytes. */
static char *padded_object(size_t len)
{
    char *buf = malloc(len);
    if (!buf) return NULL;
    memset(buf, ' ', len);
    buf[0] = '{';
    buf[len - 1] = '}';
    return buf;
}

static int gen_huge_document(const void *arg)
{
    size_t len = (size_t)TVSIM_MAX_DOCUMENT_BYTES + 1;
    char *doc = padded_object(len);
    if (!doc) return failf("out of memory");
    tvsim_scenario *sc = NULL;
    tvsim_error err;
    /* The length check comes first: a large len need not even be readable
     * beyond it, but pass a real buffer anyway. */
    int rc = tvsim_scenario_parse(doc, len, &sc, &err);
    int bad = 0;
    if (rc != TVSIM_ESCENARIO || sc)
        bad = failf("a document of %zu bytes: rc %d (%s)", len, rc, rc ? err.message : "accepted");
    else if (err.path[0] || !strstr(err.message, "16777216"))
        bad = failf("path \"%s\", message \"%s\": want the limit 16777216 named", err.path,
                    err.message);
    /* Exactly at the limit is allowed. */
    if (!bad) {
        doc[len - 2] = '}';
        rc = tvsim_scenario_parse(doc, len - 1, &sc, &err);
        tvsim_scenario_free(sc);
        if (rc != TVSIM_OK)
            bad = failf("a document of exactly 16 MiB is rejected: %s", err.message);
    }
    free(doc);
    return bad;
}

static int gen_huge_file(const void *arg)
{
    char path[] = "tvsim_validation_huge_XXXXXX";
    int fd = mkstemp(path);
    if (fd < 0) return failf("mkstemp: %s", strerror(errno));
    FILE *f = fdopen(fd, "wb");
    size_t len = (size_t)TVSIM_MAX_DOCUMENT_BYTES + 1;
    char *doc = padded_object(len);
    int bad = 0;
    if (!f || !doc || fwrite(doc, 1, len, f) != len) bad = failf("cannot write %s", path);
    if (f) fclose(f);
    free(doc);
    if (!bad) {
        tvsim_scenario *sc = NULL;
        tvsim_error err;
        int rc = tvsim_scenario_load(path, &sc, &err);
        if (rc != TVSIM_ESCENARIO || sc)
            bad = failf("a file of %zu bytes: rc %d (%s)", len, rc, rc ? err.message : "accepted");
        else if (err.path[0] || !strstr(err.message, "16777216"))
            bad = failf("path \"%s\", message \"%s\": want the limit named", err.path, err.message);
        tvsim_scenario_free(sc);
    }
    remove(path);
    return bad;
}

static int gen_missing_file(const void *arg)
{
    tvsim_scenario *sc = (tvsim_scenario *)(size_t)1;
    tvsim_error err;
    int rc = tvsim_scenario_load(BAD_DIR "/does_not_exist.json", &sc, &err);
    if (rc != TVSIM_EIO || sc)
        return failf("a missing file: rc %d, want TVSIM_EIO and *out NULL", rc);
    rc = tvsim_scenario_parse(NULL, 0, &sc, &err);
    if (rc != TVSIM_EINVAL || sc) return failf("json NULL: rc %d, want TVSIM_EINVAL", rc);
    if (tvsim_scenario_parse("{}", 2, NULL, &err) != TVSIM_EINVAL)
        return failf("out NULL: want TVSIM_EINVAL");
    return 0;
}

static int gen_deep_nesting(const void *arg)
{
    /* 100000 open brackets: cJSON's nesting limit makes it invalid JSON. */
    size_t n = 100000;
    char *doc = malloc(n);
    if (!doc) return failf("out of memory");
    memset(doc, '[', n);
    int bad = expect_error(doc, n, "", "invalid JSON");
    free(doc);
    if (bad) return bad;
    /* 400 levels inside a table: valid JSON, a wrong table entry. */
    const char *head = "{\"driver\": {\"steer\": [";
    size_t depth = 400, o = 0;
    char *deep = malloc(strlen(head) + 2 * depth + 8);
    if (!deep) return failf("out of memory");
    o += (size_t)sprintf(deep, "%s", head);
    memset(deep + o, '[', depth);
    o += depth;
    memset(deep + o, ']', depth);
    o += depth;
    o += (size_t)sprintf(deep + o, "]}}");
    bad = expect_error(deep, o, "/driver/steer/0", "must be a [t, value] pair");
    free(deep);
    return bad;
}

/* Sources for prefixes and mutations: the example scenarios and the good docs. */
typedef struct source {
    char path[512];
} source;

static int gen_prefixes(const void *arg)
{
    const source *src = arg;
    size_t len;
    char *doc = read_file(src->path, &len);
    if (!doc) return failf("cannot read %s", src->path);
    for (size_t n = 0; n < len; n++)
        if (snprintf(current_label, sizeof current_label, "prefix %zu: ", n), check_clean(doc, n)) {
            char detail[sizeof why];
            snprintf(detail, sizeof detail, "%s", why);
            free(doc);
            return failf("prefix of %zu bytes: %s", n, detail);
        }
    free(doc);
    return 0;
}

static unsigned long long rng_state;

static unsigned rng(void)
{
    rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
    return (unsigned)(rng_state >> 33);
}

/* One deterministic mutation of doc into out (capacity len + 64). */
static size_t mutate(const char *doc, size_t len, char *out)
{
    static const char *const tokens[] = {"1e999",    "-1e999",   "-0",     "1e308",
                                         "0",        "-1",       "null",   "true",
                                         "\"\"",     "[]",       "{}",     "[[0,0],[0,0],[0,0]]",
                                         "\"x\":1,", ",",        ":",      "\"",
                                         "\\u0000",  "\xff\xfe", "1e-400", "99999999999999999999"};
    size_t n_tokens = sizeof tokens / sizeof tokens[0];
    size_t at = len ? rng() % len : 0, o = 0;
    switch (rng() % 6) {
    case 0: /* replace one byte with any byte */
        memcpy(out, doc, len);
        if (len) out[at] = (char)(rng() & 0xff);
        return len;
    case 1: /* delete one byte */
        memcpy(out, doc, at);
        if (len) memcpy(out + at, doc + at + 1, len - at - 1);
        return len ? len - 1 : 0;
    case 2: /* insert a JSON-significant byte */
        memcpy(out, doc, at);
        out[at] = "{}[]\",:0-.e \\"[rng() % 13];
        memcpy(out + at + 1, doc + at, len - at);
        return len + 1;
    case 3: /* replace a number (or any byte) by a token */
    case 4: {
        size_t end = at;
        while (end < len && (strchr("0123456789.-+eE", doc[end]) != NULL))
            end++;
        if (end == at && at < len) end = at + 1;
        const char *tok = tokens[rng() % n_tokens];
        size_t tl = strlen(tok);
        memcpy(out, doc, at);
        o = at;
        memcpy(out + o, tok, tl);
        o += tl;
        memcpy(out + o, doc + end, len - end);
        return o + len - end;
    }
    default: { /* swap two bytes */
        memcpy(out, doc, len);
        if (len) {
            size_t b = rng() % len;
            char c = out[at];
            out[at] = out[b];
            out[b] = c;
        }
        return len;
    }
    }
}

/* Mutations per document; TVSIM_VALIDATION_MUTATIONS=N runs more (fuzzing). */
static int n_mutations = 400;

static int gen_mutations(const void *arg)
{
    const source *src = arg;
    size_t len;
    char *doc = read_file(src->path, &len);
    if (!doc) return failf("cannot read %s", src->path);
    char *out = malloc(len + 64);
    if (!out) {
        free(doc);
        return failf("out of memory");
    }
    rng_state = 0x9e3779b97f4a7c15ULL ^ len;
    for (int k = 0; k < n_mutations; k++) {
        size_t n = mutate(doc, len, out);
        snprintf(current_label, sizeof current_label, "mutation %d: ", k);
        if (check_clean(out, n)) {
            char detail[sizeof why];
            snprintf(detail, sizeof detail, "%s", why);
            free(doc);
            free(out);
            return failf("mutation %d: %s", k, detail);
        }
    }
    free(doc);
    free(out);
    return 0;
}

static int gen_garbage(const void *arg)
{
    static const char alphabet[] = "{}[]\",:0123456789.-e tnulrfas\\";
    char buf[512];
    rng_state = 12345;
    for (int k = 0; k < 300; k++) {
        size_t n = rng() % sizeof buf;
        int printable = k % 2;
        snprintf(current_label, sizeof current_label, "garbage %d: ", k);
        for (size_t i = 0; i < n; i++)
            buf[i] = printable ? alphabet[rng() % (sizeof alphabet - 1)] : (char)(rng() & 0xff);
        if (check_clean(buf, n)) {
            char detail[sizeof why];
            snprintf(detail, sizeof detail, "%s", why);
            return failf("garbage %d: %s", k, detail);
        }
    }
    return 0;
}

static void add_sources(const char *dir, source **list, int *n)
{
    int count = 0;
    char **files = list_json(dir, &count);
    for (int i = 0; i < count; i++) {
        source *grown = realloc(*list, sizeof **list * (size_t)(*n + 1));
        if (!grown) break;
        *list = grown;
        snprintf((*list)[*n].path, sizeof(*list)[*n].path, "%s/%s", dir, files[i]);
        (*n)++;
    }
    free_list(files, count);
}

static void run_generated(void)
{
    run_case("generated: table of 100001 points", gen_huge_table, NULL);
    run_case("generated: table of exactly 100000 points", gen_table_at_limit, NULL);
    run_case("generated: document of 16 MiB + 1 byte (parse with len)", gen_huge_document, NULL);
    run_case("generated: file of 16 MiB + 1 byte (load)", gen_huge_file, NULL);
    run_case("generated: missing file and NULL arguments", gen_missing_file, NULL);
    run_case("generated: deep nesting", gen_deep_nesting, NULL);
    run_case("generated: random garbage", gen_garbage, NULL);
    source *sources = NULL;
    int n = 0;
    add_sources(SCENARIO_DIR, &sources, &n);
    add_sources(GOOD_DIR, &sources, &n);
    if (n == 0) {
        printf("FAIL no example scenarios in %s\n", SCENARIO_DIR);
        n_failed++;
    }
    for (int i = 0; i < n; i++) {
        const char *base = strrchr(sources[i].path, '/') + 1;
        char name[300];
        snprintf(name, sizeof name, "generated: every prefix of %s", base);
        run_case(name, gen_prefixes, &sources[i]);
        snprintf(name, sizeof name, "generated: %d mutations of %s", n_mutations, base);
        run_case(name, gen_mutations, &sources[i]);
    }
    free(sources);
}

/* ------------------------------------------------------------------------- */
/* The public field check the server's handlers share, and the driveline label. */

static int api_check_fields(const void *arg)
{
    static const char *const known[] = {"channels", "rate", "format", NULL};
    tvsim_error err;
    cJSON *o = cJSON_Parse("{\"channels\": [], \"rtae\": 5}");
    int rc = tvsim_json_check_fields(o, "/subscribe", known, &err);
    cJSON_Delete(o);
    if (rc != TVSIM_ESCENARIO) return failf("unknown field accepted (rc %d)", rc);
    if (strcmp(err.path, "/subscribe/rtae") != 0) return failf("path %s", err.path);
    if (!strstr(err.message, "unknown field 'rtae' (did you mean 'rate'?)"))
        return failf("message %s", err.message);
    o = cJSON_Parse("{\"rate\": 1, \"rate\": 2}");
    rc = tvsim_json_check_fields(o, "", known, &err);
    cJSON_Delete(o);
    if (rc != TVSIM_ESCENARIO || strcmp(err.path, "/rate") != 0 ||
        !strstr(err.message, "duplicate field 'rate'"))
        return failf("duplicate: rc %d, %s", rc, err.message);
    o = cJSON_Parse("{\"format\": \"csv\"}");
    rc = tvsim_json_check_fields(o, "", known, &err);
    cJSON_Delete(o);
    if (rc != TVSIM_OK) return failf("good object refused: %s", err.message);
    o = cJSON_Parse("[1]");
    rc = tvsim_json_check_fields(o, "/x", known, &err);
    cJSON_Delete(o);
    if (rc != TVSIM_ESCENARIO || !strstr(err.message, "must be an object"))
        return failf("array accepted: %s", err.message);
    if (tvsim_json_suggest("zzzz", known) != NULL) return failf("far name got a suggestion");
    return 0;
}

static int api_driveline_label(const void *arg)
{
    static const struct {
        const char *doc, *label, *front, *rear;
    } cases[] = {
        {"{\"driveline\": {\"mechanism\": \"ayc\", \"axle\": \"rear\"}}", "ayc (rear)", "none",
         "ayc"},
        {"{\"driveline\": {\"mechanism\": \"ntu\", \"axle\": \"front\"}}", "ntu (front)", "ntu",
         "none"},
        {"{\"vehicle\": \"awd_1700\"}", "open (front) + ayc (rear), centre differential", "open",
         "ayc"},
        {"{\"mode\": \"rig\", \"driveline\": {\"mechanism\": \"ntu\"}}", "ntu (rig)", "ntu", "ntu"},
        {"{\"driveline\": {\"mechanism\": \"in_wheel\"}}", "in_wheel (4 motors)", NULL, NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        tvsim_scenario *sc = NULL;
        tvsim_error err;
        if (tvsim_scenario_parse(cases[i].doc, strlen(cases[i].doc), &sc, &err) != TVSIM_OK)
            return failf("case %zu: %s", i, err.message);
        char label[128];
        tvsim_scenario_driveline_label(sc, label, sizeof label);
        int bad = strcmp(label, cases[i].label) != 0;
        if (!bad && cases[i].front)
            bad = strcmp(tvsim_scenario_axle_mechanism(sc, 0), cases[i].front) != 0 ||
                  strcmp(tvsim_scenario_axle_mechanism(sc, 1), cases[i].rear) != 0;
        tvsim_scenario_free(sc);
        if (bad) return failf("case %zu: label \"%s\", want \"%s\"", i, label, cases[i].label);
    }
    return 0;
}

int main(int argc, char **argv)
{
    const char *env = getenv("TVSIM_VALIDATION_MUTATIONS");
    if (env && atoi(env) > 0) n_mutations = atoi(env);
    run_bad_corpus(argc, argv);
    if (argc <= 1) {
        run_good();
        run_case("api: tvsim_json_check_fields", api_check_fields, NULL);
        run_case("api: driveline label", api_driveline_label, NULL);
        run_generated();
    }
    printf("%d passed, %d failed\n", n_passed, n_failed);
    free(expected);
    return n_failed ? 1 : 0;
}
