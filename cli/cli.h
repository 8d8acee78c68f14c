/* cli.h: what the gsc commands share: loading a shape from a path or a
 * generator spec, the descriptor and matching options, and pictures. */
#ifndef GSC_CLI_H
#define GSC_CLI_H

#include <getopt.h>
#include <stdint.h>
#include <stdio.h>

#include "gsc.h"

/* Exit codes of every gsc command. */
enum { CLI_OK = 0, CLI_FAIL = 1, CLI_USAGE = 2 };

/* Loads the contour named by spec: an image (gsc_mask_load's formats), a text
 * contour (.txt, .xy), "-" for standard input (an image or a text contour,
 * told apart by its first bytes) or "gen:NAME[,rot=DEG][,scale=S][,noise=PX]
 * [,seed=N][,size=WxH]", a generated shape rendered and traced like an
 * image (its canvas within lo's pixel limit).  lo: NULL for the defaults.
 * *out is freed with gsc_contour_free; the message names spec. */
int cli_load_contour(const char *spec, const struct gsc_load_opts *lo,
		     struct gsc_contour **out, struct gsc_err *err);

/* Standard input ("-") is read whole, up to this many bytes. */
#define CLI_STDIN_MAX ((size_t)1 << 30)

/* Re-ranking: the default is diffusion where a collection allows it. */
enum { CLI_RERANK_DEFAULT = -1, CLI_RERANK_NONE = 0, CLI_RERANK_DIFFUSION = 1 };

/* Descriptor, matching, input and re-ranking options given on the command
 * line. */
struct cli_shape_opts {
	struct gsc_desc_opts desc;
	struct gsc_match_opts match;
	struct gsc_load_opts load;
	struct gsc_diffusion_opts diffusion;
	int rerank;     /* CLI_RERANK_* */
	int desc_given; /* a descriptor option or a preset was given */
	int sc_dist_given; /* --sc-distance was given (else --descriptor sc
			    * means the classic, Euclidean shape context) */
	int quiet;      /* --quiet: no progress, no warnings */
	int version;    /* --version was given: print it and exit (the
			 * command does, once its options are read) */
};

/* Fills the defaults (or the paper preset if argv holds "--preset paper"). */
void cli_shape_opts_init(struct cli_shape_opts *o, int argc, char **argv);

/* getopt_long entries for the options of cli_shape_opts, terminated by a
 * zero entry; their values are >= CLI_OPT_BASE. */
#define CLI_OPT_BASE 1000
extern const struct option cli_shape_longopts[];
/* Copies own (ended by a zero entry), then cli_shape_longopts, into out
 * (cap entries, the zero entry included) for getopt_long. */
void cli_opts_merge(struct option *out, size_t cap, const struct option *own);
/* The same with the re-ranking options too (cli_rerank_longopts), for the
 * commands over a collection. */
extern const struct option cli_rerank_longopts[];
void cli_opts_merge_rerank(struct option *out, size_t cap, const struct option *own);
/* The matching and re-ranking of a query (gsc-query.h) from the options
 * given: --rerank none / diffusion, else the library's AUTO. */
struct gsc_query_opts;
void cli_query_opts(const struct cli_shape_opts *so, struct gsc_query_opts *qo);
/* Prints the help lines of the re-ranking options, with the defaults. */
void cli_rerank_help(FILE *f);
/* Applies one option (opt from getopt_long, arg its argument).  Returns 0,
 * or CLI_USAGE after printing a one-line message naming prog. */
int cli_shape_opt(const char *prog, int opt, const char *arg,
		  struct cli_shape_opts *o);
/* Prints the help lines of these options, with the defaults. */
void cli_shape_help(FILE *f);

/* --version: prints "PROG (gsc) VERSION"; CLI_OK, or CLI_FAIL if standard
 * output cannot be written. */
int cli_version(const char *prog);
/* Keeps freed memory for reuse rather than returning it to the system at
 * once (glibc); the first call of each command's main. */
void cli_malloc_policy(void);

/* With the default re-ranking (GSC_RERANK_AUTO), a note on standard error
 * when the store db (open as ix) has a neighbour graph that no longer
 * matches (other matching options, or an earlier state of the store):
 * its hits then come in the plain order, which would otherwise go
 * without a word.  The caller leaves it out under --quiet. */
struct gsc_index;
struct gsc_query_opts;
void cli_graph_note(const char *prog, struct gsc_index *ix, const struct gsc_query_opts *qo,
		    const char *db);
