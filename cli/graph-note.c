/* graph-note.c: what gsc-query and gsc-serve say of a store whose
 * neighbour graph no longer matches.  Apart from common.c because it calls
 * libgsc-index, which gsc-match and gsc-gen do not link: only the
 * commands that call it pull this object out of the archive. */
#include <stdio.h>

#include "cli.h"
#include "gsc-index.h"
#include "gsc-query.h"

void
cli_graph_note(const char *prog, struct gsc_index *ix, const struct gsc_query_opts *qo,
	       const char *db)
{
	int present, usable;
	size_t rows;
	if (qo->rerank == GSC_RERANK_AUTO &&
	    !gsc_index_graph_state(ix, qo, &present, &usable, &rows) && present && !usable)
		fprintf(stderr,
			"%s: note: %s: its neighbour graph is of other matching options or of "
			"an earlier state of the store; the hits are not re-ranked until "
			"gsc-index graph brings it up to date\n",
			prog, db);
}
