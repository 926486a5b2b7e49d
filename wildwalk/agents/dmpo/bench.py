"""Learner and actor speed: SGD steps/s (blind and vision networks) and batch-1 inference latency.

``wildwalk bench`` calls ``run_all()``; each function also runs alone. The observation specs are the OP3 agents':
262 proprioceptive numbers (Table 1 with the 5-step histories) and, for vision, two stacked 64x64 RGB frames;
20 actions. Batches are random data — speed does not depend on the values.
"""

from __future__ import annotations

import os
import time

import gymnasium
import numpy as np

from wildwalk.agents.dmpo.agent import DMPOAgent
from wildwalk.agents.dmpo.config import DMPOConfig
from wildwalk.types import Batch

PROPRIO_DIM, ACTION_DIM, IMAGE_SHAPE = 262, 20, (64, 64, 6)


def observation_space(kind: str) -> gymnasium.spaces.Dict:
    spaces = {"proprio": gymnasium.spaces.Box(-np.inf, np.inf, (PROPRIO_DIM,), np.float32)}
    if kind == "vision":
        spaces["pixels"] = gymnasium.spaces.Box(0, 255, IMAGE_SHAPE, np.uint8)
    elif kind != "blind":
        raise ValueError(f"kind must be 'blind' or 'vision', got {kind!r}")
    return gymnasium.spaces.Dict(spaces)


ACTION_SPACE = gymnasium.spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)


def random_batch(space: gymnasium.spaces.Dict, batch_size: int, rng: np.random.Generator) -> Batch:
    def obs():
        return {k: (rng.integers(0, 256, (batch_size, *s.shape), dtype=np.uint8) if s.dtype == np.uint8
                    else rng.standard_normal((batch_size, *s.shape), dtype=np.float32))
                for k, s in space.spaces.items()}

    return Batch(obs(), rng.uniform(-1, 1, (batch_size, ACTION_DIM)).astype(np.float32),
                 rng.standard_normal(batch_size).astype(np.float32),
                 np.full(batch_size, 0.99**5, np.float32), obs())


