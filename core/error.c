/* error.c: status code names and the message helper behind gsc-error.h. */
#include <stdarg.h>
#include <stdio.h>

#include "gsc-error.h"

const char *
gsc_strerror(int rc)
{
	switch (rc) {
	case GSC_OK: return "success";
	case GSC_ENOMEM: return "out of memory";
	case GSC_EIO: return "input/output error";
	case GSC_EFORMAT: return "unrecognised or damaged data";
	case GSC_EEMPTY: return "empty shape";
	case GSC_ESMALL: return "shape too small";
	case GSC_ERANGE: return "parameter out of range";
	case GSC_EINVAL: return "invalid argument";
	case GSC_EDB: return "database error";
	case GSC_ESCHEMA: return "unknown database schema";
	case GSC_ESTALE: return "stale data";
	case GSC_EPARAM: return "parameters differ";
	case GSC_ENOTFOUND: return "not found";
	case GSC_EINTR: return "interrupted";
	}
	return "unknown error";
}

int
gsc_err_set(struct gsc_err *err, int rc, const char *fmt, ...)
{
	if (err) {
		va_list ap;
		va_start(ap, fmt);
		vsnprintf(err->msg, sizeof err->msg, fmt, ap);
		va_end(ap);
	}
	return rc;
}