/* The help lines of --quiet, --version and --help. */
void cli_general_help(FILE *f);
/* A descriptor kind's and a matcher's names on the command line
 * ("gsc+sc", "dp"). */
const char *cli_desc_name(enum gsc_desc_kind k);
const char *cli_matching_name(enum gsc_matching m);

/* The store a command uses: --db (given), else $GSC_DB, else gsc.db in the
 * current folder.  *explicit: it was given with --db. */
#define CLI_STORE_DEFAULT "gsc.db"
const char *cli_store(const char *given, int *explicit);
/* For a command that needs an existing store: 0 if db exists (or cannot
 * be told not to: open reports that), else CLI_FAIL after a one-line
 * message naming where the name came from and the command that builds
 * one. */
int cli_store_missing(const char *prog, const char *db, int explicit);
/* The shards of one collection, db[0..n): 0 if no file is given twice
 * (under two names too: the same device and inode), else CLI_USAGE after
 * a one-line message naming both (a shard given twice would answer
 * twice). */
int cli_distinct_stores(const char *prog, const char *const *db, size_t n);

/* Strict number parsing: the whole string must be the number: finite (a
 * number too small for a double reads as that tiny number), or a decimal
 * integer without sign that fits.  0 or -1. */
int cli_parse_double(const char *s, double *v);
int cli_parse_u64(const char *s, uint64_t *v);
int cli_parse_size(const char *s, size_t *v);

/* An option's value, parsed and checked against its range: 0, or
 * CLI_USAGE after a one-line message "PROG: --OPT 'ARG': expected ..."
 * that gives the range. */
int cli_opt_count(const char *prog, const char *opt, const char *arg,
		  size_t lo, size_t hi, size_t *v);
int cli_opt_number(const char *prog, const char *opt, const char *arg,
		   double lo, double hi, double *v);

/* Checks, before a command does any work, that it may write each of its
 * outputs outs[0..nout) (NULL entries skipped; "-" is standard output, at
 * most once): an existing output must be a regular file, not one of the
 * inputs ins[0..nin) (same device and inode), not the store (store may be
 * NULL) nor its -wal, -shm, -journal, .flann or .flann.stamp (by file or,
 * for those that do not exist yet, by name), not an SQLite database of any
 * kind, and not named twice; its folder must take a new file.  0, or
 * CLI_FAIL / CLI_USAGE after a one-line message naming prog and the file. */
int cli_check_outputs(const char *prog, const char *const *outs, size_t nout,
		      const char *const *ins, size_t nin, const char *store);

/* An output written atomically: cli_out_open gives a stream to a temporary
 * file beside path (unnamed where the file system allows), cli_out_commit
 * flushes it to disk and renames it over path (keeping the permissions of
 * the file it replaces), cli_out_abort throws it away.  Either frees o.
 * path "-" is standard output.  A symbolic link is written through. */
struct cli_out;
int cli_out_open(const char *path, struct cli_out **o, FILE **f,
		 struct gsc_err *err);
int cli_out_commit(struct cli_out *o, struct gsc_err *err);
void cli_out_abort(struct cli_out *o);

/* Draws two shapes side by side, one line per match from every point of da
 * to its match to[i] in db, like Fig. 6 of the paper.  svg selects the
 * format.  ca, cb: the full contours (filled as the silhouettes). */
int cli_draw_match(const char *path, int svg, const struct gsc_contour *ca,
		   const struct gsc_contour *cb, const struct gsc_desc *da,
		   const struct gsc_desc *db, const uint32_t *to,
		   const char *title, struct gsc_err *err);

/* What the correspondence picture says beside the shapes: fill with
 * cli_match_picture_init (nothing known), then set what is.  Borrowed for
 * the call. */
struct cli_match_picture {
	const char *title;           /* NULL: "NAME_A vs NAME_B" */
	const char *name_a, *name_b; /* under each panel; NULL: "A", "B" */
	const char *method;          /* e.g. "gsc+sc descriptor, dp matching" */
	double cost;                 /* shown to 3 significant digits; NAN: not */
	const uint8_t *occluded;     /* NULL, or da->n flags (gsc_match_occluded):
				      * drawn apart, dashed to their partner */
	int mirrored;                /* B's mirror image matched (gsc_match_info):
				      * B is drawn mirrored */
};
void cli_match_picture_init(struct cli_match_picture *p);
/* cli_draw_match with the title, names, cost, method and occluded points
 * of p, and a legend.  The SVG has <text> elements and one <line> per
 * pair drawn (class "pair matched" or "pair occluded", data-a and data-b
 * the indices in da and db), every point whose to[i] is not
 * GSC_MATCH_NONE. */
