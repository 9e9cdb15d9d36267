"""The fast deep engine (ctrl_bench.run.engines.lockstep): one update against stable-baselines3's,
who acts, determinism, and sessions that do not depend on their stack."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import scenario

from ctrl_bench.agents.tabular import SRC_GREEDY, SRC_RANDOM, SRC_TUTOR
from ctrl_bench.run.engines import lockstep as L
from ctrl_bench.run.records import LENGTH, SOURCES

TINY = ["sessions=3", "episodes=3", "steps=60", "algo.net_arch=[16]", "algo.buffer_size=500",
        "algo.batch_size=8", "algo.snapshot_episode=2"]  # fmt: skip


def _spec(*overrides, env="pendulum"):
    from ctrl_bench import build_spec, compose

    first = ["env=pendulum", "env.reward=gym"] if env == "pendulum" else [f"env={env}"]
    return build_spec(compose([*first, "algo=ctdqn", *TINY, *overrides], validate=False))


def _train(spec, indices=None):
    from ctrl_bench.run import run_group, session_seeds

    seeds = session_seeds(spec.seed, spec.sessions)
    indices = range(spec.sessions) if indices is None else indices
    raws = run_group(spec, [(i, seeds[i]) for i in indices])
    return {r["session"]: r for r in raws}


# --- one update, against stable-baselines3's DQN.train -----------------------------------------


def _sb3_model(seed=0, scale=1.0):
    from stable_baselines3.common.logger import configure

    from ctrl_bench.agents.ctdqn import CTDQN

    env = scenario("lunar").make_deep_env(50)
    model = CTDQN("MlpPolicy", env, learning_starts=0, buffer_size=200, batch_size=16,
                  learning_rate=1e-3, gamma=0.99, train_freq=1, gradient_steps=1,
                  target_update_interval=2**62, policy_kwargs={"net_arch": [32, 32]},
                  device="cpu", seed=seed)  # fmt: skip
    model.set_logger(configure(None, []))
    rng = np.random.default_rng(seed)
    for _ in range(60):  # transitions with terminal and time-limit ends
        obs = (scale * rng.normal(size=(1, 8))).astype(np.float32)
        done = rng.random() < 0.2
        info = [{"TimeLimit.truncated": bool(done and rng.random() < 0.5)}]
        model.replay_buffer.add(obs, (scale * rng.normal(size=(1, 8))).astype(np.float32),
                                np.array([[rng.integers(4)]]), np.array([rng.normal() * 50]),
                                np.array([done]), info)  # fmt: skip
    return model


def _linears(net):
    return [m for m in net.modules() if isinstance(m, torch.nn.Linear)]


@pytest.fixture
def one_thread():
    """torch on one thread for the test, as the engine trains (bits can depend on it)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _as_batch(data, sessions=1):
    def stack(x):
        return (
            torch.stack([x.float()] * sessions)
            if x.dtype != torch.int64
            else torch.stack([x] * sessions)
        )

    return (stack(data.observations), torch.stack([data.actions.long()] * sessions),
            stack(data.rewards), stack(data.next_observations), stack(data.dones))  # fmt: skip


@pytest.mark.parametrize("joint", [False, True], ids=["two-passes", "joint-pass"])
@pytest.mark.parametrize("scale", [1.0, 100.0], ids=["unclipped", "clipped"])
def test_one_update_matches_stable_baselines3_loss_gradients_adam_and_target(joint, scale):
    """Observations at scale 100 make every gradient norm exceed 10, so clipping acts."""
    model = _sb3_model(scale=scale)
    online = L.from_linear(_linears(model.q_net))
    target = L.from_linear(_linears(model.q_net_target))
    weights = None
    if joint:  # the engine's layout: one forward pass for both networks
        weights, online, target = L.paired(online, target)
    adam = L.StackedAdam(online, 1e-3)
    for update in range(3):  # Adam's bias correction at steps 1, 2, 3
        data = model.replay_buffer.sample(16)
        model.replay_buffer.sample = lambda *a, d=data, **k: d
        batch = _as_batch(data)
        pair = None
        if joint:
            x = torch.cat([batch[0], batch[3]])
            batch = (x[:1], batch[1], batch[2], x[1:], batch[4])
            pair = (weights, x)
        # the reference's loss and clipped gradients, by autograd on its own network
        with torch.no_grad():
            nq = model.q_net_target(data.next_observations).max(dim=1).values.reshape(-1, 1)
            y = data.rewards + (1 - data.dones) * 0.99 * nq
        q = torch.gather(model.q_net(data.observations), 1, data.actions.long())
        ref_loss = torch.nn.functional.smooth_l1_loss(q, y)
        model.q_net.zero_grad()
        ref_loss.backward()
        norm = torch.nn.utils.clip_grad_norm_(model.policy.parameters(), 10.0)
        assert (norm.item() > 10.0) == (scale > 1.0)  # clipping acts in the clipped case only
        ref_grads = L.from_linear([_Grad(m) for m in _linears(model.q_net)])
        model.q_net.zero_grad()
        grads, loss = L.td_gradients(online, target, batch, 0.99, joint=pair)
        assert loss[0].item() == pytest.approx(ref_loss.item(), rel=1e-6, abs=1e-6)
        for mine, ref in zip(grads, ref_grads, strict=True):
            np.testing.assert_allclose(mine.numpy(), ref.numpy(), rtol=0, atol=1e-6)
        adam.step([g.clone() for g in grads])
        model.train(gradient_steps=1, batch_size=16)  # DQN.train on the same minibatch
        assert model.logger.name_to_value["train/loss"] == pytest.approx(loss[0].item(), 1e-6)
        for mine, ref in zip(online, L.from_linear(_linears(model.q_net)), strict=True):
            np.testing.assert_allclose(mine.numpy(), ref.numpy(), rtol=0, atol=1e-6)
        if update == 1:  # the episode-end copy of the reference (EpisodeTargetUpdate)
            from stable_baselines3.common.utils import polyak_update

            polyak_update(model.q_net.parameters(), model.q_net_target.parameters(), 1.0)
            for pt, po in zip(target, online, strict=True):
                pt[0].copy_(po[0])
            for mine, ref in zip(target, L.from_linear(_linears(model.q_net_target)), strict=True):
                np.testing.assert_allclose(mine.numpy(), ref.numpy(), rtol=0, atol=1e-6)


