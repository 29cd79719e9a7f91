"""The planner: every change of state of a search, in the caller's transaction. The only writer of state.

Every function takes an open :class:`~sqlalchemy.orm.Session` whose transaction the
caller commits (:mod:`core.orchestrator` does), and returns the :class:`~core.jobs.Job`
records to enqueue *after* that commit: SQL is the truth, and a job enqueued for a row
that never committed would be an orphan, while a row committed without its job is found
by the reconciler. The reconciler and the worker only decide *when* to call these.

- :mod:`~core.planner.searches`: create, start and cancel a search;
- :mod:`~core.planner.generations`: spawn, close and select (eq. 1–3), and the one tail
  after a generation (the next one, or the run's final training);
- :mod:`~core.planner.work`: claim, heartbeat and finish a child or a final training,
  and recover the work of dead workers and lost jobs;
- :mod:`~core.planner.runs`: a run started, failed or succeeded, and its search settled;
- :mod:`~core.planner.measurements`: a final model's ``.tflite`` files measured on a
  team's board (queued with the final model's success, claimed and finished by a board agent).

Every status changes through :func:`core.transitions.transition`, a conditional UPDATE from
the states :data:`core.transitions.LIFECYCLES` allows. States (:mod:`core.states`): search,
run and final model ``queued → running → succeeded | failed | cancelled``; candidate
``queued → running → succeeded | failed``, with ``rejected`` and ``cached`` written final
when their generation is spawned. A
generation closes when every slotted child is done (``succeeded``, ``failed`` or
``cached``); whoever finishes its last child closes it, under the generation's row lock
and a conditional update, selects A_b and spawns the next generation in that transaction.
"""

from core.planner.generations import result_cache_key, run_rng, select_best
from core.planner.measurements import (
    abandon_measurements,
    claim_measurement,
    finish_measurement,
    queue_measurements,
)
from core.planner.searches import (
    CANCELLED_BEFORE_TRAINING,
    NewSearch,
    cancel_search,
    create_search,
    fail_search,
    start_search,
)
from core.planner.work import (
    beat,
    claim,
    fail_job,
    finish,
    finish_candidate,
    finish_final,
    gives_up,
    retry_stale,
    stale_jobs,
    unstarted_searches,
    waiting_jobs,
)

__all__ = [
    "CANCELLED_BEFORE_TRAINING",
    "NewSearch",
    "abandon_measurements",
    "beat",
    "cancel_search",
    "claim",
    "claim_measurement",
    "create_search",
    "fail_job",
    "fail_search",
    "finish",
    "finish_candidate",
    "finish_final",
    "finish_measurement",
    "gives_up",
    "queue_measurements",
    "result_cache_key",
    "retry_stale",
    "run_rng",
    "select_best",
    "stale_jobs",
    "start_search",
    "unstarted_searches",
    "waiting_jobs",
]
