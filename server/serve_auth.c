/* Access control of tvsim serve (docs/security.md): which requests need an API key,
 * checking a key against the store, who owns what, the audit log, and the start-up
 * rule for non-loopback addresses. */
#include "serve_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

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
    if (who->role == TVSIM__ROLE_NONE) {
        snprintf(why, why_cap, "the API key \"%s\" has an unknown role \"%s\"", k.name, k.role);
        return 401;
    }
    return 0;
}

int tvsim__serve_auth_request(tvsim__serve_server *srv, struct lws *wsi, tvsim__serve_who *who,
                              char *why, size_t why_cap)
{
    char hdr[320] = "";
    int n = lws_hdr_copy(wsi, hdr, sizeof hdr, WSI_TOKEN_HTTP_AUTHORIZATION);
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
    } else if (n < 0 && lws_hdr_total_length(wsi, WSI_TOKEN_HTTP_AUTHORIZATION) > 0) {
        key = "!"; /* longer than any key: not valid */
    }
    return tvsim__serve_auth_key(srv, key, who, why, why_cap);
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
