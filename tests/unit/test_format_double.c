/* The CSV number formatter (core/src/format_double.c, docs/outputs.md): every finite
 * value reads back with strtod as the same double, in as few significant digits
 * as any decimal can, and non-finite values are written as 0 as before. */
#include <float.h>
#include <stdint.h>

#include "out.h"
#include "testutil.h"

static double from_bits(uint64_t b)
{
    double v;
    memcpy(&v, &b, sizeof v);
    return v;
}

static uint64_t to_bits(double v)
{
    uint64_t b;
    memcpy(&b, &v, sizeof b);
    return b;
}

/* splitmix64: a fixed, reproducible stream of bit patterns. */
static uint64_t next_random(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

/* Significant digits of a decimal such as "-0.00120e+05". */
static int significant_digits(const char *s)
{
    int n = 0, pending_zeros = 0, started = 0;
    for (; *s && *s != 'e' && *s != 'E'; s++) {
        if (*s < '0' || *s > '9') continue;
        if (*s == '0') {
            if (started) pending_zeros++;
            continue;
        }
        started = 1;
        n += pending_zeros + 1;
        pending_zeros = 0;
    }
    return n ? n : 1;
}

/* The fewest %.*g digits that read back as v: the reference for shortness. */
static int shortest_reference(double v)
{
    char buf[40];
    for (int p = 1; p < 17; p++) {
        snprintf(buf, sizeof buf, "%.*g", p, v);
        if (strtod(buf, NULL) == v) return p;
    }
    return 17;
}

static int round_trips(double v, const char *s)
{
    char *end;
    double r = strtod(s, &end);
    if (*end || !*s) return 0;
    return isfinite(v) ? to_bits(r) == to_bits(v) : to_bits(r) == to_bits(0.0);
}

int main(void)
{
    char buf[32];
    static const struct {
        double v;
        const char *text;
    } edges[] = {
        {0.0, "0"},
        {-0.0, "-0"},
        {1.0, "1"},
        {-1.0, "-1"},
        {0.1, "0.1"},
        {0.3, "0.3"},
        {0.1 + 0.2, "0.30000000000000004"},
        {1e21, "1e+21"},
        {1e22, "1e+22"},
        {1e23, "1e+23"},
        {1e-7, "1e-07"},
        {1e-5, "1e-05"},
        {1e-4, "0.0001"},
        {123456.0, "123456"},
        {100.0, "100"},
        {1e15, "1e+15"},
        {123456789012345.0, "123456789012345"},
        {9007199254740993.0, "9007199254740992"}, /* 2^53 + 1 rounds to 2^53 */
        {4503599627370497.0, "4503599627370497"},
        {-2.5, "-2.5"},
        {1.0 / 3.0, "0.3333333333333333"},
        {2.0 / 3.0, "0.6666666666666666"},
        {DBL_MAX, "1.7976931348623157e+308"},
        {DBL_MIN, "2.2250738585072014e-308"},
        {4.9406564584124654e-324, "5e-324"},
        {-5e-324, "-5e-324"},
        {NAN, "0"},
        {INFINITY, "0"},
        {-INFINITY, "0"},
    };
    for (size_t i = 0; i < sizeof edges / sizeof edges[0]; i++) {
        tvsim_format_double(buf, sizeof buf, edges[i].v);
        CHECK(!strcmp(buf, edges[i].text), "%.17g: got \"%s\", want \"%s\"", edges[i].v, buf,
              edges[i].text);
        CHECK(round_trips(edges[i].v, buf), "%.17g: \"%s\" does not read back", edges[i].v, buf);
    }
    /* Every power of ten a double holds is one digit, and so is 2^53's neighbourhood. */
    for (int k = -323; k <= 308; k++) {
        char text[16];
        snprintf(text, sizeof text, "1e%d", k);
        double v = strtod(text, NULL);
        tvsim_format_double(buf, sizeof buf, v);
        CHECK(round_trips(v, buf) && significant_digits(buf) == 1, "%s: got \"%s\"", text, buf);
    }
    tvsim_format_double(buf, sizeof buf, 9007199254740992.0); /* 2^53 */
    CHECK(!strcmp(buf, "9007199254740992"), "2^53: got \"%s\"", buf);
    /* Subnormals and the neighbours of the edges round-trip. */
    double around[] = {DBL_MIN, DBL_MAX, 1e-22, 1e22, 9007199254740992.0, 1.0, 0.1, 5e-324};
    for (size_t i = 0; i < sizeof around / sizeof around[0]; i++)
        for (int step = -3; step <= 3; step++) {
            uint64_t b = to_bits(around[i]) + (uint64_t)(int64_t)step;
            double v = from_bits(b);
            tvsim_format_double(buf, sizeof buf, v);
            CHECK(round_trips(v, buf), "%a: \"%s\" does not read back", v, buf);
        }
    for (uint64_t b = 1; b < 1000; b += 37) { /* subnormals */
        tvsim_format_double(buf, sizeof buf, from_bits(b));
        CHECK(round_trips(from_bits(b), buf), "subnormal %a: \"%s\"", from_bits(b), buf);
    }
    /* Integers print as integers below 10^15. */
    for (long long n = -100000; n <= 100000; n += 7) {
        char want[32];
        snprintf(want, sizeof want, "%lld", n);
        tvsim_format_double(buf, sizeof buf, (double)n);
        CHECK(!strcmp(buf, n ? want : "0"), "%lld: got \"%s\"", n, buf);
    }

    /* A million random bit patterns: every one reads back (NaN and inf as 0). */
    uint64_t state = 20261216;
    long bad = 0, longer = 0, checked_short = 0;
    for (long i = 0; i < 1000000; i++) {
        double v = from_bits(next_random(&state));
        tvsim_format_double(buf, sizeof buf, v);
        if (!round_trips(v, buf)) {
            if (bad++ < 5) fprintf(stderr, "%a: \"%s\" does not read back\n", v, buf);
        }
        if (i % 10 == 0 && isfinite(v) && v != 0.0) {
            checked_short++;
            if (significant_digits(buf) > shortest_reference(v) && longer++ < 5)
                fprintf(stderr, "%a %.17g: \"%s\" not shortest\n", v, v, buf);
        }
    }
    CHECK(bad == 0, "%ld of 1000000 random bit patterns do not read back", bad);
    CHECK(longer == 0, "%ld of %ld random bit patterns longer than the shortest", longer,
          checked_short);

    /* A million values of simulation size (10^-30 .. 10^30), the fast path. */
    long bad_typical = 0, longer_typical = 0;
    for (long i = 0; i < 1000000; i++) {
        uint64_t r = next_random(&state);
        int e10 = (int)(r % 61) - 30;
        double v = (double)(r >> 11) / 9007199254740992.0 * pow(10.0, e10);
        if (r & 1024) v = -v;
        tvsim_format_double(buf, sizeof buf, v);
        if (!round_trips(v, buf)) {
            if (bad_typical++ < 5) fprintf(stderr, "%a: \"%s\" does not read back\n", v, buf);
        }
        if (i % 10 == 0 && v != 0.0 && significant_digits(buf) > shortest_reference(v)) {
            if (longer_typical++ < 5) fprintf(stderr, "%.17g: \"%s\" not shortest\n", v, buf);
        }
    }
    CHECK(bad_typical == 0, "%ld of 1000000 values do not read back", bad_typical);
    CHECK(longer_typical == 0, "%ld of 100000 values longer than the shortest", longer_typical);
    /* A million random decimals of 1 to 17 digits over the whole range
     * (10^-340 .. 10^310, so subnormals, overflow to inf and underflow to 0 too):
     * what strtod makes of the text reads back, with no more digits than it was
     * written with (the text itself rounds to v, so the shortest is no longer). */
    long bad_decimal = 0, longer_decimal = 0;
    for (long i = 0; i < 1000000; i++) {
        uint64_t r = next_random(&state);
        int n = 1 + (int)(r % 17);
        uint64_t d = next_random(&state) % 100000000000000000ull;
        for (int k = n; k < 17; k++)
            d /= 10;
        char text[48];
        snprintf(text, sizeof text, "%s%llue%d", (r >> 8) & 1 ? "-" : "", (unsigned long long)d,
                 (int)((r >> 16) % 651) - 340);
        double v = strtod(text, NULL);
        tvsim_format_double(buf, sizeof buf, v);
        if (!round_trips(v, buf) && bad_decimal++ < 5)
            fprintf(stderr, "%s = %a: \"%s\" does not read back\n", text, v, buf);
        if (isfinite(v) && v != 0.0 && d != 0 &&
            significant_digits(buf) > significant_digits(text) && longer_decimal++ < 5)
            fprintf(stderr, "%s: \"%s\" has more digits\n", text, buf);
    }
    CHECK(bad_decimal == 0, "%ld of 1000000 random decimals do not read back", bad_decimal);
    CHECK(longer_decimal == 0, "%ld random decimals came back longer", longer_decimal);

    /* Of the shortest decimals the closest to v: the same digits as %.*e rounds
     * to (the exact value correctly rounded), except where v is a power of two,
     * whose interval is lopsided and may hold a shorter decimal on its wide side. */
    long not_closest = 0, compared = 0;
    for (long i = 0; i < 200000; i++) {
        uint64_t b = next_random(&state);
        double v = from_bits(b);
        if (!isfinite(v) || v == 0.0 || (b & 0xfffffffffffffull) == 0) continue;
        tvsim_format_double(buf, sizeof buf, v);
        int n = significant_digits(buf);
        char want[48];
        snprintf(want, sizeof want, "%.*e", n - 1, v);
        compared++;
        if (strtod(want, NULL) != strtod(buf, NULL) && not_closest++ < 5)
            fprintf(stderr, "%a: \"%s\", the closest %d digits are \"%s\"\n", v, buf, n, want);
    }
    CHECK(not_closest == 0, "%ld of %ld values not the closest shortest decimal", not_closest,
          compared);
    /* A short buffer gets what fits, terminated, and the full length back. */
    char small[6];
    size_t len = tvsim_format_double(small, sizeof small, 0.30000000000000004);
    CHECK(len == 19 && !strcmp(small, "0.300"), "short buffer: %zu \"%s\"", len, small);

    /* Short decimals come back as written. */
    for (int d = 1; d < 100000; d += 3) {
        char want[32];
        snprintf(want, sizeof want, "0.%05d", d);
        double v = strtod(want, NULL);
        tvsim_format_double(buf, sizeof buf, v);
        CHECK(strtod(buf, NULL) == v && significant_digits(buf) == significant_digits(want),
              "%s: got \"%s\"", want, buf);
    }
    return tu_finish();
}
