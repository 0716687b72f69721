/* Access control of tvsim serve (docs/security.md): which requests need an API key,
 * checking a key against the store, who owns what, the audit log, and the start-up
 * rule for non-loopback addresses. */
#include "serve_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

#define TVSIM__USAGE_MINUTES 60 /* the quota's window: one-minute buckets over an hour */

struct tvsim__serve_usage {
    char key[72];
    long minute[TVSIM__USAGE_MINUTES]; /* which minute (Unix time / 60) a bucket holds */
    double cpu_s[TVSIM__USAGE_MINUTES];
};

static long tvsim__minute_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (long)(ts.tv_sec / 60);
}

void tvsim__serve_usage_add(tvsim__serve_server *srv, const char *key, double cpu_s)
{
    if (!key || !key[0] || !(cpu_s > 0)) return;
    long m = tvsim__minute_now();
    pthread_mutex_lock(&srv->usage_mu);
    struct tvsim__serve_usage *u = NULL;
    for (size_t i = 0; i < srv->nusage && !u; i++)
        if (!strcmp(srv->usage[i].key, key)) u = &srv->usage[i];
    if (!u) {
        struct tvsim__serve_usage *n = realloc(srv->usage, (srv->nusage + 1) * sizeof *n);
        if (n) {
            srv->usage = n;
            u = &n[srv->nusage++];
            memset(u, 0, sizeof *u);
            snprintf(u->key, sizeof u->key, "%s", key);
        }
    }
    if (u) {
        int b = (int)(m % TVSIM__USAGE_MINUTES);
        if (u->minute[b] != m) {
            u->minute[b] = m;
            u->cpu_s[b] = 0;
        }
        u->cpu_s[b] += cpu_s;
    }
    pthread_mutex_unlock(&srv->usage_mu);
}

double tvsim__serve_usage_hour(tvsim__serve_server *srv, const char *key)
{
    long m = tvsim__minute_now();
    double sum = 0;
    pthread_mutex_lock(&srv->usage_mu);
    for (size_t i = 0; i < srv->nusage; i++) {
        if (strcmp(srv->usage[i].key, key)) continue;
        for (int b = 0; b < TVSIM__USAGE_MINUTES; b++)
            if (m - srv->usage[i].minute[b] < TVSIM__USAGE_MINUTES) sum += srv->usage[i].cpu_s[b];
    }
    pthread_mutex_unlock(&srv->usage_mu);
    return sum;
}

int tvsim__serve_cpu_quota(tvsim__serve_server *srv, const char *owner, char *msg, size_t cap)
{
    if (!owner || !owner[0]) return 0;
    /* REST runs are counted by the process that ran them; batch runs, by whichever
     * process (serve or tvsim worker), in the store with their results. */
    double used = tvsim__serve_usage_hour(srv, owner), batch = 0;
    if (srv->store &&
        tvsim_serve_store_cpu_by(srv->store, owner, tvsim__serve_wall_s() - 3600.0, &batch) == 0)
        used += batch;
    if (used < srv->opt.key_cpu_per_hour) return 0;
    snprintf(msg, cap,
             "quota key-cpu-per-hour: the key \"%s\" used %.1f CPU seconds in the last hour, "
             "its limit is %g; retry later",
             owner, used, srv->opt.key_cpu_per_hour);
    return 1;
}

static int tvsim__host_is_loopback(const char *h)
{
    return !strcmp(h, "127.0.0.1") || !strncmp(h, "127.", 4) || !strcmp(h, "::1") ||
           !strcasecmp(h, "localhost");
}

int tvsim__serve_auth_start(tvsim__serve_server *srv)
{
    const char *mode = srv->opt.auth;
    if (strcmp(mode, "none") && strcmp(mode, "required") && strcmp(mode, "auto")) {
        fprintf(stderr, "tvsim serve: --auth must be none, required or auto, got \"%.40s\"\n",
                mode);
        return 2;
    }
    pthread_mutex_init(&srv->usage_mu, NULL);
    if (srv->opt.audit_log[0]) {
        FILE *f = fopen(srv->opt.audit_log, "a");
        if (!f) {
            fprintf(stderr, "tvsim serve: cannot append to --audit-log %s\n", srv->opt.audit_log);
            return 2;
        }
        srv->audit = f;
    }
    if (!tvsim__host_is_loopback(srv->opt.host) && strcmp(mode, "none")) {
        long active = 0;
        int rc = tvsim_serve_store_key_find(srv->store, NULL, NULL, &active);
        if (rc < 0) {
            fprintf(stderr, "tvsim serve: cannot read the API keys from the store\n");
            return 2;
        }
        if (active == 0) {
            fprintf(stderr,
                    "tvsim serve: refusing to listen on %s without access control: there is no "
                    "API key, so anyone who reaches the port could run work. Add one with "
                    "`tvsim keys add NAME` (same --store/--data-dir), or pass --auth none to "
                    "serve a trusted network without keys (docs/security.md)\n",
                    srv->opt.host);
            return 2;
        }
    }
    return 0;
}

void tvsim__serve_auth_stop(tvsim__serve_server *srv)
{
    if (srv->audit) fclose(srv->audit);
    srv->audit = NULL;
    free(srv->usage);
    srv->usage = NULL;
    free(srv->active_keys);
    srv->active_keys = NULL;
}

