"""RichProgressCallback: a rich progress bar over a stable-baselines3 training run."""

from __future__ import annotations

from rich.progress import Progress, TaskID
from stable_baselines3.common.callbacks import BaseCallback


class RichProgressCallback(BaseCallback):
    """Shows environment steps done out of ``total_steps`` on the terminal.

    stable-baselines3's own ``progress_bar=True`` needs tqdm, which roboctl does not depend
    on; rich is already a dependency.

    Args:
        total_steps: The training budget [environment steps].
        description: Label of the bar.
    """

    def __init__(self, total_steps: int, description: str = "training") -> None:
        super().__init__()
        self.total_steps = total_steps
        self.description = description
        self._progress: Progress | None = None
        self._task: TaskID | None = None

    def _on_training_start(self) -> None:
        self._progress = Progress()
        self._progress.start()
        self._task = self._progress.add_task(self.description, total=self.total_steps)

    def _on_step(self) -> bool:
        if self._progress is not None and self._task is not None:
            self._progress.update(self._task, completed=self.num_timesteps)
        return True

    def _on_training_end(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None
