/* API keys: generation, hashing, names and roles, and audit lines (serve_auth.h).
 * A key is 32 bytes from getrandom() in base64url after "tvsk_"; only its SHA-256
 * (OpenSSL's libcrypto) is stored. A key has 256 bits of entropy, so a plain hash
 * is enough: there is nothing to guess that a slow or salted hash would protect. */
#include "serve_auth.h"

#include <errno.h>
#include <openssl/evp.h>
#include <stdio.h>
#include <string.h>
#include <sys/random.h>
#include <time.h>

int tvsim__auth_role_parse(const char *name)
{
    if (!name) return TVSIM__ROLE_NONE;
    if (!strcmp(name, "viewer")) return TVSIM__ROLE_VIEWER;
    if (!strcmp(name, "runner")) return TVSIM__ROLE_RUNNER;
    if (!strcmp(name, "admin")) return TVSIM__ROLE_ADMIN;
    return TVSIM__ROLE_NONE;
}

const char *tvsim__auth_role_name(int role)
{
    switch (role) {
    case TVSIM__ROLE_VIEWER:
        return "viewer";
    case TVSIM__ROLE_RUNNER:
        return "runner";
    case TVSIM__ROLE_ADMIN:
        return "admin";
    default:
        return "none";
    }
}

int tvsim__auth_key_name_ok(const char *name)
{
    static const char ok[] = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.";
    size_t n = strlen(name);
    return n >= 1 && n <= 64 && strspn(name, ok) == n && strchr(ok + 0, name[0]) &&
           name[0] != '_' && name[0] != '-' && name[0] != '.';
}

int tvsim__auth_new_key(char *out, size_t cap)
{
    static const char b64url[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
    unsigned char raw[33] = {0}; /* 32 random bytes, one zero byte to round to 11 groups */
    if (cap < TVSIM__KEY_CHARS + 1) return -1;
    size_t got = 0;
    while (got < 32) {
        ssize_t r = getrandom(raw + got, 32 - got, 0);
        if (r < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        got += (size_t)r;
    }
    size_t n = 0;
    memcpy(out, TVSIM__KEY_PREFIX, 5);
    n = 5;
    /* RFC 4648 §5 without padding: 32 bytes are 43 characters. */
    for (size_t i = 0; i < 33; i += 3) {
        unsigned v = (unsigned)raw[i] << 16 | (unsigned)raw[i + 1] << 8 | raw[i + 2];
        out[n++] = b64url[(v >> 18) & 63];
        out[n++] = b64url[(v >> 12) & 63];
        out[n++] = b64url[(v >> 6) & 63];
        if (n < TVSIM__KEY_CHARS) out[n++] = b64url[v & 63];
    }
    out[TVSIM__KEY_CHARS] = '\0';
    memset(raw, 0, sizeof raw);
    return 0;
}

int tvsim__auth_hash(const char *key, size_t len, char *out)
{
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned int mdlen = 0;
    if (!EVP_Digest(key, len, md, &mdlen, EVP_sha256(), NULL) || mdlen != 32) return -1;
    static const char hex[] = "0123456789abcdef";
    for (unsigned i = 0; i < 32; i++) {
        out[2 * i] = hex[md[i] >> 4];
        out[2 * i + 1] = hex[md[i] & 15];
    }
    out[TVSIM__KEY_HASH_HEX] = '\0';
    return 0;
}

/* A JSON string, or null; key names and ids need no escaping beyond the basics. */
static void tvsim__audit_str(char *buf, size_t cap, size_t *n, const char *s)
{
    if (!s || !s[0]) {
        *n += (size_t)snprintf(buf + *n, *n < cap ? cap - *n : 0, "null");
        return;
    }
    if (*n < cap) buf[(*n)++] = '"';
    for (; *s && *n + 8 < cap; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\')
            *n += (size_t)snprintf(buf + *n, cap - *n, "\\%c", ch);
        else if (ch < 0x20)
            *n += (size_t)snprintf(buf + *n, cap - *n, "\\u%04x", ch);
        else
            buf[(*n)++] = (char)ch;
    }
    if (*n < cap) buf[(*n)++] = '"';
}

void tvsim__auth_audit_line(void *file, const char *key, const char *remote, const char *action,
                            const char *object, const char *result)
{
    FILE *f = file ? file : stderr;
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    struct tm tm;
    gmtime_r(&ts.tv_sec, &tm);
    char line[1024];
    size_t n = strftime(line, sizeof line, "{\"time\":\"%Y-%m-%dT%H:%M:%S", &tm);
    n += (size_t)snprintf(line + n, sizeof line - n, ".%03ldZ\",\"key\":", ts.tv_nsec / 1000000);
    tvsim__audit_str(line, sizeof line - 4, &n, key);
    n += (size_t)snprintf(line + n, sizeof line - n, ",\"remote\":");
    tvsim__audit_str(line, sizeof line - 4, &n, remote);
    n += (size_t)snprintf(line + n, sizeof line - n, ",\"action\":");
    tvsim__audit_str(line, sizeof line - 4, &n, action);
    n += (size_t)snprintf(line + n, sizeof line - n, ",\"object\":");
    tvsim__audit_str(line, sizeof line - 4, &n, object);
    n += (size_t)snprintf(line + n, sizeof line - n, ",\"result\":");
    tvsim__audit_str(line, sizeof line - 4, &n, result);
    if (n + 2 < sizeof line) {
        line[n++] = '}';
        line[n++] = '\n';
    }
    /* One write per line: concurrent writers (threads, processes) do not interleave. */
    flockfile(f);
    fwrite(line, 1, n, f);
    fflush(f);
    funlockfile(f);
}
