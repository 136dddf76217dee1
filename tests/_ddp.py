"""Data-parallel helpers for tests/test_accelerate.py.

Run as a script (``accelerate launch ... tests/_ddp.py <lerobot-train flags>``), this is LeRobot's lerobot-train,
the very function its console script runs, observed in each process: how many times ``ARIELPolicy.update``
ran, the dataset frames of the first batch, the parameters before the first step and at the end. Each process
saves them to ``$ARIEL_DDP_PROBE/rank<RANK>.pt``.

``grad_worker`` is one process of a two-process gloo group that runs one DDP forward and backward on its shard
of a batch and saves the gradients it ends with.
"""

import os
import sys
from pathlib import Path

import torch

STATE, ENV = "observation.state", "observation.environment_state"
TASKS = ["put the duck in the bowl", "take the duck out of the bowl"]


def tiny_policy():
    """An mlp ariel policy on state + environment state whose critics are far from their near-zero init, so
    the AWAC weights are far from uniform."""
    from lerobot.configs.types import FeatureType, PolicyFeature

    from lerobot_ariel.policies.ariel import ARIELConfig, ARIELPolicy

    config = ARIELConfig(
        encoder="mlp",
        input_features={STATE: PolicyFeature(FeatureType.STATE, (16,)), ENV: PolicyFeature(FeatureType.ENV, (28,))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (7,))},
        tasks=list(TASKS),
        mlp_hidden_dims=[32, 32],
        device="cpu",
        push_to_hub=False,
    )
    torch.manual_seed(0)
    policy = ARIELPolicy(config)
    with torch.no_grad():
        for p in [*policy.q1.parameters(), *policy.q2.parameters()]:
            p.normal_(0.0, 0.3)
    return policy.train()


def tiny_batch(b: int = 32) -> dict:
    """(s, s') batch; three transitions without s' (episode ends), all in the first half."""
    g = torch.Generator().manual_seed(1)
    pad = torch.zeros(b, 2, dtype=torch.bool)
    pad[[1, 5, 9], 1] = True
    batch = {
        STATE: torch.randn(b, 2, 16, generator=g),
        ENV: torch.randn(b, 2, 28, generator=g),
        "action": torch.rand(b, 7, generator=g) * 2 - 1,
        "next.reward": (torch.rand(b, generator=g) > 0.5).float(),
        "next.done": torch.zeros(b, dtype=torch.bool),
        "task": [TASKS[i % 2] for i in range(b)],
        f"{STATE}_is_pad": pad,
        f"{ENV}_is_pad": pad,
    }
    return batch


def shard(batch: dict, rank: int, world: int) -> dict:
    n = len(batch["task"]) // world
    return {k: v[rank * n : (rank + 1) * n] for k, v in batch.items()}


def mean_action(self, mean, log_std):
    """``GaussianActor.sample`` without the noise (a' = pi's mean), so one process and two compare exactly."""
    return mean


def grad_worker(rank: int, world: int, store: str, out: str) -> None:
    import torch.distributed as dist
    from torch.nn.parallel import DistributedDataParallel

    torch.set_num_threads(1)
    dist.init_process_group("gloo", init_method=f"file://{store}", rank=rank, world_size=world)
    try:
        from lerobot_ariel.policies.ariel.networks import GaussianActor

        GaussianActor.sample = mean_action  # this process only
        policy = tiny_policy()
        # as lerobot-train wraps it (lerobot_train.py: DistributedDataParallelKwargs(find_unused_parameters=True))
        ddp = DistributedDataParallel(policy, find_unused_parameters=True)
        loss, info = ddp(shard(tiny_batch(), rank, world))
        loss.backward()
        grads = {n: p.grad.clone() for n, p in policy.named_parameters() if p.grad is not None}
        torch.save({"grads": grads, "info": info}, Path(out) / f"rank{rank}.pt")
    finally:
        dist.destroy_process_group()


def _probe_lerobot_train() -> None:
    import accelerate
    import torch.distributed as dist
    from lerobot.scripts.lerobot_train import main

    from lerobot_ariel.policies.ariel.modeling_ariel import ARIELPolicy

    seen: dict = {"updates": 0, "forwards": 0}
    update, forward = ARIELPolicy.update, ARIELPolicy.forward

    def counted_update(self):
        seen["updates"] += 1
        seen["policy"] = self
        return update(self)

    def observed_forward(self, batch, *args, **kwargs):
        if seen["forwards"] == 0:
            seen["first_index"] = batch["index"].detach().cpu().clone()
            seen["initial"] = {k: v.detach().clone() for k, v in self.state_dict().items()}
        seen["forwards"] += 1
        return forward(self, batch, *args, **kwargs)

    def end_training(self):
        """lerobot-train's last call, after its last checkpoint and barrier: save what this process saw, wait for
        the other, and leave without the teardown. The teardown can deadlock: once end_training has destroyed
        the gloo group, freeing the DDP wrapper (train()'s frame) runs ~ProcessGroupGloo, which joins gloo's
        worker thread while holding the GIL, and that thread may need the GIL to free a tensor of a finished
        collective (gdb on a hung rank, 2026-12-24: Reducer::~Reducer -> ~ProcessGroupGloo -> thread::join in
        the main thread, ~AsyncBarrierWork -> decref_pyobject -> take_gil in pt_gloo_runloop)."""
        policy = seen.pop("policy")
        seen["final"] = {k: v.detach().clone() for k, v in policy.state_dict().items()}
        seen["tau"] = policy.config.tau
        torch.save(seen, Path(os.environ["ARIEL_DDP_PROBE"]) / f"rank{os.environ.get('RANK', '0')}.pt")
        if dist.is_initialized():
            dist.barrier()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)

    ARIELPolicy.update, ARIELPolicy.forward = counted_update, observed_forward
    accelerate.Accelerator.end_training = end_training
    main()
    raise SystemExit("lerobot-train returned without calling Accelerator.end_training")


if __name__ == "__main__":
    sys.argv[0] = "lerobot-train"
    _probe_lerobot_train()
