"""The training run's log: ``<out_dir>/log.csv`` (resume-safe), TensorBoard when installed, and the
loss curves ``loss.png``."""

from __future__ import annotations

import csv
import io
import sys
from pathlib import Path

from lenscope.atomic import write_text


def plot_log(csv_path: Path, png_path: Path) -> None:
    """A PNG of the total loss and the largest terms against the step, from ``log.csv``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lenscope.atomic import write_figure

    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    steps = [int(float(r["step"])) for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    ax.plot(steps, [float(r["loss"]) for r in rows], label="total", color="black", lw=1.5)
    for key in ("loss_world", "loss_ray", "loss_cam", "loss_quat", "loss_trans"):
        if key in rows[0]:
            ax.plot(steps, [float(r[key]) for r in rows], label=key[5:], lw=0.8)
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    write_figure(fig, png_path)


class RunLogger:
    """CSV log ``<out>/log.csv`` (on a resume, rows after the resume step are dropped first, by an
    atomic rewrite; then rows are appended) and TensorBoard when the ``tensorboard`` package is
    installed (``torch.utils.tensorboard`` needs it)."""

    def __init__(self, out_dir: Path, start_step: int, enabled: bool = True):
        self.enabled = enabled
        self.path = Path(out_dir) / "log.csv"
        self.fields: list[str] | None = None
        self.tb = None
        if not enabled:
            return
        if self.path.exists():
            with open(self.path, newline="") as f:
                reader = csv.DictReader(f)
                self.fields = reader.fieldnames
                keep = [r for r in reader if int(float(r["step"])) <= start_step]
            buf = io.StringIO()
            wr = csv.DictWriter(buf, fieldnames=self.fields or [])
            wr.writeheader()
            wr.writerows(keep)
            write_text(self.path, buf.getvalue())
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(Path(out_dir) / "tensorboard"))
        except ImportError:
            print("lenscope train: tensorboard is not installed; logging to CSV only", file=sys.stderr)

    def log(self, row: dict) -> None:
        if not self.enabled:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = self.fields is None
        if new:
            self.fields = list(row)
        with open(self.path, "a", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=self.fields, extrasaction="ignore")
            if new:
                wr.writeheader()
            wr.writerow(row)
        if self.tb is not None:
            for k, v in row.items():
                if k != "step":
                    self.tb.add_scalar(k, float(v), int(row["step"]))

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()
