"""A real `affnas worker` with a fault injected, chosen by ``AFFNAS_TEST_FAULT`` (for the failure-path tests).

- ``raise`` (the default): training calls 2, 5, 8, ... raise ``RuntimeError("injected failure")``;
- ``nan``: in training calls 2, 5, 8, ... every validation loss is ``nan`` (the training diverges);
- ``disk_full``: writing a final model's weights fails with ``ENOSPC`` (the artifact disk is full).

Run as ``python faulty_worker.py --name NAME``: it patches the worker's modules, then runs the worker.
"""

import errno
import os
import sys
from typing import Any

import torch

import worker.training as training

FAULT = os.environ.get("AFFNAS_TEST_FAULT", "raise")
_real_evaluate = training.evaluate
_real_predict = training.predict
_calls = [0]


def _faulty_call() -> bool:
    _calls[0] += 1
    return _calls[0] % 3 == 2


def _raising_evaluate(*args: Any, **kwargs: Any) -> Any:
    if _faulty_call():
        raise RuntimeError("injected failure")
    return _real_evaluate(*args, **kwargs)


def _diverging_evaluate(*args: Any, **kwargs: Any) -> Any:
    if not _faulty_call():
        return _real_evaluate(*args, **kwargs)

    def nan_predict(*p_args: Any, **p_kwargs: Any) -> Any:
        _, preds = _real_predict(*p_args, **p_kwargs)
        return float("nan"), preds

    training.predict = nan_predict
    try:
        return _real_evaluate(*args, **kwargs)
    finally:
        training.predict = _real_predict


def _full_disk_save(obj: Any, path: Any, *args: Any, **kwargs: Any) -> None:
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))


if FAULT == "raise":
    training.evaluate = _raising_evaluate
elif FAULT == "nan":
    training.evaluate = _diverging_evaluate
elif FAULT == "disk_full":
    torch.save = _full_disk_save
else:
    raise SystemExit(f"AFFNAS_TEST_FAULT: unknown fault {FAULT!r} (raise, nan or disk_full)")

if __name__ == "__main__":
    from affnas.cli import main

    sys.exit(main(["worker", *sys.argv[1:]]))
