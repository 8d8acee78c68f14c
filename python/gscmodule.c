/* gscmodule.c: the Python module gsc, bindings of libgsc and libgsc-index
 * for CPython and numpy: contours, descriptors and matching from a path or
 * an (n, 2) array, and the queries and the dissimilarity matrix of a store.
 * Every step is a library call, the same as the commands make; this file
 * only converts arguments, results and errors, and lets other Python
 * threads run (the GIL released) while the library computes. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <pythread.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "gsc.h"
#include "gsc-query.h"

/* Points of a resampled contour (gsc.contour(..., points=N)). */
#define PYGSC_MAX_RESAMPLE ((size_t)10000000)

/* ---- errors: each GSC_E* code raises one of these with the library's
 * one-line message; the instance carries the code as .code. */

static PyObject *pygsc_Error, *pygsc_FileError, *pygsc_InputError,
	*pygsc_StoreError, *pygsc_NotFoundError;

static PyObject *
pygsc_raise(int rc, const char *msg)
{
	PyObject *type;
	switch (rc) {
	case GSC_ENOMEM:
		PyErr_SetString(PyExc_MemoryError, msg && *msg ? msg : "out of memory");
		return NULL;
	case GSC_EIO:
		type = pygsc_FileError;
		break;
	case GSC_EFORMAT:
	case GSC_EEMPTY:
	case GSC_ESMALL:
	case GSC_ERANGE:
	case GSC_EINVAL:
		type = pygsc_InputError;
		break;
	case GSC_EDB:
	case GSC_ESCHEMA:
	case GSC_ESTALE:
	case GSC_EPARAM:
		type = pygsc_StoreError;
		break;
	case GSC_ENOTFOUND:
		type = pygsc_NotFoundError;
		break;
	default:
		type = pygsc_Error;
	}
	/* A message may hold a file name's bytes that are not UTF-8: decoded
	 * as the file system's names are (surrogateescape). */
	PyObject *text = PyUnicode_DecodeFSDefault(msg && *msg ? msg : gsc_strerror(rc));
	if (!text)
		return NULL;
	PyObject *exc = PyObject_CallFunctionObjArgs(type, text, NULL);
	Py_DECREF(text);
	if (!exc)
		return NULL;
	PyObject *code = PyLong_FromLong(rc);
	if (!code || PyObject_SetAttrString(exc, "code", code) < 0) {
		Py_XDECREF(code);
		Py_DECREF(exc);
		return NULL;
	}
	Py_DECREF(code);
	PyErr_SetObject(type, exc);
	Py_DECREF(exc);
	return NULL;
}

/* gsc.InputError (GSC_EINVAL) with a message of the binding's own. */
static PyObject *
pygsc_input_error(const char *fmt, ...)
{
	char msg[512];
	va_list ap;
	va_start(ap, fmt);
	PyOS_vsnprintf(msg, sizeof msg, fmt, ap);
	va_end(ap);
	return pygsc_raise(GSC_EINVAL, msg);
}

/* ---- options: keyword arguments named after the commands' options
 * (--sc-distance is sc_distance), filled from the library's defaults and
 * range-checked by the library's own checks. */

struct pygsc_opts {
	struct gsc_desc_opts desc;
	struct gsc_match_opts match;
	struct gsc_load_opts load;
	struct gsc_query_opts query; /* top, candidates, refine, exact, rerank,
				      * diffusion */
	size_t jobs;                 /* matrix: threads, 0 = all cores */
	int matrix_rerank;           /* matrix: 1 diffusion, 0 none */
	size_t resample;             /* contour: points, 0 = as traced */
	int kind_given, sc_dist_given;
};

enum pygsc_group {
	G_DESC = 1,    /* descriptor options */
	G_MATCH = 2,   /* matching options */
	G_LOAD = 4,    /* how a path is read */
	G_QUERY = 8,   /* a query's counts and re-ranking */
	G_MATRIX = 16, /* the matrix's threads and re-ranking */
	G_DIFF = 32,   /* the diffusion's parameters */
	G_CONTOUR = 64 /* contour(): the resampling */
};

enum pygsc_opt {
	O_DESCRIPTOR, O_PRESET, O_POINTS, O_W, O_SIGNAL, O_UNIT, O_CLIP,
	O_THRESHOLD, O_CPRIME, O_TAU, O_CLIP_POS, O_BINS, O_NBINS, O_FORM,
	O_SC_DISTANCE, O_SC_NODES, O_THICKNESS, O_POOLING,
	O_MATCHING, O_ANCHORS, O_C1, O_C2, O_PENALTY, O_SYMMETRIC, O_MIRROR,
	O_COST, O_SC_WEIGHT, O_THICK_WEIGHT, O_SPECTRUM_WEIGHT, O_OCCLUSION,
	O_INVERT, O_MAX_PIXELS,
	O_TOP, O_CANDIDATES, O_REFINE, O_EXACT, O_RERANK, O_MRERANK,
	O_RERANK_K, O_RERANK_SCALE, O_RERANK_ITER, O_JOBS, O_RESAMPLE,
};

static const struct pygsc_optdef {
	const char *name;
	enum pygsc_opt id;
	unsigned groups;
} pygsc_optdefs[] = {
	{"descriptor", O_DESCRIPTOR, G_DESC},
	{"preset", O_PRESET, G_DESC},
	{"points", O_POINTS, G_DESC},
	{"w", O_W, G_DESC},
	{"signal", O_SIGNAL, G_DESC},
	{"unit", O_UNIT, G_DESC},
	{"clip", O_CLIP, G_DESC},
	{"threshold", O_THRESHOLD, G_DESC},
	{"cprime", O_CPRIME, G_DESC},
	{"tau", O_TAU, G_DESC},
	{"clip_pos", O_CLIP_POS, G_DESC},
	{"bins", O_BINS, G_DESC},
	{"nbins", O_NBINS, G_DESC},
	{"form", O_FORM, G_DESC},
	{"sc_distance", O_SC_DISTANCE, G_DESC},
	{"sc_nodes", O_SC_NODES, G_DESC},
	{"thickness", O_THICKNESS, G_DESC},
	{"pooling", O_POOLING, G_DESC},
	{"matching", O_MATCHING, G_MATCH},
	{"anchors", O_ANCHORS, G_MATCH},
	{"c1", O_C1, G_MATCH},
	{"c2", O_C2, G_MATCH},
	{"penalty", O_PENALTY, G_MATCH},
	{"symmetric", O_SYMMETRIC, G_MATCH},
	{"mirror", O_MIRROR, G_MATCH},
	{"cost", O_COST, G_MATCH},
	{"sc_weight", O_SC_WEIGHT, G_MATCH},
	{"thickness_weight", O_THICK_WEIGHT, G_MATCH},
	{"spectrum_weight", O_SPECTRUM_WEIGHT, G_MATCH},
	{"occlusion", O_OCCLUSION, G_MATCH},
	{"invert", O_INVERT, G_LOAD},
	{"max_pixels", O_MAX_PIXELS, G_LOAD},
	{"top", O_TOP, G_QUERY},
	{"candidates", O_CANDIDATES, G_QUERY},
	{"refine", O_REFINE, G_QUERY},
	{"exact", O_EXACT, G_QUERY},
	{"rerank", O_RERANK, G_QUERY},
	{"rerank", O_MRERANK, G_MATRIX},
	{"rerank_k", O_RERANK_K, G_DIFF},
	{"rerank_scale", O_RERANK_SCALE, G_DIFF},
	{"rerank_iter", O_RERANK_ITER, G_DIFF},
	{"jobs", O_JOBS, G_MATRIX},
	{"points", O_RESAMPLE, G_CONTOUR},
};

/* The names of the enumerated options, indexed by the enum's value. */
static const char *const pygsc_kinds[] = {"gsc", "sc", "cmap", "gsc+sc", NULL};
static const char *const pygsc_threshs[] = {"off", "hard", "hyst", NULL};
static const char *const pygsc_binss[] = {"repeat", "exp", NULL};
static const char *const pygsc_forms[] = {"ring", "two-sided", NULL};
static const char *const pygsc_scdists[] = {"euclid", "inner", "both", NULL};
/* Indexed by enum gsc_pooling. */
static const char *const pygsc_poolings[] = {"quantiles", "spectral", NULL};
static const char *const pygsc_matchings[] = {"best", "anchor", "hungarian", "dp", NULL};
static const char *const pygsc_costs[] = {"dissim", "desc", NULL};
static const char *const pygsc_presets[] = {"default", "paper", NULL};
static const char *const pygsc_reranks[] = {"none", "diffusion", "auto", NULL};
static const char *const pygsc_mreranks[] = {"none", "diffusion", NULL};

/* One of names (the index into it), or -1 with ValueError "NAME 'V':
 * expected a, b or c". */
static int
pygsc_choice(PyObject *v, const char *opt, const char *const *names)
{
	if (!PyUnicode_Check(v)) {
		PyErr_Format(PyExc_TypeError, "%s: expected a str, got %.100s", opt,
			     Py_TYPE(v)->tp_name);
		return -1;
	}
	const char *s = PyUnicode_AsUTF8(v);
	if (!s)
		return -1;
	size_t n = 0;
	for (; names[n]; n++)
		if (!strcmp(s, names[n]))
			return (int)n;
	char want[160] = "";
	for (size_t i = 0; i < n; i++) {
		size_t l = strlen(want);
		snprintf(want + l, sizeof want - l, "%s%s", i == 0 ? "" : i + 1 == n ? " or " : ", ",
			 names[i]);
	}
	PyErr_Format(PyExc_ValueError, "%s %R: expected %s", opt, v, want);
	return -1;
}

