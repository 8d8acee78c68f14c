/* make-foreign-db: test fixture.  With version 0, writes a fresh SQLite
 * database of another application at PATH; with another version, sets the
 * user_version of the existing database PATH (a store from the future). */
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>

int
main(int argc, char **argv)
{
	sqlite3 *db;
	char sql[128];
	if (argc != 3)
		return 2;
	int ver = atoi(argv[2]);
	if (sqlite3_open(argv[1], &db) != SQLITE_OK)
		return 1;
	if (ver == 0)
		snprintf(sql, sizeof sql, "CREATE TABLE t(x); INSERT INTO t VALUES (1);");
	else
		snprintf(sql, sizeof sql, "PRAGMA journal_mode = DELETE; PRAGMA user_version = %d;", ver);
	int rc = sqlite3_exec(db, sql, NULL, NULL, NULL);
	sqlite3_close(db);
	return rc == SQLITE_OK ? 0 : 1;
}