def learner_sgd_per_s(kind: str, batch_size: int = 32, seconds: float = 10.0, config: DMPOConfig | None = None,
                      min_steps: int = 5, count_flops: bool = False) -> dict:
    """Median SGD steps/s over 1-second windows after compilation (and 2 warm-up calls).

    Also reports the process CPU time per step and the load average: on a shared machine the wall-clock rate
    falls with the load, CPU ms per step much less so."""
    config = (config or DMPOConfig()).replace(batch_size=batch_size)
    space = observation_space(kind)
    agent = DMPOAgent(config, space, ACTION_SPACE, seed=0)
    rng = np.random.default_rng(0)
    k = config.steps_per_call  # as the runners call it: chunks of this many steps per jitted call
    chunks = [[random_batch(space, batch_size, rng) for _ in range(k)] for _ in range(2)]
    t0 = time.perf_counter()
    agent.learner.step_many(chunks[0])
    compile_s = time.perf_counter() - t0
    agent.learner.step_many(chunks[1])
    load_before = os.getloadavg()[0]
    rates, steps, start, cpu_start = [], 0, time.perf_counter(), time.process_time()
    window_start, window_steps = start, 0
    while time.perf_counter() - start < seconds or steps < min_steps:
        agent.learner.step_many(chunks[(steps // k) % len(chunks)])
        steps += k
        window_steps += k
        now = time.perf_counter()
        if now - window_start >= 1.0:
            rates.append(window_steps / (now - window_start))
            window_start, window_steps = now, 0
    if not rates:
        rates.append(steps / (time.perf_counter() - start))
    cpu_ms = (time.process_time() - cpu_start) / steps * 1e3
    out = {"kind": kind, "batch_size": batch_size, "sgd_per_s": float(np.median(rates)), "steps": steps,
           "compile_s": compile_s, "cpu_ms_per_step": cpu_ms, "cpus": os.cpu_count(),
           "load_average": max(load_before, os.getloadavg()[0])}
    if count_flops:  # on request: counting compiles the step once more (a minute for a vision learner on CPU)
        flops = step_flops(agent, chunks[0][0])
        out.update(gflop_per_step=flops / 1e9, gflop_per_cpu_s=flops / cpu_ms / 1e6)
    return out


def step_flops(agent: DMPOAgent, batch: Batch) -> float:
    """Floating-point operations of one compiled learner step, as XLA's cost analysis counts them. With the rate it
    says how close the learner is to what the CPU can do at all (``matmul_gflop_per_s``): far below it, the time
    goes to overheads worth cutting; near it, only fewer FLOPs (smaller networks, fewer samples) or another
    machine make the learner faster."""
    from wildwalk.agents.dmpo.learner import _as_jax_batch, jitted_sgd_step

    learner = agent.learner
    step = jitted_sgd_step(learner.networks, learner.config)  # the learner's own jitted step (lowering runs nothing)
    cost = step.lower(learner.state, _as_jax_batch(batch)).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost  # a list of one dict in older JAX versions
    return float(cost.get("flops", float("nan")))


def matmul_gflop_per_s(rows: int = 640, width: int = 256, seconds: float = 2.0) -> float:
    """GFLOP per CPU-second of one jitted (rows x width) @ (width x width) float32 product — the critic's largest
    layer on the E-step's 20 samples x batch 32: about the best rate a learner step made of such layers can reach
    on this machine (per CPU-second, so the figure means the same under load)."""
    import jax
    import jax.numpy as jnp

    a, b = jnp.ones((rows, width), jnp.float32), jnp.ones((width, width), jnp.float32)
    product = jax.jit(lambda a, b: a @ b)
    jax.block_until_ready(product(a, b))
    calls, start, cpu_start = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        for _ in range(50):
            out = product(a, b)
        jax.block_until_ready(out)
        calls += 50
    return 2.0 * rows * width * width * calls / (time.process_time() - cpu_start) / 1e9


def vision_step_breakdown_ms(batch_size: int = 32, reps: int = 20, config: DMPOConfig | None = None) -> dict:
    """Where a vision learner step's time goes: median ms of each piece, jitted alone, at ``batch_size``.

    ``copy`` host-to-device of one batch; ``augment`` the DrQ shift of o and o'; ``encoder_forward`` one encoder
    pass (a step makes three: online at o', target at o', online at o); ``encoder_forward_backward`` the online
    pass at o with its gradient (the critic's); ``step`` one whole ``sgd_step``. What the step spends beyond
    ``2·encoder_forward + encoder_forward_backward`` is the MLPs, the 20-sample E-step and the optimisers."""
    import jax
    import jax.numpy as jnp

    from wildwalk.agents.dmpo.augment import shift_observation
    from wildwalk.agents.dmpo.learner import _as_jax_batch

    config = (config or DMPOConfig()).replace(batch_size=batch_size)
    space = observation_space("vision")
    agent = DMPOAgent(config, space, ACTION_SPACE, seed=0)
    learner, networks = agent.learner, agent.learner.networks
    batch = _as_jax_batch(random_batch(space, batch_size, np.random.default_rng(0)))
    on_device = jax.device_put(batch)
    params = learner.state.params["encoder"]
    keys = networks.spec.image_keys
    pad = max(config.image_shift, 4)

    forward = jax.jit(lambda p, o: networks.encoder.apply(p, o))
    forward_backward = jax.jit(jax.grad(lambda p, o: jnp.sum(networks.encoder.apply(p, o))))
    augment = jax.jit(lambda o, n, k: (shift_observation(o, keys, k, pad), shift_observation(n, keys, k, pad)))

    def timed(fn) -> float:
        jax.block_until_ready(fn())  # compile
        times = []
        for _ in range(reps):
            t = time.perf_counter()
            jax.block_until_ready(fn())
            times.append((time.perf_counter() - t) * 1e3)
        return float(np.median(times))

    key = jax.random.PRNGKey(0)
    out = {
        "copy": timed(lambda: jax.device_put(batch)),
        "augment": timed(lambda: augment(on_device.observation, on_device.next_observation, key)),
        "encoder_forward": timed(lambda: forward(params, on_device.observation)),
        "encoder_forward_backward": timed(lambda: forward_backward(params, on_device.observation)),
    }

    def one_step():
        learner.step(batch)
        return learner.state.steps

    out["step"] = timed(one_step)
    out["rest"] = out["step"] - 2 * out["encoder_forward"] - out["encoder_forward_backward"]
    return {"batch_size": batch_size, "ms": out, "load_average": os.getloadavg()[0]}


def inference_latency_ms(kind: str = "vision", n: int = 1000, config: DMPOConfig | None = None) -> dict:
    """Batch-1 ``policy.act`` latency (sampling, host noise, device copy and back), p50 / p99 over ``n`` calls."""
    space = observation_space(kind)
    agent = DMPOAgent(config or DMPOConfig(), space, ACTION_SPACE, seed=0)
    policy = agent.make_policy()
    rng = np.random.default_rng(0)
    obs = {k: v[0] for k, v in random_batch(space, 1, rng).observation.items()}
    for _ in range(20):
        policy.act(obs, rng, deterministic=False)
    times = []
    for _ in range(n):
        t = time.perf_counter()
        policy.act(obs, rng, deterministic=False)
        times.append((time.perf_counter() - t) * 1e3)
    return {"kind": kind, "p50_ms": float(np.percentile(times, 50)), "p99_ms": float(np.percentile(times, 99)),
            "load_average": os.getloadavg()[0]}


def run_all(seconds: float = 10.0) -> dict:
    """The figures `wildwalk bench` reports for the learner and the actor (default batch)."""
    batch = DMPOConfig().batch_size
    latency = inference_latency_ms("vision")
    blind, vision = learner_sgd_per_s("blind", batch, seconds), learner_sgd_per_s("vision", batch, seconds)
    # The reset-free blind preset's networks (experiments/blind_reset_free.json), one step per call (as before
    # steps_per_call existed) and in its chunks: the gain measured in the same run.
    preset = DMPOConfig(policy_hidden=(256, 256), critic_hidden=(256, 256), critic_layer_norm=True)
    preset_one = learner_sgd_per_s("blind", batch, seconds, preset.replace(steps_per_call=1))
    preset_chunked = learner_sgd_per_s("blind", batch, seconds, preset, count_flops=True)
    # CrossQ's critic (critic_batch_renorm) at the preset's width and at 1024: the price of the joint pass (it
    # scores o' with the online critic's gradient path) and of the wider critic CrossQ pairs it with.
    crossq = preset.replace(critic_layer_norm=False, critic_batch_renorm=True)
    crossq_256 = learner_sgd_per_s("blind", batch, seconds, crossq)
    crossq_1024 = learner_sgd_per_s("blind", batch, seconds, crossq.replace(critic_hidden=(1024, 1024)))
    # A pessimistic pair of critics (num_critics 2): the price of the second critic's passes.
    ensemble_2 = learner_sgd_per_s("blind", batch, seconds, preset.replace(num_critics=2))
    return {
        "learner_sgd_per_s_blind_preset_1_per_call": preset_one["sgd_per_s"],
        "learner_sgd_per_s_blind_preset": preset_chunked["sgd_per_s"],
        "learner_steps_per_call": preset.steps_per_call,
        "learner_sgd_per_s_blind_preset_crossq": crossq_256["sgd_per_s"],
        "learner_sgd_per_s_blind_preset_crossq_1024": crossq_1024["sgd_per_s"],
        "learner_sgd_per_s_blind_preset_2_critics": ensemble_2["sgd_per_s"],
        # How far the preset's learner is from compute-bound: its FLOPs per step at its CPU rate vs a plain matmul's.
        "learner_gflop_per_step_blind_preset": preset_chunked["gflop_per_step"],
        "learner_gflop_per_cpu_s_blind_preset": preset_chunked["gflop_per_cpu_s"],
        "cpu_matmul_gflop_per_s": matmul_gflop_per_s(),
        "learner_sgd_per_s_blind": blind["sgd_per_s"],
        "learner_sgd_per_s_vision": vision["sgd_per_s"],
        "learner_cpu_ms_per_step_blind": blind["cpu_ms_per_step"],
        "learner_cpu_ms_per_step_vision": vision["cpu_ms_per_step"],
        "learner_batch_size": batch,
        "learner_load_average": max(blind["load_average"], vision["load_average"]),
        "learner_vision_step_ms": vision_step_breakdown_ms(batch)["ms"],
        "inference_ms_p50": latency["p50_ms"],
        "inference_ms_p99": latency["p99_ms"],
    }


if __name__ == "__main__":
    import json
    import sys

    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
    for kind in ("blind", "vision"):
        for b in (32, 256):
            print(json.dumps(learner_sgd_per_s(kind, b, seconds)), flush=True)
    print(json.dumps(inference_latency_ms("vision")), flush=True)
