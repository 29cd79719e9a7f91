"""A real `affnas worker` whose training raises on every third child (for the failure-path test).

Run as ``python faulty_worker.py --name NAME``: it wraps ``worker.training.evaluate`` so
that calls 2, 5, 8, ... raise ``RuntimeError("injected failure")``, then runs the worker.
"""

import sys
from typing import Any

import worker.training as training

_real_evaluate = training.evaluate
_calls = [0]


def _flaky_evaluate(*args: Any, **kwargs: Any) -> Any:
    _calls[0] += 1
    if _calls[0] % 3 == 2:
        raise RuntimeError("injected failure")
    return _real_evaluate(*args, **kwargs)


training.evaluate = _flaky_evaluate

if __name__ == "__main__":
    from affnas.cli import main

    sys.exit(main(["worker", *sys.argv[1:]]))