int cli_draw_match_picture(const char *path, int svg, const struct gsc_contour *ca,
			   const struct gsc_contour *cb, const struct gsc_desc *da,
			   const struct gsc_desc *db, const uint32_t *to,
			   const struct cli_match_picture *p, struct gsc_err *err);

/* A row of silhouettes with captions: the query, then its hits (Fig. 4 of
 * the paper).  n shapes c[0..n), captions top[i] and bottom[i] (either may
 * be NULL), set smaller or wrapped to fit their cell, never cut. */
int cli_draw_sheet(const char *path, struct gsc_contour *const *c, size_t n,
		   char *const *top, char *const *bottom, struct gsc_err *err);

/* The dissimilarity matrix as an image (Fig. 5): n x n costs D in the
 * order given by perm (perm[k] = row shown k-th), dark = similar, with
 * lines between classes (label changes along perm), the class names and a
 * colour bar. */
int cli_draw_matrix(const char *path, const double *D, size_t n,
		    const size_t *perm, char *const *label,
		    struct gsc_err *err);
/* The same with a title (e.g. the store and the descriptor; NULL: none)
 * before the number of shapes, and what the colour bar measures (NULL:
 * "dissimilarity").  Colours are viridis, dark = similar; labels all NULL:
 * no class lines. */
int cli_draw_matrix_titled(const char *path, const double *D, size_t n,
			   const size_t *perm, char *const *label,
			   const char *title, const char *what,
			   struct gsc_err *err);

/* Writes a mask as an 8-bit grayscale PNG, shape 255 on background 0
 * (cairo writes an A8 surface as the grayscale of its alpha). */
int cli_write_mask_png(const char *path, const struct gsc_mask *m,
		       struct gsc_err *err);

/* Length of the well-formed UTF-8 sequence at s (1..4), or 0 when the byte
 * at s does not start one (RFC 3629: no overlongs, no surrogates, nothing
 * past U+10FFFF).  s must be readable up to its NUL. */
size_t cli_utf8_len(const unsigned char *s);

/* Writes s as a JSON string literal (quotes included), always valid
 * UTF-8: a byte that is not part of a well-formed UTF-8 sequence is written
 * as the escape \udcXX (XX its value), the rule of Python's
 * surrogateescape, so that os.fsencode(name) restores the original bytes. */
void cli_json_string(FILE *f, const char *s);
/* A matrix export for NumPy: n x n float64 (little-endian) in .npy format
 * 1.0, row-major as D,
 * written atomically (cli_out_open).  np.load reads it. */
int cli_write_npy(const char *path, const double *D, size_t n,
		  struct gsc_err *err);
/* names[0..n) one a line (cli_tsv_field escapes), atomically. */
int cli_write_names(const char *path, char *const *names, size_t n,
		    struct gsc_err *err);
/* The names file beside an .npy: "m.npy" -> "m.names.txt" (any other name
 * gets ".names.txt" appended).  -1 for "-" or a name too long for buf. */
int cli_npy_names_path(const char *npy, char *buf, size_t cap);

/* Writes s as one CSV field (RFC 4180: quoted, with quotes doubled, when it
 * holds a comma, a quote, CR or LF). */
void cli_csv_field(FILE *f, const char *s);
/* Writes s as one field of tab-separated text: tab, newline, carriage
 * return and backslash as \t, \n, \r and \\. */
void cli_tsv_field(FILE *f, const char *s);

/* A correspondence as gsc-match --json writes it: [[xa, ya, xb, yb], ...],
 * one pair per point i of da matched (to[i] != GSC_MATCH_NONE) to point
 * to[i] of db, in the images' pixel coordinates. */
void cli_json_pairs(FILE *f, const struct gsc_desc *da, const struct gsc_desc *db,
		    const uint32_t *to);

/* A query's results as gsc-query --json writes them, a line: {"query",
 * "rerank", "results": [{"rank", "name", "label", "cost", "score"
 * (re-ranked only)}, ...]}.  hits[i] and hs[i] (gsc-query.h, gsc-index.h)
 * describe hit i of n; hit_extra (may be NULL) writes further members of
 * hit i's object, each starting with ", ". */
struct gsc_query_hit;
struct gsc_index_shape;
void cli_json_query(FILE *f, const char *query, const struct gsc_query_hit *hits,
		    struct gsc_index_shape *const *hs, size_t n,
		    void (*hit_extra)(FILE *f, size_t i, void *ctx), void *ctx);

#endif
