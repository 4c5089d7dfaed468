"""What the Python TAP tests (test_cli.py, test_lsan.py, test_readme.py) share:
the failure a check raises, and the `not ok` line with its diagnostics."""
import sys
import traceback


class Fail(Exception):
    pass


def check(cond, msg):
    if not cond:
        raise Fail(msg)


def not_ok(n, name, e):
    """Case n failed with e: a Fail's message, or the traceback of a bug in the test itself."""
    print("not ok %d - %s" % (n, name))
    text = str(e) if isinstance(e, Fail) else traceback.format_exc()
    for line in text.splitlines():
        print("# " + line)
    sys.stdout.flush()
