/* `tvsim keys add NAME [--role viewer|runner|admin]`, `tvsim keys list`, `tvsim keys
 * revoke NAME`, each with [--store URI | --data-dir DIR] [--audit-log FILE]: the API
 * keys of tvsim serve in its job store (docs/security.md). `add` prints the new key
 * once; the store keeps only its SHA-256. Exit codes: 0 done, 1 store failure, 2 bad
 * arguments or no such key. */
#include "cmd_keys.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef TVSIM_HAVE_SERVER

int tvsim__cmd_keys(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    fprintf(stderr, "tvsim keys: this build has no server\n");
    return 2;
}

#else

#include <time.h>

#include "serve_auth.h"
#include "serve_store.h"

static void tvsim__keys_usage(FILE *f)
{
    fputs("usage: tvsim keys add NAME [--role viewer|runner|admin] [--store URI | --data-dir DIR]\n"
          "       tvsim keys list [--store URI | --data-dir DIR]\n"
          "       tvsim keys revoke NAME [--store URI | --data-dir DIR]\n"
          "       (each also takes --audit-log FILE; default: audit lines on stderr)\n"
          "\n"
          "API keys of tvsim serve, kept in its job store (default ./tvsim-data/tvsim.db, or\n"
          "TVSIM_STORE / TVSIM_DATA_DIR as tvsim serve reads them). add prints the new key\n"
          "once: only its SHA-256 is stored. Roles: viewer (read-only GETs), runner (also\n"
          "runs, batches and live sessions of its own; the default), admin (everything,\n"
          "including other keys' batches and sessions). Once any key exists, tvsim serve\n"
          "asks every REST request and WebSocket for one (--auth auto).\n"
          "\n"
          "examples:\n"
          "  tvsim keys add ci --role runner --data-dir /var/lib/tvsim\n"
          "  tvsim keys list --store postgresql://tvsim@db/tvsim\n"
          "  tvsim keys revoke ci\n",
          f);
}

static void tvsim__fmt_time(double t, char *out, size_t cap)
{
    time_t s = (time_t)t;
    struct tm tm;
    gmtime_r(&s, &tm);
    strftime(out, cap, "%Y-%m-%dT%H:%M:%SZ", &tm);
}

static void tvsim__print_key(void *ctx, const tvsim_serve_key *k)
{
    int *n = ctx;
    char created[32], revoked[32] = "-";
    tvsim__fmt_time(k->created_s, created, sizeof created);
    if (k->revoked_s > 0) tvsim__fmt_time(k->revoked_s, revoked, sizeof revoked);
    if (*n == 0) printf("%-24s %-7s %-21s %s\n", "NAME", "ROLE", "CREATED", "REVOKED");
    printf("%-24s %-7s %-21s %s\n", k->name, k->role, created, revoked);
    (*n)++;
}

