"""``python -m singval.cli``."""

import sys

from singval.cli.commands import main

code = main()
if code == 130:
    # A CPython quirk of ``-m`` (3.11): once a KeyboardInterrupt has passed through exec() of a string (dataclasses,
    # numba and namedtuple build functions that way, so an interrupt can land there), Py_RunMain ends the process
    # by SIGINT (exit -2) after finalising, even though singval caught the interrupt. An interrupted run exits
    # 130 as documented: run the atexit handlers, flush, and leave without that last check.
    import atexit
    import os

    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(130)
raise SystemExit(code)
