"""Training-time bookkeeping: one CSV row per episode, a progress bar, periodic
checkpoints, the episode budget, and a clean stop on Ctrl-C / SIGTERM."""

from __future__ import annotations

import signal
import sys
import time
from collections import deque

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from urbandrive.agents.run import RunDir
from urbandrive.metrics import EpisodeTracker


class TrainingMonitor(BaseCallback):
    """Records episodes from the env infos and stops at the episode budget or on a
    signal. Checkpoints every ``checkpoint_every`` episodes."""

    def __init__(self, run: RunDir, budget_episodes: int | None, checkpoint_every: int,
                 start_episode: int = 0, start_wall: float = 0.0, start_train: float = 0.0,
                 progress: bool = True):
        super().__init__()
        self.run = run
        self.budget = budget_episodes
        self.checkpoint_every = checkpoint_every
        self.episodes = start_episode
        self.wall_offset = start_wall  # [s] wall time of earlier sessions of this run
        self.train_time = start_train  # [s] of it spent in gradient updates
        self._rollout_end: float | None = None
        self.stop_signal: int | None = None
        self.progress = progress
        self._returns: deque[float] = deque(maxlen=10)
        self._evaluation = ""  # the latest periodic evaluation, e.g. "8/10@35"
        self.lost_episodes = 0  # this session's episodes lost to a restarted env worker
        self.lost_before = 0  # ... and earlier sessions' (from state.json)

    # -- lifecycle -------------------------------------------------------------------
    def _on_training_start(self) -> None:
        self._start = time.perf_counter()
        self._start_steps = self.model.num_timesteps
        self._trackers = [EpisodeTracker() for _ in range(self.training_env.num_envs)]
        self._bar = tqdm(total=self.budget, initial=self.episodes, unit="ep", desc="train",
                         disable=not self.progress, dynamic_ncols=True)
        self._old_handlers = {sig: signal.signal(sig, self._request_stop)
                              for sig in (signal.SIGINT, signal.SIGTERM)}

    def _on_training_end(self) -> None:
        self.close()

    def close(self) -> None:
        """Restore the signal handlers and end the progress bar's line (also when training
        stopped with an error, so the error starts on its own line)."""
        for sig, handler in getattr(self, "_old_handlers", {}).items():
            signal.signal(sig, handler)
        self._old_handlers = {}
        if hasattr(self, "_bar"):
            self._bar.close()

    def _request_stop(self, signum, _frame) -> None:
        self.stop_signal = signum
        tqdm.write("stopping: a checkpoint is written before exit", file=sys.stderr)

    @property
    def wall_time(self) -> float:
        """[s] training wall time of the whole run, earlier sessions included."""
        return self.wall_offset + time.perf_counter() - self._start

    @property
    def budget_reached(self) -> bool:
        return self.budget is not None and self.episodes >= self.budget

    def _on_rollout_end(self) -> None:
        self._rollout_end = time.perf_counter()

    def _on_rollout_start(self) -> None:
        if self._rollout_end is not None:  # SB3 trains between two rollouts
            self.train_time += time.perf_counter() - self._rollout_end
            self._rollout_end = None

    # -- per step --------------------------------------------------------------------
    def _on_step(self) -> bool:
        rewards, dones, infos = self.locals["rewards"], self.locals["dones"], self.locals["infos"]
        for index, tracker in enumerate(self._trackers):
            info = infos[index]
            if info.get("lost_episode"):  # its worker died and was restarted: no record
                tracker.reset()
                self.lost_episodes += 1
                tqdm.write(f"env {index}'s worker died: its episode is lost and the worker"
                           f" restarted ({self.lost_episodes} lost)", file=sys.stderr)
                continue
            truncated = bool(info.get("TimeLimit.truncated", False)) or \
                info.get("reason") == "time_limit"
            record = tracker.update(float(rewards[index]), bool(dones[index]) and not truncated,
                                    truncated, info)
            if record is not None and not self.budget_reached:
                self._finish_episode(record)
        return self.stop_signal is None and not self.budget_reached

    def note_evaluation(self, text: str) -> None:
        """Show the latest periodic evaluation ("successes/episodes@episode") on the bar."""
        self._evaluation = text
        self._show()

    def _show(self, **extra: str) -> None:
        postfix = {"ret10": f"{np.mean(self._returns):.1f}" if self._returns else "-"}
        postfix.update(getattr(self, "_postfix", {}), **extra)
        self._postfix = {k: v for k, v in postfix.items() if k != "ret10"}
        if self._evaluation:
            postfix["eval"] = self._evaluation
        self._bar.set_postfix(postfix)

    def _finish_episode(self, record) -> None:
        self.episodes += 1
        self._returns.append(record.episode_return)
        self.run.append_episode({**record.as_row(), "episode": self.episodes,
                                 "return": record.episode_return,
                                 "timesteps": self.model.num_timesteps,
                                 "wall_time": round(self.wall_time, 3),
                                 "train_time": round(self.train_time, 3)})
        rate = (self.model.num_timesteps - self._start_steps) / max(
            time.perf_counter() - self._start, 1e-9)
        self._bar.update(1)
        self._show(sps=f"{rate:.0f}", last=record.reason)
        if self.checkpoint_every and self.episodes % self.checkpoint_every == 0:
            self.run.save_checkpoint(self.model, self.episodes, self.wall_time,
                                     lost_episodes=self.total_lost)

    @property
    def total_lost(self) -> int:
        """Episodes lost to restarted env workers over the whole run."""
        return self.lost_before + self.lost_episodes
