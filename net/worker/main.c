/* mirage-worker: the worker daemon's command line (DESIGN §1). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "net_auth.h"
#include "net_proto.h"
#include "wrk.h"

static const char usage[] =
    "usage: mirage-worker [--listen HOST:PORT] --key-file FILE [options]\n"
    "       mirage-worker --new-key FILE\n"
    "Computes virtual-object tiles for Mirage engines that prove the pre-shared key.\n"
    "  --listen HOST:PORT     address to listen on (default 127.0.0.1:7878; a LAN address or\n"
    "                         0.0.0.0 to serve other PCs)\n"
    "  --key-file FILE        the pre-shared key (64 hex digits; refused unless it is yours or root's\n"
    "                         and neither group nor others may read or write it)\n"
    "  --threads N            tracing threads (default: every core)\n"
    "  --cache-mb N           levels held, in all (default 1024)\n"
    "  --cache-dir DIR        keep levels in DIR across runs (default: in memory only); DIR must be\n"
    "                         yours, and neither group nor others may write in it\n"
    "  --max-conns N          authenticated engines at most (default 32; up to 64 more connections\n"
    "                         may be handshaking, the oldest evicted past that)\n"
    "  --pace RAYS_PER_S      hold the tracing to this ray rate (tests, benchmarks)\n"
    "                         (SIGUSR1 quarters it, SIGUSR2 restores it)\n"
    "  --delay-ms N           hold each reply back N ms (tests, benchmarks: a slow network)\n"
    "  --ready-file FILE      write the port listened on to FILE once listening (scripts, tests)\n"
    "  --new-key FILE         write a fresh random key to FILE (mode 0600) and exit\n"
    "  --help, --version\n";

static int bad(const char *opt, const char *why)
{
    fprintf(stderr, "mirage-worker %s: %s\n", opt, why);
    return 2;
}

static bool number(const char *s, double lo, double hi, double *out)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end || !(v >= lo && v <= hi)) return false;
    *out = v;
    return true;
}

int main(int argc, char **argv)
{
    char listen[160];
    snprintf(listen, sizeof listen, "127.0.0.1:%d", NET_DEFAULT_PORT);
    wrk_desc d = { .listen = listen, .cache_mb = 1024, .max_conns = WRK_DEFAULT_CONNS };
    const char *new_key = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            fputs(usage, stdout);
            return 0;
        }
        if (!strcmp(a, "--version")) {
            printf("mirage-worker %s (protocol %d.%d)\n", MIRAGE_VERSION, NET_MAJOR, NET_MINOR);
            return 0;
        }
        bool takes = !strcmp(a, "--listen") || !strcmp(a, "--key-file") || !strcmp(a, "--threads") ||
                     !strcmp(a, "--cache-mb") || !strcmp(a, "--cache-dir") || !strcmp(a, "--pace") ||
                     !strcmp(a, "--delay-ms") || !strcmp(a, "--new-key") || !strcmp(a, "--max-conns") ||
                     !strcmp(a, "--ready-file");
        if (!takes) {
            fprintf(stderr, "mirage-worker: unknown option \"%s\" (see --help)\n", a);
            return 2;
        }
        if (i + 1 >= argc) return bad(a, "needs a value");
        const char *v = argv[++i];
        double x;
        if (!strcmp(a, "--listen")) d.listen = v;
        else if (!strcmp(a, "--key-file")) d.key_file = v;
        else if (!strcmp(a, "--cache-dir")) d.cache_dir = v;
        else if (!strcmp(a, "--new-key")) new_key = v;
        else if (!strcmp(a, "--ready-file")) d.ready_file = v;
        else if (!strcmp(a, "--threads")) {
            if (!number(v, 1, 256, &x) || x != (int)x) return bad(a, "expects a whole number 1..256");
            d.threads = (uint32_t)x;
        } else if (!strcmp(a, "--cache-mb")) {
            if (!number(v, 1, 1 << 20, &x) || x != (int)x) return bad(a, "expects a whole number of MB, 1..1048576");
            d.cache_mb = (uint32_t)x;
        } else if (!strcmp(a, "--max-conns")) {
            if (!number(v, 1, 4096, &x) || x != (int)x) return bad(a, "expects a whole number 1..4096");
            d.max_conns = (uint32_t)x;
        } else if (!strcmp(a, "--pace")) {
            if (!number(v, 1, 1e12, &x)) return bad(a, "expects rays per second, 1..1e12");
            d.pace = x;
        } else if (!strcmp(a, "--delay-ms")) {
            if (!number(v, 0, 60000, &x) || x != (int)x) return bad(a, "expects a whole number of ms, 0..60000");
            d.delay_ms = (uint32_t)x;
        }
    }
    if (new_key) {
        char err[512];
        if (net_crypto_init() || net_key_new(new_key, err, sizeof err)) {
            fprintf(stderr, "%s\n", err);
            return 1;
        }
        printf("%s: a new key (share this file with the engines, mode 0600)\n", new_key);
        return 0;
    }
    if (!d.key_file) {
        fprintf(stderr, "mirage-worker: --key-file FILE is required (make one with --new-key FILE)\n");
        return 2;
    }
    return wrk_run(&d);
}
