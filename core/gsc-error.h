/* gsc-error.h: status codes shared by every gsc module, and the small
 * caller-owned buffer that carries a detailed message out of a call. */
#ifndef GSC_ERROR_H
#define GSC_ERROR_H

#ifdef __cplusplus
extern "C" {
#endif

#if defined(GSC_BUILDING) && defined(__GNUC__)
#define GSC_API __attribute__((visibility("default")))
#else
#define GSC_API
#endif

/* Every call that can fail returns 0 or one of these (negative). */
enum gsc_status {
	GSC_OK = 0,
	GSC_ENOMEM = -1,   /* an allocation failed */
	GSC_EIO = -2,      /* a file could not be opened, read or written */
	GSC_EFORMAT = -3,  /* not an image / contour file, or a damaged one */
	GSC_EEMPTY = -4,   /* the mask has no foreground, or no background */
	GSC_ESMALL = -5,   /* the shape is too small to sample */
	GSC_ERANGE = -6,   /* a parameter is out of its range */
	GSC_EINVAL = -7,   /* inconsistent arguments (e.g. mismatched descriptors) */
	GSC_EDB = -8,      /* the database could not be used */
	GSC_ESCHEMA = -9,  /* foreign database, or a schema version we do not know */
	GSC_ESTALE = -10,  /* stored data no longer matches its source */
	GSC_EPARAM = -11,  /* stored parameters differ from those requested */
	GSC_ENOTFOUND = -12,
	GSC_EINTR = -13,   /* interrupted */
};

/* A detailed message, written by a failing call when the caller passes one
 * (NULL is allowed everywhere).  Owned by the caller; no global state. */
struct gsc_err {
	char msg[512];
};

/* Static, human-readable name of a status code; never NULL. */
GSC_API const char *gsc_strerror(int rc);

/* Formats a message into err (if not NULL) and returns rc, so that a failing
 * path reads `return gsc_err_set(err, GSC_EIO, "%s: cannot open", path);`. */
GSC_API int gsc_err_set(struct gsc_err *err, int rc, const char *fmt, ...)
#ifdef __GNUC__
	__attribute__((format(printf, 3, 4)))
#endif
	;

#ifdef __cplusplus
}
#endif
#endif
