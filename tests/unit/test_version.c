/* The version: tvsim_version() is the header's TVSIM_VERSION_STRING, which is
 * MAJOR.MINOR.PATCH of the macros and the CMake project version. */
#include <stdio.h>
#include <string.h>

#include "testutil.h"

#ifndef TVSIM_PROJECT_VERSION
#error "the build passes TVSIM_PROJECT_VERSION (CMake's PROJECT_VERSION)"
#endif

int main(void)
{
    int failures = 0;
    char parts[64];
    snprintf(parts, sizeof parts, "%d.%d.%d", TVSIM_VERSION_MAJOR, TVSIM_VERSION_MINOR,
             TVSIM_VERSION_PATCH);
    if (strcmp(tvsim_version(), TVSIM_VERSION_STRING) != 0) {
        printf("FAIL tvsim_version() \"%s\" != TVSIM_VERSION_STRING \"%s\"\n", tvsim_version(),
               TVSIM_VERSION_STRING);
        failures++;
    }
    if (strcmp(TVSIM_VERSION_STRING, parts) != 0) {
        printf("FAIL TVSIM_VERSION_STRING \"%s\" != MAJOR.MINOR.PATCH \"%s\"\n",
               TVSIM_VERSION_STRING, parts);
        failures++;
    }
    if (strcmp(tvsim_version(), TVSIM_PROJECT_VERSION) != 0) {
        printf("FAIL tvsim_version() \"%s\" != CMake project version \"%s\"\n", tvsim_version(),
               TVSIM_PROJECT_VERSION);
        failures++;
    }
    printf("version %s: %s\n", tvsim_version(), failures ? "FAIL" : "ok");
    return failures ? 1 : 0;
}
