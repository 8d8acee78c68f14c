/* replay.c: the main of a harness built without libFuzzer: feeds every
 * file named on the command line (or found in a folder named there) to
 * LLVMFuzzerTestOneInput once, so that the seed corpora and every input a
 * fuzzer ever crashed on run as ordinary tests, in the main build and
 * under valgrind. */
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static int
replay_file(const char *path)
{
	FILE *f = fopen(path, "rb");
	if (!f) {
		fprintf(stderr, "replay: %s: cannot open\n", path);
		return 1;
	}
	size_t cap = 1 << 16, n = 0, got;
	uint8_t *b = malloc(cap);
	while (b && (got = fread(b + n, 1, cap - n, f)) > 0) {
		n += got;
		if (n == cap) {
			uint8_t *nb = realloc(b, cap *= 2);
			if (!nb) {
				free(b);
				b = NULL;
			}
			b = nb;
		}
	}
	fclose(f);
	if (!b)
		return 1;
	/* An exactly sized copy, so that a read past the end is seen. */
	uint8_t *exact = malloc(n ? n : 1);
	if (!exact) {
		free(b);
		return 1;
	}
	memcpy(exact, b, n);
	free(b);
	LLVMFuzzerTestOneInput(exact, n);
	free(exact);
	return 0;
}

int
main(int argc, char **argv)
{
	size_t inputs = 0;
	int bad = 0;
	for (int i = 1; i < argc; i++) {
		struct stat sb;
		if (stat(argv[i], &sb) == 0 && S_ISDIR(sb.st_mode)) {
			DIR *d = opendir(argv[i]);
			struct dirent *e;
			while (d && (e = readdir(d))) {
				char p[4096];
				if (e->d_name[0] == '.')
					continue;
				snprintf(p, sizeof p, "%s/%s", argv[i], e->d_name);
				bad |= replay_file(p);
				inputs++;
			}
			if (d)
				closedir(d);
		} else {
			bad |= replay_file(argv[i]);
			inputs++;
		}
	}
	printf("%zu inputs replayed\n", inputs);
	return bad || !inputs;
}
