"""PPO for one and two cranes, jitted end to end (PureJaxRL style).

``train = make_train(config)`` returns a pure ``train(key) -> (state, metrics)``: one ``jax.jit``
compiles the whole run (rollouts, GAE, clipped-objective epochs) as nested ``lax.scan``s. The
curriculum runner uses the same pieces through ``PPO``: ``init``, ``updates`` (a fixed number of
updates, the unit between checkpoints) and ``bc_updates`` (behavioural-cloning warm start).

Two cranes are independent PPO learners (one network each, TowerCrane1 and TowerCrane2, each
trained on the steps where its crane has a lift), or one shared network (``share_params``).
Actions are a Gaussian clipped to [-1, 1] by the environment (see ``networks``). The batch holds
``rows`` rows per crane slot; a stage's lanes (``liftpath.learn.lanes``) fill them, so that in C1
and C2 no network runs on the steps of a crane that does not work.

Data parallel: with ``devices`` > 1 the environments are split over that many devices (on a CPU,
one per core: ``jax_num_cpu_devices``). Each device steps its share, computes its advantages and
draws its minibatches from it; every sum over the batch (losses, gradients, statistics, episode
figures) is summed over the devices, so the networks stay the same on all of them.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field, fields

import chex
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.flatten_util import ravel_pytree
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from liftpath.env.core import DualCraneEnv
from liftpath.env.observe import OBS_SIZE
from liftpath.env.types import EnvParams, EnvState, unpack_task
from liftpath.learn import bc as bclib
from liftpath.learn import gail as gaillib
from liftpath.learn.bc import BCConfig
from liftpath.learn.gail import GAILConfig
from liftpath.learn.lanes import LaneParams, Lanes
from liftpath.learn.replay import FailureReplay, init_replay, replayed_lately, step_replay
from liftpath.operator import rules as operator
from liftpath.operator.scripted import scripted_action
from liftpath.policy import networks as nn


@dataclass(frozen=True)
class PPOConfig:
    """Every knob of one PPO run (one curriculum stage)."""

    num_envs: int = 2048
    """parallel environments per rollout (C1 and C2 give each crane half of them)"""
    num_steps: int = 32
    """control steps each environment runs per rollout (an update sees num_envs x num_steps)"""
    update_epochs: int = 4
    """passes over each rollout"""
    num_minibatches: int = 16
    """minibatches each pass is split into"""
    gamma: float = 0.995
    """discount per control step (0.5 s); the lift takes 250-600 steps"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    clip_eps: float = 0.2
    """PPO ratio clipping"""
    vf_coef: float = 0.5
    """value-loss weight"""
    ent_coef: float = 0.0
    """entropy bonus weight"""
    lr: float = 3e-4
    """Adam learning rate"""
    lr_final: float | None = None
    """where the learning rate falls to, linearly from ``lr_falls_from`` to ``lr_falls_to`` env
    steps of the stage (None: it stays at ``lr``)"""
    lr_falls_from: int = 0
    """env steps of the stage at which the learning rate starts to fall"""
    lr_falls_to: int = 0
    """env steps of the stage at which it reaches ``lr_final``"""
    max_grad_norm: float = 0.5
    """global gradient-norm clip"""
    hidden: tuple[int, ...] = (64, 64)
    """hidden layer widths of actor and critic (tanh)"""
    init_log_std: float = -0.5
    """initial log standard deviation of the action Gaussian (learned afterwards): sigma 0.6,
    exploration that reaches the pick-up point"""
    min_log_std: float = -1.0
    """floor of the exploration noise's log standard deviation while training"""
    noise_correlation: float = 0.0
    """correlation of each crane's exploration noise from one control step to the next (an
    AR(1) process with the policy's spread at every step): a sample that lasts moves the
    rate-limited drives, where independent noise averages out (0: independent, standard PPO)"""
    min_log_std_final: float | None = None
    """where the floor falls to, linearly from ``floor_falls_from`` to ``floor_falls_to`` env
    steps of the stage (None: it stays at ``min_log_std``)"""
    floor_falls_from: int = 0
    """env steps of the stage at which the floor starts to fall"""
    floor_falls_to: int = 0
    """env steps of the stage at which it reaches ``min_log_std_final``"""
    bound_coef: float = 0.0
    """coefficient of a penalty on action means beyond +-``bound_soft``: the drives clip every
    command to [-1, 1], so a mean far beyond it turns all its noise into the same command and
    PPO loses the signal that would turn it round"""
    bound_soft: float = 1.1
    """where the penalty on action means begins"""
    failure_replay: float = 0.0
    """share of the episodes that end restarted from a state shortly before a recent collision
    (``liftpath.learn.replay``; 0: every episode starts at the environment's reset)"""
    failure_replay_size: int = 512
    """states before a collision kept for that, per lane and device (the latest)"""
    failure_replay_lead: int = 8
    """control steps between an environment's snapshots: a replayed state lies this many to
    twice as many steps before its collision"""
    replay_teacher: float = 0.0
    """weight of a cloning loss towards the scripted operator with its rules for the other
    crane (``liftpath.operator.rules``) on the first ``2 failure_replay_lead`` steps of each
    replayed episode: a demonstrator where the policy collided (0: none, PPO alone)"""
    normalize_obs: bool = True
    """normalise observations by running mean and variance (carried from stage to stage)"""
    normalize_reward: bool = False
    """divide rewards by the running standard deviation of the discounted return (the paper's
    reward needs it; the shaped reward has a fixed scale)"""
    reward_clip: float = 10.0
    """clip normalised rewards to +-this"""
    share_params: bool = True
    """one network for both cranes instead of one per crane (it tells them apart by their reach
    and height in its observation)"""
    residual: bool = False
    """act as the scripted operator plus a learned correction (see ``networks``): the baseline
    of ``configs/residual.yaml``; the default is the plain network, nothing scripted inside"""
    bc_updates: int = 0
    """behavioural-cloning updates of the scripted operator before PPO (0: none)"""
    bc_lr: float = 1e-3
    """learning rate of the behavioural-cloning warm start"""
    bc: BCConfig = field(default_factory=BCConfig)
    """behavioural cloning of the stage's demonstrations (``liftpath.learn.bc``)"""
    gail: GAILConfig = field(default_factory=GAILConfig)
    """the GAIL reward from the stage's demonstrations (``liftpath.learn.gail``)"""
    demo_buffer: int = 16384
    """demonstration rows kept per crane (drawn from the stage's demonstrations)"""
    total_env_steps: int = 2_000_000
    """environment steps of ``make_train``'s run (the runner stops stages on success instead)"""
    stage: str = "c1"
    """curriculum stage of ``make_train``'s environment"""
    n_tasks: int = 256
    """random training lifts of ``make_train``'s environment"""
    task_seed: int = 0
    """seed of those lifts"""
    extra: dict = field(default_factory=dict, compare=False, hash=False)
    """keywords for ``liftpath.env.make`` (e.g. ``max_steps``), used by ``make_train``"""

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    @property
    def n_nets(self) -> int:
        return 1 if self.share_params else 2

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