/* An integer in lo..hi: an int or anything with __index__
 * (numpy's integers), bool refused. */
static int
pygsc_count(PyObject *v, const char *opt, size_t lo, size_t hi, size_t *out)
{
	PyObject *i = PyBool_Check(v) ? NULL : PyNumber_Index(v);
	if (!i) {
		PyErr_Clear();
		PyErr_Format(PyExc_TypeError, "%s: expected an int, got %.100s", opt,
			     Py_TYPE(v)->tp_name);
		return -1;
	}
	size_t x = PyLong_AsSize_t(i);
	int bad = x == (size_t)-1 && PyErr_Occurred(); /* negative or too large */
	if (bad)
		PyErr_Clear();
	if (bad || x < lo || x > hi) {
		PyObject *zero = PyLong_FromLong(0);
		int neg = zero ? PyObject_RichCompareBool(i, zero, Py_LT) : -1;
		Py_XDECREF(zero);
		if (neg > 0)
			PyErr_Format(PyExc_ValueError, "%s = %R: expected a non-negative integer",
				     opt, i);
		else if (neg == 0 && hi != SIZE_MAX && hi != UINT_MAX)
			PyErr_Format(PyExc_ValueError, "%s = %R: expected an integer in %zu..%zu",
				     opt, i, lo, hi);
		else if (neg == 0)
			PyErr_Format(PyExc_ValueError, "%s = %R: out of range", opt, i);
		Py_DECREF(i);
		return -1;
	}
	Py_DECREF(i);
	*out = x;
	return 0;
}

/* A real number (the library's checks give the ranges, NaN included). */
static int
pygsc_number(PyObject *v, const char *opt, double *out)
{
	if (PyBool_Check(v) || !PyNumber_Check(v) || PyComplex_Check(v)) {
		PyErr_Format(PyExc_TypeError, "%s: expected a number, got %.100s", opt,
			     Py_TYPE(v)->tp_name);
		return -1;
	}
	double x = PyFloat_AsDouble(v);
	if (x == -1.0 && PyErr_Occurred())
		return -1;
	*out = x;
	return 0;
}

static int
pygsc_flag(PyObject *v, int *out)
{
	int t = PyObject_IsTrue(v);
	if (t < 0)
		return -1;
	*out = t;
	return 0;
}

/* C': "max", "pNN" (a percentile) or a number (a constant). */
static int
pygsc_cprime(PyObject *v, struct gsc_desc_opts *d)
{
	if (PyUnicode_Check(v)) {
		const char *s = PyUnicode_AsUTF8(v);
		if (!s)
			return -1;
		if (!strcmp(s, "max")) {
			d->cprime = GSC_CPRIME_MAX;
			return 0;
		}
		if (s[0] == 'p' && s[1]) {
			char *end;
			double x = PyOS_string_to_double(s + 1, &end, NULL);
			if (!(x == -1.0 && PyErr_Occurred()) && !*end) {
				d->cprime = GSC_CPRIME_PCTL;
				d->cprime_value = x;
				return 0;
			}
			PyErr_Clear();
		}
		PyErr_Format(PyExc_ValueError,
			     "cprime %R: expected 'max', 'pNN' (a percentile) or a number", v);
		return -1;
	}
	double x;
	if (pygsc_number(v, "cprime", &x))
		return -1;
	d->cprime = GSC_CPRIME_CONST;
	d->cprime_value = x;
	return 0;
}

/* One option's value into o. */
static int
pygsc_set(struct pygsc_opts *o, enum pygsc_opt id, const char *name, PyObject *v)
{
	struct gsc_desc_opts *d = &o->desc;
	struct gsc_match_opts *m = &o->match;
	struct gsc_query_opts *q = &o->query;
	size_t z;
	int k;
	switch (id) {
	case O_PRESET:
		return 0; /* applied first, by pygsc_parse */
	case O_DESCRIPTOR:
		if ((k = pygsc_choice(v, name, pygsc_kinds)) < 0)
			return -1;
		d->kind = (enum gsc_desc_kind)k;
		o->kind_given = 1;
		return 0;
	case O_POINTS:
		return pygsc_count(v, name, 0, SIZE_MAX, &d->n_points);
	case O_W:
		if (pygsc_count(v, name, 0, UINT_MAX, &z))
			return -1;
		d->w = (unsigned)z;
		return 0;
	case O_SIGNAL:
		return pygsc_count(v, name, 0, SIZE_MAX, &d->n_signal);
	case O_UNIT:
		return pygsc_number(v, name, &d->unit);
	case O_CLIP:
		return pygsc_number(v, name, &d->clip);
	case O_THRESHOLD:
		if ((k = pygsc_choice(v, name, pygsc_threshs)) < 0)
			return -1;
		d->thresh = (enum gsc_thresh)k;
		return 0;
	case O_CPRIME:
		return pygsc_cprime(v, d);
	case O_TAU:
		return pygsc_number(v, name, &d->tau_factor);
	case O_CLIP_POS:
		return pygsc_flag(v, &d->clip_pos);
	case O_BINS:
		if ((k = pygsc_choice(v, name, pygsc_binss)) < 0)
			return -1;
		d->bins = (enum gsc_bins)k;
		return 0;
	case O_NBINS:
		return pygsc_count(v, name, 0, SIZE_MAX, &d->n_bins);
	case O_FORM:
		if ((k = pygsc_choice(v, name, pygsc_forms)) < 0)
			return -1;
		d->form = (enum gsc_form)k;
		return 0;
	case O_SC_DISTANCE:
		if ((k = pygsc_choice(v, name, pygsc_scdists)) < 0)
			return -1;
		d->sc_dist = (enum gsc_sc_dist)k;
		o->sc_dist_given = 1;
		return 0;
	case O_SC_NODES:
		return pygsc_count(v, name, 0, SIZE_MAX, &d->inner_nodes);
	case O_THICKNESS:
		return pygsc_flag(v, &d->thickness);
	case O_POOLING:
		if ((k = pygsc_choice(v, name, pygsc_poolings)) < 0)
			return -1;
		d->pooling = (enum gsc_pooling)k;
		return 0;
	case O_MATCHING:
		if ((k = pygsc_choice(v, name, pygsc_matchings)) < 0)
			return -1;
		m->matching = (enum gsc_matching)k;
		return 0;
	case O_ANCHORS:
		if (pygsc_count(v, name, 0, UINT_MAX, &z))
			return -1;
		m->anchors = (unsigned)z;
		return 0;
	case O_C1:
		return pygsc_number(v, name, &m->c1);
	case O_C2:
		return pygsc_number(v, name, &m->c2);
	case O_PENALTY:
		return pygsc_number(v, name, &m->penalty);
	case O_SYMMETRIC:
		return pygsc_flag(v, &m->symmetric);
	case O_MIRROR:
		return pygsc_flag(v, &m->mirror);
	case O_COST:
		if ((k = pygsc_choice(v, name, pygsc_costs)) < 0)
			return -1;
		m->cost = (enum gsc_cost)k;
		return 0;
	case O_SC_WEIGHT:
		return pygsc_number(v, name, &m->sc_weight);
	case O_THICK_WEIGHT:
		return pygsc_number(v, name, &m->thick_weight);
	case O_SPECTRUM_WEIGHT:
		return pygsc_number(v, name, &m->spectrum_weight);
	case O_OCCLUSION:
		return pygsc_number(v, name, &m->occlusion);
	case O_INVERT:
		return pygsc_flag(v, &o->load.invert);
	case O_MAX_PIXELS:
		return pygsc_count(v, name, 1, GSC_MAX_SIDE * GSC_MAX_SIDE, &o->load.max_pixels);
	case O_TOP:
	case O_CANDIDATES: {
		size_t hi = id == O_TOP ? GSC_QUERY_MAX_TOP : GSC_QUERY_MAX_CANDIDATES;
		if (pygsc_count(v, name, 1, hi, &z))
			return -1;
		*(id == O_TOP ? &q->top : &q->candidates) = z;
		return 0;
	}
	case O_REFINE:
		return pygsc_count(v, name, 0, GSC_QUERY_MAX_CANDIDATES, &q->refine);
	case O_EXACT:
		return pygsc_flag(v, &q->exact);
	case O_RERANK:
		if ((k = pygsc_choice(v, name, pygsc_reranks)) < 0)
			return -1;
		q->rerank = k == 0 ? GSC_RERANK_NONE : k == 1 ? GSC_RERANK_DIFFUSION
							      : GSC_RERANK_AUTO;
		return 0;
	case O_MRERANK:
		if ((k = pygsc_choice(v, name, pygsc_mreranks)) < 0)
			return -1;
		o->matrix_rerank = k;
		return 0;
	case O_RERANK_K:
		/* gsc-index's --rerank-k range: k = 1 keeps no neighbour but
		 * itself, which gsc_diffusion_opts_check lets through. */
		return pygsc_count(v, name, 2, GSC_DIFFUSION_MAX_K, &q->diffusion.k);
	case O_RERANK_SCALE:
		return pygsc_count(v, name, 0, SIZE_MAX, &q->diffusion.k_scale);
	case O_RERANK_ITER:
		return pygsc_count(v, name, 0, SIZE_MAX, &q->diffusion.iterations);
	case O_JOBS:
		return pygsc_count(v, name, 0, 256, &o->jobs);
	case O_RESAMPLE:
		if (pygsc_count(v, name, 0, PYGSC_MAX_RESAMPLE, &o->resample))
			return -1;
		if (o->resample && o->resample < 3) {
			PyErr_Format(PyExc_ValueError,
				     "points = %zu: expected 0 (as traced) or an integer in 3..%zu",
				     o->resample, PYGSC_MAX_RESAMPLE);
			return -1;
		}
		return 0;
	}
	return 0;
}

