"""Many seeds: every (method, N, task, seed) training and its evaluation as a Ray task.

``run_sweep`` starts an embedded local Ray cluster (``ray.init()``) or joins one (``address``),
so the same call runs on a laptop or a cluster. Each run lives in its own folder under ``out``
(``<method>/n<N>/<task>/seed<k>/``): ``controller.json``, its checkpoint while it trains,
``curve.json`` (validation success vs env-steps and wall time), ``config.json`` (the method's
config, the budget, the code commit) and ``metrics.json`` last (the test summary and the
training cost) and the digests of the others, which marks the run done: a restarted sweep
skips done runs whose files check out (:mod:`cable_mj.reports.sweep_files`) and resumes the others from
their checkpoints.

Every run also writes ``episodes.json`` (its test episodes, one row each); the report over the
runs, with the statistics over seeds, is :mod:`cable_mj.reports.sweep_report`.

Budgets: ``default`` uses each trainer's defaults for the team; ``laptop`` cuts the two slow
trainers to what a 2-core machine runs in about an hour for 5 seeds at N = 3 and 5 (GA: 20
generations; PPO: 2 M env-steps, where the shipped runs held validation from 1.7-1.9 M), the
budget stated in every run's config and the report; ``tiny`` a few seconds per run (the test's);
``shipped`` the recipe the shipped controller of the run's (method, N, task) was trained with, as
its file records it (team sizes included), only the seed the sweep's: is the shipped file the
lucky seed of its own recipe?
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import re
import signal
import socket
import subprocess
import sys
from pathlib import Path

from cable_mj.errors import CableMJError
from cable_mj.io.outputs import OutputFile, claim, show
from cable_mj.reports.sweep_files import MAX_SEED, DamagedRun, RunSpec, load_run, write_metrics

BUDGETS = ("default", "laptop", "tiny", "shipped")
#: Test episodes the tiny budget scores.
TINY_TEST = 4


def sweep_methods() -> tuple[str, ...]:
    """The methods a sweep can train: every method of the registry with a trainer."""
    from cable_mj import methods

    return tuple(m.name for m in methods.registry().values() if m.trainer is not None)


def specs(methods, robots, tasks, seeds: int) -> list[RunSpec]:
    """Every run of the sweep, after checking the names (one-line errors)."""
    from cable_mj.envs.tasks import get_task
    from cable_mj.physics.params import MAX_ROBOTS

    trainable = sweep_methods()
    for m in methods:
        if m not in trainable:
            raise CableMJError(f"unknown sweep method {m!r}; expected some of {', '.join(trainable)}")
    for t in tasks:
        get_task(t)
    if not 1 <= seeds <= MAX_SEED + 1:
        raise CableMJError(f"--seeds must lie in 1..{MAX_SEED + 1}, got {seeds}")
    if not all(3 <= n <= MAX_ROBOTS for n in robots):
        raise CableMJError(f"--robots must be team sizes in 3..{MAX_ROBOTS}, got {' '.join(map(str, robots))}")
    return [RunSpec(m, n, t, s) for m in methods for n in robots for t in tasks for s in range(seeds)]


# -- one run -----------------------------------------------------------------------------------
def shipped_recipe(spec: RunSpec) -> dict:
    """The settings the shipped controller of ``spec``'s (method, N, task) was trained with, as its
    file's metadata records them (the fields of its trainer's config), without the seed; or a
    one-line error where no file ships for exactly that task."""
    from cable_mj import methods
    from cable_mj.io.controller_files import read_controller
    from cable_mj.methods import controller_for
    from cable_mj.methods.training import recorded_config

    method = methods.get(spec.method)
    path, trained_on = controller_for(spec.method, spec.n_robots, spec.task)
    if trained_on != spec.task:
        raise CableMJError(
            f"--budget shipped: no {spec.method} controller ships trained on {spec.task} for N = {spec.n_robots} "
            f"(the nearest is {path.name}, trained on {trained_on})"
        )
    recorded = recorded_config(read_controller(path).get("metadata") or {})
    trainer = method.training()
    if any(recorded.get(k) for k in trainer.skip):
        raise CableMJError(
            f"--budget shipped: {path.name} was trained with {', '.join(trainer.skip)} set; the sweep sets none"
        )
    fields = {f.name for f in dataclasses.fields(trainer.config_class)} - {"seed", *trainer.skip}
    recipe = {k: tuple(v) if isinstance(v, list) else v for k, v in recorded.items() if k in fields}  # JSON lists
    teams = recipe.get("robots", spec.n_robots)
    first = teams[0] if isinstance(teams, tuple) else teams
    if first != spec.n_robots:  # the run trains and is scored on the recipe's first team
        raise CableMJError(
            f"--budget shipped: {path.name} was trained on N = {teams}; sweep its recipe with --robots {first}"
        )
    return recipe


def run_settings(spec: RunSpec, budget: str) -> dict:
    """The trainer settings of one run: the method's own and the budget's (``shipped``: the shipped
    file's recipe), then the sweep's team size (but under ``shipped``), task and seed."""
    from cable_mj import methods

    method = methods.get(spec.method)
    if budget == "shipped":
        return {**dict(method.train_settings), **shipped_recipe(spec), "task": spec.task, "seed": spec.seed}
    return {
        "robots": spec.n_robots,
        **dict(method.train_settings),
        **method.training().budgets.get(budget, {}),
        "task": spec.task,
        "seed": spec.seed,
    }


def run_one(spec: RunSpec, out: str, budget: str) -> dict:
    """Train ``spec`` (resuming its checkpoint), score it on the task's test episodes, write its
    files; ``metrics.json`` last. Returns the metrics."""
    from cable_mj import methods
    from cable_mj.envs.rollout import episode_rows, run_episodes, summarize
    from cable_mj.envs.tasks import get_task, standard_episodes
    from cable_mj.methods import load_policy

    folder = spec.folder(Path(out))
    folder.mkdir(parents=True, exist_ok=True)
    task = get_task(spec.task)
    params = task.params(n_robots=spec.n_robots)
    method = methods.get(spec.method)
    trainer = method.training()
    ckpt = folder / "checkpoint.npz"
    trained = trainer.train(
        trainer.config(run_settings(spec, budget), {}),
        params,
        checkpoint=ckpt,
        resume=ckpt.exists(),
        progress=False,
        command=f"sweep {spec}",
    )
    trained.write(folder / "controller.json")
    targets, draw = standard_episodes(task, params, "test", TINY_TEST if budget == "tiny" else None)
    policy = load_policy(spec.method, params, folder / "controller.json")
    episodes = run_episodes(params, policy, None if draw.paths is not None else targets, **draw.episode_kwargs())
    summary = summarize(episodes)
    rows = episode_rows(episodes, targets if draw.paths is None else draw.paths[:, 0])
    OutputFile(folder / "episodes.json", "test episodes").write_text(json.dumps(rows, indent=1) + "\n")
    OutputFile(folder / "curve.json", "learning curve").write_text(json.dumps(trained.curve, indent=1) + "\n")
    OutputFile(folder / "config.json", "run config").write_text(
        json.dumps(
            {"spec": dataclasses.asdict(spec), "budget": budget, "config": trained.config, "commit": trained.commit},
            indent=1,
        )
        + "\n"
    )
    return write_metrics(
        folder,
        {
            "spec": dataclasses.asdict(spec),
            "test": summary,
            "env_steps": trained.env_steps,
            "wall_s": trained.wall_s,
            "cpu_s": trained.cpu_s,
        },
    )


# -- the sweep ---------------------------------------------------------------------------------
#: Seconds for a cluster's port to accept a connection, then for its GCS to answer (together
#: under 10 s; Ray itself retries for a minute).
CONNECT_TIMEOUT_S, GCS_TIMEOUT_S = 3.0, 6.0
#: Largest embedded cluster: more CPUs than any machine it runs on.
MAX_CPUS = 4096
#: Asks a cluster's GCS for its id with Ray's own client; exit 3 (and the reason) if it cannot,
#: 4 if this Ray has no such client (then the probe is skipped).
_GCS_PROBE = """
import sys
try:
    from ray._raylet import GcsClient
except ImportError:
    sys.exit(4)
try:
    GcsClient(address=sys.argv[1]).cluster_id
except Exception as err:
    print(type(err).__name__, err, file=sys.stderr)
    sys.exit(3)
"""


def check_address(address: str | None) -> tuple[str, int] | None:
    """(host, port) of ``--address`` (``HOST:PORT`` or ``ray://HOST:PORT``), None for the embedded
    cluster or ``auto``; a one-line error for anything else."""
    if address is None or address == "auto":
        return None
    match = re.fullmatch(r"(?:ray://)?([A-Za-z0-9.-]+|\[[0-9A-Fa-f:.]+\]):([0-9]{1,5})", address)
    if match is None or not 1 <= int(match.group(2)) <= 65535:
        raise CableMJError(f"--address {show(address)} is not HOST:PORT, ray://HOST:PORT or auto")
    return match.group(1).strip("[]"), int(match.group(2))


def check_reachable(address: str, host_port: tuple[str, int], timeout: float = CONNECT_TIMEOUT_S) -> None:
    """One TCP connection to the cluster's port, so an unreachable host is an error in
    ``timeout`` seconds."""
    try:
        socket.create_connection(host_port, timeout=timeout).close()
    except OSError as err:
        reason = "no answer" if isinstance(err, TimeoutError) else (err.strerror or str(err))
        raise CableMJError(f"cannot reach the Ray cluster at {show(address)} ({reason} within {timeout:g} s)") from None


def check_gcs(address: str, timeout: float = GCS_TIMEOUT_S) -> None:
    """A Ray cluster answers at ``address`` (HOST:PORT of its GCS): asked in a child process
    with a deadline, since Ray's connection retries cannot be cut short in this one."""
    try:
        done = subprocess.run(
            [sys.executable, "-c", _GCS_PROBE, address], capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        raise CableMJError(
            f"the Ray cluster at {show(address)} does not answer (no reply within {timeout:g} s)"
        ) from None
    if done.returncode == 3:
        reason = (done.stderr.strip().splitlines() or ["no reason given"])[-1][:200]
        raise CableMJError(f"no Ray cluster answers at {show(address)} ({reason})")


def check_sweep(out, budget: str, address: str | None, num_cpus: int | None) -> OutputFile:
    """Every sweep argument checked before Ray starts; returns the sweep folder's lock."""
    if budget not in BUDGETS:
        raise CableMJError(f"unknown budget {budget!r}; expected one of {BUDGETS}")
    if str(out) == "":
        raise CableMJError("--out: the sweep folder's path is empty")
    if num_cpus is not None and address is not None:
        raise CableMJError("--num-cpus sizes the embedded cluster; a cluster given by --address has its own")
    if num_cpus is not None and not 1 <= num_cpus <= MAX_CPUS:
        raise CableMJError(f"--num-cpus must lie in 1..{MAX_CPUS}, got {num_cpus}")
    lock = OutputFile(Path(out) / ".sweep", "--out sweep folder")  # checks --out is a directory we can write in
    host_port = check_address(address)
    if address is not None and host_port is not None:
        check_reachable(address, host_port)
        if not address.startswith("ray://"):  # a Ray Client server speaks another protocol than the GCS
            check_gcs(address)
    return lock


def _failure(spec: RunSpec, err: Exception) -> CableMJError:
    """A run's error, as the one line it carries, with the run it belongs to."""
    cause = getattr(err, "cause", None) or err
    if isinstance(cause, CableMJError):
        return CableMJError(f"run {spec.label}: {cause}")
    text = " ".join(str(cause).split())[:200]
    return CableMJError(f"run {spec.label} failed ({type(cause).__name__}: {text})")


@contextlib.contextmanager
def _terminate_as_interrupt():
    """SIGTERM ends the sweep as Ctrl-C does, so the embedded cluster is shut down with it."""

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _wait_all(ray, pending: dict, bar) -> None:
    """Collect the runs as they finish (``pending``: ref -> spec, emptied); the first failed run
    ends the sweep with its one-line error."""
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            spec = pending.pop(ref)
            try:
                ray.get(ref)
            except ray.exceptions.RayError as err:
                raise _failure(spec, err) from None
            bar.update()
            bar.set_postfix_str(spec.label)


def run_sweep(
    runs: list[RunSpec],
    out: str | Path,
    budget: str = "default",
    address: str | None = None,
    num_cpus: int | None = None,
    progress: bool = True,
) -> list[dict]:
    """Every unfinished run as a Ray task (one CPU each); one progress bar; the metrics of all.
    Arguments are checked before Ray starts; one sweep at a time holds ``out``."""
    lock = check_sweep(out, budget, address, num_cpus)
    if budget == "shipped":
        for spec in runs:
            shipped_recipe(spec)  # a one-line error before Ray starts
    try:
        import ray
    except ModuleNotFoundError:
        raise CableMJError("the sweep runs on Ray: pip install 'cable_mj[sweep]'") from None
    from tqdm import tqdm

    out = Path(out)
    with claim(lock):
        todo = [s for s in runs if _verified(s, out) is None]  # missing, damaged or planted: (re)train
        if todo:
            started = not ray.is_initialized()
            if started:
                try:
                    ray.init(
                        address=address,
                        num_cpus=None if address else num_cpus,
                        include_dashboard=False,
                        log_to_driver=False,
                        configure_logging=False,
                    )
                except ConnectionError as err:
                    raise CableMJError(
                        f"cannot join the Ray cluster at {show(address)} ({' '.join(str(err).split())[:200]})"
                    ) from None
            remote = ray.remote(num_cpus=1)(run_one)
            pending = {remote.remote(s, str(out.resolve()), budget): s for s in todo}
            bar = tqdm(
                total=len(runs),
                initial=len(runs) - len(todo),
                disable=not progress,
                unit="run",
                desc="sweep",
                file=sys.stderr,
            )
            try:
                with _terminate_as_interrupt():  # after ray.init, which installs its own SIGTERM handler
                    _wait_all(ray, pending, bar)
            finally:
                bar.close()
                for ref in pending:  # on a joined cluster the others would train on for nobody
                    with contextlib.suppress(Exception):
                        ray.cancel(ref, force=True)
                if started:
                    ray.shutdown()
    done = [_verified(s, out) for s in runs]
    if None in done:
        raise CableMJError(f"run {runs[done.index(None)].label} wrote files that do not check out; rerun the sweep")
    return [d for d in done if d is not None]


def _verified(spec: RunSpec, out: Path) -> dict | None:
    """The run's verified metrics, or None when its folder holds no finished run that checks out."""
    try:
        return load_run(spec.folder(out), out, sweep_methods(), BUDGETS)
    except DamagedRun:
        return None
