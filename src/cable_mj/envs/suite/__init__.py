"""A dm_control-style suite of cable tasks: ``load("cable5", "reach")`` like ``suite.load``.

Domains live in :mod:`cable_mj.envs.suite.cable`; see its docstring for the task options.
"""

from __future__ import annotations

from cable_mj.envs.suite.cable import DOMAINS
from cable_mj.errors import CableMJError


def _get_tasks(tag: str | None) -> tuple[tuple[str, str], ...]:
    """(domain, task) pairs, all of them or those carrying ``tag``."""
    return tuple(
        (domain, task)
        for domain in sorted(DOMAINS)
        for task in (DOMAINS[domain] if tag is None else DOMAINS[domain].tagged(tag))
    )


ALL_TASKS = _get_tasks(None)
BENCHMARKING = _get_tasks("benchmarking")
EXTRA = tuple(sorted(set(ALL_TASKS) - set(BENCHMARKING)))
TASKS_BY_DOMAIN = {domain: tuple(DOMAINS[domain]) for domain in sorted(DOMAINS)}


def load(domain_name, task_name, task_kwargs=None, environment_kwargs=None, visualize_reward=False):
    """An environment from a domain name, task name and optional settings.

    ``task_kwargs`` go to the task factory (team, targets, time limit, seed, parameters);
    ``environment_kwargs`` to ``dm_control.rl.control.Environment``. The cable domains have no
    reward colouring, so ``visualize_reward`` only sets the task flag, as dm_control does."""
    if domain_name not in DOMAINS:
        raise CableMJError(f"unknown domain {domain_name!r}; expected one of {sorted(DOMAINS)}")
    tasks = DOMAINS[domain_name]
    if task_name not in tasks:
        raise CableMJError(f"unknown task {task_name!r} in domain {domain_name!r}; expected one of {sorted(tasks)}")
    kwargs = dict(task_kwargs or {})
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    env = tasks[task_name](**kwargs)
    env.task.visualize_reward = visualize_reward
    return env
