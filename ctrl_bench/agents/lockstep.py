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

Who acts, per session and step, follows :class:`ctrl_bench.agents.ctdqn.CTDQN`: random actions
before ``learning_starts``; then with probability omega the tutor, else epsilon-greedy on the
online network (epsilon is 0 at a session's very first step, as DQN's exploration rate is
until its first ``_on_step``). Greedy actions are read from numpy views of the same weights
(no torch call per env step). Sessions are independent: session s's records depend on its own
seed only, not on which sessions share its stack (tested), so a run resumed from per-session
checkpoints gives the records of an uninterrupted one. A session whose return or weights turn
NaN stops; its stack-mates go on, and the fault is raised when they are done.

``engine=gym`` is the stable-baselines3 class itself, the reference (``run_deep_session``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from numba import njit

from ctrl_bench import records
from ctrl_bench.agents.tabular import SRC_GREEDY, SRC_RANDOM, SRC_TUTOR

MAX_GRAD_NORM = 10.0  # stable-baselines3 DQN's default max_grad_norm
ADAM_BETAS, ADAM_EPS = (0.9, 0.999), 1e-8  # torch.optim.Adam's defaults, as SB3's DQN uses
TRAINER = "ctrl_bench.agents.lockstep"  # what run.json names as this engine's trainer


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
    records; ``tag`` says which run it belongs to (:func:`run_stack`)."""

    spec: object
    tag: object
    index: int
    fingerprint: str | None
    env: object
    eval_env: object
    eval_seed: int
    rng: np.random.Generator
    tutor: Callable | None
    out: np.ndarray
    obs: np.ndarray | None = None
    e: int = 0  # episodes done
    t: int = 0  # env steps done (SB3's num_timesteps)
    pos: int = 0
    full: bool = False
    ret: float = 0.0
    length: int = 0
    counts: np.ndarray | None = None
    snapshot: dict | None = None
    done: bool = False
    save_now: bool = False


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
    together; yield each session's raw result (:func:`ctrl_bench.records.raw`) as it finishes.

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
        yield from _train(entries, progress, store)
    finally:
        torch.set_flush_denormal(False)  # torch's default (see the update step in _train)


def _train(entries, progress, store) -> Iterator[tuple]:
    import gymnasium as gym

    from ctrl_bench.checks import ConfigError, NumericalFault
    from ctrl_bench.rundir import RunDirError

    spec = entries[0][1]  # the shared settings (stack_key); per-session ones from ss.spec
    a, sc = spec.agent, spec.scenario
    S = len(entries)
    eval_steps = sc.evaluation_steps(spec.steps)
    sessions, model_seeds = [], []
    for tag, sspec, index, seq, fingerprint in entries:
        model_seed, eval_seed = (int(v) for v in seq.generate_state(2) % (2**31))
        model_seeds.append(model_seed)
        sessions.append(
            _Session(
                spec=sspec,
                tag=tag,
                index=index,
                fingerprint=fingerprint,
                env=sc.make_deep_env(spec.steps),
                eval_env=sc.make_deep_env(eval_steps),
                eval_seed=eval_seed,
                rng=np.random.default_rng(model_seed),
                tutor=sc.make_tutor(sspec.tutor) if sspec.tutor is not None else None,
                out=records.empty(spec.episodes),
                counts=np.zeros(records.N_OUT - records.SOURCES),
            )
        )
    env0 = sessions[0].env
    space = env0.observation_space
    if not (isinstance(space, gym.spaces.Box) and np.issubdtype(space.dtype, np.floating)):
        raise ConfigError(
            "engine", "fast", f"the fast deep engine takes float vector observations, not "
            f"{space}; engine=gym (stable-baselines3) preprocesses others"
        )  # fmt: skip
    obs_dim = int(np.prod(space.shape))
    flat = space.shape == (obs_dim,)  # observations go into the buffer rows as they are
    n_actions = int(env0.action_space.n)
    sizes = [obs_dim, *a.net_arch, n_actions]
    joint, online, target = paired(init_params(sizes, model_seeds))
    adam = StackedAdam(online, a.learning_rate)
    online_np = [p.numpy() for p in online]  # shares the weights' memory: Adam works in place
    cap = max(1, min(a.buffer_size, spec.episodes * spec.steps))
    # the replay buffers: one float32 row per transition, (obs, next obs, action, reward,
    # terminated), so that a minibatch is one gather (a row each) rather than five
    d = obs_dim
    ACT, REW, DONE = 2 * d, 2 * d + 1, 2 * d + 2
    buf = np.zeros((S, cap, 2 * d + 3), dtype=np.float32)
    buf_rows = buf.reshape(S * cap, 2 * d + 3)
    # the network rows: session si trains in row slot[si] of the stacks; a finished session's
    # row is dropped (the stacks shrink), its buffer row stays where it was
    slot = list(range(S))
    live = list(range(S))
    omegas = [float(ss.spec.agent.omega) for ss in sessions]
    epsilons = [float(ss.spec.agent.epsilon) for ss in sessions]

    def greedy_of(s: int):
        """Session s's greedy policy on its weights as they are now (an evaluation runs
        between two steps, so they do not change while it runs)."""
        k = slot[s]
        mine = [p[k : k + 1] for p in online_np]

        def act(obs):
            x = np.asarray(obs, dtype=np.float32).reshape(1, 1, -1)
            return int(np.argmax(q_values(mine, x)))

        return act

    def path_of(ss: _Session) -> Path | None:
        if not (ss.spec.checkpoint_every and ss.spec.checkpoint_dir):
            return None
        if store is None:
            raise ValueError("checkpoint_every needs the runner's checkpoint store")
        return Path(ss.spec.checkpoint_dir) / f"session_{ss.index:04d}.ckpt"

    def save(si: int, ss: _Session) -> None:
        n = cap if ss.full else ss.pos
        k = slot[si]
        training = {
            "engine": TRAINER,
            "online": [p[k].clone() for p in online],
            "target": [p[k].clone() for p in target],
            "adam": adam.state(k),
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
        store.save(
            path_of(ss),
            {"training": training, "out": ss.out.copy(), "e": ss.e,
             "snapshot": dict(ss.snapshot or {}), "shape": ss.out.shape,
             "fingerprint": ss.fingerprint},
        )  # fmt: skip

    @torch.no_grad()
    def restore(si: int, ss: _Session, state: dict) -> None:
        tr = state["training"]
        if tr.get("engine") != TRAINER:
            raise RunDirError(f"{path_of(ss)}: not a checkpoint of the fast engine; delete it")
        for p, w in zip(online + target, tr["online"] + tr["target"], strict=True):
            p[si].copy_(w)
        adam.restore(si, tr["adam"])
        b = tr["buffer"]
        n = len(b["obs"])
        for cols, key in ((slice(0, d), "obs"), (slice(d, ACT), "next"),
                          (slice(ACT, ACT + 1), "act"), (slice(REW, REW + 1), "rew"),
                          (slice(DONE, DONE + 1), "done")):  # fmt: skip
            buf[si, :n, cols] = b[key]
        ss.t, ss.pos, ss.full = (tr["counters"][k] for k in ("t", "pos", "full"))
        ss.rng.bit_generator.state = tr["rng"]
        ss.out[:] = state["out"]
        ss.e = int(state["e"])
        ss.snapshot = dict(state["snapshot"]) or None
        if tr["env_rng"] is None:
            raise RunDirError(f"{path_of(ss)}: taken before the first episode ended; delete it")
        ss.env.restore_rng(tr["env_rng"])
        ss.obs, _ = ss.env.reset()

    for si, ss in enumerate(sessions):
        path = path_of(ss)
        state = store.load(path, ss.spec, ss.fingerprint) if path else None
        if state is not None:
            restore(si, ss, state)
            store.resumed(path.parent, ss.index, ss.e)
            if progress is not None:
                progress(ss.index, ss.e)
        else:
            ss.obs, _ = ss.env.reset(seed=model_seeds[si])

    def finish(si: int, ss: _Session) -> dict:
        ss.done = True
        if not ss.snapshot:  # fewer episodes than the snapshot episode: the final policy
            control, traj = sc.evaluate(greedy_of(si), ss.eval_env, eval_steps, ss.eval_seed)
            ss.snapshot = {"control": control, "traj": traj}
        raw = records.raw(ss.index, ss.out, ss.snapshot["traj"], ss.snapshot["control"])
        return ss.tag, raw

    obs_now = np.zeros((S, obs_dim), dtype=np.float32)
    for si, ss in enumerate(sessions):
        obs_now[si] = np.asarray(ss.obs, dtype=np.float32).reshape(-1)
    for si, ss in enumerate(sessions):
        if ss.e >= spec.episodes:  # a checkpoint of a finished session (not written, but safe)
            yield finish(si, ss)
    faults: list = []
    while not all(ss.done for ss in sessions):
        # 1. who acts, per session (CTDQN._sample_action)
        actions = np.zeros(S, dtype=np.int64)
        sources = np.zeros(S, dtype=np.int64)
        need_greedy = []
        for si, ss in enumerate(sessions):
            if ss.done:
                continue
            if ss.t < a.learning_starts:
                actions[si], sources[si] = ss.rng.integers(n_actions), SRC_RANDOM
            elif omegas[si] > 0.0 and ss.rng.random() < omegas[si]:
                actions[si], sources[si] = int(ss.tutor(ss.obs)), SRC_TUTOR
            elif ss.rng.random() < (epsilons[si] if ss.t > 0 else 0.0):
                actions[si], sources[si] = ss.rng.integers(n_actions), SRC_RANDOM
            else:
                need_greedy.append(si)
                sources[si] = SRC_GREEDY
        if need_greedy:
            best = np.argmax(q_values(online_np, obs_now[live][:, None, :])[:, 0, :], axis=1)
            for si in need_greedy:
                actions[si] = best[slot[si]]
        # 2. the envs step; episode ends: target copy, records, NaN check, snapshot
        stored = []
        for si, ss in enumerate(sessions):
            if ss.done:
                continue
            obs2, r, terminated, truncated, info = ss.env.step(int(actions[si]))
            ss.t += 1
            ss.ret += float(np.float32(r))  # as SB3's vec env hands it on: float32
            ss.length += 1
            ss.counts[sources[si]] += 1
            o2 = obs2  # the transition's next observation: the terminal one, not the reset's
            if terminated or truncated:
                k = slot[si]
                for pt, po in zip(target, online, strict=True):
                    pt[k].copy_(po[k])
                row = ss.out[ss.e]
                row[records.RETURN], row[records.LENGTH] = ss.ret, ss.length
                row[records.GOAL] = float(info.get("goal", False))
                row[records.SOURCES : records.N_OUT] = ss.counts
                ss.e += 1
                ss.ret, ss.length = 0.0, 0
                ss.counts[:] = 0
                fault = None
                if not np.isfinite(row[records.RETURN]):
                    fault = f"session {ss.index}, episode {ss.e}: a NaN or infinite return"
                elif not all(np.isfinite(p[slot[si]]).all() for p in online_np):
                    fault = (
                        f"session {ss.index}, episode {ss.e}: a NaN or infinite Q-network "
                        "weight (the loss diverged); the session stops"
                    )
                if fault is not None:  # this session stops; its stack-mates go on
                    ss.done = True
                    faults.append((ss.tag, fault))
                    continue
                if ss.e == a.snapshot_episode:
                    control, traj = sc.evaluate(
                        greedy_of(si), ss.eval_env, eval_steps, ss.eval_seed
                    )
                    ss.snapshot = {"control": control, "traj": traj}
                if progress is not None:
                    progress(ss.index, 1)
                if ss.e >= spec.episodes:  # SB3 stops before storing this last transition
                    yield finish(si, ss)
                    continue
                if path_of(ss) is not None and ss.e % ss.spec.checkpoint_every == 0:
                    ss.save_now = True
                obs2, _ = ss.env.reset()
            # 3. store the transition
            rec = buf[si, ss.pos]
            rec[:d] = obs_now[si]
            rec[d:ACT] = o2 if flat else np.ravel(o2)  # (numpy casts to float32 on assignment)
            rec[ACT], rec[REW], rec[DONE] = actions[si], r, bool(terminated)
            ss.pos += 1
            if ss.pos == cap:
                ss.full, ss.pos = True, 0
            ss.obs = obs2
            obs_now[si] = obs2 if flat else np.ravel(obs2)
            stored.append(si)
        if all(ss.done for ss in sessions):
            break
        # 4. the finished sessions leave the stacks (their results are out)
        if any(sessions[si].done for si in live):
            keep = [slot[si] for si in live if not sessions[si].done]
            live = [si for si in live if not sessions[si].done]
            for k, si in enumerate(live):
                slot[si] = k
            joint, online, target = paired([p[keep] for p in online], [p[keep] for p in target])
            adam = adam.subset(online, keep)
            online_np = [p.numpy() for p in online]
        # 5. one gradient step for every session that stored a transition past learning_starts
        mask = np.array([sessions[si].t > a.learning_starts for si in live])
        if mask.any():
            idx = np.zeros((len(live), a.batch_size), dtype=np.int64)
            for k, si in enumerate(live):
                ss = sessions[si]
                upper = cap if ss.full else max(ss.pos, 1)
                if mask[k]:
                    idx[k] = ss.rng.integers(upper, size=a.batch_size)  # integers(0, upper), faster
            idx += np.array(live)[:, None] * cap  # rows of buf_rows
            got = torch.from_numpy(buf_rows.take(idx.ravel(), axis=0)).view(*idx.shape, -1)
            x = torch.cat([got[..., :d], got[..., d:ACT]])  # obs, then next obs
            # actions, rewards and dones as the rows hold them (views; the update's loop
            # reads the float action as an index)
            batch = (x[: len(live)], got[..., ACT : ACT + 1], got[..., REW : REW + 1],
                     x[len(live) :], got[..., DONE : DONE + 1])  # fmt: skip
            # Adam's second moments decay into denormal floats, where the CPU's arithmetic is
            # several times slower: flushed to zero for the update only (the env, the tutor and
            # the greedy actions run with torch's default)
            torch.set_flush_denormal(True)
            td_update(online, target, adam, batch, a.gamma, mask, joint=(joint, x))
            torch.set_flush_denormal(False)
        for si in stored:
            ss = sessions[si]
            if ss.save_now:
                save(si, ss)
                ss.save_now = False
    if faults:
        tag, message = faults[0]
        err = NumericalFault(message)
        err.tag = tag  # which run (run_many names its folder)
        raise err