@chex.dataclass
class TrainState:
    nets: dict  # (n_nets, ...) actor-critic parameters
    opt_state: object  # Adam state
    stats: dict  # (n_nets, OBS_SIZE) running observation mean and variance
    ret_stats: dict  # (n,) running variance of the discounted return per crane
    ret_acc: chex.Array  # (M, n) discounted return so far
    env_state: tuple  # per lane an EnvState of (M, ...) environments
    obs: chex.Array  # (M, n, OBS_SIZE) current observations of the crane slots
    key: chex.PRNGKey  # (2,)
    update: chex.Array  # () int32 updates done in this stage
    imitation: dict = field(default_factory=dict)  # demo buffer (n, M, ...), discriminators
    replay: tuple = ()  # per lane a FailureReplay (failure_replay > 0)
    noise: tuple | chex.Array = ()  # (M, n, 3) the exploration noise (noise_correlation > 0)


AXIS = "envs"
"""the mesh axis a data-parallel PPO splits its environments along"""


def _active(env_state: EnvState, n: int) -> chex.Array:
    return jax.vmap(lambda row: unpack_task(row, n).active)(env_state.task_row)


def _merge(stats: dict, count: chex.Array, mean: chex.Array, var: chex.Array) -> dict:
    """Running mean/var (n,) merged with a batch's count, mean and variance (n,) (Chan et al.)."""
    total = stats["count"] + count
    delta = mean - stats["mean"]
    m2 = stats["var"] * stats["count"] + var * count + delta**2 * stats["count"] * count / total
    return {"mean": stats["mean"] + delta * count / total, "var": m2 / total, "count": total}


def lane_params(params: EnvParams | LaneParams) -> tuple:
    """Environment parameters per lane (one EnvParams stands for a single lane)."""
    return (params,) if isinstance(params, EnvParams) else params.lanes


