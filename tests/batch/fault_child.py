"""A batch run's process that misbehaves on purpose (tests only): set as ``SINGVAL_BATCH_CHILD``.

``SINGVAL_FAULT_MODE=segv``: the run dies of SIGSEGV inside the app (its staging folder exists);
``sleep``: the run hangs inside the app (so the batch can be killed "mid-run"), after writing its pid to
``SINGVAL_FAULT_MARK`` (when set). Only runs whose
``constraints.0.k`` equals ``SINGVAL_FAULT_WHEN`` misbehave; the others are normal runs.
"""

import dataclasses
import json
import os
import signal
import sys
import time

from singval.runs import apps
from singval.runs.batch import child

msg = child.read_message()
mode = os.environ.get("SINGVAL_FAULT_MODE")
when = json.loads(os.environ.get("SINGVAL_FAULT_WHEN", "null"))
if msg is not None and msg["spec"]["sweep"].get("constraints.0.k") == when:
    runner = apps.RUNNERS[msg["spec"]["app"]]

    def bad_run(cfg, inputs, progress):
        if mode == "segv":
            os.kill(os.getpid(), signal.SIGSEGV)
        mark = os.environ.get("SINGVAL_FAULT_MARK")
        if mark:  # tell the test that the run is mid-run (its staging folder exists)
            with open(mark + ".tmp", "w") as fh:
                fh.write(str(os.getpid()))
            os.replace(mark + ".tmp", mark)
        time.sleep(600)

    apps.RUNNERS[msg["spec"]["app"]] = dataclasses.replace(runner, run=bad_run)
sys.exit(child.main(message=msg))