/* Fills o with the library's defaults, then applies the keyword arguments
 * kw of function fn that belong to groups (the paper preset first, as
 * gsc-match applies --preset), then the library's checks.  0, or -1 with
 * TypeError for a keyword fn does not take, ValueError / gsc.InputError
 * for a value. */
static int
pygsc_parse(const char *fn, PyObject *kw, unsigned groups, struct pygsc_opts *o)
{
	memset(o, 0, sizeof *o);
	gsc_desc_opts_init(&o->desc);
	gsc_match_opts_init(&o->match);
	gsc_load_opts_init(&o->load);
	gsc_query_opts_init(&o->query);
	o->matrix_rerank = 1; /* gsc-index matrix re-ranks unless --rerank none */
	if (!kw)
		goto check;
	PyObject *preset = PyDict_GetItemString(kw, "preset");
	if (preset && (groups & G_DESC)) {
		int k = pygsc_choice(preset, "preset", pygsc_presets);
		if (k < 0)
			return -1;
		if (k == 1) {
			gsc_desc_opts_paper(&o->desc);
			gsc_match_opts_paper(&o->match);
		}
	}
	PyObject *key, *val;
	Py_ssize_t pos = 0;
	while (PyDict_Next(kw, &pos, &key, &val)) {
		const char *name = PyUnicode_Check(key) ? PyUnicode_AsUTF8(key) : NULL;
		if (!name) {
			if (!PyErr_Occurred())
				PyErr_SetString(PyExc_TypeError, "keywords must be strings");
			return -1;
		}
		const struct pygsc_optdef *def = NULL;
		for (size_t i = 0; i < sizeof pygsc_optdefs / sizeof pygsc_optdefs[0]; i++)
			if ((pygsc_optdefs[i].groups & groups) && !strcmp(pygsc_optdefs[i].name, name)) {
				def = &pygsc_optdefs[i];
				break;
			}
		if (!def) {
			int desc_opt = 0;
			for (size_t i = 0; i < sizeof pygsc_optdefs / sizeof pygsc_optdefs[0]; i++)
				if ((pygsc_optdefs[i].groups & G_DESC) &&
				    !strcmp(pygsc_optdefs[i].name, name))
					desc_opt = 1;
			PyErr_Format(PyExc_TypeError, "%s() got an unexpected keyword argument '%s'%s",
				     fn, name,
				     desc_opt && (groups & G_QUERY)
					     ? " (descriptor options come from the store)"
					     : "");
			return -1;
		}
		if (pygsc_set(o, def->id, name, val))
			return -1;
	}
	/* The shape context baseline is Belongie's unless asked (as
	 * gsc-match --descriptor sc). */
	if (o->kind_given && !o->sc_dist_given)
		o->desc.sc_dist = o->desc.kind == GSC_DESC_SC ? GSC_SC_EUCLID : GSC_SC_BOTH;
check:;
	struct gsc_err err;
	int rc;
	if ((groups & G_DESC) && (rc = gsc_desc_opts_check(&o->desc, &err)))
		return pygsc_raise(rc, err.msg), -1;
	if ((groups & (G_MATCH)) && (rc = gsc_match_opts_check(&o->match, &err)))
		return pygsc_raise(rc, err.msg), -1;
	if ((groups & G_DIFF) && (rc = gsc_diffusion_opts_check(&o->query.diffusion, &err)))
		return pygsc_raise(rc, err.msg), -1;
	return 0;
}

/* ---- shapes: a path (str, bytes or os.PathLike), read by the library
 * without the GIL, or an (n, 2) array of points, converted with it. */

struct pygsc_shape {
	PyObject *path;         /* bytes, or NULL */
	struct gsc_contour *c;  /* from an array, or NULL */
	const char *what;       /* for messages: the path, or "array" */
};

static void
pygsc_shape_clear(struct pygsc_shape *s)
{
	Py_CLEAR(s->path);
	gsc_contour_free(s->c);
	s->c = NULL;
}

/* An (n, 2) array of finite points within +-GSC_COORD_MAX (the text
 * contours' bound, which the descriptors assume), n >= 3, as a contour;
 * (n, 1, 2), OpenCV's layout, too. */
static int
pygsc_array_contour(PyObject *obj, const char *what, struct gsc_contour **out)
{
	*out = NULL;
	PyArrayObject *a = (PyArrayObject *)PyArray_FROMANY(obj, NPY_DOUBLE, 0, 0,
							    NPY_ARRAY_IN_ARRAY |
							    NPY_ARRAY_C_CONTIGUOUS);
	if (!a) {
		if (PyErr_ExceptionMatches(PyExc_TypeError)) {
			PyErr_Clear();
			PyErr_Format(PyExc_TypeError,
				     "%s: expected a path (str or os.PathLike) or an (n, 2) array of "
				     "points, got %.100s", what, Py_TYPE(obj)->tp_name);
		}
		return -1;
	}
	int rc = -1;
	int nd = PyArray_NDIM(a);
	npy_intp *dims = PyArray_DIMS(a);
	/* OpenCV's contours (cv2.findContours) are (n, 1, 2): the same
	 * points in the same memory order. */
	int cv = nd == 3 && dims[1] == 1 && dims[2] == 2;
	if (!cv && (nd != 2 || dims[1] != 2)) {
		char shape[96] = "";
		for (int i = 0; i < nd && i < 4; i++) {
			size_t l = strlen(shape);
			snprintf(shape + l, sizeof shape - l, "%s%lld", i ? ", " : "",
				 (long long)dims[i]);
		}
		if (nd == 1)
			strcat(shape, ",");
		if (nd > 4)
			strcat(shape, ", ...");
		if (nd == 0) {
			PyErr_Format(PyExc_TypeError,
				     "%s: expected a path (str or os.PathLike) or an (n, 2) array "
				     "of points, got %.100s", what, Py_TYPE(obj)->tp_name);
			goto out;
		}
		pygsc_input_error("%s: expected an (n, 2) array of points, got shape (%s)", what,
				  shape);
		goto out;
	}
	size_t n = (size_t)dims[0];
	if (n < 3) {
		pygsc_input_error("%s: %zu point%s: a contour needs at least 3", what, n,
				  n == 1 ? "" : "s");
		goto out;
	}
	const double *v = PyArray_DATA(a);
	for (size_t i = 0; i < 2 * n; i++)
		if (!isfinite(v[i]) || fabs(v[i]) > GSC_COORD_MAX) {
			char x[40], y[40];
			PyOS_snprintf(x, sizeof x, "%.17g", v[i & ~(size_t)1]);
			PyOS_snprintf(y, sizeof y, "%.17g", v[i | 1]);
			pygsc_input_error("%s: point %zu (%s, %s) is %s", what, i / 2, x, y,
					  isfinite(v[i]) ? "outside +-1e6 (GSC_COORD_MAX)"
							 : "not finite");
			goto out;
		}
	struct gsc_contour *c = gsc_contour_new(n);
	if (!c) {
		PyErr_NoMemory();
		goto out;
	}
	for (size_t i = 0; i < n; i++) {
		c->p[i].x = v[2 * i];
		c->p[i].y = v[2 * i + 1];
	}
	*out = c;
	rc = 0;
out:
	Py_DECREF(a);
	return rc;
}

/* obj as a shape; 0, or -1 with an exception. */
static int
pygsc_shape_convert(PyObject *obj, const char *what, struct pygsc_shape *s)
{
	memset(s, 0, sizeof *s);
	if (PyUnicode_Check(obj) || PyBytes_Check(obj) ||
	    PyObject_HasAttrString(obj, "__fspath__")) {
		if (!PyUnicode_FSConverter(obj, &s->path))
			return -1;
		s->what = PyBytes_AS_STRING(s->path);
		return 0;
	}
	s->what = what;
	return pygsc_array_contour(obj, what, &s->c);
}

/* The contour of s: read from its path (*owned = 1: free it) or its
 * array's.  Needs no GIL. */
static int
pygsc_shape_contour(const struct pygsc_shape *s, const struct gsc_load_opts *lo,
		    struct gsc_contour **out, int *owned, struct gsc_err *err)
{
	if (s->c) {
		*out = s->c;
		*owned = 0;
		return 0;
	}
	*owned = 1;
	return gsc_contour_load(s->what, lo, out, err);
}

/* The descriptor of s with o; the message names the shape, as gsc-match's
 * do.  Needs no GIL. */
static int
pygsc_shape_desc(const struct pygsc_shape *s, const struct gsc_load_opts *lo,
		 const struct gsc_desc_opts *o, struct gsc_desc **out,
		 struct gsc_err *err)
{
	struct gsc_contour *c;
	struct gsc_err e2;
	int owned, rc;
	*out = NULL;
	if ((rc = pygsc_shape_contour(s, lo, &c, &owned, err)))
		return rc;
	if ((rc = gsc_desc_compute(c, o, out, &e2)))
		gsc_err_set(err, rc, "%s: %s", s->what, e2.msg);
	if (owned)
		gsc_contour_free(c);
	return rc;
}

