"""The fast deep engine: the sessions of a DQN / CT-DQN run trained together, in lockstep.

Every session keeps its own env, replay buffer, random generator, tutor coin (eq. 5.10),
epsilon-greedy draw, episode boundaries and target copy; only the arithmetic is shared. The
sessions' Q-networks (MLPs) are stacked along a leading session axis, their target copies
behind them in the same tensors (:func:`paired`). One ``torch.baddbmm`` per layer runs the
minibatch forward pass of every online and target network at once, one ``torch.bmm`` per
layer and gradient the backward pass's products; the TD targets, the loss's gradient, the
ReLUs' backward with the biases' gradients and the norm clipping run in numba loops over the
stacks (a few calls in place of some forty small torch ones), and one elementwise Adam step
updates them all. Per session that is the update stable-baselines3's ``DQN.train`` performs
(Appendix A.1: a minibatch at every step, Huber loss, gradient-norm clipping at 10, Adam),
with the target network copied at each of the session's episode ends.

:class:`LockstepEngine` trains one stack; its :meth:`~LockstepEngine.run` loop starts each
session from its checkpoint or its first reset (:meth:`~LockstepEngine.resume`), then repeats
one lockstep step of every live session, in the session protocol of
:mod:`ctrl_bench.run.protocol`:

1. :meth:`~LockstepEngine.act`: who acts (:func:`~ctrl_bench.run.protocol.who_acts`, as
   :class:`ctrl_bench.agents.ctdqn.CTDQN` does): random actions before ``learning_starts``; then
   with probability omega the tutor, else epsilon-greedy on the online network (epsilon is 0 at
   a session's very first step, as DQN's exploration rate is until its first ``_on_step``). The
   greedy actions of all sessions come from one pass over numpy views of the stacked weights
   (no torch call per env step).
2. :meth:`~LockstepEngine.step`: the envs step; at an episode end
   (:meth:`~LockstepEngine.end_episode`) the target copy, the record, the NaN check and the
   greedy snapshot; a session past its last episode is yielded
   (:meth:`~LockstepEngine.finish`); :meth:`~LockstepEngine.store` puts the transition into the
   session's replay rows.
3. :meth:`~LockstepEngine.shrink`: the finished sessions leave the stacks.
4. :meth:`~LockstepEngine.update`: one gradient step of every session past ``learning_starts``.
5. :meth:`~LockstepEngine.save`: the checkpoints due at this step's episode ends, after the
   update, as the reference engine takes them (:meth:`~LockstepEngine.restore` reads them).

Sessions are independent: session s's records depend on its own seed only, not on which
sessions share its stack (tested), so a run resumed from per-session checkpoints gives the
records of an uninterrupted one. A session whose return or weights turn NaN stops; its
stack-mates go on, and the fault is raised when they are done.

``engine=gym`` is the stable-baselines3 class itself, the reference
(:mod:`ctrl_bench.run.engines.sb3`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from numba import njit

from ctrl_bench.agents.tabular import SRC_GREEDY, SRC_RANDOM, SRC_TUTOR
from ctrl_bench.agents.tutor_use import make as make_use
from ctrl_bench.run import records
from ctrl_bench.run.protocol import (
    EpisodeTally,
    checkpoint_payload,
    snapshot_or_final,
    split_seed,
    who_acts,
)

MAX_GRAD_NORM = 10.0  # stable-baselines3 DQN's default max_grad_norm
ADAM_BETAS, ADAM_EPS = (0.9, 0.999), 1e-8  # torch.optim.Adam's defaults, as SB3's DQN uses
TRAINER = "ctrl_bench.agents.lockstep"  # run.json's and checkpoints' name (kept: older runs resume)


# --- stacked networks ----------------------------------------------------------------------


def init_params(sizes: list[int], seeds: list[int]) -> list[torch.Tensor]:
    """Stacked MLP parameters ``[W_1, b_1, W_2, b_2, ...]``, W of shape (S, in, out) and b
    (S, 1, out), each session's drawn as ``torch.nn.Linear`` draws its own (weight, then bias,
    uniform within 1/sqrt(fan_in)) from a generator seeded by the session's seed."""
    per_session = []
    for seed in seeds:
        g = torch.Generator().manual_seed(int(seed))
        mine = []
        for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = 1.0 / math.sqrt(n_in)
            w = torch.empty(n_out, n_in).uniform_(-bound, bound, generator=g)
            b = torch.empty(n_out).uniform_(-bound, bound, generator=g)
            mine += [w.t().contiguous(), b[None, :]]
        per_session.append(mine)
    return [torch.stack(ts).contiguous() for ts in zip(*per_session, strict=True)]


def paired(online: list[torch.Tensor], target: list | None = None) -> tuple[list, list, list]:
    """The online networks and their target networks (copies of the online ones when None)
    in one stack of 2S per parameter, the online ones first: (joint, online, target), the
    last two views of its halves. An update then runs both networks' forward passes in one
    ``baddbmm`` per layer (:func:`td_gradients` with ``joint``); a target copy is still
    ``target[i][k].copy_(online[i][k])``."""
    S = online[0].shape[0]
    target = online if target is None else target
    joint = [torch.cat([o, t]) for o, t in zip(online, target, strict=True)]
    return joint, [j[:S] for j in joint], [j[S:] for j in joint]


def from_linear(layers: list) -> list[torch.Tensor]:
    """One stacked session from ``torch.nn.Linear`` layers (e.g. stable-baselines3's q_net)."""
    out = []
    for lin in layers:
        out += [lin.weight.detach().t().contiguous()[None], lin.bias.detach()[None, None, :]]
    return [t.clone() for t in out]


