/* labels.c: a labels file, file<TAB>class a line after a header line, the
 * form of the Kimia sets' labels.tsv; looked up by shape name (an exact
 * entry, or the name's base name) in O(log n). */
#include <stdlib.h>
#include <string.h>

#include "gsc.h"

#define LABELS_MAX 10000000

struct gsc_labels {
	size_t n;
	struct label {
		char *file, *cls;
	} *l;
};

void
gsc_labels_free(struct gsc_labels *ls)
{
	if (!ls)
		return;
	for (size_t i = 0; i < ls->n; i++) {
		free(ls->l[i].file);
		free(ls->l[i].cls);
	}
	free(ls->l);
	free(ls);
}

static int
label_cmp(const struct label *a, const struct label *b)
{
	return strcmp(a->file, b->file);
}

/* Bottom-up merge sort, stable: of two lines of one file the first wins. */
static int
labels_sort(struct gsc_labels *ls)
{
	if (ls->n < 2)
		return 0;
	struct label *tmp = malloc(ls->n * sizeof *tmp), *a = ls->l, *b = tmp;
	if (!tmp)
		return -1;
	for (size_t w = 1; w < ls->n; w *= 2) {
		for (size_t lo = 0; lo < ls->n; lo += 2 * w) {
			size_t mid = lo + w < ls->n ? lo + w : ls->n;
			size_t hi = lo + 2 * w < ls->n ? lo + 2 * w : ls->n;
			size_t i = lo, j = mid, k = lo;
			while (i < mid && j < hi)
				b[k++] = label_cmp(&a[j], &a[i]) < 0 ? a[j++] : a[i++];
			while (i < mid)
				b[k++] = a[i++];
			while (j < hi)
				b[k++] = a[j++];
		}
		struct label *t = a;
		a = b;
		b = t;
	}
	if (a != ls->l)
		memcpy(ls->l, a, ls->n * sizeof *a);
	free(tmp);
	return 0;
}

int
gsc_labels_load(const char *path, struct gsc_labels **out, struct gsc_err *err)
{
	char line[4096];
	size_t cap = 0, lineno = 0;
	FILE *f;
	*out = NULL;
	struct gsc_labels *ls = calloc(1, sizeof *ls);
	if (!ls)
		return gsc_err_set(err, GSC_ENOMEM, "out of memory");
	int rc = gsc_input_open(path, &f, err);
	if (rc) {
		free(ls);
		return rc;
	}
	long len;
	while ((len = gsc_read_line(f, line, sizeof line)) != -1) {
		lineno++;
		if (len < 0) {
			rc = gsc_err_set(err, GSC_EFORMAT,
					 len == -2 ? "%s:%zu: line longer than 4095 bytes"
						   : "%s:%zu: a NUL byte: not a text file",
					 path, lineno);
			break;
		}
		if (lineno == 1 || !*line)
			continue;
		char *tab = strchr(line, '\t');
		if (!tab) {
			rc = gsc_err_set(err, GSC_EFORMAT, "%s:%zu: expected file<TAB>class",
					 path, lineno);
			break;
		}
		if (ls->n >= LABELS_MAX) {
			rc = gsc_err_set(err, GSC_ERANGE, "%s: more than %d labels", path,
					 LABELS_MAX);
			break;
		}
		*tab = 0;
		if (ls->n == cap) {
			size_t nc = cap ? 2 * cap : 256;
			struct label *nl = realloc(ls->l, nc * sizeof *nl);
			if (!nl) {
				rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
				break;
			}
			ls->l = nl;
			cap = nc;
		}
		struct label *l = &ls->l[ls->n];
		l->file = strdup(line);
		l->cls = strdup(tab + 1);
		if (!l->file || !l->cls) {
			free(l->file);
			free(l->cls);
			rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
			break;
		}
		ls->n++;
	}
	if (!rc && ferror(f))
		rc = gsc_err_set(err, GSC_EIO, "%s: read error", path);
	fclose(f);
	if (!rc && labels_sort(ls))
		rc = gsc_err_set(err, GSC_ENOMEM, "out of memory");
	if (rc) {
		gsc_labels_free(ls);
		return rc;
	}
	*out = ls;
	return 0;
}

size_t
gsc_labels_count(const struct gsc_labels *ls)
{
	return ls ? ls->n : 0;
}

/* The first line of file, or NULL. */
static const char *
labels_get(const struct gsc_labels *ls, const char *file)
{
	size_t lo = 0, hi = ls->n;
	while (lo < hi) {
		size_t mid = lo + (hi - lo) / 2;
		if (strcmp(ls->l[mid].file, file) < 0)
			lo = mid + 1;
		else
			hi = mid;
	}
	return lo < ls->n && !strcmp(ls->l[lo].file, file) ? ls->l[lo].cls : NULL;
}

const char *
gsc_labels_find(const struct gsc_labels *ls, const char *name)
{
	if (!ls)
		return NULL;
	const char *c = labels_get(ls, name);
	const char *base = strrchr(name, '/');
	return c ? c : base ? labels_get(ls, base + 1) : NULL;
}