static void tvsim__who_open(tvsim__serve_who *who)
{
    memset(who, 0, sizeof *who);
    who->role = TVSIM__ROLE_ADMIN; /* access control off: anyone may do anything */
}

int tvsim__serve_auth_key(tvsim__serve_server *srv, const char *key, tvsim__serve_who *who,
                          char *why, size_t why_cap)
{
    tvsim__who_open(who);
    why[0] = '\0';
    if (!strcmp(srv->opt.auth, "none")) return 0;
    char hash[TVSIM__KEY_HASH_HEX + 1];
    int have = key && key[0] && strlen(key) <= 256 && tvsim__auth_hash(key, strlen(key), hash) == 0;
    tvsim_serve_key k;
    long active = 0;
    int rc = tvsim_serve_store_key_find(srv->store, have ? hash : NULL, &k, &active);
    if (rc < 0) {
        /* Fail closed: without the store nobody can tell whether keys exist. */
        const char *broken = tvsim_serve_store_broken(srv->store);
        if (broken)
            snprintf(why, why_cap, "the job store, which holds the API keys, %.380s", broken);
        else
            snprintf(why, why_cap, "the job store, which holds the API keys, cannot be reached");
        return 503;
    }
    if (strcmp(srv->opt.auth, "required") && active == 0) return 0; /* auto, no key yet */
    if (!key || !key[0]) {
        snprintf(why, why_cap,
                 "this server needs an API key: send \"Authorization: Bearer KEY\" (a key from "
                 "`tvsim keys add`)");
        return 401;
    }
    if (rc != 0) {
        snprintf(why, why_cap, "the API key is not valid (unknown, or revoked)");
        return 401;
    }
    who->role = tvsim__auth_role_parse(k.role);
    who->checked = 1;
    snprintf(who->key, sizeof who->key, "%s", k.name);
    who->key_created_s = k.created_s;
    if (who->role == TVSIM__ROLE_NONE) {
        snprintf(why, why_cap, "the API key \"%s\" has an unknown role \"%s\"", k.name, k.role);
        return 401;
    }
    return 0;
}

/* The key of an Authorization header copied into hdr (n: lws_hdr_copy's result,
 * total: the header's length): NULL without one, "" for another scheme than
 * Bearer, "!" (never valid) for one too long to copy. */
static const char *tvsim__bearer_key(char *hdr, int n, int total)
{
    const char *key = NULL;
    if (n > 0) {
        char *p = hdr + strspn(hdr, " \t");
        if (!strncasecmp(p, "Bearer", 6) && (p[6] == ' ' || p[6] == '\t')) {
            char *k = p + 6 + strspn(p + 6, " \t");
            size_t l = strlen(k);
            while (l && (k[l - 1] == ' ' || k[l - 1] == '\t'))
                k[--l] = '\0';
            key = k;
        } else {
            key = ""; /* another scheme: no key */
        }
    } else if (n < 0 && total > 0) {
        key = "!"; /* longer than any key: not valid */
    }
    return key;
}

int tvsim__serve_auth_request(tvsim__serve_server *srv, struct lws *wsi, tvsim__serve_who *who,
                              char *why, size_t why_cap)
{
    char hdr[320] = "";
    int n = lws_hdr_copy(wsi, hdr, sizeof hdr, WSI_TOKEN_HTTP_AUTHORIZATION);
    int total = n < 0 ? lws_hdr_total_length(wsi, WSI_TOKEN_HTTP_AUTHORIZATION) : n;
    return tvsim__serve_auth_key(srv, tvsim__bearer_key(hdr, n, total), who, why, why_cap);
}

int tvsim__serve_auth_header(tvsim__serve_server *srv, const char *value, tvsim__serve_who *who,
                             char *why, size_t why_cap)
{
    char hdr[320] = "";
    int total = value ? (int)strlen(value) : 0;
    int n = total < (int)sizeof hdr ? total : -1;
    if (n > 0) memcpy(hdr, value, (size_t)n + 1);
    return tvsim__serve_auth_key(srv, tvsim__bearer_key(hdr, n, total), who, why, why_cap);
}

int tvsim__serve_auth_owns(const tvsim__serve_who *who, const char *owner)
{
    if (!who->checked || who->role >= TVSIM__ROLE_ADMIN) return 1;
    return owner && !strcmp(owner, who->key);
}

void tvsim__serve_peer(struct lws *wsi, char *out, size_t cap)
{
    out[0] = '\0';
    if (!lws_get_peer_simple(wsi, out, cap)) out[0] = '\0';
}

void tvsim__serve_audit(tvsim__serve_server *srv, const char *key, const char *remote,
                        const char *action, const char *object, const char *result)
{
    tvsim__auth_audit_line(srv->audit, key, remote, action, object, result);
}

int tvsim__serve_auth_on(tvsim__serve_server *srv)
{
    if (!strcmp(srv->opt.auth, "none")) return 0;
    if (!strcmp(srv->opt.auth, "required")) return 1;
    long active = 0;
    int rc = tvsim_serve_store_key_find(srv->store, NULL, NULL, &active);
    return rc < 0 ? -1 : active > 0;
}
