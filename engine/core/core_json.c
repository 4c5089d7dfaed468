/* core_json: JSON documents out. */
#include "core_json.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "core.h"

int core_json_write(const char *path, const cJSON *doc)
{
    char *text = cJSON_Print(doc);
    if (!text) {
        fprintf(stderr, "%s: cannot write JSON: out of memory\n", path);
        return CORE_EIO;
    }
    char tmp[4096];
    if (snprintf(tmp, sizeof tmp, "%s.tmp", path) >= (int)sizeof tmp) {
        fprintf(stderr, "%s: cannot write JSON: path too long\n", path);
        cJSON_free(text);
        return CORE_EIO;
    }
    FILE *f = fopen(tmp, "w");
    int err = f ? 0 : errno;
    if (f) {
        if (fputs(text, f) < 0 || fputc('\n', f) == EOF) err = errno ? errno : EIO;
        if (fclose(f) != 0 && !err) err = errno ? errno : EIO;
        if (!err && rename(tmp, path) != 0) err = errno ? errno : EIO;
        if (err) remove(tmp);
    }
    cJSON_free(text);
    if (err) {
        fprintf(stderr, "%s: cannot write JSON: %s\n", path, strerror(err));
        return CORE_EIO;
    }
    return CORE_OK;
}

cJSON *core_json_count(cJSON *obj, const char *key, uint64_t v) { return cJSON_AddNumberToObject(obj, key, (double)v); }

cJSON *core_json_real(cJSON *obj, const char *key, double v, int decimals)
{
    double scale = pow(10.0, decimals);
    if (isfinite(v)) v = round(v * scale) / scale;
    else v = 0; // JSON has no NaN or infinity
    return cJSON_AddNumberToObject(obj, key, v);
}