class _Grad:
    """A Linear's gradient in a Linear's clothes, for :func:`L.from_linear`."""

    def __init__(self, m):
        self.weight, self.bias = m.weight.grad, m.bias.grad


def test_stacked_sessions_update_as_each_would_alone():
    model = _sb3_model()
    one = L.from_linear(_linears(model.q_net))
    other = L.init_params([8, 32, 32, 4], [7])
    two = [torch.cat([a, b]) for a, b in zip(one, other, strict=True)]
    data = model.replay_buffer.sample(16)
    solo_adam, pair_adam = L.StackedAdam(one, 1e-3), L.StackedAdam(two, 1e-3)
    L.td_update(one, [p.clone() for p in one], solo_adam, _as_batch(data), 0.99)
    L.td_update(two, [p.clone() for p in two], pair_adam, _as_batch(data, 2), 0.99)
    for a, b in zip(one, two, strict=True):
        np.testing.assert_allclose(a[0].numpy(), b[0].numpy(), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("S", [1, 5])
def test_the_joint_pass_gives_the_bits_of_two_passes(S, one_thread):
    """The engine runs the online and target networks in one batched GEMM per layer
    (:func:`L.paired`'s layout); each matrix of a batched GEMM is its own product, so the
    gradients are bit for bit those of the two separate passes."""
    sizes, B = [8, 128, 128, 4], 64
    online = L.init_params(sizes, list(range(S)))
    target = L.init_params(sizes, list(range(10, 10 + S)))
    weights, jo, jt = L.paired(online)
    assert all(torch.equal(o, t) for o, t in zip(jo, jt, strict=True))  # target = a copy
    for t, mine in zip(jt, target, strict=True):
        t.copy_(mine)  # through the view: the target networks now differ from the online
    assert all(torch.equal(w[S:], mine) for w, mine in zip(weights, target, strict=True))
    g = torch.Generator().manual_seed(1)
    x = torch.randn(2 * S, B, 8, generator=g)
    rest = (torch.randint(0, 4, (S, B, 1), generator=g), torch.randn(S, B, 1, generator=g))
    dones = (torch.rand(S, B, 1, generator=g) < 0.1).float()
    two, loss2 = L.td_gradients(online, target, (x[:S].clone(), *rest, x[S:].clone(), dones),
                                0.99)  # fmt: skip
    one, loss1 = L.td_gradients(jo, jt, (x[:S], *rest, x[S:], dones), 0.99,
                                ws=L.Workspace(jo, B), joint=(weights, x))  # fmt: skip
    with pytest.raises(ValueError, match="halves"):  # a pair not laid out as one stack
        L.td_gradients(online, target, (x[:S], *rest, x[S:], dones), 0.99,
                       joint=(weights, x))  # fmt: skip
    assert torch.equal(loss1, loss2)
    for a, b in zip(one, two, strict=True):
        assert torch.equal(a, b)


def test_the_compiled_clipping_is_torchs_per_session_and_keeps_nan_and_inf():
    """:func:`L._clip_grad_norm` against ``torch.nn.utils.clip_grad_norm_`` on each session's
    gradients alone, sessions at norms well below, just below, just above and well above
    10: to float32 rounding where it clips, bit for bit where it does not (a factor of one
    is skipped, as the torch path skipped it); a NaN gradient makes all of its session's NaN
    (its weights then turn NaN and the session stops), an infinite one zeroes the others and
    goes NaN itself, as in torch."""
    norms = [5.0, 10.0 * (1 - 1e-5), 10.0 * (1 + 1e-5), 20.0, 1.0, 1.0]
    S, shapes = len(norms), [(8, 16), (1, 16), (16, 4), (1, 4)]
    g = torch.Generator().manual_seed(3)
    grads = [torch.randn(S, *sh, generator=g, dtype=torch.float64) for sh in shapes]
    total = sum(t.pow(2).sum(dim=(1, 2)) for t in grads).sqrt()
    scale = (torch.tensor(norms, dtype=torch.float64) / total).view(S, 1, 1)
    grads = [(t * scale).float() for t in grads]  # session s at norms[s]
    grads[0][4, 0, 0] = float("nan")  # session 4: a NaN gradient
    grads[1][5, 0, 5] = float("inf")  # session 5: an infinite one
    ref = [[t[s].clone().requires_grad_() for t in grads] for s in range(S)]
    for s in range(S):
        for p in ref[s]:
            p.grad = p.detach().clone()
        torch.nn.utils.clip_grad_norm_(ref[s], L.MAX_GRAD_NORM)
    before = [t.clone() for t in grads]
    L._clip_grad_norm(tuple(t.numpy() for t in grads), L.MAX_GRAD_NORM)
    for s in range(S):
        for mine, p, old in zip((t[s] for t in grads), ref[s], (t[s] for t in before),
                                strict=True):  # fmt: skip
            np.testing.assert_allclose(mine.numpy(), p.grad.numpy(), rtol=1e-6, atol=0)
            assert torch.equal(mine, old) == (norms[s] < 10.0 and s < 4)  # skipped below 10
    assert all(torch.isnan(t[4]).all() for t in grads)  # NaN norm: NaN factor, as torch's
    assert torch.isnan(grads[1][5, 0, 5]) and not grads[0][5].any()  # inf: factor 0, inf * 0


def test_the_td_head_reads_float_actions_as_their_indices():
    """The engine hands the update the replay rows' float action column (a strided view);
    it must give the bits of the int64 actions the unit tests use."""
    S, B, A = 3, 16, 4
    g = torch.Generator().manual_seed(4)
    q, tq = torch.randn(S, B, A, generator=g), torch.randn(S, B, A, generator=g)
    rows = torch.zeros(S, B, 3)  # action, reward, done columns, as in a replay row
    rows[..., 0] = torch.randint(0, A, (S, B), generator=g).float()
    rows[..., 1] = torch.randn(S, B, generator=g)
    rows[..., 2] = (torch.rand(S, B, generator=g) < 0.2).float()
    outs = []
    for actions in (rows[..., 0:1], rows[..., 0:1].long()):
        diff, dq, gb = np.empty((S, B, 1), np.float32), np.empty((S, B, A), np.float32), \
            np.empty((S, 1, A), np.float32)  # fmt: skip
        L._td_head(q.numpy(), tq.numpy(), actions.numpy(), rows[..., 1:2].numpy(),
                   rows[..., 2:3].numpy(), 0.99, diff, dq, gb)  # fmt: skip
        outs.append((diff, dq, gb))
    for a, b in zip(*outs, strict=True):
        np.testing.assert_array_equal(a, b)
    # and the arithmetic itself: y = r + gamma (1 - done) max Q', the Huber gradient / B
    act = rows[..., 0].long()
    y = rows[..., 1] + 0.99 * (1 - rows[..., 2]) * tq.amax(dim=2)
    e = q.gather(2, act[..., None])[..., 0] - y
    np.testing.assert_allclose(outs[0][0][..., 0], e.numpy(), rtol=1e-6, atol=1e-6)
    want = torch.zeros(S, B, A).scatter_(2, act[..., None], e.clamp(-1, 1)[..., None] / B)
    np.testing.assert_allclose(outs[0][1], want.numpy(), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(outs[0][2], want.sum(dim=1, keepdim=True).numpy(), atol=1e-6)


def _autograd_gradients(online, target, batch, gamma):
    """The reference of :func:`L.td_gradients`: autograd per session on its own copies,
    smooth L1 (mean), clip_grad_norm_ at 10, as DQN.train does it."""
    obs, actions, rewards, next_obs, dones = batch
    out, losses = [], []
    for s in range(obs.shape[0]):
        ps = [p[s].clone().requires_grad_() for p in online]

        def net(x, params):
            for i in range(0, len(params), 2):
                x = x @ params[i] + params[i + 1]
                if i + 2 < len(params):
                    x = torch.relu(x)
            return x

        with torch.no_grad():
            y = rewards[s] + (1 - dones[s]) * gamma * net(next_obs[s], [t[s] for t in target]).amax(
                dim=1, keepdim=True
            )
        loss = torch.nn.functional.smooth_l1_loss(net(obs[s], ps).gather(1, actions[s]), y)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(ps, L.MAX_GRAD_NORM)
        out.append([p.grad for p in ps])
        losses.append(loss.item())
    return [torch.stack(gs) for gs in zip(*out, strict=True)], losses


@pytest.mark.parametrize(
    "sizes,B", [([5, 3], 4), ([4, 7, 1], 1), ([6, 9, 9, 9, 3], 5), ([8, 16, 4], 32)],
    ids=["no-hidden-layer", "one-action-B1", "three-hidden", "lander-like"],
)  # fmt: skip
def test_the_written_out_update_is_autograds_for_any_mlp(sizes, B):
    """:func:`L.td_gradients` (and its compiled loops) against autograd on networks of no,
    one and three hidden layers, one action, a minibatch of one, clipping acting or not
    (observations at two scales); the output buffers and workspace filled with NaN first and
    used twice, so that nothing stale is read."""
    S = 3
    g = torch.Generator().manual_seed(sum(sizes) + B)
    online = L.init_params(sizes, [1, 2, 3])
    target = L.init_params(sizes, [4, 5, 6])
    out = [torch.full_like(p, float("nan")) for p in online]
    ws = L.Workspace(online, B)
    for t in (*ws.online, *ws.target, *ws.joint, *ws.back, ws.dq, ws.diff):
        t.fill_(float("nan"))
    for scale in (1.0, 50.0):
        obs = scale * torch.randn(S, B, sizes[0], generator=g)
        batch = (obs, torch.randint(0, sizes[-1], (S, B, 1), generator=g),
                 torch.randn(S, B, 1, generator=g), torch.randn(S, B, sizes[0], generator=g),
                 (torch.rand(S, B, 1, generator=g) < 0.3).float())  # fmt: skip
        ref, ref_loss = _autograd_gradients(online, target, batch, 0.99)
        grads, loss = L.td_gradients(online, target, batch, 0.99, out=out, ws=ws)
        fresh, _ = L.td_gradients(online, target, batch, 0.99)
        np.testing.assert_allclose(loss.numpy(), ref_loss, rtol=1e-5, atol=1e-6)
        for mine, want, new in zip(grads, ref, fresh, strict=True):
            np.testing.assert_allclose(mine.numpy(), want.numpy(), rtol=1e-5, atol=1e-6)
            assert torch.equal(mine, new)  # reused buffers: the bits of fresh ones


def test_the_td_head_keeps_a_nan_target_and_refuses_an_action_out_of_range():
    S, B, A = 2, 3, 4
    q, tq = np.zeros((S, B, A), np.float32), np.zeros((S, B, A), np.float32)
    tq[0, 1, 2] = np.nan  # a NaN Q_target value, not in the first column
    cols = np.zeros((S, B, 1), np.float32)
    diff, dq, gb = (np.empty(sh, np.float32) for sh in ((S, B, 1), (S, B, A), (S, 1, A)))
    L._td_head(q, tq, np.zeros((S, B, 1), np.int64), cols, cols, 0.99, diff, dq, gb)
    assert np.isnan(diff[0, 1, 0]) and np.isnan(gb[0]).any() and not np.isnan(gb[1]).any()
    for bad in (-1, A):
        actions = np.zeros((S, B, 1), np.int64)
        actions[1, 2, 0] = bad
        with pytest.raises(IndexError, match="action"):
            L._td_head(q, q, actions, cols, cols, 0.99, diff, dq, gb)
    with pytest.raises(IndexError, match="action"):
        L._td_head(q, q, np.full((S, B, 1), np.nan, np.float32), cols, cols, 0.99, diff, dq, gb)


def test_a_masked_session_keeps_its_weights_moments_and_step():
    params = L.init_params([4, 8, 2], [1, 2])
    before = [p.clone() for p in params]
    adam = L.StackedAdam(params, 1e-2)
    grads = [torch.ones_like(p) for p in params]
    adam.step(grads, np.array([True, False]))
    assert adam.counts.tolist() == [1, 0]
    for p, b, m in zip(params, before, adam.m, strict=True):
        assert not torch.equal(p[0], b[0])
        assert torch.equal(p[1], b[1]) and not m[1].any()


def test_stacked_adam_gives_each_session_the_bits_it_gets_alone(one_thread):
    """One fused call over the whole stacks (sessions at one step count), the 4-wide last
    bias sliced, per-session calls while the counts differ, and whole-stack calls again once
    a lagging session has caught up: bit for bit each alone (on one thread, as the engine
    trains)."""
    sizes, seeds = [8, 128, 64, 4], [3, 4, 5]
    stack = L.init_params(sizes, seeds)
    alone = [L.init_params(sizes, [s]) for s in seeds]
    adam, solos = L.StackedAdam(stack, 1e-2), [L.StackedAdam(p, 1e-2) for p in alone]
    g = torch.Generator().manual_seed(0)
    T, F = True, False
    # counts: 1 1 1 / 2 2 2 (all-True mask, as the engine passes) / 3 3 3, then 4 3 4 / 5 4 5 /
    # 6 4 6 (apart), 6 5 6 / 6 6 6 (caught up: whole-stack calls again), 7 7 7, 8 8 8
    masks = [None, [T, T, T], None, [T, F, T], [T, T, T], [T, F, T], [F, T, F], [F, T, F],
             [T, T, T], None]  # fmt: skip
    calls = []
    adam._adam = lambda *args, f=adam._adam: calls.append(1) or f(*args)
    for t, mask in enumerate(masks):
        mask = None if mask is None else np.array(mask)
        grads = [torch.randn(p.shape, generator=g) for p in stack]
        calls.clear()
        adam.step(grads, mask)
        assert adam._even == (len(set(adam.counts.tolist())) == 1)
        whole = t in (0, 1, 2, 8, 9)  # even counts, every session stepping
        assert len(calls) == (2 if whole else int(mask.sum()))  # whole + sliced, or one each
        for k, solo in enumerate(solos):
            if mask is None or mask[k]:
                solo.step([gr[k : k + 1].clone() for gr in grads])
    for k, params in enumerate(alone):
        for mine, theirs in zip(stack + adam.m + adam.v, params + solos[k].m + solos[k].v,
                                strict=True):  # fmt: skip
            assert torch.equal(mine[k], theirs[0])
    assert adam.counts.tolist() == [8, 8, 8]
    # a stack whose counts are apart, shrunk to sessions at one count, calls whole again
    adam.step([torch.randn(p.shape, generator=g) for p in stack], np.array([T, F, F]))
    assert not adam._even
    kept = adam.subset([p[1:].clone() for p in stack], [1, 2])
    assert kept._even and kept.counts.tolist() == [8, 8]
    assert not adam.subset([p[:2].clone() for p in stack], [0, 1])._even


# --- a whole run, against stable-baselines3's, on the reference's own draws ---------------------


class _TheirDraws:
    """A session generator for the fast engine that hands it, call by call, the draws the
    reference made: its coins (the fast engine compares them with omega and epsilon itself),
    its random actions and its minibatch rows."""

    def __init__(self, coins: list, actions: list, rows: list, n_actions: int):
        self.coins, self.actions, self.rows, self.n_actions = coins, actions, rows, n_actions

    def random(self):
        return self.coins.pop(0)

    def integers(self, high, size=None):
        if size is None:  # a random action, over every action
            assert high == self.n_actions
            return self.actions.pop(0)
        rows, bound = self.rows.pop(0)  # a minibatch: the rows stable-baselines3 sampled
        assert rows.shape == (size,) and high == bound  # from the rows stored so far, as SB3
        return rows


class _Edge(gym.Env):
    """Two coordinates decaying under a push left (0) or right (1), small rewards; the episode
    terminates when the first leaves [-1.2, 1.2] (else the time limit ends it)."""

    observation_space = gym.spaces.Box(-5.0, 5.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1, 1, 2).astype(np.float32)
        return self.x.copy(), {}

    def step(self, action):
        self.x = (np.float32(0.9) * self.x + np.float32(0.3 if action == 1 else -0.3)).astype(
            np.float32
        )  # fmt: skip
        out = abs(float(self.x[0])) > 1.2
        return self.x.copy(), -0.5 if out else 0.1 - 0.05 * abs(float(self.x[0])), out, False, {}


def _reference_with_its_draws(spec, seed, monkeypatch):
    """engine=gym's session, with every draw it makes written down: (raw, its final online and
    target weights, its initial weights, the draws as :class:`_TheirDraws` wants them, who
    acted at each step)."""
    from stable_baselines3.common.buffers import ReplayBuffer

    from ctrl_bench.agents import tutored
    from ctrl_bench.run.engines import sb3 as runner

    acted, coins, rows, models = [], [], [], []
    sample, get, build = (tutored.TutoredExploration._sample_action,
                          ReplayBuffer._get_samples, runner.build_model)  # fmt: skip
    rand = np.random.rand  # the coins: the tutor's (omega > 0) and epsilon's, in that order

    def rand_and_note():
        coins.append(rand())
        return coins[-1]

    def sample_and_note(self, *args, **kwargs):
        action, buffer_action = sample(self, *args, **kwargs)
        acted.append((self.last_source, int(action[0])))
        return action, buffer_action

    def get_and_note(self, batch_inds, env=None):
        rows.append((np.array(batch_inds), self.buffer_size if self.full else self.pos))
        return get(self, batch_inds, env)

    def build_and_note(*args):
        model = build(*args)
        models.append((model, L.from_linear(_linears(model.q_net))))
        return model

    with monkeypatch.context() as mp:
        mp.setattr(tutored.TutoredExploration, "_sample_action", sample_and_note)
        mp.setattr(ReplayBuffer, "_get_samples", get_and_note)
        mp.setattr(runner, "build_model", build_and_note)
        mp.setattr(np.random, "rand", rand_and_note)
        raw = runner.run_deep_session(spec, 0, seed)
    model, start = models[0]
    actions = [action for source, action in acted if source == SRC_RANDOM]
    final = [L.from_linear(_linears(net)) for net in (model.q_net, model.q_net_target)]
    return raw, final, start, (coins, actions, rows), [source for source, _ in acted]


@pytest.mark.parametrize(
    "env,overrides",
    [
        ("pendulum", ["omega=0.3", "algo.epsilon=0.3", "algo.learning_starts=7"]),
        # A.1's lander network and minibatch; crashes end episodes early, the buffer wraps
        ("lunar", ["omega=0.1", "algo.epsilon=0.2", "algo.learning_starts=7", "steps=250",
                   "episodes=4", "algo.snapshot_episode=3", "algo.net_arch=[128,128]",
                   "algo.batch_size=64", "algo.buffer_size=300"]),
        # small rewards (the Huber loss below its kink, where the lander's +-100 saturates
        # it): the terminal and time-limit rows' targets and next observations count
        ("gym", ["algo=dqn", "env.id=LockstepEdge-v0", "env.error=[0]",
                 "env.settle_radius=0.5", "steps=40", "episodes=20", "algo.epsilon=0.5",
                 "algo.learning_starts=0", "algo.snapshot_episode=15"]),
    ],
)  # fmt: skip
def test_a_run_on_the_references_draws_trains_the_references_network(env, overrides,
                                                                      monkeypatch):  # fmt: skip
    """The whole protocol, not one update: given stable-baselines3's draws (coins, random
    actions, minibatch rows) and its initial weights, the fast engine takes the same actions,
    stores the same transitions, trains on the same minibatches, copies the target at the
    same steps and records the same episodes and greedy snapshot; its final weights equal
    the reference's to 1e-6 after hundreds of updates (they part by float rounding only).
    (The records are compared exactly: a greedy step whose two best Q-values were within
    rounding of each other could pick another action on another CPU; none does here.)"""
    from ctrl_bench.run import session_seeds

    monkeypatch.setitem(gym.registry, "LockstepEdge-v0", gym.envs.registration.EnvSpec(
        "LockstepEdge-v0", entry_point=_Edge, max_episode_steps=40))  # fmt: skip
    spec = _spec("sessions=1", *overrides, env=env)
    (seed,) = session_seeds(spec.seed, 1)
    raw, (online, target), start, (coins, actions, rows), sources = _reference_with_its_draws(
        spec, seed, monkeypatch
    )  # fmt: skip
    assert len(rows) > 150  # gradient steps
    if env == "lunar":  # minibatches drawn before and after the buffer wrapped
        bounds = {bound for _, bound in rows}
        assert spec.agent.buffer_size in bounds and min(bounds) < spec.agent.buffer_size
    if env == "gym":  # episodes ended by the env and by the time limit
        lengths = raw["out"][:, LENGTH]
        assert (lengths < spec.steps).any() and (lengths == spec.steps).any()
        # the first step's epsilon coin falls below epsilon, and the step is greedy: epsilon
        # is 0 until DQN's first _on_step
        assert spec.agent.learning_starts == 0 and coins[0] < spec.agent.epsilon
        assert sources[0] == SRC_GREEDY
    actors = SOURCES + np.array([SRC_TUTOR, SRC_RANDOM, SRC_GREEDY])
    present = raw["out"][:, actors].sum(axis=0) > 0
    assert present[1:].all() and present[0] == (spec.agent.omega > 0)  # every actor acted
    n_actions = start[-1].shape[-1]  # the width of the last bias
    draws, stacks, paired = _TheirDraws(coins, actions, rows, n_actions), [], L.paired

    def paired_and_kept(*args):
        stacks.append(paired(*args))
        return stacks[-1]

    with monkeypatch.context() as mp:
        mp.setattr(L, "init_params", lambda sizes, seeds: [t.clone() for t in start])
        mp.setattr(L, "paired", paired_and_kept)
        mp.setattr(L.np.random, "default_rng", lambda seed: draws)  # the session's generator
        (fast,) = L.run_sessions(spec, [(0, seed)])
    assert draws.coins == draws.actions == draws.rows == []  # each draw used, and no other
    np.testing.assert_array_equal(fast["out"], raw["out"])  # returns, lengths, goals, actors
    np.testing.assert_array_equal(fast["traj"], raw["traj"])
    np.testing.assert_array_equal(fast["control"], raw["control"])
    _, fast_online, fast_target = stacks[-1]
    for mine, theirs in zip(fast_online + fast_target, online + target, strict=True):
        torch.testing.assert_close(mine, theirs, rtol=0, atol=1e-6)


# --- who acts ----------------------------------------------------------------------------------


def test_tutor_share_is_omega_within_binomial_bounds_and_zero_at_omega_zero():
    spec = _spec("omega=0.5", "episodes=10", "sessions=2")
    out = np.concatenate([r["out"] for r in _train(spec).values()])
    n, n_tutor = out[:, LENGTH].sum(), out[:, SOURCES + SRC_TUTOR].sum()
    assert n == 2 * 10 * 60
    assert abs(n_tutor / n - 0.5) < 4 * np.sqrt(0.25 / n)
    # the rest: epsilon-greedy, epsilon = 0.02 of the non-tutor steps
    n_random = out[:, SOURCES + SRC_RANDOM].sum()
    assert abs(n_random / (n - n_tutor) - 0.02) < 4 * np.sqrt(0.02 * 0.98 / (n - n_tutor))
    assert n == out[:, SOURCES + np.array([SRC_TUTOR, SRC_RANDOM, SRC_GREEDY])].sum()

    spec = _spec("algo=dqn", "episodes=4")
    out = np.concatenate([r["out"] for r in _train(spec).values()])
    assert out[:, SOURCES + SRC_TUTOR].sum() == 0


def test_omega_zero_never_calls_the_tutor(monkeypatch):
    from ctrl_bench.scenarios import pendulum

    def boom(self, obs):
        raise AssertionError("the tutor was called with omega = 0")

    spec = _spec("omega=0.0", "episodes=2")  # validation tries the tutor once, before training
    monkeypatch.setattr(pendulum.PolePlacementTutor, "__call__", boom)
    _train(spec)


def test_the_tutor_never_acts_in_the_greedy_evaluation(monkeypatch):
    from ctrl_bench.scenarios import pendulum

    calls = {"n": 0}
    real = pendulum.PolePlacementTutor.__call__

    def counting(self, obs):
        calls["n"] += 1
        return real(self, obs)

    spec = _spec("omega=1.0", "episodes=2", "sessions=1", "algo.snapshot_episode=5")
    monkeypatch.setattr(pendulum.PolePlacementTutor, "__call__", counting)  # after validation
    raw = _train(spec)[0]
    # omega = 1: the tutor chose every training action, and none of the evaluation rollout's
    assert calls["n"] == raw["out"][:, SOURCES + SRC_TUTOR].sum() == 2 * 60


# --- determinism and independence --------------------------------------------------------------


def test_same_seed_same_records_and_another_seed_other_records():
    a, b = _train(_spec()), _train(_spec())
    for s in a:
        np.testing.assert_array_equal(a[s]["out"], b[s]["out"])
        np.testing.assert_array_equal(a[s]["control"], b[s]["control"])
    c = _train(_spec("seed=1"))
    assert not np.array_equal(a[0]["out"], c[0]["out"])


@pytest.mark.parametrize("env", ["pendulum", "lunar"])
def test_a_session_records_the_same_alone_as_in_its_stack(env):
    # on the lander the sessions end at different steps: the stack sheds them as they finish
    extra = ["steps=120", "episodes=4", "algo.snapshot_episode=3"] if env == "lunar" else []
    spec = _spec(*extra, env=env)
    together = _train(spec)
    if env == "lunar":
        assert len({int(r["out"][:, LENGTH].sum()) for r in together.values()}) == 3
    for i in (0, 2):
        alone = _train(spec, indices=[i])
        np.testing.assert_array_equal(alone[i]["out"], together[i]["out"])
        np.testing.assert_array_equal(alone[i]["traj"], together[i]["traj"])


class _Drift(gym.Env):
    """Four coordinates drifting under a push left (0) or right (1), in float32 arithmetic;
    the reward is -|x_0|. ``shape``/``dtype``: how the observation is handed out."""

    def __init__(self, shape, dtype):
        self.observation_space = gym.spaces.Box(-50.0, 50.0, shape, dtype)
        self.action_space = gym.spaces.Discrete(2)

    def _obs(self):
        return self.x.astype(self.observation_space.dtype).reshape(self.observation_space.shape)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1, 1, 4).astype(np.float32)
        return self._obs(), {}

    def step(self, action):
        push = np.float32(0.1 if action == 1 else -0.1)
        self.x = (np.float32(0.9) * self.x + push).astype(np.float32)
        return self._obs(), -abs(float(self.x[0])), False, False, {}


def test_a_matrix_observation_trains_as_its_flat_float32_twin():
    # the engine flattens a Box of any shape into its buffer rows and greedy inputs, in float32
    gym.register("LockstepMatrix-v0", lambda: _Drift((2, 2), np.float64), max_episode_steps=30)
    gym.register("LockstepFlat-v0", lambda: _Drift((4,), np.float32), max_episode_steps=30)
    runs = {}
    try:
        for name in ("LockstepMatrix-v0", "LockstepFlat-v0"):
            spec = _spec("algo=dqn", "env.error=[0]", "env.settle_radius=0.5", "steps=30",
                         f"env.id={name}", env="gym")  # fmt: skip
            runs[name] = _train(spec)
    finally:  # the registry is the process's: leave it as it was
        for name in ("LockstepMatrix-v0", "LockstepFlat-v0"):
            gym.registry.pop(name, None)
    matrix, flat = runs.values()
    for s in flat:
        np.testing.assert_array_equal(matrix[s]["out"], flat[s]["out"])
        np.testing.assert_array_equal(matrix[s]["traj"], flat[s]["traj"])
    assert not np.array_equal(flat[0]["out"], flat[1]["out"])  # the sessions differ


def test_a_nan_weight_stops_the_session_with_a_numerical_fault(monkeypatch):
    from ctrl_bench.checks import NumericalFault

    original = L.td_gradients

    def poisoned(*args, **kwargs):
        grads, loss = original(*args, **kwargs)
        grads[0].fill_(float("nan"))
        return grads, loss

    monkeypatch.setattr(L, "td_gradients", poisoned)
    with pytest.raises(NumericalFault, match="session 0, episode 1: a NaN or infinite network w"):
        _train(_spec("sessions=1", "episodes=2"))


# --- the rows of a table in one stack (hydra/launcher=lockstep) --------------------------------


def test_rows_trained_together_record_as_each_row_alone(tmp_path):
    from ctrl_bench import cli

    small = ["episodes=2", "steps=40", "algo.buffer_size=300", "algo.batch_size=8",
             "algo.net_arch=[16]"]  # fmt: skip
    together, alone = tmp_path / "together", tmp_path / "alone"
    cli.main(["run", "experiment=table5_5", "hydra/launcher=lockstep", *small, f"out={together}"])

    def row_dirs(root):
        return {p.name.rsplit(",", 1)[-1]: p for p in root.iterdir() if p.is_dir()}

    rows = row_dirs(together)
    assert sorted(rows) == ["row=ctdqn_0.01", "row=ctdqn_0.05", "row=ctdqn_0.1", "row=dqn"]
    cli.main(["run", "experiment=table5_5", "row=ctdqn_0.1", *small, "jobs=1", f"out={alone}"])
    single = row_dirs(alone)["row=ctdqn_0.1"]
    for f in ("episodes.csv", "control.csv", "greedy.csv"):
        assert (rows["row=ctdqn_0.1"] / f).read_bytes() == (single / f).read_bytes(), f
    import json

    run = json.loads((rows["row=dqn"] / "run.json").read_text())
    assert run["status"] == "finished" and run["trainer"].startswith("ctrl_bench.agents.lockstep")


SMALL_RUN = ["env=pendulum", "env.reward=gym", "algo=ctdqn", "sessions=2", "episodes=2",
             "steps=30", "algo.net_arch=[8]", "algo.buffer_size=200",
             "algo.batch_size=8"]  # fmt: skip


def test_a_finished_fast_run_reruns_as_a_no_op(tmp_path):
    import json

    from ctrl_bench import cli

    cli.main(["run", *SMALL_RUN, f"out={tmp_path}"])
    before = (tmp_path / "episodes.csv").read_bytes()
    cli.main(["run", *SMALL_RUN, f"out={tmp_path}"])
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["status"] == "finished" and run["sessions_resumed"] == [0, 1]
    assert (tmp_path / "episodes.csv").read_bytes() == before


def test_the_lockstep_launcher_without_a_sweep_runs_the_run(tmp_path):
    from ctrl_bench import cli

    cli.main(["run", *SMALL_RUN, "hydra/launcher=lockstep", f"out={tmp_path}"])
    assert (tmp_path / "episodes.csv").exists()


def test_sessions_of_one_engine_are_not_continued_by_the_other(tmp_path, capsys):
    import json

    from ctrl_bench import cli

    cli.main(["run", *SMALL_RUN, "engine=gym", f"out={tmp_path}"])
    (tmp_path / "sessions" / "session_0001.npz").unlink()  # part-way again
    rec = json.loads((tmp_path / "run.json").read_text())
    del rec["trainer"]  # as a run.json from before the fast engine existed ...
    (tmp_path / "run.json").write_text(json.dumps(rec))
    cfg = (tmp_path / "config.yaml").read_text()
    (tmp_path / "config.yaml").write_text(cfg.replace("engine: gym", "engine: fast"))
    with pytest.raises(SystemExit) as e:  # ... whose engine: fast meant stable-baselines3
        cli.main(["run", *SMALL_RUN, "engine=fast", f"out={tmp_path}"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "trained by ctrl_bench.agents.ctdqn.CTDQN" in err and "engine=gym" in err


def test_a_nan_in_a_stacked_sweep_names_its_run_folder_and_fails_only_unfinished_runs(
    tmp_path, monkeypatch, capsys
):
    import json

    from ctrl_bench import cli

    original = L.td_gradients
    calls = {"n": 0}

    def poisoned(*args, **kwargs):
        grads, loss = original(*args, **kwargs)
        calls["n"] += 1
        if calls["n"] > 40 and grads[0].shape[0] == 2:  # after the first episode (30 steps),
            grads[0][0].fill_(float("nan"))  # the stack's first session, until it leaves
        return grads, loss

    monkeypatch.setattr(L, "td_gradients", poisoned)
    small = ["episodes=3", "steps=30", "algo.buffer_size=200", "algo.batch_size=8",
             "algo.net_arch=[8]", "sessions=1", "hydra.launcher.workers=1"]  # fmt: skip
    with pytest.raises(SystemExit) as e:
        cli.main(["run", "experiment=table5_5", "hydra/launcher=lockstep", "row=dqn,ctdqn_0.1",
                  *small, f"out={tmp_path}"])  # fmt: skip
    assert e.value.code == cli.EXIT_FAULT
    err = capsys.readouterr().err
    status = {p.name.rsplit(",", 1)[-1]: json.loads((p / "run.json").read_text())["status"]
              for p in tmp_path.iterdir() if p.is_dir()}  # fmt: skip
    faulted = [r for r, s in status.items() if s == "failed"]
    assert len(faulted) == 1 and faulted[0] in err and "NaN" in err
    assert sorted(status.values()) == ["failed", "finished"]  # its stack-mate finished