/* An n x 2 float64 array of the points p. */
static PyObject *
pygsc_points_array(const struct gsc_point *p, size_t n)
{
	npy_intp dims[2] = {(npy_intp)n, 2};
	PyObject *a = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
	if (!a)
		return NULL;
	double *v = PyArray_DATA((PyArrayObject *)a);
	for (size_t i = 0; i < n; i++) {
		v[2 * i] = p[i].x;
		v[2 * i + 1] = p[i].y;
	}
	return a;
}

/* ---- contour, descriptor, match */

PyDoc_STRVAR(pygsc_contour_doc,
"contour(shape, /, *, points=0, invert=False, max_pixels=67108864)\n--\n\n"
"The closed contour of shape as an (n, 2) float64 array of x, y (image\n"
"pixel coordinates: x right, y down, pixel centres at integers).\n\n"
"shape: a path (str, bytes or os.PathLike) to an image (PNG, JPEG, TIFF,\n"
"WebP, BMP, GIF, PGM, PBM) of a silhouette, traced as gsc-match traces\n"
"it (the outer boundary of the largest 8-connected component,\n"
"counter-clockwise on screen), or to a text\n"
"contour (.txt, .xy); or an (n, 2) array of points (n >= 3, finite, within\n"
"+-1e6; OpenCV's (n, 1, 2) contours too), returned as an (n, 2) float64\n"
"copy.\n"
"points: resample to this many points equally spaced by arc length\n"
"(0: as traced or given).\n"
"invert: swap shape and background in images; max_pixels: refuse larger\n"
"images.");

static PyObject *
pygsc_contour(PyObject *self, PyObject *args, PyObject *kw)
{
	(void)self;
	PyObject *obj;
	struct pygsc_opts o;
	struct pygsc_shape s;
	if (!PyArg_ParseTuple(args, "O:contour", &obj) ||
	    pygsc_parse("contour", kw, G_LOAD | G_CONTOUR, &o) ||
	    pygsc_shape_convert(obj, "array", &s))
		return NULL;
	struct gsc_contour *c = NULL, *r = NULL;
	struct gsc_err err = {""};
	int owned = 0, rc;
	Py_BEGIN_ALLOW_THREADS
	rc = pygsc_shape_contour(&s, &o.load, &c, &owned, &err);
	if (!rc && o.resample) {
		struct gsc_err e2;
		if ((rc = gsc_contour_resample(c, o.resample, &r, &e2)))
			gsc_err_set(&err, rc, "%s: %s", s.what, e2.msg);
	}
	Py_END_ALLOW_THREADS
	PyObject *res = NULL;
	if (rc)
		pygsc_raise(rc, err.msg);
	else
		res = r ? pygsc_points_array(r->p, r->n) : pygsc_points_array(c->p, c->n);
	gsc_contour_free(r);
	if (owned)
		gsc_contour_free(c);
	pygsc_shape_clear(&s);
	return res;
}

PyDoc_STRVAR(pygsc_descriptor_doc,
"descriptor(shape, /, *, descriptor='gsc+sc', preset='default', points=100,\n"
"           w=3, signal=100, unit=0.3, clip=20, threshold='hard', cprime=1,\n"
"           tau=0.25, clip_pos=True, bins='exp', nbins=8, form='two-sided',\n"
"           sc_distance='both', sc_nodes=64, thickness=True, invert=False,\n"
"           max_pixels=67108864)\n--\n\n"
"The descriptor of every sampled point of shape (a path or an (n, 2)\n"
"array, as contour() takes) as a (points, dim) float32 array: the\n"
"geodesic shape context and, for gsc+sc, the shape contexts after it.\n"
"The options are gsc-match's (--sc-distance is sc_distance); an option\n"
"not given takes the library's default (gsc.defaults() lists them).\n"
"descriptor: 'gsc', 'sc', 'cmap' or 'gsc+sc'; preset 'paper': the method\n"
"exactly as printed; threshold: 'off', 'hard' (Eq. 1) or 'hyst' (Eq. 2);\n"
"cprime: 'max', 'pNN' (a percentile) or a number; bins: 'exp' or\n"
"'repeat'; form: 'ring' or 'two-sided'; sc_distance: 'euclid', 'inner' or\n"
"'both' ('euclid' for descriptor='sc' unless given); thickness: gsc+sc's\n"
"two local-thickness channels after the geodesic part.");

static PyObject *
pygsc_descriptor(PyObject *self, PyObject *args, PyObject *kw)
{
	(void)self;
	PyObject *obj;
	struct pygsc_opts o;
	struct pygsc_shape s;
	if (!PyArg_ParseTuple(args, "O:descriptor", &obj) ||
	    pygsc_parse("descriptor", kw, G_DESC | G_LOAD, &o) ||
	    pygsc_shape_convert(obj, "array", &s))
		return NULL;
	struct gsc_desc *d = NULL;
	struct gsc_err err = {""};
	int rc;
	Py_BEGIN_ALLOW_THREADS
	rc = pygsc_shape_desc(&s, &o.load, &o.desc, &d, &err);
	Py_END_ALLOW_THREADS
	PyObject *res = NULL;
	if (rc) {
		pygsc_raise(rc, err.msg);
	} else {
		npy_intp dims[2] = {(npy_intp)d->n, (npy_intp)d->dim};
		res = PyArray_SimpleNew(2, dims, NPY_FLOAT32);
		if (res)
			memcpy(PyArray_DATA((PyArrayObject *)res), d->v,
			       d->n * d->dim * sizeof *d->v);
	}
	gsc_desc_free(d);
	pygsc_shape_clear(&s);
	return res;
}

/* The result of match(), a named tuple: (cost, pairs, unmatched), and the
 * rest by name. */
static PyTypeObject *pygsc_MatchType;
static PyStructSequence_Field pygsc_match_fields[] = {
	{"cost", "the shape dissimilarity (gsc-match's cost)"},
	{"pairs", "(m, 2) int64: [i, j] = point i of a's samples matched to point j "
		  "of b's (every point of a that has a partner)"},
	{"unmatched", "points of a the order-preserving matcher found occluded (they "
		      "are paired by interpolation between their neighbours' partners)"},
	{"coords", "(m, 4) float64: [xa, ya, xb, yb] of each pair, gsc-match --json's "
		   "\"pairs\""},
	{"points_a", "(na, 2) float64: the sampled points of a"},
	{"points_b", "(nb, 2) float64: the sampled points of b"},
	{"mirrored", "whether b's mirror image matched better (mirror=True)"},
	{"descriptor", "the descriptor kind matched on"},
	{NULL, NULL},
};
static PyStructSequence_Desc pygsc_match_desc = {
	"gsc.Match",
	"The correspondence of gsc.match(a, b) and its cost: cost, pairs and\n"
	"unmatched as a tuple; coords, points_a, points_b, mirrored and\n"
	"descriptor by name.",
	pygsc_match_fields,
	3,
};

PyDoc_STRVAR(pygsc_match_doc,
"match(a, b, /, *, matching='dp', anchors=2, c1=4, c2=4, penalty=1,\n"
"      symmetric=False, mirror=False, cost='desc', sc_weight=1,\n"
"      thickness_weight=0.25, occlusion=0.4, **descriptor_options)\n--\n\n"
"Matches every sampled point of shape a to a point of shape b and returns\n"
"a gsc.Match: cost (the shape dissimilarity, gsc-match's number), pairs\n"
"((m, 2) indices into points_a and points_b), unmatched, and by name\n"
"coords ((m, 4): xa, ya, xb, yb, gsc-match --json's pairs), points_a,\n"
"points_b, mirrored, descriptor.  a, b: paths or (n, 2) arrays, as\n"
"contour() takes; the descriptor options are descriptor()'s, the matching\n"
"options gsc-match's (matching: 'best', 'anchor', 'hungarian' or 'dp';\n"
"cost: 'dissim' or 'desc').  gsc.defaults() lists every default.\n\n"
"cv2.createShapeContextDistanceExtractor().computeDistance(c1, c2) is\n"
"gsc.match(c1, c2).cost.");

