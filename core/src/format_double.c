/* The shortest decimal that reads back as the same double (docs/outputs.md
 * "Numbers"), after Ulf Adams, "Ryu: fast float-to-string conversion", PLDI 2018:
 * the interval of decimals that round to v is scaled by a 125-bit power of five
 * (format_double_table.h, exact, generated) so that its bounds are known to the
 * digit, then digits are removed while both bounds still differ. No division
 * by a variable, no loop over precisions, no printf: about 30 ns a value (%.17g: 250-290 ns). */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "tvsim/json.h"
#include "format_double_table.h"

typedef unsigned __int128 u128;

#define MANTISSA_BITS 52
#define EXPONENT_BIAS 1023

/* ceil(log2(5^e)) (1 for e = 0), floor(log10(2^e)), floor(log10(5^e)): exact
 * for the exponents of binary64 (Ryu, section 3.3, lemmas checked there). */
static inline int pow5bits(int e)
{
    return (int)(((uint32_t)e * 1217359u) >> 19) + 1;
}
static inline int log10_pow2(int e)
{
    return (int)(((uint32_t)e * 78913u) >> 18);
}
static inline int log10_pow5(int e)
{
    return (int)(((uint32_t)e * 732923u) >> 20);
}

static inline int pow5_factor(uint64_t v)
{
    int n = 0;
    while (v % 5 == 0) {
        v /= 5;
        n++;
    }
    return n;
}

static inline int multiple_of_pow5(uint64_t v, int p)
{
    return pow5_factor(v) >= p;
}
static inline int multiple_of_pow2(uint64_t v, int p)
{
    return (v & ((1ull << p) - 1)) == 0;
}

/* (m * mul) >> j for the 128-bit mul {low, high}, j >= 64. */
static inline uint64_t mul_shift(uint64_t m, const uint64_t *mul, int j)
{
    u128 b0 = (u128)m * mul[0];
    u128 b2 = (u128)m * mul[1];
    return (uint64_t)(((b0 >> 64) + b2) >> (j - 64));
}

/* v as digits * 10^exponent (digits 0 for zero, at most 17 digits, the sign
 * left out); -1 for a NaN or infinity. */
static int shortest_decimal(double v, uint64_t *digits, int *exponent)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    uint64_t mantissa = bits & ((1ull << MANTISSA_BITS) - 1);
    int biased = (int)((bits >> MANTISSA_BITS) & 0x7ff);
    if (biased == 0x7ff) return -1;
    if (biased == 0 && mantissa == 0) {
        *digits = 0;
        *exponent = 0;
        return 0;
    }
    /* v = m2 * 2^e2, two more bits so that the interval's bounds are integers. */
    int e2;
    uint64_t m2;
    if (biased == 0) {
        e2 = 1 - EXPONENT_BIAS - MANTISSA_BITS - 2;
        m2 = mantissa;
    } else {
        e2 = biased - EXPONENT_BIAS - MANTISSA_BITS - 2;
        m2 = (1ull << MANTISSA_BITS) | mantissa;
    }
    /* Round-half-even reading: the bounds belong to the interval for an even m2. */
    int accept_bounds = (m2 & 1) == 0;
    uint64_t mv = 4 * m2;
    /* The lower gap is half as wide at a power of two (not for subnormals). */
    uint32_t mm_shift = mantissa != 0 || biased <= 1;

    uint64_t vr, vp, vm;
    int e10;
    int vm_trailing_zeros = 0, vr_trailing_zeros = 0;
    if (e2 >= 0) {
        int q = log10_pow2(e2) - (e2 > 3);
        e10 = q;
        int k = TVSIM__POW5_INV_BITS + pow5bits(q) - 1;
        int i = -e2 + q + k;
        const uint64_t *mul = tvsim__pow5_inv[q];
        vr = mul_shift(4 * m2, mul, i);
        vp = mul_shift(4 * m2 + 2, mul, i);
        vm = mul_shift(4 * m2 - 1 - mm_shift, mul, i);
        if (q <= 21) {
            /* Only here can a bound be an exact decimal with q trailing zeros. */
            if (mv % 5 == 0)
                vr_trailing_zeros = multiple_of_pow5(mv, q);
            else if (accept_bounds)
                vm_trailing_zeros = multiple_of_pow5(mv - 1 - mm_shift, q);
            else
                vp -= (uint64_t)multiple_of_pow5(mv + 2, q);
        }
    } else {
        int q = log10_pow5(-e2) - (-e2 > 1);
        e10 = q + e2;
        int i = -e2 - q;
        int k = pow5bits(i) - TVSIM__POW5_BITS;
        int j = q - k;
        const uint64_t *mul = tvsim__pow5[i];
        vr = mul_shift(4 * m2, mul, j);
        vp = mul_shift(4 * m2 + 2, mul, j);
        vm = mul_shift(4 * m2 - 1 - mm_shift, mul, j);
        if (q <= 1) {
            vr_trailing_zeros = 1;
            if (accept_bounds)
                vm_trailing_zeros = mm_shift == 1;
            else
                vp--;
        } else if (q < 63) {
            vr_trailing_zeros = multiple_of_pow2(mv, q);
        }
    }

    /* Remove digits while the bounds still differ: the shortest in the interval. */
    int removed = 0;
    uint64_t out;
    if (vm_trailing_zeros || vr_trailing_zeros) {
        /* Exact bounds or an exact tie (rare): track the removed digits. */
        unsigned last_removed = 0;
        while (vp / 10 > vm / 10) {
            vm_trailing_zeros &= vm % 10 == 0;
            vr_trailing_zeros &= last_removed == 0;
            last_removed = (unsigned)(vr % 10);
            vr /= 10;
            vp /= 10;
            vm /= 10;
            removed++;
        }
        if (vm_trailing_zeros) {
            while (vm % 10 == 0) {
                vr_trailing_zeros &= last_removed == 0;
                last_removed = (unsigned)(vr % 10);
                vr /= 10;
                vp /= 10;
                vm /= 10;
                removed++;
            }
        }
        if (vr_trailing_zeros && last_removed == 5 && vr % 2 == 0)
            last_removed = 4; /* exactly ...5000: round half to even */
        out = vr + ((vr == vm && (!accept_bounds || !vm_trailing_zeros)) || last_removed >= 5);
    } else {
        int round_up = 0;
        if (vp / 100 > vm / 100) { /* two digits at a time, the common case */
            round_up = vr % 100 >= 50;
            vr /= 100;
            vp /= 100;
            vm /= 100;
            removed += 2;
        }
        while (vp / 10 > vm / 10) {
            round_up = vr % 10 >= 5;
            vr /= 10;
            vp /= 10;
            vm /= 10;
            removed++;
        }
        out = vr + (vr == vm || round_up);
    }
    *digits = out;
    *exponent = e10 + removed;
    return 0;
}