def q_values(params_np: list[np.ndarray], x: np.ndarray) -> np.ndarray:
    """(S, B, in) -> (S, B, actions) on numpy views of the weights (the greedy actions: no
    torch call per env step); :func:`forward` is the update's torch pass."""
    h = x
    last = len(params_np) // 2 - 1
    for i in range(last + 1):
        h = np.matmul(h, params_np[2 * i]) + params_np[2 * i + 1]
        if i < last:
            h = np.maximum(h, 0.0)
    return h


class StackedAdam:
    """torch.optim.Adam over stacked parameters, with a step count per session, so that a
    session that does not train at a step (before its ``learning_starts``) keeps its weights,
    moments and bias correction.

    torch's fused CPU kernel does the arithmetic. When every session trains at the same step
    count (the usual case), one call covers the stacks whole: the kernel is elementwise, and on
    one thread (as the engine runs) a parameter whose per-session size is a multiple of
    :data:`ALIGN` meets the kernel's vector loop at the same element boundaries whole as
    sliced, so each session gets the very bits it would get alone; the other parameters (a
    4-wide last bias) go in per-session slices, as alone they would (the kernel's scalar tail
    computes in double, its vector loop in float)."""

    ALIGN = 64  # floats: a multiple of any CPU vector width torch's kernels use

    def __init__(self, params: list[torch.Tensor], lr: float):
        self.params, self.lr = params, float(lr)
        self.m = [torch.zeros_like(p) for p in params]
        self.v = [torch.zeros_like(p) for p in params]
        self.grads = [torch.zeros_like(p) for p in params]  # td_update writes into these
        self.ws: Workspace | None = None  # td_update's intermediates, for this stack
        S = params[0].shape[0]
        self.counts = np.zeros(S, dtype=np.int64)  # Adam steps taken, per session
        self._even = True  # every session at one step count (whole-stack calls)
        self._step = torch.tensor(0.0)  # the shared step of a whole-stack call
        whole = [i for i, p in enumerate(params) if p[0].numel() % self.ALIGN == 0]
        sliced = [i for i in range(len(params)) if i not in whole]
        lists = (params, self.grads, self.m, self.v)
        self._whole = tuple([t[i] for i in whole] for t in lists)
        self._sliced = tuple([t[i][s] for s in range(S) for i in sliced] for t in lists)
        self._steps = ([self._step] * len(whole), [self._step] * len(self._sliced[0]))
        self._rows = [
            ([p[s] for p in params], [g[s] for g in self.grads], [m[s] for m in self.m],
             [v[s] for v in self.v])
            for s in range(S)
        ]  # fmt: skip

    def _adam(self, p, g, m, v, steps) -> None:
        torch._fused_adam_(
            p, g, m, v, [], steps, lr=self.lr, beta1=ADAM_BETAS[0], beta2=ADAM_BETAS[1],
            weight_decay=0.0, eps=ADAM_EPS, amsgrad=False, maximize=False,
        )  # fmt: skip

    @torch.no_grad()
    def step(self, grads: list[torch.Tensor], mask: np.ndarray | None = None) -> None:
        """Adam on ``grads`` (which must be :attr:`grads`, where :func:`td_gradients` wrote),
        for the sessions in ``mask`` (all when None)."""
        if grads is not self.grads:
            for mine, g in zip(self.grads, grads, strict=True):
                mine.copy_(g)
        if self._even and (mask is None or mask.all()):
            self.counts += 1  # as Adam counts the step before its kernel
            self._step.fill_(float(self.counts[0]))
            for (p, g, m, v), steps in zip((self._whole, self._sliced), self._steps, strict=True):
                if p:
                    self._adam(p, g, m, v, steps)
            return
        rows = np.arange(len(self.counts)) if mask is None else np.flatnonzero(mask)
        if len(rows) == 0:
            return
        self.counts[rows] += 1
        # sessions at different step counts (resumed, or masked before learning_starts): one
        # call each, with its own step; in the engine every session past learning_starts steps
        # at once, so counts once apart stay apart until those sessions leave (subset)
        for s in rows:
            p, g, m, v = self._rows[s]
            self._adam(p, g, m, v, [torch.tensor(float(self.counts[s]))] * len(p))
        self._even = bool((self.counts == self.counts[0]).all())

    def state(self, s: int) -> dict:
        return {"m": [m[s].clone() for m in self.m], "v": [v[s].clone() for v in self.v],
                "step": int(self.counts[s])}  # fmt: skip

    def subset(self, params: list[torch.Tensor], keep: list[int]) -> StackedAdam:
        """The optimiser of ``params``, the rows ``keep`` of this one's, in that order."""
        new = StackedAdam(params, self.lr)
        with torch.no_grad():
            for mine, old in zip(new.m + new.v, self.m + self.v, strict=True):
                mine.copy_(old[keep])
        new.counts[:] = self.counts[keep]
        new._even = bool((new.counts == new.counts[0]).all())
        return new

    @torch.no_grad()
    def restore(self, s: int, state: dict) -> None:
        for m, v, ms, vs in zip(self.m, self.v, state["m"], state["v"], strict=True):
            m[s].copy_(ms)
            v[s].copy_(vs)
        self.counts[s] = int(state["step"])
        self._even = bool((self.counts == self.counts[0]).all())


def forward(params, x: torch.Tensor, keep: list | None = None, outs: list | None = None):
    """(S, B, in) -> (S, B, actions) by ``torch.baddbmm``; ``keep`` gets each layer's input,
    ``outs`` (one tensor per layer) takes each layer's output in place of new tensors."""
    h = x
    last = len(params) // 2 - 1
    for i in range(last + 1):
        if keep is not None:
            keep.append(h)
        if outs is None:
            h = torch.baddbmm(params[2 * i + 1], h, params[2 * i])
        else:
            h = torch.baddbmm(params[2 * i + 1], h, params[2 * i], out=outs[i])
        if i < last:
            h = torch.clamp_min_(h, 0.0)  # relu_, one dispatch shorter
    return h


