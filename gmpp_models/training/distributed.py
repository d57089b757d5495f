"""DDP through torchrun: process-group setup from the environment torchrun sets, and small reductions.

    torchrun --nproc_per_node 4 -m cli.main train --data multidex.h5 --model geomatch ...

Backend gloo on CPU, nccl on GPU; each process uses cuda:LOCAL_RANK. Without WORLD_SIZE (> 1) in the
environment everything runs in one process and the helpers are no-ops.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class Distributed:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def setup(device_type: str) -> Distributed:
    """Join the process group torchrun describes (RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR/PORT)."""
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    if world_size <= 1:
        return Distributed()
    rank, local_rank = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    if not dist.is_initialized():
        backend = "nccl" if device_type == "cuda" else "gloo"
        if device_type == "cuda":
            torch.cuda.set_device(local_rank)
        dist.init_process_group(backend=backend, rank=rank, world_size=world_size)
    return Distributed(rank, world_size, local_rank)


def teardown(state: Distributed) -> None:
    if state.enabled and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()


def all_sum(tensor: torch.Tensor, state: Distributed) -> torch.Tensor:
    """Sum over processes (in place, returned)."""
    if state.enabled:
        dist.all_reduce(tensor, op=dist.ReduceOp.SUM)
    return tensor


def barrier(state: Distributed) -> None:
    if state.enabled:
        dist.barrier()