static PyObject *
pygsc_match(PyObject *self, PyObject *args, PyObject *kw)
{
	(void)self;
	PyObject *oa, *ob;
	struct pygsc_opts o;
	struct pygsc_shape sa, sb;
	if (!PyArg_ParseTuple(args, "OO:match", &oa, &ob) ||
	    pygsc_parse("match", kw, G_DESC | G_MATCH | G_LOAD, &o) ||
	    pygsc_shape_convert(oa, "a", &sa))
		return NULL;
	if (pygsc_shape_convert(ob, "b", &sb)) {
		pygsc_shape_clear(&sa);
		return NULL;
	}
	struct gsc_desc *da = NULL, *db = NULL;
	struct gsc_match_ws *ws = NULL;
	struct gsc_match_info info;
	struct gsc_err err = {""};
	uint32_t *to = NULL;
	double cost = 0;
	int rc;
	Py_BEGIN_ALLOW_THREADS
	if (!(rc = pygsc_shape_desc(&sa, &o.load, &o.desc, &da, &err)) &&
	    !(rc = pygsc_shape_desc(&sb, &o.load, &o.desc, &db, &err))) {
		ws = gsc_match_ws_new();
		to = malloc(da->n * sizeof *to);
		if (!ws || !to)
			rc = gsc_err_set(&err, GSC_ENOMEM, "out of memory");
		else
			rc = gsc_match(ws, da, db, &o.match, &cost, to, &info, &err);
	}
	Py_END_ALLOW_THREADS
	PyObject *res = NULL, *pairs = NULL, *coords = NULL, *pa = NULL, *pb = NULL;
	if (rc) {
		pygsc_raise(rc, err.msg);
		goto out;
	}
	/* Points without a partner (the Hungarian's, when a has more points
	 * than b) have no pair, as in gsc-match --json. */
	npy_intp m = 0;
	for (size_t i = 0; i < da->n; i++)
		m += to[i] != GSC_MATCH_NONE;
	npy_intp pd[2] = {m, 2}, cd[2] = {m, 4};
	if (!(pairs = PyArray_SimpleNew(2, pd, NPY_INT64)) ||
	    !(coords = PyArray_SimpleNew(2, cd, NPY_DOUBLE)) ||
	    !(pa = pygsc_points_array(da->p, da->n)) || !(pb = pygsc_points_array(db->p, db->n)))
		goto out;
	int64_t *pv = PyArray_DATA((PyArrayObject *)pairs);
	double *cv = PyArray_DATA((PyArrayObject *)coords);
	for (size_t i = 0, k = 0; i < da->n; i++) {
		if (to[i] == GSC_MATCH_NONE)
			continue;
		pv[2 * k] = (int64_t)i;
		pv[2 * k + 1] = (int64_t)to[i];
		cv[4 * k] = da->p[i].x;
		cv[4 * k + 1] = da->p[i].y;
		cv[4 * k + 2] = db->p[to[i]].x;
		cv[4 * k + 3] = db->p[to[i]].y;
		k++;
	}
	if (!(res = PyStructSequence_New(pygsc_MatchType)))
		goto out;
	PyObject *items[8] = {
		PyFloat_FromDouble(cost), pairs, PyLong_FromSize_t(info.unmatched), coords, pa,
		pb, PyBool_FromLong(info.mirrored), PyUnicode_FromString(pygsc_kinds[da->kind]),
	};
	pairs = coords = pa = pb = NULL; /* stolen below */
	for (int i = 0; i < 8; i++) {
		if (!items[i]) {
			for (int j = i; j < 8; j++)
				Py_XDECREF(items[j]);
			Py_CLEAR(res);
			goto out;
		}
		PyStructSequence_SetItem(res, i, items[i]);
	}
out:
	Py_XDECREF(pairs);
	Py_XDECREF(coords);
	Py_XDECREF(pa);
	Py_XDECREF(pb);
	free(to);
	gsc_match_ws_free(ws);
	gsc_desc_free(da);
	gsc_desc_free(db);
	pygsc_shape_clear(&sa);
	pygsc_shape_clear(&sb);
	return res;
}

/* ---- defaults */

static int
pygsc_dict_set(PyObject *d, const char *k, PyObject *v)
{
	if (!v)
		return -1;
	int r = PyDict_SetItemString(d, k, v);
	Py_DECREF(v);
	return r;
}

PyDoc_STRVAR(pygsc_defaults_doc,
"defaults()\n--\n\n"
"Every option's default as a dict, read from the library (its _init\n"
"functions): descriptor, matching, input, query and re-ranking options.");

static PyObject *
pygsc_defaults(PyObject *self, PyObject *unused)
{
	(void)self;
	(void)unused;
	struct pygsc_opts o;
	if (pygsc_parse("defaults", NULL, 0, &o))
		return NULL;
	const struct gsc_desc_opts *d = &o.desc;
	const struct gsc_match_opts *m = &o.match;
	const struct gsc_query_opts *q = &o.query;
	PyObject *r = PyDict_New(), *cp;
	if (!r)
		return NULL;
	if (d->cprime == GSC_CPRIME_MAX)
		cp = PyUnicode_FromString("max");
	else if (d->cprime == GSC_CPRIME_PCTL) {
		char *t = PyOS_double_to_string(d->cprime_value, 'r', 0, 0, NULL);
		cp = t ? PyUnicode_FromFormat("p%s", t) : NULL;
		PyMem_Free(t);
	}
	else
		cp = PyFloat_FromDouble(d->cprime_value);
	if (pygsc_dict_set(r, "descriptor", PyUnicode_FromString(pygsc_kinds[d->kind])) ||
	    pygsc_dict_set(r, "preset", PyUnicode_FromString("default")) ||
	    pygsc_dict_set(r, "points", PyLong_FromSize_t(d->n_points)) ||
	    pygsc_dict_set(r, "w", PyLong_FromUnsignedLong(d->w)) ||
	    pygsc_dict_set(r, "signal", PyLong_FromSize_t(d->n_signal)) ||
	    pygsc_dict_set(r, "unit", PyFloat_FromDouble(d->unit)) ||
	    pygsc_dict_set(r, "clip", PyFloat_FromDouble(d->clip)) ||
	    pygsc_dict_set(r, "threshold", PyUnicode_FromString(pygsc_threshs[d->thresh])) ||
	    pygsc_dict_set(r, "cprime", cp) ||
	    pygsc_dict_set(r, "tau", PyFloat_FromDouble(d->tau_factor)) ||
	    pygsc_dict_set(r, "clip_pos", PyBool_FromLong(d->clip_pos)) ||
	    pygsc_dict_set(r, "bins", PyUnicode_FromString(pygsc_binss[d->bins])) ||
	    pygsc_dict_set(r, "nbins", PyLong_FromSize_t(d->n_bins)) ||
	    pygsc_dict_set(r, "form", PyUnicode_FromString(pygsc_forms[d->form])) ||
	    pygsc_dict_set(r, "sc_distance", PyUnicode_FromString(pygsc_scdists[d->sc_dist])) ||
	    pygsc_dict_set(r, "sc_nodes", PyLong_FromSize_t(d->inner_nodes)) ||
	    pygsc_dict_set(r, "thickness", PyBool_FromLong(d->thickness)) ||
	    pygsc_dict_set(r, "pooling", PyUnicode_FromString(pygsc_poolings[d->pooling])) ||
	    pygsc_dict_set(r, "matching", PyUnicode_FromString(pygsc_matchings[m->matching])) ||
	    pygsc_dict_set(r, "anchors", PyLong_FromUnsignedLong(m->anchors)) ||
	    pygsc_dict_set(r, "c1", PyFloat_FromDouble(m->c1)) ||
	    pygsc_dict_set(r, "c2", PyFloat_FromDouble(m->c2)) ||
	    pygsc_dict_set(r, "penalty", PyFloat_FromDouble(m->penalty)) ||
	    pygsc_dict_set(r, "symmetric", PyBool_FromLong(m->symmetric)) ||
	    pygsc_dict_set(r, "mirror", PyBool_FromLong(m->mirror)) ||
	    pygsc_dict_set(r, "cost", PyUnicode_FromString(pygsc_costs[m->cost])) ||
	    pygsc_dict_set(r, "sc_weight", PyFloat_FromDouble(m->sc_weight)) ||
	    pygsc_dict_set(r, "thickness_weight", PyFloat_FromDouble(m->thick_weight)) ||
	    pygsc_dict_set(r, "spectrum_weight", PyFloat_FromDouble(m->spectrum_weight)) ||
	    pygsc_dict_set(r, "occlusion", PyFloat_FromDouble(m->occlusion)) ||
	    pygsc_dict_set(r, "invert", PyBool_FromLong(o.load.invert)) ||
	    pygsc_dict_set(r, "max_pixels", PyLong_FromSize_t(o.load.max_pixels)) ||
	    pygsc_dict_set(r, "top", PyLong_FromSize_t(q->top)) ||
	    pygsc_dict_set(r, "candidates", PyLong_FromSize_t(q->candidates)) ||
	    pygsc_dict_set(r, "refine", PyLong_FromSize_t(q->refine)) ||
	    pygsc_dict_set(r, "exact", PyBool_FromLong(q->exact)) ||
	    pygsc_dict_set(r, "rerank_k", PyLong_FromSize_t(q->diffusion.k)) ||
	    pygsc_dict_set(r, "rerank_scale", PyLong_FromSize_t(q->diffusion.k_scale)) ||
	    pygsc_dict_set(r, "rerank_iter", PyLong_FromSize_t(q->diffusion.iterations))) {
		Py_DECREF(r);
		return NULL;
	}
	return r;
}

/* ---- Store: a store opened read-only.  One lock per store serialises
 * the calls on its handle (the library's handle is not shared between
 * threads); it is only ever waited for with the GIL released. */

typedef struct {
	PyObject_HEAD
	struct gsc_index *ix;
	PyThread_type_lock lock;
	unsigned long owner; /* the thread holding lock, 0 for none */
	PyObject *path; /* str, for repr */
} pygsc_Store;

static PyTypeObject *pygsc_StoreType;
static PyTypeObject *pygsc_HitType;

/* Takes the store's lock; -1 with RuntimeError if this thread holds it
 * already (a signal handler run by matrix()'s wait that uses the store),
 * which would wait for itself.  owner is read and written with the GIL
 * held. */
