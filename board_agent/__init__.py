"""The board agent (`affnas board-agent`): a queue worker that measures final models on a team's board.

It sits beside :mod:`worker` (the training queue's worker) and runs the same claim → work →
finish loop (:mod:`core.job_runner`). It needs the database and Redis only: it imports
neither torch, TensorFlow, :mod:`worker` nor :mod:`server`.
"""