class Workspace:
    """The update's intermediate tensors, allocated once per stack: the forward passes'
    layer outputs, the backward's input gradients, the loss's gradient and the TD errors
    (with numpy views of the last three for the compiled loops). Writing
    into them (``out=``) runs the same kernels as allocating new ones, without the
    allocator's cost on every step."""

    def __init__(self, online: list[torch.Tensor], batch_size: int):
        S, B = online[0].shape[0], batch_size
        widths = [w.shape[2] for w in online[0::2]]
        self.shape = (S, B, tuple(widths))
        new = lambda *shape: torch.empty(shape, dtype=online[0].dtype)  # noqa: E731
        self.target = [new(S, B, n) for n in widths]
        self.online = [new(S, B, n) for n in widths]
        self.joint = [new(2 * S, B, n) for n in widths]  # both networks' passes in one
        self.back = [new(S, B, w.shape[1]) for w in online[2::2]]  # dL/d(input), i > 0
        self.diff = new(S, B, 1)  # Q(x, a) - y, for the loss
        self.dq = new(S, B, widths[-1])
        # numpy views of the same memory, for the compiled loops
        self.diff_np, self.dq_np = self.diff.numpy(), self.dq.numpy()
        self.back_np = [t.numpy() for t in self.back]

    def fits(self, online: list[torch.Tensor], batch_size: int) -> bool:
        widths = tuple(w.shape[2] for w in online[0::2])
        return self.shape == (online[0].shape[0], batch_size, widths)


# --- the update's compiled loops ----------------------------------------------------------
# Each works on one session's rows at a time, in a fixed order, so a session's bits do not
# depend on the sessions beside it in the stack.


@njit(cache=True)
def _td_head(q, target_q, actions, rewards, dones, gamma, diff, dq, grad_b):
    """The TD targets and the Huber loss's gradient at the Q-values, per session s and
    minibatch row b: y = r + gamma (1 - done) max_a' Q_target(x', a') (a NaN among the
    Q_target values gives a NaN max, as torch's); diff = Q(x, a) - y (written for the loss);
    dq = dL/dQ, clamp(diff, -1, 1) / B at the action taken and 0 elsewhere (smooth L1, mean
    over the minibatch); grad_b = the last bias's gradient, dq summed over the minibatch.
    ``actions``: whole numbers in [0, A) of any number type (the replay rows' float column,
    or int64); one outside raises IndexError, as torch's gather would."""
    S, B, A = q.shape
    g = np.float32(gamma)
    one, n = np.float32(1.0), np.float32(B)
    for s in range(S):
        grad_b[s, 0, :] = 0.0
        for b in range(B):
            m = target_q[s, b, 0]
            for k in range(1, A):
                v = target_q[s, b, k]
                if v > m or v != v:  # once NaN, m stays NaN
                    m = v
            y = rewards[s, b, 0] + (one - dones[s, b, 0]) * m * g
            act = actions[s, b, 0]
            if not (act >= 0 and act < A):  # also NaN: no index out of this row
                raise IndexError("td_gradients: an action outside [0, n_actions)")
            a = int(act)
            e = q[s, b, a] - y
            diff[s, b, 0] = e
            dq[s, b, :] = 0.0
            e = min(max(e, -one), one) / n  # NaN stays NaN (e is max's and min's first)
            dq[s, b, a] = e
            grad_b[s, 0, a] += e


@njit(cache=True)
def _relu_back(back, h, grad_b):
    """Through a ReLU, in place: back (dL/dh) set to 0 where the layer's output h is at or
    below 0 (a NaN h passes it, as torch's threshold_backward); grad_b = that layer's bias
    gradient, the result summed over the minibatch."""
    S, B, H = back.shape
    for s in range(S):
        grad_b[s, 0, :] = 0.0
        for b in range(B):
            for j in range(H):
                v = np.float32(0.0) if h[s, b, j] <= 0.0 else back[s, b, j]
                back[s, b, j] = v
                grad_b[s, 0, j] += v


@njit(cache=True, fastmath={"reassoc"})  # the sum vectorised: its order fixed per size and CPU
def _sum_squares(x):
    acc = 0.0
    for i in range(x.size):
        v = np.float64(x[i])
        acc += v * v
    return acc


@njit(cache=True)
def _clip_grad_norm(grads, max_norm):
    """torch.nn.utils.clip_grad_norm_ per session, in place: every gradient of session s
    times min(1, max_norm / (norm + 1e-6)), norm the 2-norm of all of them (summed in double);
    left as they are where the factor is 1; a NaN norm makes them all NaN, as torch's does.
    (torch sums in float: a norm beyond float32's range, some 1.8e19, is inf there and
    zeroes the gradients, where this one still scales them.)"""
    S = grads[0].shape[0]
    for s in range(S):
        total = 0.0
        for g in grads:
            total += _sum_squares(g[s].ravel())
        coef = np.float32(max_norm / (np.sqrt(total) + 1e-6))
        if not coef >= 1.0:  # below one, or NaN
            for g in grads:
                mine = g[s]
                mine *= coef


