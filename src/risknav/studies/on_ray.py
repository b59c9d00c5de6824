"""The Ray executor of a study: every task a Ray task, results stored on the driver as they arrive."""

from __future__ import annotations

import math
from typing import Any

from risknav.studies.grid import Study
from risknav.studies.runner import Layout, Plan, Store, StudyError, eval_args, train_args
from risknav.studies.tasks import eval_task, train_task

START_ATTEMPTS = 3


def start_local_ray(num_cpus: int, attempts: int = START_ATTEMPTS) -> None:
    """Start a local Ray instance, retrying: on a loaded machine its raylet can die at startup waiting
    for the dashboard agent's port file (ray-project/ray#65983), which ``ray.init`` reports as a node
    that timed out during startup. The last failure is a one-line :class:`StudyError`."""
    import ray

    for attempt in range(1, attempts + 1):
        try:
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
            return
        except Exception as exc:  # noqa: BLE001 - Ray raises plain Exception here
            ray.shutdown()
            if attempt == attempts:
                raise StudyError(
                    f"a local Ray instance did not start in {attempts} attempts ({_cause(exc)}); "
                    "rerun (the study resumes) or use --workers 1"
                ) from None


def run_on_ray(
    study: Study, layout: Layout, todo: Plan, store: Store, workers: int, address: str | None
) -> None:
    """Every task on Ray (``cpus_per_task`` CPUs each): a local instance of ``workers`` task slots, or the
    cluster at ``address``; a Ray session already started by the caller is used as it is. Evaluations
    depend on their training task's result, so they start as soon as their own run is trained."""
    import ray

    started = False
    if not ray.is_initialized():
        if address is None:
            start_local_ray(math.ceil(workers * study.cpus_per_task))
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    try:
        remote_train = ray.remote(train_task).options(num_cpus=study.cpus_per_task, max_retries=0)
        remote_eval = ray.remote(eval_task).options(num_cpus=study.cpus_per_task, max_retries=0)
        kinds: dict[Any, tuple[str, str]] = {}
        sources: dict[str, Any] = {}
        for run in todo.train:
            ref = remote_train.remote(*train_args(study, layout, run, local=address is None))
            kinds[ref] = ("train", run.run_id)
            sources[run.run_id] = ref
        for run, scenario in todo.evaluate:
            if run.run_id not in sources:
                sources[run.run_id] = ray.put(layout.policy(run).read_bytes())
            ref = remote_eval.remote(*eval_args(study, layout, run, scenario, sources[run.run_id]))
            kinds[ref] = ("evaluate", f"{run.run_id} on {scenario}")
        failures: list[str] = []
        pending = list(kinds)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            kind, what = kinds[ready[0]]
            try:
                result = ray.get(ready[0])
            except Exception as exc:  # noqa: BLE001 - a failed task must not stop the others
                failures.append(f"{kind} {what}: {_cause(exc)}")
                store.log(f"failed: {failures[-1]}")
                continue
            (store.train_done if kind == "train" else store.eval_done)(result)
        if failures:
            raise StudyError(f"{len(failures)} task(s) failed; first: {failures[0]} (rerun to retry them)")
    finally:
        if started:
            ray.shutdown()


def _cause(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None) or exc
    return " ".join(f"{type(cause).__name__}: {cause}".split())[:300]
