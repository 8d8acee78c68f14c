/* io.c: the one way gsc opens an input file (gsc-io.h).  A FIFO named as an
 * image used to hang the reader in open(2) forever, /dev/zero in read(2):
 * opening with O_NONBLOCK returns at once for either, and fstat on the open
 * descriptor (not a stat before the open, which a rename could race) keeps
 * everything but regular files out. */
#include <errno.h>
#include <fcntl.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "gsc-io.h"

const char *
gsc_file_kind(unsigned mode)
{
	switch (mode & S_IFMT) {
	case S_IFREG: return "a regular file";
	case S_IFDIR: return "a directory";
	case S_IFIFO: return "a FIFO";
	case S_IFCHR: return "a character device";
	case S_IFBLK: return "a block device";
	case S_IFSOCK: return "a socket";
	case S_IFLNK: return "a symbolic link";
	}
	return "not a regular file";
}

int
gsc_input_open(const char *path, FILE **out, struct gsc_err *err)
{
	struct stat sb;
	int fd, flags;

	*out = NULL;
	fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
	if (fd < 0)
		return gsc_err_set(err, GSC_EIO, "%s: cannot open: %s", path,
				   strerror(errno));
	if (fstat(fd, &sb) != 0) {
		int e = errno;
		close(fd);
		return gsc_err_set(err, GSC_EIO, "%s: cannot open: %s", path,
				   strerror(e));
	}
	if (!S_ISREG(sb.st_mode)) {
		close(fd);
		return gsc_err_set(err, GSC_EIO, "%s: is %s, not a regular file",
				   path, gsc_file_kind((unsigned)sb.st_mode));
	}
	/* Regular files never block; clear the flag for the readers' sake. */
	flags = fcntl(fd, F_GETFL);
	if (flags >= 0)
		(void)fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
	*out = fdopen(fd, "rb");
	if (!*out) {
		int e = errno;
		close(fd);
		return gsc_err_set(err, GSC_ENOMEM, "%s: cannot open: %s", path,
				   strerror(e));
	}
	return 0;
}

long
gsc_read_line(FILE *f, char *buf, size_t cap)
{
	size_t n = 0;
	int ch;
	while ((ch = getc(f)) != EOF) {
		if (ch == '\n')
			break;
		if (ch == '\0')
			return -3;
		if (n + 1 >= cap)
			return -2;
		buf[n++] = (char)ch;
	}
	if (ch == EOF && n == 0)
		return -1;
	if (n && buf[n - 1] == '\r')
		n--;
	buf[n] = '\0';
	return (long)n;
}