@torch.no_grad()
def td_gradients(
    online,
    target,
    batch,
    gamma: float,
    out: list | None = None,
    need_loss: bool = True,
    ws: Workspace | None = None,
    joint: tuple | None = None,
):
    """Every stacked session's DQN gradient on its own minibatch, and its loss: the forward
    and the backward pass written out (no autograd: the same arithmetic in fewer calls).
    ``batch``: CPU float32 tensors obs (S, B, d), actions (S, B, 1) (whole numbers, int64 or
    float), rewards (S, B, 1), next_obs, dones (S, B, 1) (1 where the episode terminated,
    not where the time limit cut it). As
    ``DQN.train``: target r + (1 - done) gamma max_a Q_target(x', a), Huber loss (mean over
    the minibatch); gradients clipped to norm 10 per session. ``out``: tensors shaped as
    ``online`` to write the gradients into; ``ws``: a :class:`Workspace` of this stack for the
    intermediates. ``joint``: (weights, x), the stack of :func:`paired` whose halves are
    ``online`` and ``target``, and the (2S, B, d) tensor whose halves are obs and next obs:
    one forward pass then runs both networks (each matrix of a batched GEMM is its own
    product, so the bits are those of two passes). Returns (grads, loss (S,)); the loss is
    None unless ``need_loss`` (training needs only the gradients)."""
    obs, actions, rewards, next_obs, dones = batch
    n_layers = len(online) // 2
    S = obs.shape[0]
    if ws is None:
        ws = Workspace(online, obs.shape[1])
    hs: list = []  # each layer's input
    if joint is None:
        target_q = forward(target, next_obs, outs=ws.target)
        q = forward(online, obs, hs, ws.online)
    else:
        if (
            online[0].data_ptr() != joint[0][0].data_ptr()
            or target[0].data_ptr() != joint[0][0][S:].data_ptr()
        ):
            raise ValueError("joint: online and target must be the halves of its weights")
        both = forward(joint[0], joint[1], hs, ws.joint)
        hs = [h[:S] for h in hs]
        q, target_q = both[:S], both[S:]
    grads = out if out is not None else [torch.empty_like(p) for p in online]
    # the loss's gradient at q (and the last bias's), then back through the layers: the
    # weights' gradients by batched GEMMs, the ReLUs and the biases' sums in compiled loops
    _td_head(q.numpy(), target_q.numpy(), actions.numpy(), rewards.numpy(), dones.numpy(),
             gamma, ws.diff_np, ws.dq_np, grads[-1].numpy())  # fmt: skip
    loss = None
    if need_loss:
        loss = torch.nn.functional.smooth_l1_loss(ws.diff, torch.zeros_like(ws.diff),
                                                  reduction="none").mean(dim=(1, 2))  # fmt: skip
    d = ws.dq
    for i in range(n_layers - 1, -1, -1):
        torch.bmm(hs[i].transpose(1, 2), d, out=grads[2 * i])
        if i > 0:  # through the ReLU: the gradient where the layer's output was positive
            d = torch.bmm(d, online[2 * i].transpose(1, 2), out=ws.back[i - 1])
            _relu_back(ws.back_np[i - 1], hs[i].numpy(), grads[2 * i - 1].numpy())
    _clip_grad_norm(tuple(g.numpy() for g in grads), MAX_GRAD_NORM)
    return grads, loss


def td_update(
    online, target, adam: StackedAdam, batch, gamma: float, mask=None, need_loss: bool = False,
    joint: tuple | None = None,
):  # fmt: skip
    """One DQN gradient step of every stacked session (:func:`td_gradients` into Adam's
    gradient buffers, then Adam); the loss per session when ``need_loss``, else None."""
    if adam.ws is None or not adam.ws.fits(online, batch[0].shape[1]):
        adam.ws = Workspace(online, batch[0].shape[1])
    grads, loss = td_gradients(
        online, target, batch, gamma, adam.grads, need_loss, adam.ws, joint
    )  # fmt: skip
    adam.step(grads, mask)
    return loss


# --- the sessions --------------------------------------------------------------------------


@dataclass
class _Session:
    """One session's own state: its run's spec, env, generator, tutor, buffer position and
    records (:class:`~ctrl_bench.run.protocol.EpisodeTally`); ``tag`` says which run it
    belongs to (:func:`run_stack`)."""

    spec: object
    tag: object
    index: int
    fingerprint: str | None
    model_seed: int  # the network's init, the generator's seed and the first reset's
    env: object
    eval_env: object
    eval_seed: int
    rng: np.random.Generator
    tutor: Callable | None
    tally: EpisodeTally
    obs: np.ndarray | None = None  # as the env gave it (the tutor reads it)
    t: int = 0  # env steps done (SB3's num_timesteps)
    pos: int = 0  # the replay row the next transition goes into
    full: bool = False  # the replay buffer has wrapped around
    snapshot: dict | None = None
    done: bool = False
    use: object | None = None  # another way of using the tutor (tutor_use); None: omega's coin
    save_now: bool = False  # a checkpoint is due after this step's update
    # rng.random bound once: who_acts takes the coin as a callable, and a bound method made
    # afresh at every session-step would be an allocation the loop did not have
    coin: Callable[[], float] = field(init=False, repr=False)

    def __post_init__(self):
        self.coin = self.rng.random


