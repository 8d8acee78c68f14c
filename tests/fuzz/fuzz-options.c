/* fuzz-options: libFuzzer harness for the option parsers: the stored
 * parameter text (gsc_desc_opts_parse), the command-line descriptor and
 * matching options (cli_shape_opt, with the checks every command runs
 * after them) and gen: specs (cli_load_contour, on a small pixel limit).
 * The input is split at NUL bytes into an option index and its values. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	char buf[600];
	struct gsc_err err;
	if (size < 1 || size >= sizeof buf)
		return 0;
	memcpy(buf, data + 1, size - 1);
	buf[size - 1] = 0;

	/* Stored parameters: a parse that succeeds is in range and formats
	 * back to text that parses to the same. */
	struct gsc_desc_opts o, o2;
	if (gsc_desc_opts_parse(buf, &o, &err) == 0) {
		char txt[1024];
		if (gsc_desc_opts_check(&o, &err))
			abort();
		gsc_desc_opts_format(&o, txt, sizeof txt);
		if (gsc_desc_opts_parse(txt, &o2, &err) ||
		    gsc_desc_opts_diff(&o, &o2, NULL, 0))
			abort();
	}

	/* One command-line option, its value the text. */
	static char prog[] = "fuzz";
	char *argv[] = {prog, NULL};
	struct cli_shape_opts so;
	cli_shape_opts_init(&so, 1, argv);
	size_t nopt = 0;
	while (cli_shape_longopts[nopt].name)
		nopt++;
	const struct option *opt = &cli_shape_longopts[data[0] % nopt];
	/* (cli_shape_opt reports a bad value on stderr, as it should.) */
	if (cli_shape_opt(prog, opt->val, opt->has_arg ? buf : NULL, &so) == 0 &&
	    opt->has_arg && strcmp(opt->name, "preset") && strcmp(opt->name, "descriptor") &&
	    (gsc_desc_opts_check(&so.desc, &err) || gsc_match_opts_check(&so.match, &err)))
		abort(); /* a value accepted at parse time is in range */

	/* A gen: spec. */
	if (data[0] & 0x80) {
		char spec[640];
		struct gsc_contour *c = NULL;
		snprintf(spec, sizeof spec, "gen:%s", buf);
		so.load.max_pixels = 1 << 16;
		if (cli_load_contour(spec, &so.load, &c, &err) == 0) {
			if (c->n < 3)
				abort();
			gsc_contour_free(c);
		}
	}
	return 0;
}
