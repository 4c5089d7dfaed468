/* core_json: every JSON file Mirage writes (--stats, benchmarks) is built as
 * a cJSON document and written here, one way: strings escaped, numbers
 * exact, the file complete or absent. */
#ifndef MIRAGE_CORE_JSON_H
#define MIRAGE_CORE_JSON_H

#include <stdint.h>

#include <cjson/cJSON.h>

/* Writes doc to path, pretty-printed, through a temporary file renamed over
 * it, so that a reader never sees half of one. Returns 0, or CORE_EIO with
 * one line on stderr ("PATH: cannot write JSON: reason"). doc stays the
 * caller's. */
int core_json_write(const char *path, const cJSON *doc);

/* cJSON_AddNumberToObject for counts (exact below 2^53) and for
 * measurements rounded to `decimals` places, so that files do not carry
 * float noise. Both return the item added. */
cJSON *core_json_count(cJSON *obj, const char *key, uint64_t v);
cJSON *core_json_real(cJSON *obj, const char *key, double v, int decimals);

#endif