class LockstepEngine:
    """The sessions of one stack trained together; :meth:`run` drives the loop and yields
    (tag, raw) as each session finishes. A lockstep step is :meth:`act`, :meth:`step` (which
    calls :meth:`end_episode` and :meth:`store` per session), :meth:`shrink`, :meth:`update`,
    then :meth:`save` for the sessions whose checkpoint is due.

    Session ``si`` (its place in ``entries``) keeps its buffer row ``buf[si]`` throughout; its
    networks are row ``slot[si]`` of the stacks, which shrink as sessions finish.

    :param entries: (tag, spec, index, seed sequence, fingerprint) per session, their specs of
        one :func:`stack_key`
    :param progress: called with (index, episodes just done), or None
    :param store: the runner's checkpoint store (``load(path, spec, fingerprint)``,
        ``save(path, state)``, ``resumed(folder, session, episode)``), or None
    :raises ConfigError: the scenario's observations are not float vectors
    """

    def __init__(self, entries: list[tuple], progress=None, store=None):
        import gymnasium as gym

        from ctrl_bench.checks import ConfigError

        spec = entries[0][1]  # the shared settings (stack_key); per-session ones from ss.spec
        self.a, self.sc = a, sc = spec.agent, spec.scenario
        self.progress, self.checkpoints = progress, store
        self.S = S = len(entries)
        self.episodes = spec.episodes
        self.eval_steps = sc.evaluation_steps(spec.steps)
        self.sessions = [self._open(entry, spec.steps) for entry in entries]
        env0 = self.sessions[0].env
        space = env0.observation_space
        if not (isinstance(space, gym.spaces.Box) and np.issubdtype(space.dtype, np.floating)):
            raise ConfigError(
                "engine", "fast", f"the fast deep engine takes float vector observations, not "
                f"{space}; engine=gym (stable-baselines3) preprocesses others"
            )  # fmt: skip
        self.d = d = int(np.prod(space.shape))
        self.flat = space.shape == (d,)  # observations go into the buffer rows as they are
        self.n_actions = int(env0.action_space.n)
        sizes = [d, *a.net_arch, self.n_actions]
        seeds = [ss.model_seed for ss in self.sessions]
        self.joint, self.online, self.target = paired(init_params(sizes, seeds))
        self.adam = StackedAdam(self.online, a.learning_rate)
        # numpy views sharing the weights' memory (Adam works in place): the greedy actions
        self.online_np = [p.numpy() for p in self.online]
        self.cap = cap = max(1, min(a.buffer_size, spec.episodes * spec.steps))
        # the replay buffers: one float32 row per transition, (obs, next obs, action, reward,
        # terminated), so that a minibatch is one gather (a row each) rather than five
        self.ACT, self.REW, self.DONE = 2 * d, 2 * d + 1, 2 * d + 2
        self.buf = np.zeros((S, cap, 2 * d + 3), dtype=np.float32)
        self.buf_rows = self.buf.reshape(S * cap, 2 * d + 3)
        # the network rows: session si trains in row slot[si] of the stacks; a finished
        # session's row is dropped (:meth:`shrink`), its buffer row stays where it was
        self.slot = list(range(S))
        self.live = list(range(S))
        self.omegas = [float(ss.spec.agent.omega) for ss in self.sessions]
        self.epsilons = [float(ss.spec.agent.epsilon) for ss in self.sessions]
        self.obs_now = np.zeros((S, d), dtype=np.float32)  # each session's obs, as a row
        self.actions = np.zeros(S, dtype=np.int64)  # this step's, by act
        self.sources = np.zeros(S, dtype=np.int64)
        self.stored: list[int] = []  # the sessions that stored a transition this step
        self.faults: list[tuple] = []  # (tag, message) of the sessions stopped on a NaN

    def _open(self, entry: tuple, steps: int) -> _Session:
        """A session of ``entry`` (tag, spec, index, seed sequence, fingerprint), its envs made
        and its generator seeded, not yet reset."""
        tag, spec, index, seq, fingerprint = entry
        model_seed, eval_seed = split_seed(seq)
        sc = self.sc
        return _Session(
            spec=spec,
            tag=tag,
            index=index,
            fingerprint=fingerprint,
            model_seed=model_seed,
            env=sc.make_deep_env(steps),
            eval_env=sc.make_deep_env(self.eval_steps),
            eval_seed=eval_seed,
            rng=np.random.default_rng(model_seed),
            tutor=sc.make_tutor(spec.tutor) if spec.tutor is not None else None,
            tally=EpisodeTally(self.episodes),
            use=make_use(
                spec.agent.tutor_use,
                spec.agent.omega,
                1,
                spec.episodes * steps,
                steps,
                getattr(sc, "goal_return", None),
            ),  # fmt: skip
        )

    # --- the loop --------------------------------------------------------------------------

    def run(self) -> Iterator[tuple]:
        """Train every session to its last episode; yield (tag, raw) as each finishes.

        :raises NumericalFault: a session's return or Q-network weight became NaN or
            infinite (the first such session's, once its stack-mates are done)
        """
        from ctrl_bench.checks import NumericalFault

        sessions = self.sessions
        self.resume()
        for si, ss in enumerate(sessions):
            # resumed from a checkpoint of a finished session (none is written, but be safe)
            if ss.tally.e >= self.episodes:
                yield self.finish(si, ss)
        while not all(ss.done for ss in sessions):
            self.act()
            yield from self.step()
            if all(ss.done for ss in sessions):
                break
            self.shrink()
            self.update()
            # the checkpoints due at this step's episode ends, taken after its update
            for si in self.stored:
                ss = sessions[si]
                if ss.save_now:
                    self.save(si, ss)
                    ss.save_now = False
        if self.faults:
            tag, message = self.faults[0]
            err = NumericalFault(message)
            err.tag = tag  # which run (run_many names its folder)
            raise err

    def resume(self) -> None:
        """Each session from its checkpoint where it has one (:meth:`restore`), else from its
        first reset, seeded by its model seed."""
        for si, ss in enumerate(self.sessions):
            path = self.path_of(ss)
            state = self.checkpoints.load(path, ss.spec, ss.fingerprint) if path else None
            if state is not None:
                self.restore(si, ss, state)
                self.checkpoints.resumed(path.parent, ss.index, ss.tally.e)
                if self.progress is not None:
                    self.progress(ss.index, ss.tally.e)
            else:
                ss.obs, _ = ss.env.reset(seed=ss.model_seed)
        for si, ss in enumerate(self.sessions):
            self.obs_now[si] = np.asarray(ss.obs, dtype=np.float32).reshape(-1)

    def act(self) -> None:
        """Who acts, per live session (CTDQN._sample_action through :func:`who_acts`), into
        :attr:`actions` and :attr:`sources`: a warm-up step or epsilon's coin draws a uniform
        action after the coins, the tutor acts on the env's observation, and the greedy
        actions of all sessions come from one pass of the stacked online networks."""
        n_actions, starts = self.n_actions, self.a.learning_starts
        omegas, epsilons = self.omegas, self.epsilons
        self.actions = actions = np.zeros(self.S, dtype=np.int64)
        self.sources = sources = np.zeros(self.S, dtype=np.int64)
        need_greedy = []
        for si, ss in enumerate(self.sessions):
            if ss.done:
                continue
            # epsilon is 0 at a session's very first step, as DQN's exploration rate is until
            # its first _on_step (the coin is still drawn)
            eps = epsilons[si] if ss.t > 0 else 0.0
            if ss.use is None:
                src = who_acts(ss.coin, ss.t, starts, omegas[si], eps)
            else:
                src = who_acts(ss.coin, ss.t, starts, omegas[si], eps, self._decider(si, ss))
                if src == SRC_TUTOR:
                    ss.use.acted()
            if src == SRC_GREEDY:
                need_greedy.append(si)
            elif src == SRC_TUTOR:
                actions[si] = int(ss.tutor(ss.obs))
            else:  # WARMUP or SRC_RANDOM: both a uniform action, recorded as random
                actions[si] = ss.rng.integers(n_actions)
                src = SRC_RANDOM
            sources[si] = src
        if need_greedy:
            q = q_values(self.online_np, self.obs_now[self.live][:, None, :])
            best = np.argmax(q[:, 0, :], axis=1)
            for si in need_greedy:
                actions[si] = best[self.slot[si]]

    def _decider(self, si: int, ss: _Session) -> Callable[[], bool]:
        """Session ``si``'s tutor_use decision at this step, as a call (its Q-values at the
        observation computed only where the strategy reads them)."""
        q = None
        if ss.use.needs_q:
            k = self.slot[si]
            mine = [p[k : k + 1] for p in self.online_np]
            q = lambda: q_values(mine, self.obs_now[si].reshape(1, 1, -1))  # noqa: E731
        return lambda: ss.use.decide(0, ss.coin, ss.t, q)

    def step(self) -> Iterator[tuple]:
        """The envs step, one live session after the other: its records, then at an episode
        end :meth:`end_episode` and the reset, then :meth:`store`. Yields (tag, raw) of a
        session that has done its last episode (:meth:`finish`), as it does."""
        actions, sources, episodes = self.actions, self.sources, self.episodes
        self.stored = stored = []
        for si, ss in enumerate(self.sessions):
            if ss.done:
                continue
            obs2, r, terminated, truncated, info = ss.env.step(int(actions[si]))
            ss.t += 1
            if ss.use is not None:
                ss.use.stepped(0, r, terminated or truncated)
            ss.tally.step(np.float32(r), sources[si])  # as SB3's vec env hands it on: float32
            o2 = obs2  # the transition's next observation: the terminal one, not the reset's
            if terminated or truncated:
                self.end_episode(si, ss, info.get("goal", False))
                if ss.done:  # a NaN: this session stops, its stack-mates go on
                    continue
                if ss.tally.e >= episodes:  # SB3 stops before storing this last transition
                    yield self.finish(si, ss)
                    continue
                obs2, _ = ss.env.reset()
            self.store(si, ss, o2, r, terminated, obs2)
            stored.append(si)

    def end_episode(self, si: int, ss: _Session, goal) -> None:
        """Session ``si``'s episode ended: its target copy, its record, the NaN check (a fault
        stops the session: ``ss.done``, the message in :attr:`faults`), the greedy snapshot at
        the snapshot episode, progress, and whether a checkpoint is due after the update.

        :param goal: the env's ``info["goal"]``
        """
        k = self.slot[si]
        for pt, po in zip(self.target, self.online, strict=True):
            pt[k].copy_(po[k])
        tally = ss.tally
        tally.close(goal)
        online_np = self.online_np
        fault = tally.fault(ss.index, lambda: all(np.isfinite(p[k]).all() for p in online_np))
        if fault is not None:
            ss.done = True
            self.faults.append((ss.tag, fault))
            return
        e = tally.e
        if e == self.a.snapshot_episode:
            control, traj = self.evaluate(si, ss)
            ss.snapshot = {"control": control, "traj": traj}
        if self.progress is not None:
            self.progress(ss.index, 1)
        # none after the last episode: the session finishes there (SB3 stops)
        if e < self.episodes and self.path_of(ss) is not None and e % ss.spec.checkpoint_every == 0:
            ss.save_now = True

    def store(self, si: int, ss: _Session, o2, r, terminated, obs2) -> None:
        """The transition into session ``si``'s next replay row, and ``obs2`` (the reset's
        observation at an episode end) as the session's observation.

        :param o2: the step's next observation (at an episode end, the terminal one)
        :param r: the step's reward
        :param terminated: whether the episode terminated (a time limit is not)
        :param obs2: the observation the session goes on from
        """
        d, ACT = self.d, self.ACT
        rec = self.buf[si, ss.pos]
        rec[:d] = self.obs_now[si]
        rec[d:ACT] = o2 if self.flat else np.ravel(o2)  # (numpy casts to float32 on assignment)
        rec[ACT], rec[self.REW], rec[self.DONE] = self.actions[si], r, bool(terminated)
        ss.pos += 1
        if ss.pos == self.cap:
            ss.full, ss.pos = True, 0
        ss.obs = obs2
        self.obs_now[si] = obs2 if self.flat else np.ravel(obs2)

    def shrink(self) -> None:
        """The finished sessions leave the stacks (their results are out): the live ones'
        network rows, target rows and Adam states move up, in order."""
        sessions = self.sessions
        if not any(sessions[si].done for si in self.live):
            return
        keep = [self.slot[si] for si in self.live if not sessions[si].done]
        self.live = [si for si in self.live if not sessions[si].done]
        for k, si in enumerate(self.live):
            self.slot[si] = k
        self.joint, self.online, self.target = paired(
            [p[keep] for p in self.online], [p[keep] for p in self.target]
        )
        self.adam = self.adam.subset(self.online, keep)
        self.online_np = [p.numpy() for p in self.online]

    def update(self) -> None:
        """One gradient step for every live session past ``learning_starts``, each on a
        minibatch of its own buffer drawn from its own generator (the others keep their
        weights and Adam states)."""
        a, sessions, live, cap = self.a, self.sessions, self.live, self.cap
        d, ACT, REW, DONE = self.d, self.ACT, self.REW, self.DONE
        mask = np.array([sessions[si].t > a.learning_starts for si in live])
        if not mask.any():
            return
        idx = np.zeros((len(live), a.batch_size), dtype=np.int64)
        for k, si in enumerate(live):
            ss = sessions[si]
            upper = cap if ss.full else max(ss.pos, 1)
            if mask[k]:
                idx[k] = ss.rng.integers(upper, size=a.batch_size)  # integers(0, upper), faster
        idx += np.array(live)[:, None] * cap  # rows of buf_rows
        got = torch.from_numpy(self.buf_rows.take(idx.ravel(), axis=0)).view(*idx.shape, -1)
        x = torch.cat([got[..., :d], got[..., d:ACT]])  # obs, then next obs
        # actions, rewards and dones as the rows hold them (views; the update's loop reads the
        # float action as an index)
        batch = (x[: len(live)], got[..., ACT : ACT + 1], got[..., REW : REW + 1],
                 x[len(live) :], got[..., DONE : DONE + 1])  # fmt: skip
        # Adam's second moments decay into denormal floats, where the CPU's arithmetic is
        # several times slower: flushed to zero for the update only (the env, the tutor and the
        # greedy actions run with torch's default)
        torch.set_flush_denormal(True)
        td_update(self.online, self.target, self.adam, batch, a.gamma, mask,
                  joint=(self.joint, x))  # fmt: skip
        torch.set_flush_denormal(False)

    # --- a session's results and checkpoints -----------------------------------------------

    def greedy_of(self, si: int) -> Callable:
        """Session ``si``'s greedy policy (obs -> action) on its weights as they are now (an
        evaluation runs between two steps, so they do not change while it runs)."""
        k = self.slot[si]
        mine = [p[k : k + 1] for p in self.online_np]

        def policy(obs):
            x = np.asarray(obs, dtype=np.float32).reshape(1, 1, -1)
            return int(np.argmax(q_values(mine, x)))

        return policy

    def evaluate(self, si: int, ss: _Session) -> tuple:
        """(control, traj): session ``si``'s greedy rollout from its evaluation seed."""
        return self.sc.evaluate(self.greedy_of(si), ss.eval_env, self.eval_steps, ss.eval_seed)

    def finish(self, si: int, ss: _Session) -> tuple:
        """(tag, raw) of a session that has done its last episode; its greedy record is the
        snapshot's, or the final policy's when the run is shorter than the snapshot episode."""
        ss.done = True
        ss.snapshot = snapshot_or_final(ss.snapshot, lambda: self.evaluate(si, ss))
        raw = records.raw(ss.index, ss.tally.out, ss.snapshot["traj"], ss.snapshot["control"])
        if ss.spec.save_model:
            raw["agent"] = self.export(si, ss)
        return ss.tag, raw

    @torch.no_grad()
    def export(self, si: int, ss: _Session) -> dict:
        """Session ``si``'s trained agent as the reference engine would save it: a
        stable-baselines3 model of the run's class (CT-DQN's, built as
        :func:`~ctrl_bench.run.engines.sb3.build_model` builds it) holding this session's
        online and target weights, saved to its zip (:func:`~ctrl_bench.run.engines.sb3.
        agent_payload`); its step count is the session's."""
        from ctrl_bench.run.engines.sb3 import agent_payload, build_model

        k = self.slot[si]
        model = build_model(ss.spec.agent, ss.env, ss.tutor, ss.model_seed)
        nets = ((model.q_net.q_net, self.online), (model.q_net_target.q_net, self.target))
        for net, params in nets:
            layers = [m for m in net if isinstance(m, torch.nn.Linear)]
            for i, lin in enumerate(layers):
                lin.weight.copy_(params[2 * i][k].t())
                lin.bias.copy_(params[2 * i + 1][k, 0])
        model.num_timesteps = ss.t
        return agent_payload(model, ss.spec.agent.model)

    def path_of(self, ss: _Session) -> Path | None:
        """The session's checkpoint file (the reference engine's), or None without
        checkpoints.

        :raises ValueError: checkpoints asked for, but no store to write them through
        """
        if not (ss.spec.checkpoint_every and ss.spec.checkpoint_dir):
            return None
        if self.checkpoints is None:
            raise ValueError("checkpoint_every needs the runner's checkpoint store")
        return Path(ss.spec.checkpoint_dir) / f"session_{ss.index:04d}.ckpt"

    def save(self, si: int, ss: _Session) -> None:
        """Session ``si``'s checkpoint (:func:`checkpoint_payload`): its network, target and
        Adam rows, its replay rows in the reference engine's columns, its counters and its
        generators' states."""
        d, ACT, REW, DONE = self.d, self.ACT, self.REW, self.DONE
        n = self.cap if ss.full else ss.pos
        k = self.slot[si]
        buf = self.buf
        training = {
            "engine": TRAINER,
            "online": [p[k].clone() for p in self.online],
            "target": [p[k].clone() for p in self.target],
            "adam": self.adam.state(k),
            "buffer": {
                "obs": buf[si, :n, :d].copy(),
                "next": buf[si, :n, d:ACT].copy(),
                "act": buf[si, :n, ACT : ACT + 1].astype(np.int64),
                "rew": buf[si, :n, REW : REW + 1].copy(),
                "done": buf[si, :n, DONE : DONE + 1].copy(),
            },  # fmt: skip
            "counters": {"t": ss.t, "pos": ss.pos, "full": ss.full},
            "rng": ss.rng.bit_generator.state,
            "env_rng": ss.env.rng_state,
        }
        if ss.use is not None:
            training["tutor_use"] = ss.use.state()
        payload = checkpoint_payload(training, ss.tally, ss.snapshot, ss.fingerprint)
        self.checkpoints.save(self.path_of(ss), payload)

    @torch.no_grad()
    def restore(self, si: int, ss: _Session, state: dict) -> None:
        """Session ``si`` from its checkpoint ``state`` (as :meth:`save` wrote it), its env
        reset from the env generator's saved state.

        :raises RunDirError: the checkpoint is not the fast engine's, or was taken before the
            first episode ended
        """
        from ctrl_bench.run.rundir import RunDirError

        d, ACT, REW, DONE = self.d, self.ACT, self.REW, self.DONE
        path = self.path_of(ss)
        tr = state["training"]
        if tr.get("engine") != TRAINER:
            raise RunDirError(f"{path}: not a checkpoint of the fast engine; delete it")
        k = self.slot[si]
        for p, w in zip(self.online + self.target, tr["online"] + tr["target"], strict=True):
            p[k].copy_(w)
        self.adam.restore(k, tr["adam"])
        b = tr["buffer"]
        n = len(b["obs"])
        for cols, key in ((slice(0, d), "obs"), (slice(d, ACT), "next"),
                          (slice(ACT, ACT + 1), "act"), (slice(REW, REW + 1), "rew"),
                          (slice(DONE, DONE + 1), "done")):  # fmt: skip
            self.buf[si, :n, cols] = b[key]
        ss.t, ss.pos, ss.full = (tr["counters"][key] for key in ("t", "pos", "full"))
        ss.rng.bit_generator.state = tr["rng"]
        if ss.use is not None and "tutor_use" in tr:
            ss.use.restore(tr["tutor_use"])
        ss.tally.restore(state["out"], state["e"])
        ss.snapshot = dict(state["snapshot"]) or None
        if tr["env_rng"] is None:
            raise RunDirError(f"{path}: taken before the first episode ended; delete it")
        ss.env.restore_rng(tr["env_rng"])
        ss.obs, _ = ss.env.reset()


