/* The level fuzz target's input format (fuzz_level.c), shared with its seeds
 * (make_seeds.c): one input holds a whole level, its files one after the
 * other with a separator line between them,
 *
 *     JSON  SEP  OBJ  SEP  MTL  SEP  PNG        SEP = FUZZ_PART_SEP
 *
 * split at the first three separators (the texture takes the rest, whatever
 * bytes follow). A part the input does not reach is empty, and is still
 * written: as an empty file. The parts go under fixed names (fuzz_part_name)
 * into one folder, the level JSON naming "level.obj", the OBJ "mtllib
 * level.mtl", the MTL "map_Kd t.png". */
#ifndef MIRAGE_FUZZ_PARTS_H
#define MIRAGE_FUZZ_PARTS_H

#include <stddef.h>
#include <stdint.h>

/* A line that a mutation hardly makes by accident. */
#define FUZZ_PART_SEP "\n--mirage-part--\n"
#define FUZZ_PART_COUNT 4
/* The largest input fuzz_level loads (larger ones it skips) and the largest
 * seed make_seeds writes: small inputs, fast iterations, memory bounded. */
#define FUZZ_PART_MAX_INPUT (64u << 10)

enum { FUZZ_PART_JSON, FUZZ_PART_OBJ, FUZZ_PART_MTL, FUZZ_PART_PNG };

typedef struct fuzz_part {
    const uint8_t *p; /* into the input; NULL when n is 0 */
    size_t n;
} fuzz_part;

/* "level.json", "level.obj", "level.mtl", "t.png". */
extern const char *const fuzz_part_name[FUZZ_PART_COUNT];

/* The parts of an input (pointers into data). */
void fuzz_parts_split(const uint8_t *data, size_t size, fuzz_part parts[FUZZ_PART_COUNT]);

/* Makes a private folder (mkdtemp, mode 0700): under /dev/shm when that is
 * a folder, else under $TMPDIR, else /tmp; its path (without symlinks) into
 * dir. 0, or -1 with one line in err. */
int fuzz_parts_dir_create(char *dir, size_t size, char *err, size_t err_size);

/* Writes every part to dir/NAME (a missing part as an empty file). 0, or -1
 * with one line in err. */
int fuzz_parts_write(const char *dir, const fuzz_part parts[FUZZ_PART_COUNT], char *err, size_t err_size);

/* Removes the parts' files and the folder (nothing else is in it). */
void fuzz_parts_dir_remove(const char *dir);

#endif
