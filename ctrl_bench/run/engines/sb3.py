"""The reference engine: one session of a deep agent trained by stable-baselines3 (or
sb3-contrib, or a user's off-policy class), tutored through the mixin
(:class:`ctrl_bench.agents.tutored.TutoredExploration`), with its greedy snapshot and
checkpoints (:mod:`ctrl_bench.run.protocol` for what it shares with the fast engine)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ctrl_bench.agents.tutor_use import ResidualEnv, residual_scale
from ctrl_bench.agents.tutor_use import make as make_use
from ctrl_bench.checks import NumericalFault, import_object
from ctrl_bench.run import protocol, records
from ctrl_bench.run.specs import DeepAgent, RunSpec
from ctrl_bench.run.store import STORE, checkpoint_path

POLICIES = {"mlp": "MlpPolicy", "cnn": "CnnPolicy"}  # algo.policy's short names


def greedy(model):
    """obs -> the model's greedy action (``deterministic=True``: the tutor never acts)."""
    if model.action_space.shape:  # a Box: the action vector
        return lambda obs: model.predict(obs, deterministic=True)[0]
    return lambda obs: int(model.predict(obs, deterministic=True)[0])


def build_model(a: DeepAgent, env, tutor, seed: int, use=None):
    """The tutored model of a deep agent on ``env``: its class (``a.model``) made tutored, DQN's
    family trained as A.1 trains DQN (a minibatch at every step, a constant epsilon, the target
    copied at each episode end by a callback), the others with their own settings
    (``a.kwargs``; a typed setting left None is the class's own default)."""
    from stable_baselines3.common.noise import NormalActionNoise

    from ctrl_bench.agents.tutored import tutored_class

    cls = tutored_class(import_object(a.model))
    kwargs = dict(a.kwargs)
    policy_kwargs: dict = dict(kwargs.pop("policy_kwargs", None) or {})
    if a.net_arch:
        policy_kwargs = {"net_arch": list(a.net_arch), **policy_kwargs}
    if "train_freq" in kwargs and isinstance(kwargs["train_freq"], list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])  # [1, episode] from YAML
    typed = dict(
        learning_rate=a.learning_rate,
        buffer_size=a.buffer_size,
        learning_starts=a.learning_starts,
        batch_size=a.batch_size,
        gamma=a.gamma,
    )
    common = dict(
        tutor=tutor,
        omega=a.omega,
        **({"tutor_use": use} if use is not None else {}),
        **{k: v for k, v in typed.items() if v is not None},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    if a.q_learner:
        if a.policy == "cnn":
            from ctrl_bench.agents.cnn import ThesisCNN

            policy_kwargs = {
                "features_extractor_class": ThesisCNN,
                "features_extractor_kwargs": {"features_dim": int(a.net_arch[0])},
                "net_arch": [],
                # the fused CPU Adam: a quarter of the default's time on this network, same maths
                "optimizer_kwargs": {"fused": True},
                **{k: v for k, v in policy_kwargs.items() if k != "net_arch"},  # n_quantiles
            }
        return cls(
            POLICIES[a.policy],
            env,
            train_freq=1,  # a minibatch at every step (A.1)
            gradient_steps=1,
            target_update_interval=2**62,  # the target is updated per episode, by a callback
            exploration_initial_eps=a.epsilon,  # constant epsilon^rl
            exploration_final_eps=a.epsilon,
            policy_kwargs=policy_kwargs,
            **common,
            **kwargs,
        )
    if a.action_noise > 0:  # TD3's Gaussian exploration noise
        n = int(np.prod(env.action_space.shape))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), a.action_noise * np.ones(n))
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    return cls(POLICIES.get(a.policy, a.policy), env, **common, **kwargs)