def stack_key(spec) -> tuple:
    """What sessions must share to train in one stack: the scenario, the network and its
    update, and the episode budget. omega, the tutor, epsilon and the run folder may differ
    (the rows of one table)."""
    a = spec.agent
    return (repr(spec.scenario), a.policy, tuple(a.net_arch), a.learning_rate, a.gamma,
            a.buffer_size, a.batch_size, a.learning_starts, a.snapshot_episode, spec.episodes,
            spec.steps)  # fmt: skip


def run_sessions(
    spec,
    items: list[tuple[int, np.random.SeedSequence]],
    progress=None,
    fingerprints: dict | None = None,
    store=None,
) -> Iterator[dict]:
    """Train the sessions ``items`` ((index, seed sequence), ...) of a DQN / CT-DQN run
    together; yield each session's raw result (:func:`ctrl_bench.run.records.raw`) as it finishes.

    Seeds: each sequence gives the model seed (network init and the session's generator) and
    the evaluation seed, as the reference engine draws them; the session's first reset is
    seeded by the model seed. Checkpoints (``spec.checkpoint_every``) are per session, at its
    own episode ends, after the step's update, in the reference engine's file, through
    ``store`` (the runner's: ``load(path, spec, fingerprint)``, ``save(path, state)``,
    ``resumed(folder, session, episode)``).

    :raises NumericalFault: a session's return or Q-network weight became NaN or infinite
    """
    fingerprints = fingerprints or {}
    entries = [(None, spec, i, seq, fingerprints.get(i)) for i, seq in items]
    for _tag, raw in run_stack(entries, progress, store):
        yield raw


def run_stack(entries: list[tuple], progress=None, store=None) -> Iterator[tuple]:
    """Sessions of one or several runs in one stack: ``entries`` are (tag, spec, index, seed
    sequence, fingerprint), their specs of one :func:`stack_key`; yields (tag, raw) as each
    session finishes. ``progress`` is called with (index, episodes); ``store`` as for
    :func:`run_sessions`."""
    if not entries:
        return
    keys = {stack_key(e[1]) for e in entries}
    if len(keys) != 1:
        raise ValueError("sessions of one stack must share scenario, network and budget")
    torch.set_num_threads(1)
    try:
        yield from LockstepEngine(entries, progress, store).run()
    finally:
        torch.set_flush_denormal(False)  # torch's default (LockstepEngine.update sets it)
