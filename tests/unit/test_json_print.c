/* tvsim_json_print (core/src/json_print.c, docs/outputs.md "Numbers"): the
 * layout of cJSON_Print / cJSON_PrintUnformatted byte for byte, and numbers
 * that read back (through cJSON_Parse, as the server and its clients read them)
 * as the same double, where cJSON's own printing loses some. */
#include <stdint.h>

#include "testutil.h"
#include "tvsim/json.h"

static uint64_t next_random(uint64_t *state) /* splitmix64 */
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

/* A document with every type, nesting, escapes and empty containers, whose
 * numbers cJSON prints exactly (integers, binary fractions, powers of ten), so
 * that the two printers must agree to the byte. */
static cJSON *layout_doc(void)
{
    cJSON *d = cJSON_CreateObject();
    cJSON_AddNumberToObject(d, "int", 42);
    cJSON_AddNumberToObject(d, "negative", -7);
    cJSON_AddNumberToObject(d, "half", 0.5);
    cJSON_AddNumberToObject(d, "small", 1e-6);
    cJSON_AddNumberToObject(d, "big", 1e20);
    cJSON_AddNumberToObject(d, "nan", NAN);
    cJSON_AddNumberToObject(d, "inf", -INFINITY);
    cJSON_AddStringToObject(d, "escapes", "q\" b\\ \b\f\n\r\t \x01\x1f caf\xc3\xa9 \x7f");
    cJSON_AddStringToObject(d, "empty", "");
    cJSON_AddTrueToObject(d, "yes");
    cJSON_AddFalseToObject(d, "no");
    cJSON_AddNullToObject(d, "none");
    cJSON_AddItemToObject(d, "raw", cJSON_CreateRaw("{\"pre\":1}"));
    cJSON_AddItemToObject(d, "empty_object", cJSON_CreateObject());
    cJSON_AddItemToObject(d, "empty_array", cJSON_CreateArray());
    cJSON *a = cJSON_AddArrayToObject(d, "array");
    cJSON_AddItemToArray(a, cJSON_CreateNumber(1));
    cJSON_AddItemToArray(a, cJSON_CreateString("two"));
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "x", 0.25);
    cJSON_AddItemToObject(o, "deeper", cJSON_CreateObject());
    cJSON_AddItemToObject(cJSON_GetObjectItem(o, "deeper"), "y", cJSON_CreateArray());
    cJSON_AddItemToArray(a, o);
    cJSON_AddItemToArray(a, cJSON_CreateArray());
    cJSON_AddItemToObject(d, "key \"quoted\"\n", cJSON_CreateNumber(3));
    return d;
}

static void check_layout(void)
{
    cJSON *d = layout_doc();
    for (int formatted = 0; formatted <= 1; formatted++) {
        char *ours = tvsim_json_print(d, formatted);
        char *theirs = formatted ? cJSON_Print(d) : cJSON_PrintUnformatted(d);
        CHECK(ours && theirs && !strcmp(ours, theirs), "formatted=%d:\nours   %s\ncJSON  %s",
              formatted, ours ? ours : "(null)", theirs ? theirs : "(null)");
        free(ours);
        free(theirs);
    }
    cJSON_Delete(d);
    /* Top-level scalars and arrays too. */
    const char *texts[] = {"[]",   "{}", "[[], {}, [1, [2, {\"a\": []}]]]", "\"s\"", "true",
                           "null", "-3"};
    for (size_t i = 0; i < sizeof texts / sizeof texts[0]; i++) {
        cJSON *v = cJSON_Parse(texts[i]);
        for (int formatted = 0; formatted <= 1; formatted++) {
            char *ours = tvsim_json_print(v, formatted);
            char *theirs = formatted ? cJSON_Print(v) : cJSON_PrintUnformatted(v);
            CHECK(ours && theirs && !strcmp(ours, theirs), "%s formatted=%d: \"%s\" vs \"%s\"",
                  texts[i], formatted, ours ? ours : "(null)", theirs ? theirs : "(null)");
            free(ours);
            free(theirs);
        }
        cJSON_Delete(v);
    }
    CHECK(tvsim_json_print(NULL, 0) == NULL, "NULL prints as NULL");
}

/* v, printed in a one-element array and parsed back by cJSON, is v. */
static int reads_back(double v, char **text)
{
    cJSON *a = cJSON_CreateArray();
    cJSON_AddItemToArray(a, cJSON_CreateNumber(v));
    *text = tvsim_json_print(a, 0);
    cJSON_Delete(a);
    cJSON *b = *text ? cJSON_Parse(*text) : NULL;
    int ok = b && cJSON_IsNumber(b->child) && (b->child->valuedouble == v) &&
             (signbit(b->child->valuedouble) == signbit(v));
    cJSON_Delete(b);
    return ok;
}

static void check_numbers(void)
{
    /* Values cJSON 1.7.15 writes with 15 digits although they need more. */
    const struct {
        double v;
        const char *text;
    } lossy[] = {
        {0.1 + 0.2, "[0.30000000000000004]"},
        {0.1 + 0.7, "[0.7999999999999999]"},
        {2.5e15 + 0.5, "[2500000000000000.5]"},
        {1.0 + 2.220446049250313e-16, "[1.0000000000000002]"},
        {-0.0, "[-0]"},
    };
    for (size_t i = 0; i < sizeof lossy / sizeof lossy[0]; i++) {
        char *text = NULL;
        CHECK(reads_back(lossy[i].v, &text), "%.17g: \"%s\" does not read back", lossy[i].v,
              text ? text : "(null)");
        CHECK(text && !strcmp(text, lossy[i].text), "%.17g: got \"%s\", want \"%s\"", lossy[i].v,
              text ? text : "(null)", lossy[i].text);
        free(text);
    }
    /* That the test can fail: cJSON's own printer loses 0.1 + 0.2. */
    cJSON *n = cJSON_CreateNumber(0.1 + 0.2);
    char *theirs = cJSON_PrintUnformatted(n);
    CHECK(theirs && strtod(theirs, NULL) != 0.1 + 0.2,
          "cJSON now prints 0.1 + 0.2 exactly (\"%s\"): docs/outputs.md says it does not",
          theirs ? theirs : "(null)");
    free(theirs);
    cJSON_Delete(n);
    /* Random bit patterns and random values of a simulation's magnitudes. */
    uint64_t state = 20261220;
    int bad = 0;
    for (int i = 0; i < 200000; i++) {
        uint64_t b = next_random(&state);
        double v;
        if (i % 2) {
            memcpy(&v, &b, sizeof v);
            if (!isfinite(v)) continue;
        } else {
            v = ((double)(b >> 11) / 9007199254740992.0 - 0.5) * pow(10.0, (double)(i % 13) - 6);
        }
        char *text = NULL;
        if (!reads_back(v, &text) && bad++ < 5) CHECK(0, "%a: \"%s\"", v, text ? text : "(null)");
        free(text);
    }
    CHECK(bad == 0, "%d random values did not read back", bad);
    /* Non-finite numbers are null, as JSON has no NaN. */
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "a", NAN);
    cJSON_AddNumberToObject(o, "b", INFINITY);
    char *t = tvsim_json_print(o, 0);
    CHECK(t && !strcmp(t, "{\"a\":null,\"b\":null}"), "non-finite: \"%s\"", t ? t : "(null)");
    free(t);
    cJSON_Delete(o);
}

int main(void)
{
    check_layout();
    check_numbers();
    return tu_finish();
}
