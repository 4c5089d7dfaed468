/* The level fuzz target's input format (see fuzz_parts.h). */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fuzz_parts.h"

const char *const fuzz_part_name[FUZZ_PART_COUNT] = { "level.json", "level.obj", "level.mtl", "t.png" };

/* Where the separator first starts in p[0..n), or n. */
static size_t find_sep(const uint8_t *p, size_t n)
{
    static const char sep[] = FUZZ_PART_SEP;
    const size_t k = sizeof sep - 1;
    for (size_t i = 0; i + k <= n; i++)
        if (p[i] == '\n' && memcmp(p + i, sep, k) == 0) return i;
    return n;
}

void fuzz_parts_split(const uint8_t *data, size_t size, fuzz_part parts[FUZZ_PART_COUNT])
{
    const size_t k = sizeof FUZZ_PART_SEP - 1;
    size_t at = 0;
    for (int i = 0; i < FUZZ_PART_COUNT; i++) {
        parts[i] = (fuzz_part){ NULL, 0 };
        if (at > size) continue; // the input ended before this part's separator
        size_t n = i == FUZZ_PART_COUNT - 1 ? size - at : find_sep(data + at, size - at);
        if (n) parts[i] = (fuzz_part){ data + at, n };
        at += n + k;
    }
}

int fuzz_parts_dir_create(char *dir, size_t size, char *err, size_t err_size)
{
    struct stat st;
    const char *base = getenv("TMPDIR");
    if (stat("/dev/shm", &st) == 0 && S_ISDIR(st.st_mode)) base = "/dev/shm";
    else if (!base || !base[0]) base = "/tmp";
    char tmpl[PATH_MAX];
    if ((size_t)snprintf(tmpl, sizeof tmpl, "%s/mirage-fuzz-level-XXXXXX", base) >= sizeof tmpl) {
        snprintf(err, err_size, "%s: path too long", base);
        return -1;
    }
    if (!mkdtemp(tmpl)) {
        snprintf(err, err_size, "mkdtemp %s: %s", tmpl, strerror(errno));
        return -1;
    }
    // The folder as the loader's paths will name it: no symlinks in it.
    char real[PATH_MAX];
    errno = 0;
    if (!realpath(tmpl, real) || strlen(real) >= size) {
        snprintf(err, err_size, "%s: %s", tmpl, errno ? strerror(errno) : "path too long");
        rmdir(tmpl);
        return -1;
    }
    snprintf(dir, size, "%s", real);
    return 0;
}

int fuzz_parts_write(const char *dir, const fuzz_part parts[FUZZ_PART_COUNT], char *err, size_t err_size)
{
    for (int i = 0; i < FUZZ_PART_COUNT; i++) {
        char path[PATH_MAX];
        snprintf(path, sizeof path, "%s/%s", dir, fuzz_part_name[i]);
        int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
        if (fd < 0) {
            snprintf(err, err_size, "%s: %s", path, strerror(errno));
            return -1;
        }
        const uint8_t *p = parts[i].p;
        size_t left = parts[i].n;
        while (left > 0) {
            ssize_t w = write(fd, p, left);
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) {
                snprintf(err, err_size, "%s: %s", path, w < 0 ? strerror(errno) : "short write");
                close(fd);
                return -1;
            }
            p += w, left -= (size_t)w;
        }
        if (close(fd)) {
            snprintf(err, err_size, "%s: %s", path, strerror(errno));
            return -1;
        }
    }
    return 0;
}

void fuzz_parts_dir_remove(const char *dir)
{
    if (!dir || !dir[0]) return;
    for (int i = 0; i < FUZZ_PART_COUNT; i++) {
        char path[PATH_MAX];
        snprintf(path, sizeof path, "%s/%s", dir, fuzz_part_name[i]);
        unlink(path);
    }
    rmdir(dir);
}
