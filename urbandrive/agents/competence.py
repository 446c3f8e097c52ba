"""Stop training when the agent is competent: periodic deterministic evaluation in a
second process, on the other core, while training goes on.

Every ``every`` episodes (from episode ``start_after``) the trainer takes a snapshot of
the model (``model.save`` to memory) and sends its policy weights to an evaluation
worker. The worker holds its own env (libsumo runs one simulation per process) and a
copy of the policy, drives ``episodes`` deterministic episodes on the validation seeds
``seed .. seed + episodes - 1`` (apart from the test seeds 1000-1019 of the pipeline's
evaluation) and answers with the successes. The first snapshot, in episode order,
whose success rate reaches ``threshold`` is the run's result: its saved bytes become
``final.zip``, so the agent that passed is the agent that is kept, even though training
went on while it was being evaluated. The choice does not depend on how fast either
process ran: every snapshot is evaluated in turn until one passes.

Why not SB3's ``EvalCallback`` with ``StopTrainingOnRewardThreshold``: it evaluates in
the training process, between training steps, so training waits for it on the same
core; it needs a second env in that process, which libsumo cannot give (one simulation
per process); and it stops on a mean reward, where the task's definition of done is the
success rate.
"""

from __future__ import annotations

import contextlib
import io
import multiprocessing
import os
import signal
import sys
from collections import Counter
from dataclasses import asdict, dataclass
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from urbandrive.errors import ConfigError

VALIDATION_SEED = 2000  # episode seeds of the periodic evaluation (the test uses 1000+)


@dataclass
class CompetenceSettings:
    """When to evaluate and what counts as competent."""

    threshold: float = 1.0  # success rate over the evaluation episodes to stop at
    episodes: int = 10  # deterministic evaluation episodes per snapshot
    every: int = 5  # [training episodes] between snapshots
    start_after: int = 10  # [training episodes] before the first snapshot
    seed: int = VALIDATION_SEED

    def check(self) -> None:
        if not 0.0 < self.threshold <= 1.0:
            raise ConfigError(f"the success threshold must be in (0, 1], got {self.threshold}")
        if min(self.episodes, self.every) < 1 or self.start_after < 0:
            raise ConfigError("competence episodes and every must be positive, start_after"
                              " not negative")

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> CompetenceSettings:
        settings = cls(**config)
        settings.check()
        return settings

    def as_config(self) -> dict[str, Any]:
        return asdict(self)


def _worker(conn, run_config: dict[str, Any], settings: dict[str, Any]) -> None:
    """The evaluation process: builds its env once, then evaluates every saved model it
    receives (the trainer's own bytes, so loading them is safe) until it receives None."""
    from urbandrive.agents.evaluation import deterministic_policy, episodes_with_policy
    from urbandrive.agents.factory import check_algo
    from urbandrive.agents.vec import make_vec_env, worker_process_setup

    worker_process_setup()  # one torch thread; Ctrl-C is the trainer's
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # so is SIGTERM: the trainer closes it
    cls = check_algo(run_config["algo"], run_config.get("backend", "sb3"))
    holder = make_vec_env(run_config["env"], 1, run_config["seed"])
    env = holder.envs[0].unwrapped
    try:
        while (message := conn.recv()) is not None:
            episode, saved = message
            model = cls.load(io.BytesIO(saved), device="cpu")
            records = episodes_with_policy(env, deterministic_policy(model), settings["episodes"],
                                           settings["seed"], close=False)
            conn.send((episode, [record.as_row() for record in records]))
    except (EOFError, BrokenPipeError, ConnectionResetError, KeyboardInterrupt):
        pass  # the trainer has gone: nobody waits for this result
    finally:
        holder.close()


class CompetenceStop(BaseCallback):
    """Snapshots the model every few episodes, has them evaluated in a worker process,
    and stops training at the first that passes. Reads the episode count from the run's
    ``TrainingMonitor`` (it must come before this callback)."""

    def __init__(self, monitor, run_config: dict[str, Any],
                 settings: CompetenceSettings) -> None:
        super().__init__()
        self.monitor = monitor
        self.settings = settings
        self.run_config = run_config
        self.pending: dict[int, bytes] = {}  # episode -> saved model of the snapshot
        self.results: list[dict[str, Any]] = []  # one per evaluated snapshot, in order
        self.passed: tuple[int, bytes] | None = None
        self._next = max(settings.start_after, monitor.episodes + 1)
        self._process = None
        self._conn = None

    # -- worker ----------------------------------------------------------------------
    def _on_training_start(self) -> None:
        import torch

        # the worker takes a core: a trainer on more threads than it has cores left
        # loses more to contention than it gains (docs/bench/grad_step.md)
        torch.set_num_threads(max(1, (os.cpu_count() or 1) - 1))
        context = multiprocessing.get_context("forkserver")
        self._conn, child = context.Pipe()
        self._process = context.Process(target=_worker, daemon=True, args=(
            child, self.run_config, self.settings.as_config()))
        self._process.start()
        child.close()

    def _on_training_end(self) -> None:
        """Wait for the snapshots still being evaluated (one of them may pass), unless
        training was interrupted."""
        while self.pending and self.passed is None and self._process.is_alive() and \
                self.monitor.stop_signal is None:
            self._receive(block=True)
        self.close()

    def close(self) -> None:
        """Ends the worker. One still evaluating a snapshot nobody waits for any more
        (training stopped or was interrupted) is killed at once: it ignores SIGTERM, and
        finishing its episodes would only delay the run."""
        if self._conn is None:
            return
        with contextlib.suppress(BrokenPipeError, ConnectionResetError, OSError):
            self._conn.send(None)
        if self.pending:
            self._process.kill()
        self._process.join(timeout=10)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(timeout=5)
        self._conn.close()
        self._conn = None

    # -- per step ----------------------------------------------------------------------
    def _on_step(self) -> bool:
        if self._conn is None:  # the worker died: training goes on to the budget
            return True
        if self.monitor.episodes >= self._next:
            self._submit(self.monitor.episodes)
            self._next = self.monitor.episodes + self.settings.every
        if self.pending and self._conn.poll():
            self._receive(block=False)
        return self.passed is None

    def _submit(self, episode: int) -> None:
        buffer = io.BytesIO()
        self.model.save(buffer)
        self.pending[episode] = buffer.getvalue()
        try:
            self._conn.send((episode, self.pending[episode]))
        except (BrokenPipeError, ConnectionResetError, OSError):
            self._worker_died()

    def _receive(self, block: bool) -> None:
        if not block and not self._conn.poll():
            return
        try:
            episode, rows = self._conn.recv()
        except (EOFError, ConnectionResetError):
            self._worker_died()
            return
        saved = self.pending.pop(episode)
        successes = sum(bool(row["success"]) for row in rows)
        result = {"episode": episode, "successes": successes, "episodes": len(rows),
                  "reasons": dict(Counter(row["reason"] for row in rows))}
        self.results.append(result)
        self.monitor.note_evaluation(f"{successes}/{len(rows)}@{episode}")
        if successes >= self.settings.threshold * len(rows) - 1e-9 and self.passed is None:
            self.passed = (episode, saved)


    def _worker_died(self) -> None:
        """Go on without the stop: the run still trains to its budget and loses nothing."""
        self._process.join(timeout=5)
        if self.monitor.stop_signal is None:
            tqdm.write(f"the competence evaluation worker ended (exit code"
                       f" {self._process.exitcode}); training goes on to the budget without"
                       " the stop on competence", file=sys.stderr)
        self.pending.clear()
        self._conn = None