static int
pygsc_store_acquire(pygsc_Store *s)
{
	if (s->owner == PyThread_get_thread_ident()) {
		PyErr_SetString(PyExc_RuntimeError,
				"gsc.Store used again by the thread already inside it "
				"(from a signal handler?)");
		return -1;
	}
	if (!PyThread_acquire_lock(s->lock, NOWAIT_LOCK)) {
		Py_BEGIN_ALLOW_THREADS
		PyThread_acquire_lock(s->lock, WAIT_LOCK);
		Py_END_ALLOW_THREADS
	}
	s->owner = PyThread_get_thread_ident();
	return 0;
}

/* Gives the store's lock back (the GIL held). */
static void
pygsc_store_release(pygsc_Store *s)
{
	s->owner = 0;
	PyThread_release_lock(s->lock);
}

/* Takes the lock of an open store: 0, or -1 with ValueError (closed). */
static int
pygsc_store_enter(pygsc_Store *s)
{
	if (pygsc_store_acquire(s))
		return -1;
	if (!s->ix) {
		pygsc_store_release(s);
		PyErr_SetString(PyExc_ValueError, "operation on a closed gsc.Store");
		return -1;
	}
	return 0;
}

static PyObject *
pygsc_store_new(PyTypeObject *type, PyObject *args, PyObject *kw)
{
	(void)args;
	(void)kw;
	pygsc_Store *s = (pygsc_Store *)PyType_GenericAlloc(type, 0);
	if (!s)
		return NULL;
	if (!(s->lock = PyThread_allocate_lock())) {
		Py_DECREF(s);
		return PyErr_NoMemory();
	}
	return (PyObject *)s;
}

static void
pygsc_store_close_handle(pygsc_Store *s)
{
	struct gsc_index *ix = s->ix;
	s->ix = NULL;
	if (ix) {
		Py_BEGIN_ALLOW_THREADS
		gsc_index_close(ix);
		Py_END_ALLOW_THREADS
	}
}

static int
pygsc_store_init(PyObject *self, PyObject *args, PyObject *kw)
{
	pygsc_Store *s = (pygsc_Store *)self;
	static char *kwlist[] = {"path", NULL};
	PyObject *bytes = NULL;
	if (!PyArg_ParseTupleAndKeywords(args, kw, "O&:Store", kwlist, PyUnicode_FSConverter,
					 &bytes))
		return -1;
	struct gsc_index *ix = NULL;
	struct gsc_err err = {""};
	int rc;
	const char *path = PyBytes_AS_STRING(bytes);
	Py_BEGIN_ALLOW_THREADS
	rc = gsc_index_open(path, GSC_INDEX_READONLY, NULL, &ix, &err);
	Py_END_ALLOW_THREADS
	if (rc) {
		Py_DECREF(bytes);
		pygsc_raise(rc, err.msg);
		return -1;
	}
	PyObject *name = PyUnicode_DecodeFSDefault(path);
	Py_DECREF(bytes);
	if (!name) {
		gsc_index_close(ix);
		return -1;
	}
	/* __init__ called again on an open store: the new one replaces it. */
	if (pygsc_store_acquire(s)) {
		gsc_index_close(ix);
		Py_DECREF(name);
		return -1;
	}
	pygsc_store_close_handle(s);
	s->ix = ix;
	Py_XSETREF(s->path, name);
	pygsc_store_release(s);
	return 0;
}

static void
pygsc_store_dealloc(PyObject *self)
{
	pygsc_Store *s = (pygsc_Store *)self;
	PyTypeObject *tp = Py_TYPE(self);
	/* No other thread can hold a reference, hence the lock, now. */
	pygsc_store_close_handle(s);
	if (s->lock)
		PyThread_free_lock(s->lock);
	Py_XDECREF(s->path);
	tp->tp_free(self);
	Py_DECREF(tp);
}

static PyObject *
pygsc_store_repr(PyObject *self)
{
	pygsc_Store *s = (pygsc_Store *)self;
	return PyUnicode_FromFormat("<gsc.Store %R%s>", s->path ? s->path : Py_None,
				    s->ix ? "" : " (closed)");
}

static PyObject *
pygsc_store_close(PyObject *self, PyObject *unused)
{
	(void)unused;
	pygsc_Store *s = (pygsc_Store *)self;
	if (pygsc_store_acquire(s))
		return NULL;
	pygsc_store_close_handle(s);
	pygsc_store_release(s);
	Py_RETURN_NONE;
}

static PyObject *
pygsc_store_enter_cm(PyObject *self, PyObject *unused)
{
	(void)unused;
	pygsc_Store *s = (pygsc_Store *)self;
	if (pygsc_store_enter(s))
		return NULL;
	pygsc_store_release(s);
	Py_INCREF(self);
	return self;
}

static PyObject *
pygsc_store_exit_cm(PyObject *self, PyObject *args)
{
	(void)args;
	return pygsc_store_close(self, NULL);
}

static Py_ssize_t
pygsc_store_len(PyObject *self)
{
	pygsc_Store *s = (pygsc_Store *)self;
	struct gsc_index_info in;
	if (pygsc_store_enter(s))
		return -1;
	int rc;
	Py_BEGIN_ALLOW_THREADS
	rc = gsc_index_info(s->ix, &in);
	Py_END_ALLOW_THREADS
	if (rc) {
		pygsc_raise(rc, gsc_index_errmsg(s->ix));
		pygsc_store_release(s);
		return -1;
	}
	pygsc_store_release(s);
	return (Py_ssize_t)in.shapes;
}

/* names() and labels(): a walk of the store in name order (gsc-index
 * list's), with the GIL held (it reads no descriptor). */
struct pygsc_walk {
	PyObject *list;
	int labels;
};

static int
pygsc_walk_one(const struct gsc_index_shape *sh, void *ctx)
{
	struct pygsc_walk *w = ctx;
	PyObject *v;
	if (w->labels && !sh->label) {
		v = Py_None;
		Py_INCREF(v);
	} else {
		v = PyUnicode_DecodeFSDefault(w->labels ? sh->label : sh->name);
	}
	if (!v)
		return 1;
	int r = PyList_Append(w->list, v);
	Py_DECREF(v);
	return r ? 1 : 0;
}

static PyObject *
pygsc_store_walk(pygsc_Store *s, int labels)
{
	struct pygsc_walk w = {PyList_New(0), labels};
	if (!w.list)
		return NULL;
	if (pygsc_store_enter(s)) {
		Py_DECREF(w.list);
		return NULL;
	}
	int rc = gsc_index_foreach(s->ix, 0, pygsc_walk_one, &w);
	if (rc < 0)
		pygsc_raise(rc, gsc_index_errmsg(s->ix));
	pygsc_store_release(s);
	if (rc) {
		Py_DECREF(w.list);
		return NULL;
	}
	return w.list;
}

static PyObject *
pygsc_store_names(PyObject *self, PyObject *unused)
{
	(void)unused;
	return pygsc_store_walk((pygsc_Store *)self, 0);
}

static PyObject *
pygsc_store_labels(PyObject *self, PyObject *unused)
{
	(void)unused;
	return pygsc_store_walk((pygsc_Store *)self, 1);
}

static PyObject *
pygsc_store_info(PyObject *self, PyObject *unused)
{
	(void)unused;
	pygsc_Store *s = (pygsc_Store *)self;
	struct gsc_index_info in;
	if (pygsc_store_enter(s))
		return NULL;
	int rc;
	Py_BEGIN_ALLOW_THREADS
	rc = gsc_index_info(s->ix, &in);
	Py_END_ALLOW_THREADS
	if (rc) {
		pygsc_raise(rc, gsc_index_errmsg(s->ix));
		pygsc_store_release(s);
		return NULL;
	}
	pygsc_store_release(s);
	PyObject *r = PyDict_New();
	if (!r)
		return NULL;
	if (pygsc_dict_set(r, "shapes", PyLong_FromSize_t(in.shapes)) ||
	    pygsc_dict_set(r, "labelled", PyLong_FromSize_t(in.labelled)) ||
	    pygsc_dict_set(r, "classes", PyLong_FromSize_t(in.classes)) ||
	    pygsc_dict_set(r, "schema", PyLong_FromLong(in.schema)) ||
	    pygsc_dict_set(r, "generation", PyLong_FromLongLong(in.generation)) ||
	    pygsc_dict_set(r, "points", PyLong_FromSize_t(in.points)) ||
	    pygsc_dict_set(r, "dim", PyLong_FromSize_t(in.dim)) ||
	    pygsc_dict_set(r, "pooled_dim", PyLong_FromSize_t(in.pooled_dim)) ||
	    pygsc_dict_set(r, "params", PyUnicode_FromString(in.params))) {
		Py_DECREF(r);
		return NULL;
	}
	return r;
}

static PyStructSequence_Field pygsc_hit_fields[] = {
	{"name", "the stored shape's name"},
	{"cost", "the full correspondence cost, query to hit"},
	{"score", "the re-ranked score (larger = more similar), None when the "
		  "results were not re-ranked"},
	{"label", "the stored shape's label, or None"},
	{"rank", "1 for the best hit"},
	{NULL, NULL},
};
static PyStructSequence_Desc pygsc_hit_desc = {
	"gsc.Hit",
	"One result of gsc.Store.query: (name, cost, score) as a tuple, label\n"
	"and rank by name; gsc-query's columns.",
	pygsc_hit_fields,
	3,
};

