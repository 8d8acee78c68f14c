/* version.c: the library's version, for programs to compare with the
 * GSC_VERSION they were compiled against. */
#include "gsc-version.h"

const char *
gsc_version(void)
{
	return GSC_VERSION;
}
