/* sqlrun: test fixture.  sqlrun [--live-wal] DB SQL runs SQL on the SQLite
 * database DB (created if missing), as a foreign application or a damaging
 * tool would, and prints the rows a query returns (fields by tabs).  With --live-wal it exits without closing the database, so
 * that a WAL-mode database keeps a -wal file holding what the main file
 * lacks (a writer that was killed). */
#include <sqlite3.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

static int
print_row(void *ctx, int n, char **v, char **names)
{
	(void)ctx;
	(void)names;
	for (int i = 0; i < n; i++)
		printf("%s%s", i ? "\t" : "", v[i] ? v[i] : "NULL");
	putchar('\n');
	return 0;
}

int
main(int argc, char **argv)
{
	sqlite3 *db;
	char *msg = NULL;
	int live = argc == 4 && !strcmp(argv[1], "--live-wal");
	if (argc != 3 + live) {
		fprintf(stderr, "usage: sqlrun [--live-wal] DB SQL\n");
		return 2;
	}
	if (sqlite3_open(argv[1 + live], &db) != SQLITE_OK)
		return 1;
	if (sqlite3_exec(db, argv[2 + live], print_row, NULL, &msg) != SQLITE_OK) {
		fprintf(stderr, "sqlrun: %s\n", msg ? msg : "error");
		return 1;
	}
	if (live)
		_exit(0);
	return sqlite3_close(db) == SQLITE_OK ? 0 : 1;
}