PyDoc_STRVAR(pygsc_store_query_doc,
"query($self, shape=None, /, *, name=None, top=5, candidates=320, refine=40,\n"
"      exact=False, rerank='auto', rerank_k=10, rerank_scale=5,\n"
"      rerank_iter=4, invert=False, max_pixels=67108864,\n"
"      **matching_options)\n--\n\n"
"The top stored shapes most similar to shape (a path or an (n, 2) array)\n"
"or, with name=, to the stored shape of that name (itself left out), as\n"
"gsc-query finds them: a list of gsc.Hit (name, cost, score; label, rank),\n"
"best first.  The descriptor options come from the store; the matching\n"
"options are match()'s.  rerank: 'auto' re-ranks by diffusion over the\n"
"store's neighbour graph when it is fresh, 'none' never, 'diffusion'\n"
"always (gsc.StoreError without such a graph).");

static PyObject *
pygsc_store_query(PyObject *self, PyObject *args, PyObject *kw)
{
	pygsc_Store *s = (pygsc_Store *)self;
	PyObject *obj = Py_None, *nameobj = NULL, *kwc = NULL;
	struct pygsc_opts o;
	if (!PyArg_ParseTuple(args, "|O:query", &obj))
		return NULL;
	if (kw) {
		if (!(kwc = PyDict_Copy(kw)))
			return NULL;
		nameobj = PyDict_GetItemString(kwc, "name");
		Py_XINCREF(nameobj);
		if (nameobj && PyDict_DelItemString(kwc, "name") < 0)
			goto fail_early;
	}
	if (nameobj == Py_None)
		Py_CLEAR(nameobj);
	if (pygsc_parse("query", kwc, G_MATCH | G_LOAD | G_QUERY | G_DIFF, &o))
		goto fail_early;
	if ((obj == Py_None) == (nameobj == NULL)) {
		PyErr_SetString(PyExc_TypeError, "query(): give one query shape, or name=NAME");
		goto fail_early;
	}
	PyObject *name_bytes = NULL;
	struct pygsc_shape sq = {0};
	if (nameobj) {
		if (!PyUnicode_FSConverter(nameobj, &name_bytes))
			goto fail_early;
	} else if (pygsc_shape_convert(obj, "array", &sq)) {
		goto fail_early;
	}
	Py_CLEAR(kwc);
	Py_CLEAR(nameobj);
	if (pygsc_store_enter(s)) {
		Py_XDECREF(name_bytes);
		pygsc_shape_clear(&sq);
		return NULL;
	}
	struct gsc_query_opts *q = &o.query;
	q->match = o.match;
	const char *name = name_bytes ? PyBytes_AS_STRING(name_bytes) : NULL;
	struct gsc_query_result qr;
	struct gsc_contour *qc = NULL;
	struct gsc_err err = {""};
	const char *msg = NULL;
	int rc, owned = 0;
	/* The query as gsc-query makes it, in one snapshot. */
	Py_BEGIN_ALLOW_THREADS
	memset(&qr, 0, sizeof qr);
	if (!name && (rc = pygsc_shape_contour(&sq, &o.load, &qc, &owned, &err))) {
		msg = err.msg;
	} else if ((rc = gsc_query_shape(s->ix, name ? NULL : qc, name, name ? name : sq.what, q,
					 0, &qr))) {
		/* The handle's message lasts until its next call: kept. */
		snprintf(err.msg, sizeof err.msg, "%s", gsc_index_errmsg(s->ix));
		msg = err.msg;
	}
	Py_END_ALLOW_THREADS
	const struct gsc_query_hit *hits = qr.hits;
	struct gsc_index_shape **hs = qr.shapes;
	size_t nh = qr.n;
	PyObject *res = NULL;
	if (rc) {
		pygsc_raise(rc, msg);
		goto out;
	}
	if (!(res = PyList_New(0)))
		goto out;
	for (size_t i = 0; i < nh; i++) {
		PyObject *h = PyStructSequence_New(pygsc_HitType);
		if (!h) {
			Py_CLEAR(res);
			goto out;
		}
		PyObject *score;
		if (isnan(hits[i].score)) {
			score = Py_None;
			Py_INCREF(score);
		} else {
			score = PyFloat_FromDouble(hits[i].score);
		}
		PyObject *label;
		if (hs[i]->label) {
			label = PyUnicode_DecodeFSDefault(hs[i]->label);
		} else {
			label = Py_None;
			Py_INCREF(label);
		}
		PyObject *items[5] = {PyUnicode_DecodeFSDefault(hs[i]->name),
				      PyFloat_FromDouble(hits[i].cost), score, label,
				      PyLong_FromSize_t(i + 1)};
		int bad = 0;
		for (int k = 0; k < 5; k++) {
			if (!items[k])
				bad = 1;
			else
				PyStructSequence_SetItem(h, k, items[k]);
		}
		/* The tuple owns what was set; an unset item stays NULL. */
		if (bad || PyList_Append(res, h)) {
			Py_DECREF(h);
			Py_CLEAR(res);
			goto out;
		}
		Py_DECREF(h);
	}
out:
	pygsc_store_release(s);
	gsc_query_result_free(&qr);
	if (owned)
		gsc_contour_free(qc);
	Py_XDECREF(name_bytes);
	pygsc_shape_clear(&sq);
	return res;
fail_early:
	Py_XDECREF(kwc);
	Py_XDECREF(nameobj);
	return NULL;
}

/* The matrix's computation, on a thread of its own so that the calling
 * thread can take signals (Ctrl-C) while it runs: gsc_matrix asks its
 * progress callback after every row, which answers the cancel flag. */
struct pygsc_mx {
	const struct gsc_index_all *a;
	struct gsc_matrix_opts mo;
	const struct gsc_diffusion_opts *dif; /* NULL: no re-ranking */
	double *D;  /* the costs, n x n */
	double *R;  /* the re-ranked dissimilarity (with dif), n x n */
	struct gsc_err err;
	int rc;
	pthread_mutex_t mu;
	pthread_cond_t cv;
	int done, cancel;
};

static int
pygsc_mx_progress(size_t done, size_t total, void *ctx)
{
	(void)done;
	(void)total;
	struct pygsc_mx *x = ctx;
	pthread_mutex_lock(&x->mu);
	int c = x->cancel;
	pthread_mutex_unlock(&x->mu);
	return c;
}

static void *
pygsc_mx_run(void *arg)
{
	struct pygsc_mx *x = arg;
	x->rc = gsc_matrix(x->a->desc, x->a->n, &x->mo, x->D, &x->err);
	if (!x->rc && x->dif)
		x->rc = gsc_diffuse(x->D, x->a->n, x->dif, x->R, &x->err);
	pthread_mutex_lock(&x->mu);
	x->done = 1;
	pthread_cond_signal(&x->cv);
	pthread_mutex_unlock(&x->mu);
	return NULL;
}

PyDoc_STRVAR(pygsc_store_matrix_doc,
"matrix($self, /, *, rerank='diffusion', rerank_k=10, rerank_scale=5,\n"
"       rerank_iter=4, jobs=0, **matching_options)\n--\n\n"
"The all-pairs dissimilarity of the stored shapes, as gsc-index matrix\n"
"writes it: (D, names), D an (n, n) float64 array whose row i is shape i\n"
"matched onto each shape (0 on the diagonal), names in the order of\n"
"names() (gsc-index list).  rerank 'diffusion' (the default): the\n"
"dissimilarity re-ranked by diffusion over the matrix; 'none': the plain\n"
"correspondence costs.  jobs: threads (0: every core).  Ctrl-C (a signal\n"
"handler that raises) stops it after the rows in progress.");

