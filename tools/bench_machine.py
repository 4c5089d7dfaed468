"""bench_machine.py: where and when a benchmark ran, for the "machine" and "date" of its JSON.

    from bench_machine import stamp;  doc.update(stamp())
    -> {"machine": "Debian GNU/Linux 12 (bookworm), x86_64, Intel(R) Xeon(R) Processor, 2 cores",
        "date": "2026-12-17T15:25:01Z"}
"""
import datetime
import os
import platform


def first_value(path, key, sep):
    """The value of the first `key<sep>value` line of a file, or None."""
    try:
        with open(path) as f:
            for line in f:
                k, found, v = line.partition(sep)
                if found and k.strip() == key:
                    return v.strip().strip('"')
    except OSError:
        pass
    return None


def stamp():
    system = first_value("/etc/os-release", "PRETTY_NAME", "=") or platform.platform()
    cpu = first_value("/proc/cpuinfo", "model name", ":") or platform.processor() or "unknown CPU"
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return {"machine": "%s, %s, %s, %d cores" % (system, platform.machine(), cpu, os.cpu_count() or 0),
            "date": now}