def run_deep_session(
    spec: RunSpec,
    session: int,
    seed: np.random.SeedSequence,
    progress=None,
    fingerprint: str | None = None,
):
    """Train a deep agent for E episodes; control metrics of the greedy snapshot (A.1, 5.4).

    With ``spec.checkpoint_every`` and ``spec.checkpoint_dir`` the session saves its whole
    training state every so many episodes and, when started again, continues from the last
    save: the records equal an uninterrupted run's.
    """
    import torch

    from ctrl_bench.agents.ctdqn import (
        Checkpoint,
        EpisodeRecorder,
        EpisodeTargetUpdate,
        restore_training_state,
    )

    torch.set_num_threads(1)  # one thread per session process
    a, sc = spec.agent, spec.scenario
    model_seed, eval_seed = protocol.split_seed(seed)
    env = sc.make_deep_env(spec.steps)
    eval_steps = sc.evaluation_steps(spec.steps)
    eval_env = sc.make_deep_env(eval_steps)
    tutor = sc.make_tutor(spec.tutor) if spec.tutor is not None else None

    def evaluate():
        return sc.evaluate(greedy(model), eval_env, eval_steps, eval_seed)

    use = make_use(a.tutor_use, a.omega, 1, spec.episodes * spec.steps, spec.steps,
                   getattr(sc, "goal_return", None))  # fmt: skip
    scale = residual_scale(a.tutor_use)
    if scale is not None:  # residual: the agent learns corrections of the tutor's action
        env, eval_env = ResidualEnv(env, tutor, scale), ResidualEnv(eval_env, tutor, scale)
        a, tutor = replace(a, omega=0.0), None
    model = build_model(a, env, tutor, model_seed, use)
    if spec.log_dir is not None:  # log=tensorboard: the library's own logger, as it trains
        from ctrl_bench.run.tblog import trainer_logger

        model.set_logger(trainer_logger(spec.log_dir, session))
    snapshot = {}

    def weights_finite() -> bool:
        return all(torch.isfinite(w).all() for w in model.policy.parameters())

    def on_episode(e, rec):
        fault = rec.tally.fault(session, weights_finite)
        if fault is not None:
            raise NumericalFault(fault)
        if e == a.snapshot_episode:
            snapshot["control"], snapshot["traj"] = evaluate()
        if progress is not None:
            progress(session, 1)

    rec = EpisodeRecorder(spec.episodes, on_episode)
    # A.1: DQN's target copied at each episode end; the others keep their own target updates
    callbacks = [EpisodeTargetUpdate(), rec] if a.q_learner else [rec]
    resumed = False
    if spec.checkpoint_every and spec.checkpoint_dir:
        path = checkpoint_path(spec.checkpoint_dir, session)
        state = STORE.load(path, spec, fingerprint)
        if state is not None:
            restore_training_state(model, env, state["training"])
            rec.tally.restore(state["out"], state["e"])
            snapshot.update(state["snapshot"])
            resumed = True
            STORE.resumed(path.parent, session, rec.e)
            if progress is not None:
                progress(session, rec.e)

        def save(training):
            STORE.save(path, protocol.checkpoint_payload(training, rec.tally, snapshot,
                                                         fingerprint))  # fmt: skip

        callbacks.append(Checkpoint(spec.checkpoint_every, save, rec, env))
    remaining = (spec.episodes - rec.e) * spec.steps
    model.learn(total_timesteps=remaining, callback=callbacks, reset_num_timesteps=not resumed)
    final = protocol.snapshot_or_final(snapshot, evaluate)
    raw = records.raw(session, rec.out, final["traj"], final["control"])
    if spec.save_model:
        raw["agent"] = agent_payload(model, a.model)
    return raw


def agent_payload(model, cls: str) -> dict:
    """A trained model as the run folder keeps it (:func:`ctrl_bench.run.store.save_agent`):
    stable-baselines3's own zip (``model.save``: no replay buffer), its class's import path."""
    import io

    buf = io.BytesIO()
    model.save(buf)
    return {"kind": "model", "zip": buf.getvalue(), "class": cls}