static PyObject *
pygsc_store_matrix(PyObject *self, PyObject *args, PyObject *kw)
{
	pygsc_Store *s = (pygsc_Store *)self;
	struct pygsc_opts o;
	if (!PyArg_ParseTuple(args, ":matrix") ||
	    pygsc_parse("matrix", kw, G_MATCH | G_MATRIX | G_DIFF, &o))
		return NULL;
	if (pygsc_store_enter(s))
		return NULL;
	struct gsc_index_all *a = NULL;
	PyObject *res = NULL, *arr = NULL, *names = NULL;
	double *tmp = NULL;
	int rc;
	/* As gsc-index matrix: the store loaded, gsc_matrix, then
	 * gsc_diffuse unless rerank='none'; the result is written into the
	 * array returned (the costs beside it when re-ranked). */
	Py_BEGIN_ALLOW_THREADS
	rc = gsc_index_all_load(s->ix, &a);
	Py_END_ALLOW_THREADS
	if (rc) {
		pygsc_raise(rc, gsc_index_errmsg(s->ix));
		goto out;
	}
	npy_intp dims[2] = {(npy_intp)a->n, (npy_intp)a->n};
	if (!(arr = PyArray_SimpleNew(2, dims, NPY_DOUBLE)) ||
	    !(names = PyList_New((Py_ssize_t)a->n)))
		goto out;
	for (size_t i = 0; i < a->n; i++) {
		PyObject *nm = PyUnicode_DecodeFSDefault(a->name[i]);
		if (!nm)
			goto out;
		PyList_SET_ITEM(names, (Py_ssize_t)i, nm);
	}
	double *out = PyArray_DATA((PyArrayObject *)arr);
	if (o.matrix_rerank && !(tmp = malloc((a->n ? a->n * a->n : 1) * sizeof *tmp))) {
		PyErr_NoMemory();
		goto out;
	}
	struct pygsc_mx x = {.a = a, .dif = o.matrix_rerank ? &o.query.diffusion : NULL,
			     .D = o.matrix_rerank ? tmp : out, .R = out};
	gsc_matrix_opts_init(&x.mo);
	x.mo.match = o.match;
	x.mo.jobs = o.jobs;
	x.mo.names = a->name;
	x.mo.progress = pygsc_mx_progress;
	x.mo.ctx = &x;
	pthread_mutex_init(&x.mu, NULL);
	pthread_cond_init(&x.cv, NULL);
	int interrupted = 0;
	Py_BEGIN_ALLOW_THREADS
	pthread_t th;
	if (pthread_create(&th, NULL, pygsc_mx_run, &x)) {
		pygsc_mx_run(&x); /* no thread to spare: not interruptible */
	} else {
		pthread_mutex_lock(&x.mu);
		while (!x.done) {
			struct timespec ts;
			clock_gettime(CLOCK_REALTIME, &ts);
			ts.tv_nsec += 100000000; /* a signal is seen within 0.1 s */
			if (ts.tv_nsec >= 1000000000) {
				ts.tv_sec++;
				ts.tv_nsec -= 1000000000;
			}
			pthread_cond_timedwait(&x.cv, &x.mu, &ts);
			if (x.done || interrupted)
				continue;
			pthread_mutex_unlock(&x.mu);
			Py_BLOCK_THREADS
			interrupted = PyErr_CheckSignals() < 0;
			Py_UNBLOCK_THREADS
			pthread_mutex_lock(&x.mu);
			x.cancel = interrupted;
		}
		pthread_mutex_unlock(&x.mu);
		pthread_join(th, NULL);
	}
	Py_END_ALLOW_THREADS
	pthread_cond_destroy(&x.cv);
	pthread_mutex_destroy(&x.mu);
	if (interrupted)
		goto out; /* the signal handler's exception */
	if (x.rc) {
		pygsc_raise(x.rc, x.err.msg);
		goto out;
	}
	res = PyTuple_Pack(2, arr, names);
out:
	pygsc_store_release(s);
	Py_XDECREF(arr);
	Py_XDECREF(names);
	free(tmp);
	gsc_index_all_free(a);
	return res;
}

static PyMethodDef pygsc_store_methods[] = {
	{"query", (PyCFunction)(void (*)(void))pygsc_store_query, METH_VARARGS | METH_KEYWORDS,
	 pygsc_store_query_doc},
	{"matrix", (PyCFunction)(void (*)(void))pygsc_store_matrix,
	 METH_VARARGS | METH_KEYWORDS, pygsc_store_matrix_doc},
	{"names", pygsc_store_names, METH_NOARGS,
	 "names($self, /)\n--\n\nThe stored shapes' names, in name order (gsc-index list's)."},
	{"labels", pygsc_store_labels, METH_NOARGS,
	 "labels($self, /)\n--\n\nThe stored shapes' labels (None for none), in the order of names()."},
	{"info", pygsc_store_info, METH_NOARGS,
	 "info($self, /)\n--\n\nThe store's figures, as gsc-index info prints them, as a dict."},
	{"close", pygsc_store_close, METH_NOARGS,
	 "close($self, /)\n--\n\nCloses the store (again: nothing); later calls raise ValueError."},
	{"__enter__", pygsc_store_enter_cm, METH_NOARGS, NULL},
	{"__exit__", pygsc_store_exit_cm, METH_VARARGS, NULL},
	{NULL, NULL, 0, NULL},
};

PyDoc_STRVAR(pygsc_store_doc,
"Store(path)\n--\n\n"
"An existing gsc store (made by gsc-index build), opened read-only: query(),\n"
"matrix(), names(), labels(), info(), len(store); close() or a with block\n"
"closes it.  A file that is not a gsc store raises gsc.StoreError, a\n"
"missing one gsc.FileError or gsc.StoreError, with the library's message.");

static PyType_Slot pygsc_store_slots[] = {
	{Py_tp_new, pygsc_store_new},
	{Py_tp_init, pygsc_store_init},
	{Py_tp_dealloc, pygsc_store_dealloc},
	{Py_tp_repr, pygsc_store_repr},
	{Py_tp_methods, pygsc_store_methods},
	{Py_tp_doc, (void *)pygsc_store_doc},
	{Py_sq_length, pygsc_store_len},
	{0, NULL},
};

static PyType_Spec pygsc_store_spec = {
	"gsc.Store", sizeof(pygsc_Store), 0, Py_TPFLAGS_DEFAULT, pygsc_store_slots,
};

/* ---- the module */

static PyMethodDef pygsc_methods[] = {
	{"contour", (PyCFunction)(void (*)(void))pygsc_contour, METH_VARARGS | METH_KEYWORDS,
	 pygsc_contour_doc},
	{"descriptor", (PyCFunction)(void (*)(void))pygsc_descriptor,
	 METH_VARARGS | METH_KEYWORDS, pygsc_descriptor_doc},
	{"match", (PyCFunction)(void (*)(void))pygsc_match, METH_VARARGS | METH_KEYWORDS,
	 pygsc_match_doc},
	{"defaults", pygsc_defaults, METH_NOARGS, pygsc_defaults_doc},
	{NULL, NULL, 0, NULL},
};

PyDoc_STRVAR(pygsc_doc,
"gsc: the geodesic shape context of Jain and Zhang (libgsc) from Python.\n\n"
"contour(shape), descriptor(shape), match(a, b) take a path (str or\n"
"os.PathLike: an image or a text contour) or an (n, 2) array of points;\n"
"Store(path) opens a store made by gsc-index for query() and matrix().\n"
"Errors raise gsc.Error subclasses with the library's message:\n"
"FileError (an OSError), InputError (a ValueError), StoreError,\n"
"NotFoundError (a LookupError); each has .code, the GSC_E* status.");

static struct PyModuleDef pygsc_module = {
	PyModuleDef_HEAD_INIT, "gsc", pygsc_doc, -1, pygsc_methods, NULL, NULL, NULL, NULL,
};

/* Adds a new exception class NAME (bases: gsc.Error and other, if any). */
static PyObject *
pygsc_add_error(PyObject *mod, const char *name, PyObject *other, const char *doc)
{
	char full[64];
	snprintf(full, sizeof full, "gsc.%s", name);
	PyObject *bases = other ? PyTuple_Pack(2, pygsc_Error, other) : NULL;
	if (other && !bases)
		return NULL;
	PyObject *e = PyErr_NewExceptionWithDoc(full, doc, bases ? bases : pygsc_Error, NULL);
	Py_XDECREF(bases);
	if (!e)
		return NULL;
	Py_INCREF(e); /* one for the module, one kept here */
	if (PyModule_AddObject(mod, name, e) < 0) {
		Py_DECREF(e);
		return NULL;
	}
	return e;
}

PyMODINIT_FUNC
PyInit_gsc(void)
{
	import_array();
	PyObject *mod = PyModule_Create(&pygsc_module);
	if (!mod)
		return NULL;
	if (!(pygsc_Error = PyErr_NewExceptionWithDoc(
		      "gsc.Error", "A gsc library call failed; .code is its GSC_E* status.",
		      NULL, NULL)))
		goto fail;
	Py_INCREF(pygsc_Error);
	if (PyModule_AddObject(mod, "Error", pygsc_Error) < 0) {
		Py_DECREF(pygsc_Error);
		goto fail;
	}
	if (!(pygsc_FileError = pygsc_add_error(mod, "FileError", PyExc_OSError,
						"A file could not be opened or read (GSC_EIO).")) ||
	    !(pygsc_InputError = pygsc_add_error(
		      mod, "InputError", PyExc_ValueError,
		      "Bad input: not an image or contour, an empty or degenerate shape, a value "
		      "out of range (GSC_EFORMAT, GSC_EEMPTY, GSC_ESMALL, GSC_ERANGE, "
		      "GSC_EINVAL).")) ||
	    !(pygsc_StoreError = pygsc_add_error(
		      mod, "StoreError", NULL,
		      "The store could not be used: foreign, damaged, newer, stale or of other "
		      "parameters (GSC_EDB, GSC_ESCHEMA, GSC_ESTALE, GSC_EPARAM).")) ||
	    !(pygsc_NotFoundError = pygsc_add_error(mod, "NotFoundError", PyExc_LookupError,
						    "No stored shape of that name (GSC_ENOTFOUND).")))
		goto fail;
	if (!(pygsc_MatchType = PyStructSequence_NewType(&pygsc_match_desc)) ||
	    !(pygsc_HitType = PyStructSequence_NewType(&pygsc_hit_desc)) ||
	    !(pygsc_StoreType = (PyTypeObject *)PyType_FromSpec(&pygsc_store_spec)))
		goto fail;
	Py_INCREF(pygsc_MatchType);
	Py_INCREF(pygsc_HitType);
	Py_INCREF(pygsc_StoreType);
	if (PyModule_AddObject(mod, "Match", (PyObject *)pygsc_MatchType) < 0 ||
	    PyModule_AddObject(mod, "Hit", (PyObject *)pygsc_HitType) < 0 ||
	    PyModule_AddObject(mod, "Store", (PyObject *)pygsc_StoreType) < 0)
		goto fail;
	return mod;
fail:
	Py_DECREF(mod);
	return NULL;
}
