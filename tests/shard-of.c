/* shard-of: test fixture.  shard-of N reads shape names, one a line, and
 * prints "NAME<TAB>SHARD" with the shard gsc_index_shard_of gives each of
 * N shards: the rule the split and build --shard must follow. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gsc-index.h"

int
main(int argc, char **argv)
{
	char line[8192];
	if (argc != 2 || atoi(argv[1]) < 1) {
		fprintf(stderr, "usage: shard-of N <names\n");
		return 2;
	}
	unsigned n = (unsigned)atoi(argv[1]);
	while (fgets(line, sizeof line, stdin)) {
		line[strcspn(line, "\n")] = 0;
		printf("%s\t%u\n", line, gsc_index_shard_of(line, n));
	}
	return 0;
}