int tvsim__cmd_keys(int argc, char **argv)
{
    /* argv[0] is "keys". */
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) {
        tvsim__keys_usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    const char *verb = argv[1];
    const char *name = NULL, *role = "runner", *audit = NULL;
    const char *store = getenv("TVSIM_STORE"), *data_dir = getenv("TVSIM_DATA_DIR");
    int role_given = 0;
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        const char *eq = strchr(a, '=');
        size_t nl = eq ? (size_t)(eq - a) : strlen(a);
        const char *val = eq ? eq + 1 : (i + 1 < argc ? argv[i + 1] : NULL);
#define TVSIM__IS(opt) (nl == strlen(opt) && !strncmp(a, opt, nl))
        if (TVSIM__IS("--help") || TVSIM__IS("-h")) {
            tvsim__keys_usage(stdout);
            return 0;
        }
        if (TVSIM__IS("--role") || TVSIM__IS("--store") || TVSIM__IS("--data-dir") ||
            TVSIM__IS("--audit-log")) {
            if (!val) {
                fprintf(stderr, "tvsim keys: %.*s needs a value\n", (int)nl, a);
                return 2;
            }
            if (!eq) i++;
            if (TVSIM__IS("--role")) {
                role = val;
                role_given = 1;
            } else if (TVSIM__IS("--store")) {
                store = val;
            } else if (TVSIM__IS("--data-dir")) {
                data_dir = val;
            } else {
                audit = val;
            }
        } else if (a[0] == '-') {
            fprintf(stderr, "tvsim keys: unknown option \"%s\" (see tvsim keys --help)\n", a);
            return 2;
        } else if (!name) {
            name = a;
        } else {
            fprintf(stderr, "tvsim keys: unexpected argument \"%s\"\n", a);
            return 2;
        }
#undef TVSIM__IS
    }
    int is_add = !strcmp(verb, "add"), is_list = !strcmp(verb, "list"),
        is_revoke = !strcmp(verb, "revoke");
    if (!is_add && !is_list && !is_revoke) {
        fprintf(stderr, "tvsim keys: unknown subcommand \"%s\" (add, list or revoke)\n", verb);
        return 2;
    }
    if (is_list && name) {
        fprintf(stderr, "tvsim keys list: takes no name, got \"%s\"\n", name);
        return 2;
    }
    if (!is_list && !name) {
        fprintf(stderr, "tvsim keys %s: needs the key's NAME\n", verb);
        return 2;
    }
    if (name && !tvsim__auth_key_name_ok(name)) {
        fprintf(stderr,
                "tvsim keys %s: NAME must be 1 to 64 letters, digits, '_', '-' or '.', starting "
                "with a letter or digit, got \"%.80s\"\n",
                verb, name);
        return 2;
    }
    if (!is_add && role_given) {
        fprintf(stderr, "tvsim keys %s: --role is for add\n", verb);
        return 2;
    }
    if (tvsim__auth_role_parse(role) == TVSIM__ROLE_NONE) {
        fprintf(stderr, "tvsim keys add: --role must be viewer, runner or admin, got \"%.40s\"\n",
                role);
        return 2;
    }
    FILE *audit_f = NULL;
    if (audit && audit[0] && !is_list) {
        audit_f = fopen(audit, "a");
        if (!audit_f) {
            fprintf(stderr, "tvsim keys: cannot append to --audit-log %s\n", audit);
            return 2;
        }
    }
    tvsim_serve_store_config cfg = {0};
    cfg.uri = store && store[0] ? store : NULL;
    cfg.data_dir = data_dir && data_dir[0] ? data_dir : "./tvsim-data";
    cfg.kind = "keys";
    cfg.connections = 1;
    tvsim_serve_store *st = NULL;
    char err[600];
    if (tvsim_serve_store_open_config(&cfg, &st, err, sizeof err)) {
        fprintf(stderr, "tvsim keys: %s\n", err);
        if (audit_f) fclose(audit_f);
        return 1;
    }
    int status = 0;
    if (is_list) {
        int n = 0;
        if (tvsim_serve_store_keys(st, tvsim__print_key, &n) < 0) {
            fprintf(stderr, "tvsim keys list: the store failed\n");
            status = 1;
        } else if (n == 0) {
            printf("no keys (tvsim serve --auth auto answers without one)\n");
        }
    } else if (is_add) {
        char key[TVSIM__KEY_CHARS + 1], hash[TVSIM__KEY_HASH_HEX + 1];
        int rc = -1;
        if (tvsim__auth_new_key(key, sizeof key) || tvsim__auth_hash(key, strlen(key), hash)) {
            fprintf(stderr, "tvsim keys add: no randomness or no SHA-256 for a key\n");
            status = 1;
        } else if ((rc = tvsim_serve_store_key_add(st, name, role, hash)) == 1) {
            fprintf(stderr,
                    "tvsim keys add: \"%s\" already has an active key; revoke it first or "
                    "pick another name\n",
                    name);
            status = 2;
        } else if (rc < 0) {
            fprintf(stderr, "tvsim keys add: the store failed\n");
            status = 1;
        } else {
            printf("%s\n", key);
            fflush(stdout);
            fprintf(stderr,
                    "tvsim keys: added key \"%s\" (%s); it is shown only now, store it safely\n",
                    name, role);
        }
        memset(key, 0, sizeof key);
        tvsim__auth_audit_line(audit_f, NULL, "local", "key.add", name,
                               status == 0   ? "ok"
                               : status == 2 ? "exists"
                                             : "store_error");
    } else {
        int rc = tvsim_serve_store_key_revoke(st, name);
        if (rc == 1) {
            fprintf(stderr, "tvsim keys revoke: \"%s\" has no active key\n", name);
            status = 2;
        } else if (rc < 0) {
            fprintf(stderr, "tvsim keys revoke: the store failed\n");
            status = 1;
        } else {
            fprintf(stderr, "tvsim keys: revoked \"%s\"\n", name);
        }
        tvsim__auth_audit_line(audit_f, NULL, "local", "key.revoke", name,
                               status == 0   ? "ok"
                               : status == 2 ? "not_found"
                                             : "store_error");
    }
    tvsim_serve_store_close(st);
    if (audit_f) fclose(audit_f);
    return status;
}

#endif /* TVSIM_HAVE_SERVER */
