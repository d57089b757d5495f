"""Per-epoch metrics: accumulated as sums over batches (and processes), written to metrics.csv and, when
the tensorboard package is installed, to TensorBoard event files."""

from __future__ import annotations

import csv
from pathlib import Path

import torch

# accumulated per epoch, in this order (a fixed layout so that one all-reduce sums them over processes)
SUMS = (
    "contact_sum",
    "contact_count",
    "ar_sum",
    "ar_count",
    "contact_top1_kp0",
    "contact_top1_kp0_total",
    "contact_top1",
    "contact_top1_total",
    "ar_top1",
    "ar_top1_total",
    "embedding_norm",
    "batches",
    "samples",
)


class EpochSums:
    """Running sums of one epoch's losses, hit counts and diagnostics."""

    def __init__(self, device: torch.device):
        self.values = torch.zeros(len(SUMS), dtype=torch.float64, device=device)

    def add(self, terms, counts: dict, embedding_norm: torch.Tensor, samples: int) -> None:
        update = {
            "contact_sum": terms.contact_sum,
            "contact_count": terms.contact_count,
            "ar_sum": terms.ar_sum,
            "ar_count": terms.ar_count,
            "embedding_norm": embedding_norm,
            **counts,
        }
        row = torch.stack(
            [update[name].detach().double() if name in update else torch.zeros((), dtype=torch.float64, device=self.values.device) for name in SUMS]
        )
        row[SUMS.index("batches")] = 1.0
        row[SUMS.index("samples")] = float(samples)
        self.values += row

    def summary(self, prefix: str, contact_weight: float, ar_weight: float) -> dict[str, float]:
        """Means over the epoch: losses per entry, hit rates over active keypoints, mean |embedding|."""
        v = dict(zip(SUMS, self.values.tolist()))
        if v["batches"] == 0:
            return {}

        def ratio(a: str, b: str) -> float:
            return v[a] / v[b] if v[b] else float("nan")

        contact, ar = ratio("contact_sum", "contact_count"), ratio("ar_sum", "ar_count")
        return {
            f"{prefix}_loss": contact_weight * contact + ar_weight * ar,
            f"{prefix}_contact_loss": contact,
            f"{prefix}_ar_loss": ar,
            f"{prefix}_contact_top1_kp0": ratio("contact_top1_kp0", "contact_top1_kp0_total"),
            f"{prefix}_contact_top1": ratio("contact_top1", "contact_top1_total"),
            f"{prefix}_ar_top1": ratio("ar_top1", "ar_top1_total"),
            f"{prefix}_embedding_norm": v["embedding_norm"] / v["batches"],
            f"{prefix}_grasps": int(v["samples"]),
        }


class MetricsWriter:
    """metrics.csv (one row per epoch; rewritten from the history on resume) and optional TensorBoard."""

    def __init__(self, out: Path, history: list[dict], tensorboard: bool):
        self.path = Path(out) / "metrics.csv"
        self.rows = list(history)
        self.tensorboard_status = "off"
        self._writer = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:
                self.tensorboard_status = "not installed (pip install tensorboard)"
            else:
                self._writer = SummaryWriter(str(Path(out) / "tensorboard"), purge_step=len(self.rows) + 1)
                self.tensorboard_status = str(Path(out) / "tensorboard")
        self._write_csv()

    def _write_csv(self) -> None:
        if not self.rows:
            return
        columns = list(dict.fromkeys(key for row in self.rows for key in row))
        temporary = self.path.with_name(".metrics.csv.partial")
        with open(temporary, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns)
            writer.writeheader()
            writer.writerows(self.rows)
        temporary.replace(self.path)

    def add(self, row: dict) -> None:
        self.rows.append(row)
        self._write_csv()
        if self._writer is not None:
            for key, value in row.items():
                if key != "epoch" and isinstance(value, (int, float)):
                    self._writer.add_scalar(key, value, row["epoch"])
            self._writer.flush()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