class PPO:
    """The pieces of a PPO run for one environment configuration (shapes fixed, values free).

    ``env`` is one environment (every crane trains) or a stage's ``Lanes``; the ``params`` of
    every method are then one EnvParams or the stage's LaneParams. ``devices``: how many devices
    ``updates`` and ``bc_updates`` split the environments over (see the module's docstring)."""

    def __init__(self, config: PPOConfig, env: DualCraneEnv | Lanes, devices: int = 1) -> None:
        self.cfg = config
        self.lanes = env if isinstance(env, Lanes) else Lanes.whole(env)
        self.n = self.lanes.n_slots
        self.envs_per_lane = self.lanes.per_lane(config.num_envs)
        if self.envs_per_lane % devices or (devices > 1 and config.gail.strength > 0):
            raise ValueError(
                f"{devices} devices: {self.envs_per_lane} environments a lane do not split "
                "evenly, or GAIL trains (its discriminators run on one device)"
            )
        self.devices = devices
        self.local_envs = self.envs_per_lane // devices
        """environments of each lane on each device"""
        self.rows = self.local_envs * config.num_steps
        """rows of each update's batch per crane slot on each device"""
        self.tx = optax.chain(
            optax.clip_by_global_norm(config.max_grad_norm),
            optax.adam(self._learning_rate(), eps=1e-5),
        )
        self.bc_tx = optax.chain(
            optax.clip_by_global_norm(config.max_grad_norm), optax.adam(config.bc_lr, eps=1e-5)
        )

    def _learning_rate(self) -> float | optax.Schedule:
        """PPO's learning rate: constant, or falling linearly as ``lr_final`` says (a stage's
        optimiser is fresh, so its step count is the stage's gradient steps)."""
        cfg = self.cfg
        if cfg.lr_final is None:
            return cfg.lr
        per_env_step = cfg.update_epochs * cfg.num_minibatches / cfg.batch_size
        begin = int(cfg.lr_falls_from * per_env_step)
        span = max(int((cfg.lr_falls_to - cfg.lr_falls_from) * per_env_step), 1)
        return optax.linear_schedule(cfg.lr, cfg.lr_final, span, begin)

    # ACROSS DEVICES

    def _total(self, x: chex.Array) -> chex.Array:
        """The sum over the leading (environment or row) axis, over every device's share."""
        return self._all(jnp.sum(x, 0))

    def _all(self, tree: object) -> object:
        """Per-device sums (or each device's part of a mean) added up over the devices, in one
        exchange: a sum across devices costs about as much for one number as for thousands."""
        if self.devices == 1:
            return tree
        flat, unflatten = ravel_pytree(tree)
        return unflatten(jax.lax.psum(flat, AXIS))

    def _own(self, key: chex.PRNGKey) -> chex.PRNGKey:
        """A key of this device's own: its environments draw their own noise and resets."""
        return jax.random.fold_in(key, jax.lax.axis_index(AXIS)) if self.devices > 1 else key

    def _specs(self, ts: TrainState) -> TrainState:
        """Partition specs of a TrainState: the environments' leaves split, the rest whole."""
        split = jax.tree_util.tree_map(
            lambda _: P(AXIS), (ts.env_state, ts.obs, ts.ret_acc, ts.replay, ts.noise)
        )
        whole = jax.tree_util.tree_map(lambda _: P(), ts)
        return whole.replace(
            env_state=split[0], obs=split[1], ret_acc=split[2], replay=split[3], noise=split[4]
        )

    def data_parallel(self, fn: Callable) -> Callable:
        """``fn(ts, params) -> (ts, metrics)`` jitted; with several devices, run by each on its
        share of the environments (``ts`` from ``init`` or a checkpoint is placed on them)."""
        if self.devices == 1:
            return jax.jit(fn)
        mesh = Mesh(np.array(jax.devices()[: self.devices]), (AXIS,))

        def spread(ts: TrainState, params: object) -> tuple:
            specs = self._specs(ts)
            body = jax.shard_map(
                fn, mesh=mesh, in_specs=(specs, P()), out_specs=(specs, P()), check_vma=False
            )
            return body(ts, params)

        jitted = jax.jit(spread)

        def call(ts: TrainState, params: object) -> tuple:
            placed = jax.tree_util.tree_map(lambda s: NamedSharding(mesh, s), self._specs(ts))
            whole = NamedSharding(mesh, P())
            return jitted(jax.device_put(ts, placed), jax.device_put(params, whole))

        return call

    # INITIALISE

    def init(
        self,
        key: chex.PRNGKey,
        env_params: EnvParams | LaneParams,
        carry: tuple[dict, dict] | None = None,
        demos: dict | None = None,
    ) -> TrainState:
        """A fresh run; ``carry`` = (nets, observation statistics) from the previous stage;
        ``demos`` a demonstration buffer (``liftpath.learn.imitation``) for BC and GAIL."""
        cfg = self.cfg
        k_net, k_env, key = jax.random.split(key, 3)
        if carry is None:
            prior = operator.prior_constants(env_params.cranes) if cfg.residual else None
            nets = nn.init_networks(
                k_net, cfg.n_nets, OBS_SIZE, cfg.hidden, cfg.init_log_std, prior
            )
            stats = nn.init_stats(cfg.n_nets, OBS_SIZE)
        else:
            nets, stats = carry
        imitation = {}
        if demos is not None:
            imitation = self._init_imitation(jax.random.fold_in(k_net, 1), demos)
            if carry is None and cfg.normalize_obs:  # a fresh network starts from their scales
                stats = nn.update_stats(
                    stats, jnp.swapaxes(demos["obs"], 0, 1), jnp.swapaxes(demos["weight"], 0, 1)
                )
        resets = [
            jax.vmap(lane.env.reset, in_axes=(0, None))(jax.random.split(k, self.envs_per_lane), p)
            for lane, p, k in zip(
                self.lanes.lanes,
                lane_params(env_params),
                jax.random.split(k_env, len(self.lanes.lanes)),
                strict=True,
            )
        ]
        obs = self.lanes.to_slots([o for o, _ in resets])
        env_state = tuple(s for _, s in resets)
        replay = ()
        if cfg.failure_replay > 0:  # every device a ring of its own: the rings split with the envs
            size = cfg.failure_replay_size * self.devices
            replay = tuple(init_replay(s, o, size, self.devices) for o, s in resets)
        if carry is not None and cfg.normalize_obs:
            stats = nn.adopt_unseen(stats, obs, self._mask(env_state))
        zeros = jnp.zeros((self.n,), jnp.float32)
        noise = ()
        if cfg.noise_correlation > 0:  # drawn at its stationary spread: every step alike
            noise = jax.random.normal(
                jax.random.fold_in(k_env, 1), (*obs.shape[:2], nn.ACTION_SIZE)
            )
        return TrainState(
            nets=nets,
            opt_state=self.tx.init(nets),
            stats=stats,
            ret_stats={"mean": zeros, "var": zeros, "count": zeros + 1e-4},
            ret_acc=jnp.zeros((self.envs_per_lane, self.n), jnp.float32),
            env_state=env_state,
            obs=obs,
            key=key,
            update=jnp.zeros((), jnp.int32),
            imitation=imitation,
            replay=replay,
            noise=noise,
        )

    def _init_imitation(self, key: chex.PRNGKey, demos: dict) -> dict:
        imitation = {"buffer": demos}
        if self.cfg.gail.strength > 0:
            disc = gaillib.init_discriminators(key, self.cfg.gail, self.n)
            imitation |= {"disc": disc, "disc_opt": gaillib.optimizer(self.cfg.gail).init(disc)}
        return imitation

    # COLLECT TRAJECTORIES

    def _mask(self, env_state: tuple) -> chex.Array:
        """(M, n) the crane slots that have a lift."""
        return self.lanes.to_slots(
            [
                _active(st, lane.env.n_cranes)
                for st, lane in zip(env_state, self.lanes.lanes, strict=True)
            ]
        )

    def _step_lanes(
        self, key: chex.PRNGKey, env_state: tuple, action: chex.Array, params: tuple, replay: tuple
    ):
        """Every lane one step with the slots' actions (M, n, 3): the next observations, the
        states, per slot (M, n) the reward, the end of the lane's episode and its figures, and
        the lanes' failure replays."""
        outs, replayed = [], []
        keys = jax.random.split(key, len(self.lanes.lanes))
        for i, (lane, p) in enumerate(zip(self.lanes.lanes, params, strict=True)):
            step = jax.vmap(lane.env.step, in_axes=(0, 0, 0, None))
            ks = jax.random.split(keys[i], self.local_envs)
            out = step(ks, env_state[i], self.lanes.to_lane(i, action), p)
            if replay:
                out, r = self._replay(replay[i], jax.random.fold_in(keys[i], 1), out)
                replayed.append(r)
            outs.append(out)

        each = self.lanes.broadcast_to_slots
        info = [o[5] for o in outs]
        done = each([o[3] | o[4] for o in outs])
        episode = {
            "ep_end": done & jnp.array(self.lanes.counts_episodes()),
            "ep_return": each([jnp.sum(i["episode_return"], -1) for i in info]),
            "ep_length": each([i["episode_length"] for i in info]),
            "success": each([i["success"] for i in info]),
            "collision": each([i["collision"] for i in info]),
        }
        obs = self.lanes.to_slots([o[0] for o in outs])
        reward = self.lanes.to_slots([o[2] for o in outs])
        return obs, tuple(o[1] for o in outs), reward, done, episode, tuple(replayed)

    def _taught(self, replay: tuple, env_state: tuple, obs: chex.Array, params: object) -> dict:
        """The scripted operator's actions (M, n, 3) and (M, n) whether each slot's step is one
        of the first of a replayed episode (``replayed_lately``)."""
        lead = self.cfg.failure_replay_lead
        replayed = self.lanes.broadcast_to_slots(
            [replayed_lately(r, s, lead) for r, s in zip(replay, env_state, strict=True)]
        )
        teacher = jax.vmap(operator.scripted_prior)(
            operator.prior_constants(params.cranes), jnp.moveaxis(obs, 1, 0)
        )
        return {"teacher": jnp.moveaxis(teacher, 0, 1), "replayed": replayed}

    def _replay(self, replay: FailureReplay, key: chex.PRNGKey, out: tuple) -> tuple:
        """One lane's step with some of its ended episodes restarted by its failure replay."""
        obs, state, reward, term, trunc, info = out
        cfg = self.cfg
        replay, state, obs = step_replay(
            replay,
            key,
            state,
            obs,
            term | trunc,
            info["collision"],
            cfg.failure_replay,
            cfg.failure_replay_lead,
        )
        return (obs, state, reward, term, trunc, info), replay

    def _expert(self, env_state: tuple, params: tuple) -> chex.Array:
        """The scripted operator's actions (M, n, 3) in every lane."""
        return self.lanes.to_slots(
            [
                jax.vmap(lambda s, p=p: scripted_action(p, s))(st)
                for st, p in zip(env_state, params, strict=True)
            ]
        )

    def _apply(self, nets: dict, stats: dict, obs: chex.Array, floor: chex.Array) -> tuple:
        """The networks' outputs, the exploration noise's log standard deviation held at
        ``floor`` or above."""
        mean, log_std, value = nn.apply(nets, stats, obs)
        return mean, jnp.maximum(log_std, floor), value

    def _floor(self, update: chex.Array) -> chex.Array:
        """The noise floor after ``update`` updates of the stage (see ``min_log_std_final``)."""
        cfg = self.cfg
        if cfg.min_log_std_final is None:
            return jnp.float32(cfg.min_log_std)
        steps = update.astype(jnp.float32) * cfg.batch_size
        span = max(cfg.floor_falls_to - cfg.floor_falls_from, 1)
        fallen = jnp.clip((steps - cfg.floor_falls_from) / span, 0.0, 1.0)
        return cfg.min_log_std + fallen * (cfg.min_log_std_final - cfg.min_log_std)

    def _rollout(self, ts: TrainState, env_params: object, beta: chex.Array, teacher: bool):
        cfg = self.cfg
        params = lane_params(env_params)
        floor = self._floor(ts.update)

        def body(carry: tuple, _: None) -> tuple:
            env_state, obs, ret_acc, replay, noise, key = carry
            key, k_act, k_mix, k_step = jax.random.split(key, 4)
            mask = self._mask(env_state)
            mean, log_std, value = self._apply(ts.nets, ts.stats, obs, floor)
            eps = jax.random.normal(k_act, mean.shape)
            if rho := cfg.noise_correlation:  # mixed with the last step's, its spread still 1
                eps = noise = rho * noise + jnp.sqrt(1.0 - rho**2) * eps
            action = mean + jnp.exp(log_std) * eps
            if teacher:
                expert = self._expert(env_state, params)
                use = jax.random.uniform(k_mix, (self.local_envs, 1, 1)) < beta
                executed = jnp.where(use, expert, action)
            else:
                expert = action
                executed = action
            logp = nn.log_prob(mean, log_std, executed)
            taught = {}
            if cfg.replay_teacher > 0:
                taught = self._taught(replay, env_state, obs, env_params)
            obs2, env_state2, reward, done, episode, replay = self._step_lanes(
                k_step, env_state, executed, params, replay
            )
            if "disc" in ts.imitation:  # GAIL: the discriminator's reward where the crane works
                bonus = gaillib.gail_reward(cfg.gail, ts.imitation["disc"], ts.stats, obs, executed)
                working = gaillib.working_steps(mask, obs, ts.imitation["buffer"])
                reward = gaillib.mix_reward(reward, bonus, working, cfg.gail.strength)
            ret_acc = ret_acc * cfg.gamma + reward
            discounted = ret_acc
            ret_acc = jnp.where(done, 0.0, ret_acc)
            out = (
                episode
                | {
                    "obs": obs,
                    "action": executed,
                    "logp": logp,
                    "value": value,
                    "reward": reward,
                    "done": done,
                    "mask": mask,
                }
                | ({"expert": expert} if teacher else {})
                | taught
                | ({"discounted": discounted} if cfg.normalize_reward else {})
            )
            return (env_state2, obs2, ret_acc, replay, noise, key), out

        key, k_roll = jax.random.split(ts.key)
        carry = (ts.env_state, ts.obs, ts.ret_acc, ts.replay, ts.noise, self._own(k_roll))
        (env_state, obs, ret_acc, replay, noise, _), traj = jax.lax.scan(
            body, carry, None, length=cfg.num_steps
        )
        ts = ts.replace(
            env_state=env_state, obs=obs, ret_acc=ret_acc, replay=replay, noise=noise, key=key
        )
        if cfg.normalize_reward:
            ret_stats = self._return_stats(ts.ret_stats, traj.pop("discounted"), traj["mask"])
            ts = ts.replace(ret_stats=ret_stats)
            scale = jnp.sqrt(ret_stats["var"] + 1e-8)
            traj["reward"] = jnp.clip(traj["reward"] / scale, -cfg.reward_clip, cfg.reward_clip)
        return ts, traj

    def _return_stats(self, stats: dict, discounted: chex.Array, mask: chex.Array) -> dict:
        """The running statistics of the discounted return (n,) merged with each rollout step's
        returns (T, M, n) in turn: two exchanges between devices a rollout, not three a step."""
        w = mask.astype(jnp.float32)
        count, total = self._all((jnp.sum(w, 1), jnp.sum(discounted * w, 1)))
        mean = total / jnp.maximum(count, 1.0)
        spread = self._all(jnp.sum((discounted - mean[:, None]) ** 2 * w, 1))
        var = spread / jnp.maximum(count, 1.0)
        return jax.lax.scan(lambda s, step: (_merge(s, *step), None), stats, (count, mean, var))[0]

    # CALCULATE ADVANTAGE

    def _gae(self, ts: TrainState, traj: dict) -> tuple[chex.Array, chex.Array]:
        cfg = self.cfg
        _, _, last_value = nn.apply(ts.nets, ts.stats, ts.obs)

        def body(carry: tuple, t: dict) -> tuple:
            adv, next_value = carry
            not_done = 1.0 - t["done"].astype(jnp.float32)
            delta = t["reward"] + cfg.gamma * next_value * not_done - t["value"]
            adv = delta + cfg.gamma * cfg.gae_lambda * not_done * adv
            return (adv, t["value"]), adv

        sub = {k: traj[k] for k in ("reward", "done", "value")}
        _, adv = jax.lax.scan(body, (jnp.zeros_like(last_value), last_value), sub, reverse=True)
        return adv, adv + traj["value"]

    # UPDATE NETWORK

    def _epochs(self, ts: TrainState, batch: dict, loss_fn: object, tx: object) -> tuple:
        cfg = self.cfg
        size = self.rows
        batch = jax.tree_util.tree_map(lambda x: x.reshape(size, *x.shape[2:]), batch)
        grad_fn = jax.value_and_grad(loss_fn, has_aux=True)

        def minibatch(carry: tuple, mb: dict) -> tuple:
            nets, opt_state = carry
            (_, aux), grads = grad_fn(nets, ts.stats, mb)
            grads, aux = self._all((grads, aux))
            updates, opt_state = tx.update(grads, opt_state, nets)
            return (optax.apply_updates(nets, updates), opt_state), aux

        def epoch(carry: tuple, key: chex.PRNGKey) -> tuple:
            rows = self._minibatch_rows(self._own(key))
            mbs = jax.tree_util.tree_map(lambda x: x[rows], batch)
            return jax.lax.scan(minibatch, carry, self._weigh(mbs))

        key, k_ep = jax.random.split(ts.key)
        (nets, opt_state), aux = jax.lax.scan(
            epoch, (ts.nets, ts.opt_state), jax.random.split(k_ep, cfg.update_epochs)
        )
        return ts.replace(nets=nets, opt_state=opt_state, key=key), jax.tree_util.tree_map(
            jnp.mean, aux
        )

    def _weigh(self, mbs: dict) -> dict:
        """An epoch's minibatches (K, rows, ...) with each one's working rows per crane slot
        (``weight``, (K, n), counted over every device) and its advantages normalised over
        them: computed before the gradients, so that the loss itself exchanges nothing."""
        w = mbs["mask"].astype(jnp.float32)
        if "adv" not in mbs:
            return mbs | {"weight": self._all(jnp.sum(w, 1))}
        adv = mbs["adv"]
        weight, adv_sum = self._all((jnp.sum(w, 1), jnp.sum(adv * w, 1)))
        count = jnp.maximum(weight, 1.0)[:, None]
        mean = adv_sum[:, None] / count
        std = jnp.sqrt(self._all(jnp.sum((adv - mean) ** 2 * w, 1))[:, None] / count) + 1e-8
        return mbs | {"weight": weight, "adv": (adv - mean) / std}

    def _minibatch_rows(self, key: chex.PRNGKey) -> chex.Array:
        """(num_minibatches, rows / num_minibatches) a random split of the batch's rows (step t
        of environment e is row t * envs + e). Each minibatch holds every step of the rollout,
        at each step from its own random group of environments (the groups rotate from step to
        step), so no sort of the whole batch is needed: a random permutation of the rows sorted
        them twice, a fifth of the epochs' time. Environments that do not split into equal
        groups fall back to that permutation."""
        cfg = self.cfg
        steps, envs, count = cfg.num_steps, self.local_envs, cfg.num_minibatches
        if envs % count:
            return jax.random.permutation(key, self.rows).reshape(count, -1)
        groups = jnp.argsort(jax.random.bits(key, (envs,))).reshape(count, envs // count)
        t = jnp.arange(steps)
        group_at = (jnp.arange(count)[:, None] + t) % count  # (count, steps)
        return (t[:, None] * envs + groups[group_at]).reshape(count, -1)

    def _ppo_loss(self, nets: dict, stats: dict, mb: dict, floor: chex.Array) -> tuple:
        cfg = self.cfg
        mean, log_std, value = self._apply(nets, stats, mb["obs"], floor)
        logp = nn.log_prob(mean, log_std, mb["action"])
        w = mb["mask"].astype(jnp.float32)  # (M, n)
        count = jnp.maximum(mb["weight"], 1.0)

        def masked_mean(x: chex.Array) -> chex.Array:
            """This device's part of the minibatch's mean (the devices' parts add up to it)."""
            return jnp.sum(x * w, 0) / count

        adv = mb["adv"]  # normalised (``_weigh``)
        ratio = jnp.exp(logp - mb["logp"])
        pg = -jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - cfg.clip_eps, 1 + cfg.clip_eps) * adv)
        v_loss = 0.5 * (value - mb["ret"]) ** 2
        ent = masked_mean(nn.entropy(log_std))
        beyond = jnp.sum(jax.nn.relu(jnp.abs(mean) - cfg.bound_soft) ** 2, -1)
        per_crane = masked_mean(pg) + cfg.vf_coef * masked_mean(v_loss) - cfg.ent_coef * ent
        per_crane += cfg.bound_coef * masked_mean(beyond)
        if "teacher" in mb:  # cloning the operator on the replayed episodes' steps
            clone = jnp.sum((mean - mb["teacher"]) ** 2, -1) * mb["replayed"]
            per_crane += cfg.replay_teacher * masked_mean(clone)
        total = jnp.sum(jnp.where(mb["weight"] > 0, per_crane, 0.0))
        aux = {
            "policy_loss": jnp.mean(masked_mean(pg)),
            "value_loss": jnp.mean(masked_mean(v_loss)),
            "entropy": jnp.mean(ent),
            "mean_beyond": jnp.mean(masked_mean(beyond)),
            "approx_kl": jnp.mean(masked_mean((ratio - 1) - (logp - mb["logp"]))),
        }
        return total, aux

    def _bc_loss(self, nets: dict, stats: dict, mb: dict) -> tuple:
        mean, _, value = nn.apply(nets, stats, mb["obs"])
        w = mb["mask"].astype(jnp.float32)
        count = jnp.maximum(jnp.sum(mb["weight"]), 1.0)
        bc = jnp.sum(jnp.mean((mean - mb["expert"]) ** 2, -1) * w) / count
        v_loss = jnp.sum(0.5 * (value - mb["ret"]) ** 2 * w) / count
        return bc + self.cfg.vf_coef * v_loss, {"bc_loss": bc, "value_loss": v_loss}

    def _finish(self, ts: TrainState, traj: dict) -> TrainState:
        if self.cfg.normalize_obs:
            stats = nn.update_stats(ts.stats, traj["obs"], traj["mask"], self._total)
            ts = ts.replace(stats=stats)
        return ts.replace(update=ts.update + 1)

    def _episode_metrics(self, traj: dict) -> dict:
        """Means over the episodes that ended in the rollout."""
        done = traj["ep_end"].astype(jnp.float32)
        names = {"return": "ep_return", "length": "ep_length"} | {
            k: k for k in ("success", "collision")
        }
        n_done, sums = self._all(
            (jnp.sum(done), {k: jnp.sum(traj[f] * done) for k, f in names.items()})
        )
        return {"episodes": n_done} | {k: x / jnp.maximum(n_done, 1.0) for k, x in sums.items()}

    def update(self, ts: TrainState, env_params: EnvParams) -> tuple[TrainState, dict]:
        """One PPO update: a rollout, GAE, the clipped-objective epochs (with the cloning loss of
        demonstration rows when BC runs alongside PPO), then the GAIL discriminators."""
        cfg = self.cfg
        ts, traj = self._rollout(ts, env_params, jnp.float32(0.0), teacher=False)
        adv, ret = self._gae(ts, traj)
        kept = ("obs", "action", "logp", "mask") + (
            ("teacher", "replayed") if "teacher" in traj else ()
        )
        batch = {k: traj[k] for k in kept} | {"adv": adv, "ret": ret}
        floor = self._floor(ts.update)
        loss_fn, extra = functools.partial(self._ppo_loss, floor=floor), {}
        if "buffer" in ts.imitation and cfg.bc.strength > 0:
            key, k_demo = jax.random.split(ts.key)
            ts = ts.replace(key=key)
            shape = (cfg.num_steps, self.local_envs)
            batch |= bclib.sample_rows(ts.imitation["buffer"], self._own(k_demo), shape)
            weight = bclib.weight_at(cfg.bc, ts.update.astype(jnp.float32) * cfg.batch_size)
            loss_fn = self._with_bc(weight, floor)
            extra["bc_weight"] = weight
        ts, aux = self._epochs(ts, batch, loss_fn, self.tx)
        if "disc" in ts.imitation:
            ts, gail_aux = self._train_gail(ts, traj)
            aux |= gail_aux
        return self._finish(ts, traj), self._episode_metrics(traj) | aux | extra

    def _with_bc(self, weight: chex.Array, floor: chex.Array) -> object:
        """PPO's loss plus ``weight`` x the cloning loss of the minibatch's demonstration rows."""

        def loss(nets: dict, stats: dict, mb: dict) -> tuple:
            total, aux = self._ppo_loss(nets, stats, mb, floor)
            cloning = bclib.bc_loss(
                nets, stats, mb["demo_obs"], mb["demo_action"], mb["demo_weight"], self.cfg.bc.loss
            )
            cloning = cloning / self.devices  # each device's part of the devices' mean
            return total + weight * cloning, aux | {"bc_demo_loss": cloning}

        return loss

    def _train_gail(self, ts: TrainState, traj: dict) -> tuple[TrainState, dict]:
        """The discriminators' epochs on this rollout's working steps against demonstrations."""
        cfg = self.cfg
        size = self.rows
        working = gaillib.working_steps(traj["mask"], traj["obs"], ts.imitation["buffer"])
        policy = {
            "obs": traj["obs"].reshape(size, self.n, -1),
            "action": jnp.clip(traj["action"], -1.0, 1.0).reshape(size, self.n, -1),
            "weight": working.astype(jnp.float32).reshape(size, self.n),
        }
        key, k = jax.random.split(ts.key)
        im = ts.imitation
        state = {"disc": im["disc"], "disc_opt": im["disc_opt"]}
        state, aux = gaillib.train_discriminators(
            cfg.gail, state, ts.stats, policy, im["buffer"], k, cfg.num_minibatches
        )
        bonus = gaillib.gail_reward(cfg.gail, im["disc"], ts.stats, traj["obs"], traj["action"])
        w = working.astype(jnp.float32)
        aux["gail_reward"] = jnp.sum(bonus * w) / jnp.maximum(jnp.sum(w), 1.0)
        return ts.replace(key=key, imitation=im | state), aux

    def pretrain(self, ts: TrainState) -> tuple[TrainState, chex.Array]:
        """Behavioural-cloning pre-training of the actor on the demonstration buffer
        (``bc.pretrain_steps`` steps); returns the state and the loss of every step."""
        key, k = jax.random.split(ts.key)
        nets, losses = bclib.pretrain(
            self.cfg.bc, ts.nets, ts.stats, ts.imitation["buffer"], k, self.cfg.max_grad_norm
        )
        return ts.replace(nets=nets, key=key, opt_state=self.tx.init(nets)), losses

    def bc_update(
        self, ts: TrainState, env_params: EnvParams, beta: chex.Array, opt_state: object
    ) -> tuple[TrainState, object, dict]:
        """One behavioural-cloning update (DAgger): the scripted operator acts with probability
        ``beta`` per environment and step, the student otherwise; every visited state is labelled
        with the operator's action. The critic learns the returns of those rollouts."""
        ts, traj = self._rollout(ts, env_params, beta, teacher=True)
        _, ret = self._gae(ts, traj)
        batch = {k: traj[k] for k in ("obs", "expert", "mask")} | {"ret": ret}
        ppo_opt = ts.opt_state
        ts, aux = self._epochs(ts.replace(opt_state=opt_state), batch, self._bc_loss, self.bc_tx)
        bc_opt = ts.opt_state
        ts = self._finish(ts.replace(opt_state=ppo_opt), traj).replace(update=ts.update)
        return ts, bc_opt, self._episode_metrics(traj) | aux

    def updates(self, ts: TrainState, env_params: EnvParams, n: int) -> tuple[TrainState, dict]:
        """``n`` PPO updates in one scan; metrics have a leading axis of n."""
        return jax.lax.scan(lambda s, _: self.update(s, env_params), ts, None, length=n)

    def bc_updates(self, ts: TrainState, env_params: EnvParams, n: int) -> tuple[TrainState, dict]:
        """``n`` behavioural-cloning updates, beta falling from 1 to 0 over the first half."""
        opt_state = self.bc_tx.init(ts.nets)

        def body(carry: tuple, i: chex.Array) -> tuple:
            s, o = carry
            beta = jnp.clip(1.0 - 2.0 * i / jnp.maximum(n, 1), 0.0, 1.0)
            s, o, m = self.bc_update(s, env_params, beta, o)
            return (s, o), m

        (ts, _), metrics = jax.lax.scan(body, (ts, opt_state), jnp.arange(n, dtype=jnp.float32))
        return ts.replace(opt_state=self.tx.init(ts.nets)), metrics


def make_train(config: PPOConfig) -> object:
    """A pure ``train(key) -> (TrainState, metrics)`` for ``config`` on the case study (jit it
    whole), with the stage's lanes (``liftpath.learn.lanes``).

    Example::

        train = jax.jit(make_train(PPOConfig(total_env_steps=500_000)))
        state, metrics = train(jax.random.PRNGKey(0))
    """
    from liftpath.learn.lanes import stage_lanes

    lanes, params = stage_lanes(
        None, config.stage, config.n_tasks, config.task_seed, **config.extra
    )
    ppo = PPO(config, lanes)
    n_updates = max(1, config.total_env_steps // config.batch_size)

    def train(key: chex.PRNGKey) -> tuple[TrainState, dict]:
        ts = ppo.init(key, params)
        if config.bc_updates:
            ts, _ = ppo.bc_updates(ts, params, config.bc_updates)
        return ppo.updates(ts, params, n_updates)

    return train
