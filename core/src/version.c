/* The library's version, for callers that link against a different build than
 * the header they compiled with. */
#include "tvsim/tvsim.h"

const char *tvsim_version(void)
{
    return TVSIM_VERSION_STRING;
}
