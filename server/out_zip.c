/* A minimal zip writer: stored entries only (the FMU's .so and texts are small
 * and an FMU importer reads stored entries as well as deflated ones).
 * Layout from PKWARE's APPNOTE.TXT 6.3: local headers, central directory,
 * end of central directory record; no zip64 (every FMU is far below 4 GiB). */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "out.h"

uint32_t tvsim__crc32(const void *data, size_t len)
{
    /* CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), bit by bit:
     * the FMU is a few MB, written once. */
    const unsigned char *p = data;
    uint32_t crc = 0xffffffffu;
    for (size_t i = 0; i < len; i++) {
        crc ^= p[i];
        for (int k = 0; k < 8; k++)
            crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static void put16(FILE *f, unsigned v)
{
    fputc((int)(v & 0xff), f);
    fputc((int)((v >> 8) & 0xff), f);
}

static void put32(FILE *f, uint32_t v)
{
    put16(f, v & 0xffffu);
    put16(f, v >> 16);
}

/* 1980-01-01 00:00 in DOS date/time: a fixed stamp keeps exports reproducible. */
#define DOS_TIME 0u
#define DOS_DATE ((0u << 9) | (1u << 5) | 1u)

int tvsim__zip_write(const char *path, const tvsim__zip_entry *e, size_t n, char *err,
                     size_t err_size)
{
    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s.part", path);
    FILE *f = fopen(tmp, "wb");
    if (!f) {
        snprintf(err, err_size, "cannot create %s: %s", tmp, strerror(errno));
        return TVSIM_EIO;
    }
    uint32_t *offset = calloc(n ? n : 1, sizeof(uint32_t));
    uint32_t *crc = calloc(n ? n : 1, sizeof(uint32_t));
    if (!offset || !crc) {
        free(offset);
        free(crc);
        fclose(f);
        remove(tmp);
        snprintf(err, err_size, "out of memory");
        return TVSIM_ENOMEM;
    }
    long pos = 0;
    for (size_t i = 0; i < n; i++) {
        size_t nl = strlen(e[i].name);
        offset[i] = (uint32_t)pos;
        crc[i] = tvsim__crc32(e[i].data, e[i].len);
        put32(f, 0x04034b50u); /* local file header */
        put16(f, 10);          /* version needed: 1.0, stored */
        put16(f, 0);           /* flags */
        put16(f, 0);           /* method: stored */
        put16(f, DOS_TIME);
        put16(f, DOS_DATE);
        put32(f, crc[i]);
        put32(f, (uint32_t)e[i].len);
        put32(f, (uint32_t)e[i].len);
        put16(f, (unsigned)nl);
        put16(f, 0); /* extra field length */
        fwrite(e[i].name, 1, nl, f);
        if (e[i].len) fwrite(e[i].data, 1, e[i].len, f);
        pos += 30 + (long)nl + (long)e[i].len;
    }
    long cd_start = pos;
    for (size_t i = 0; i < n; i++) {
        size_t nl = strlen(e[i].name);
        put32(f, 0x02014b50u);    /* central directory header */
        put16(f, (3u << 8) | 20); /* made by: unix, 2.0 */
        put16(f, 10);
        put16(f, 0);
        put16(f, 0);
        put16(f, DOS_TIME);
        put16(f, DOS_DATE);
        put32(f, crc[i]);
        put32(f, (uint32_t)e[i].len);
        put32(f, (uint32_t)e[i].len);
        put16(f, (unsigned)nl);
        put16(f, 0); /* extra */
        put16(f, 0); /* comment */
        put16(f, 0); /* disk number */
        put16(f, 0); /* internal attributes */
        put32(f, (uint32_t)(e[i].executable ? 0100755u : 0100644u) << 16);
        put32(f, offset[i]);
        fwrite(e[i].name, 1, nl, f);
        pos += 46 + (long)nl;
    }
    put32(f, 0x06054b50u); /* end of central directory */
    put16(f, 0);
    put16(f, 0);
    put16(f, (unsigned)n);
    put16(f, (unsigned)n);
    put32(f, (uint32_t)(pos - cd_start));
    put32(f, (uint32_t)cd_start);
    put16(f, 0);
    free(offset);
    free(crc);
    int bad = ferror(f);
    if (fclose(f) != 0) bad = 1;
    if (bad || rename(tmp, path) != 0) {
        snprintf(err, err_size, "error writing %s: %s", path, strerror(errno));
        remove(tmp);
        return TVSIM_EIO;
    }
    return TVSIM_OK;
}