static const char two_digits[201] = "00010203040506070809"
                                    "10111213141516171819"
                                    "20212223242526272829"
                                    "30313233343536373839"
                                    "40414243444546474849"
                                    "50515253545556575859"
                                    "60616263646566676869"
                                    "70717273747576777879"
                                    "80818283848586878889"
                                    "90919293949596979899";

/* Decimal digits of d (0 < d < 10^17). */
static inline int digit_count(uint64_t d)
{
    static const uint64_t pow10[17] = {1ull,
                                       10ull,
                                       100ull,
                                       1000ull,
                                       10000ull,
                                       100000ull,
                                       1000000ull,
                                       10000000ull,
                                       100000000ull,
                                       1000000000ull,
                                       10000000000ull,
                                       100000000000ull,
                                       1000000000000ull,
                                       10000000000000ull,
                                       100000000000000ull,
                                       1000000000000000ull,
                                       10000000000000000ull};
    /* bits * 1233 / 4096 is floor(log10(2^bits)), at most one under the count. */
    int bits = 64 - __builtin_clzll(d);
    int n = (bits * 1233) >> 12;
    return n + (n < 17 && d >= pow10[n]);
}

/* Writes the n digits of d ending at end[-1], two at a time, in 32-bit parts of
 * eight digits (the 64-bit divisions by a constant are the slow ones). */
static inline void write_digits(char *end, uint64_t d)
{
    while (d >= 100000000ull) {
        uint32_t lo = (uint32_t)(d % 100000000ull);
        d /= 100000000ull;
        for (int k = 0; k < 4; k++) {
            uint32_t r = lo % 100;
            lo /= 100;
            end -= 2;
            memcpy(end, two_digits + 2 * r, 2);
        }
    }
    uint32_t x = (uint32_t)d;
    while (x >= 100) {
        uint32_t r = x % 100;
        x /= 100;
        end -= 2;
        memcpy(end, two_digits + 2 * r, 2);
    }
    if (x >= 10) {
        end -= 2;
        memcpy(end, two_digits + 2 * x, 2);
    } else {
        *--end = (char)('0' + x);
    }
}

/* Laid out as %.*g would with precision max(digits, 15): fixed for decimal
 * exponents -4 .. precision-1, else d.ddde+XX, so that short values read as
 * before and the text of values that needed 15 or fewer digits is unchanged. */
size_t tvsim_format_double(char *buf, size_t size, double v)
{
    char tmp[40];
    char *p = size >= 32 ? buf : tmp;
    char *start = p;
    if (!isfinite(v)) v = 0.0; /* as the CLI always wrote them (docs/outputs.md) */
    if (signbit(v)) *p++ = '-';
    uint64_t d = 0;
    int q = 0;
    shortest_decimal(v, &d, &q);
    if (d == 0) {
        *p++ = '0';
    } else {
        while (d % 10 == 0) { /* a rounding up may leave trailing zeros */
            d /= 10;
            q++;
        }
        int n = digit_count(d);
        int x = q + n - 1; /* decimal exponent of the first digit */
        int precision = n > 15 ? n : 15;
        if (x < -4 || x >= precision) {
            write_digits(p + 1 + n, d); /* d.ddd: the first digit moves before the point */
            p[0] = p[1];
            if (n > 1) {
                p[1] = '.';
                p += n + 1;
            } else {
                p += 1;
            }
            *p++ = 'e';
            *p++ = x < 0 ? '-' : '+';
            int ax = x < 0 ? -x : x;
            if (ax >= 100) *p++ = (char)('0' + ax / 100);
            memcpy(p, two_digits + 2 * (ax % 100), 2);
            p += 2;
        } else if (x < 0) {
            *p++ = '0';
            *p++ = '.';
            for (int i = -1; i > x; i--)
                *p++ = '0';
            write_digits(p + n, d);
            p += n;
        } else if (n <= x + 1) {
            write_digits(p + n, d);
            p += n;
            for (int i = n; i <= x; i++)
                *p++ = '0';
        } else {
            write_digits(p + 1 + n, d); /* then the integer part moves left over the point */
            memmove(p, p + 1, (size_t)(x + 1));
            p[x + 1] = '.';
            p += n + 1;
        }
    }
    *p = '\0';
    size_t len = (size_t)(p - start);
    if (start == tmp) { /* a short buffer gets what fits, as snprintf would */
        if (size) {
            size_t k = len < size - 1 ? len : size - 1;
            memcpy(buf, tmp, k);
            buf[k] = '\0';
        }
    }
    return len;
}
