"""The Optuna side of `orchestrator tune-kick`: a multi-objective study (NSGA-II or TPE) over kick-engine
parameters.

Rust owns the loop (orchestrator/src/cmd/tune.rs): it asks this study for a batch of parameter sets, plans
each one with kick_engine, hands the planned references back for one batched replay, and reads the trials
back to compute the Pareto front and choose a kick. This module only samples (Optuna), replays (MuJoCo C,
jax_env.env.replay) and stores (trials.jsonl in the run directory: one line per finished trial, made durable
after every batch; a resumed study re-creates them in Optuna and continues).

    study = KickStudy(config, space, log_path, seed=0, pushes=2, push_force=10.0, threads=None,
                      ball_jitter=0.01, sampler="nsga2", population=64)   (the CLI's defaults)
    study.ask(n)                 -> [{"number", "params"}]   (the base parameters are trial 0 of a new study)
    study.fail(number, reason)   the engine or IK rejected the trial's parameters
    study.replay(numbers, refs)  replays every trial (nominal + `pushes` pushed draws) and tells Optuna
    study.trials()               -> every trial as a dict (state, params, measures, objectives, error)

Objectives (all three minimised by Optuna, see objective_values: "ball" negated, and a kick that fell in some
draw gets ball 0 and direction error 180 there; the measures keep the true values):
    0  -ball_distance         planar ball distance at the horizon, the least over the draws (the nominal
                              replay and the perturbed ones: pushed, the ball moved up to ball_jitter) [m]
    1  instability            the number of draws (nominal + pushes) in which the robot fell, plus the
                              mean over the draws of a severity in [0, 1): for a fall how early it came
                              (1 - fall time / horizon), for a standing draw its worst trunk tilt / 90
                              degrees. Below 1 exactly when no draw fell; a kick that falls unpushed
                              counts as falling in every draw (its pushes are not replayed)
    2  direction_error        |launch direction - commanded direction| of the nominal replay [deg]
                              (180 if the ball never travels replay.LAUNCH_DISTANCE)
"""

from __future__ import annotations

import json
import math
import os
import warnings

import numpy as np

from jax_env.support import files
from jax_env.env import replay, scene
from jax_env.support.config import Config
from jax_env.support.errors import InputError

OBJECTIVES = ("ball_distance", "instability", "direction_error")
SAMPLERS = ("tpe", "nsga2")
STUDY_NAME = "tune-kick"


def objective_values(m: dict) -> list[float]:
    """The values Optuna minimises for a trial's measures. A kick that fell in some draw gets ball 0 and
    direction error 180, so that it cannot be on the front beside a standing kick: with the plain
    measures the front (and so TPE's "good" group) kept far-kicking kicks that fall. Until some kick
    stands the study then minimises the instability alone. (Optuna's constraints would express the
    same, but its multi-objective TPE gives infeasible trials almost no weight, so while standing kicks
    are rare it samples nearly at random: measured, the share of standing kicks fell as the study ran.)"""
    if m["instability"] < 1.0:
        return [-m["ball_distance"], m["instability"], m["direction_error"]]
    return [0.0, m["instability"], 180.0]


def _angle_diff_deg(a: float, b: float) -> float:
    return abs(math.degrees(math.atan2(math.sin(a - b), math.cos(a - b))))


class KickStudy:
    """See the module docstring."""

    def __init__(self, config: Config, space: dict, log_path: str, seed: int = 0, pushes: int = 2,
                 push_force: float = 10.0, threads: int | None = None, ball_jitter: float = 0.01,
                 sampler: str = "nsga2", population: int = 64, push_mode: str = "window"):
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self._optuna = optuna
        self.config = config
        self.control_hz = float(config.sim.control_hz)
        self.n_substeps = config.sim.n_substeps
        self.horizon_s = config.sim.horizon_s
        self.direction = config.kick.direction
        self.pushes, self.push_force, self.seed = int(pushes), float(push_force), int(seed)
        self.ball_jitter = float(ball_jitter)
        if push_mode not in replay.PUSH_MODES:
            raise InputError(f"push_mode must be one of {', '.join(replay.PUSH_MODES)}, got {push_mode!r}")
        self.push_mode = push_mode
        self.threads = threads
        self.space = {k: (float(v[0]), float(v[1])) for k, v in space["search"].items()}
        self._dists = {k: optuna.distributions.FloatDistribution(lo, hi) for k, (lo, hi) in self.space.items()}
        self.model = scene.build_model(config.sim)
        if sampler not in SAMPLERS:
            raise InputError(f"sampler must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            if sampler == "tpe":
                sampler = optuna.samplers.TPESampler(seed=self.seed, multivariate=True,
                                                     n_startup_trials=int(space.get("startup_trials", 32)))
            else:
                sampler = optuna.samplers.NSGAIISampler(seed=self.seed, population_size=int(population))
        # In memory, persisted by this class as one JSON line per finished trial (see _load): Optuna's
        # SQLite storage spent about 7 s per 64 asks on this machine, more than the batch's physics.
        self.study = optuna.create_study(study_name=STUDY_NAME, sampler=sampler,
                                         directions=["minimize"] * len(OBJECTIVES))
        self._pending = {}
        self._log_path = log_path
        self._load()
        self._log = open(log_path, "a", encoding="utf-8")
        if not self.study.trials:
            base = {k: float(v) for k, v in space.get("base_values", {}).items() if k in self.space}
            inside = all(self.space[k][0] <= v <= self.space[k][1] for k, v in base.items())
            if len(base) == len(self.space) and inside:
                self.study.enqueue_trial(base, user_attrs={"base": True})

    def _load(self) -> None:
        """Re-creates the finished trials of an earlier run from the log, in order (so their numbers stay).
        A line cut short by a kill is dropped, and the file rewritten without it."""
        # (A resumed study then draws new trials; Optuna's sampler state is not stored, only the trials.)
        optuna = self._optuna
        if not os.path.exists(self._log_path):
            return
        with open(self._log_path, encoding="utf-8") as f:
            lines = f.read().splitlines()
        records = []
        for line in lines:
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        # Lines are written in the order trials are told (a batch's rejected trials before its replayed
        # ones); Optuna numbers re-created trials in the order they are added. A kill between the two
        # leaves a gap: the trials are numbered anew from 0 and the file says so.
        records.sort(key=lambda r: r["number"])
        renumbered = any(r["number"] != i for i, r in enumerate(records))
        for i, r in enumerate(records):
            r["number"] = i
        trials = []
        for r in records:
            trials.append(optuna.trial.create_trial(
                params=r["params"], distributions={k: self._dists[k] for k in r["params"]},
                values=r["values"], state=optuna.trial.TrialState.COMPLETE, user_attrs=r["user_attrs"]))
        self.study.add_trials(trials)
        if len(records) != len(lines) or renumbered:
            files.write_atomic(self._log_path, "".join(json.dumps(r) + "\n" for r in records))

    def _record(self, trial, state: str, values=None) -> None:
        rec = {"number": trial.number, "state": state, "params": dict(trial.params), "values": values,
               "user_attrs": dict(trial.user_attrs)}
        self._log.write(json.dumps(rec) + "\n")

    def flush(self) -> None:
        """Make the trials told so far durable (called after every batch)."""
        self._log.flush()
        os.fsync(self._log.fileno())

    def ask(self, n: int) -> list[dict]:
        out = []
        for _ in range(int(n)):
            trial = self.study.ask()
            params = {k: trial.suggest_float(k, lo, hi) for k, (lo, hi) in self.space.items()}
            self._pending[trial.number] = trial
            out.append({"number": trial.number, "params": params})
        return out

    def fail(self, number: int, reason: str) -> None:
        """A trial the engine or the IK rejected. It is told to Optuna with the worst objective values
        rather than as FAIL, which TPE would ignore and keep drawing from; trials() and the log report it
        as "fail" with its reason."""
        trial = self._pending.pop(int(number))
        trial.set_user_attr("error", str(reason))
        values = [0.0, float(self.pushes + 2), 180.0]
        self.study.tell(trial, values)
        self._record(trial, "fail", values)

    def _draws(self, number: int, duration: float) -> list:
        """(push, ball offset) per draw: the nominal replay, then `pushes` perturbed ones, each a push and
        a ball moved up to ball_jitter from its place (how sensitive the contact with the ball is), drawn
        from (seed, trial number): reproducible per trial."""
        rng = np.random.default_rng([self.seed, int(number)])
        draws = [(None, (0.0, 0.0))]
        for _ in range(self.pushes):
            push = (self.push_force, rng.uniform(0.0, duration), rng.uniform(0.0, 2 * math.pi))
            r, phi = self.ball_jitter * math.sqrt(rng.uniform()), rng.uniform(0.0, 2 * math.pi)
            draws.append((push, (r * math.cos(phi), r * math.sin(phi))))
        return draws

    def measure(self, references: list, numbers: list[int]) -> list[dict]:
        """Replays each reference and returns its measures and objective values: first the nominal replay
        of every trial (one batched rollout), then the pushed draws of the trials that stood (a second
        one). A kick that falls unpushed is counted as falling in every draw: pushing it is not needed to
        rank it below every standing kick, and skipping those replays saves most of a study's physics."""
        numbers = [int(n) for n in numbers]
        nominal = replay.rollout(self.model, [(r, None) for r in references], self.control_hz, self.n_substeps,
                                 self.horizon_s, threads=self.threads)
        episodes, owners = [], []
        for i, (num, ref) in enumerate(zip(numbers, references, strict=True)):
            if not nominal[i]["fell"]:
                for push, offset in self._draws(num, float(ref.duration))[1:]:
                    episodes.append((ref, push, offset))
                    owners.append(i)
        pushed = replay.rollout(self.model, episodes, self.control_hz, self.n_substeps, self.horizon_s,
                                threads=self.threads, push_mode=self.push_mode)
        per = [[r] for r in nominal]
        for i, r in zip(owners, pushed):
            per[i].append(r)
        out = []
        draws = self.pushes + 1
        for ref, runs in zip(references, per):
            nom = runs[0]
            # Per draw: a fall counts 1 plus its earliness (1 - fall time / horizon), a standing
            # draw its worst tilt / 90 deg (< 1). A kick that falls unpushed falls in every draw.
            severity = [(1.0 + (1.0 - r["fall_time"] / self.horizon_s)) if r["fell"]
                        else min(r["max_tilt"], 0.5 * math.pi - 1e-9) / (0.5 * math.pi) for r in runs]
            if nom["fell"]:
                falls, severity = draws, severity[:1] * draws
            else:
                falls = sum(r["fell"] for r in runs)
            instability = falls + sum(s - (1.0 if s >= 1.0 else 0.0) for s in severity) / draws
            tilt = max(r["max_tilt"] for r in runs)
            launch = nom["launch_dir"]
            dir_err = 180.0 if launch is None else _angle_diff_deg(launch, self.direction)
            end_err = None if nom["end_dir"] is None else _angle_diff_deg(nom["end_dir"], self.direction)
            out.append({
                # The least over the draws: a kick whose distance hangs on the exact contact scores low
                # (with the mean, the study's first choice kicked 0.98 m on average in MuJoCo C, 0.67 m
                # nominally, and 0.69 m in the float32 MJX env).
                "ball_distance": float(min(r["ball_distance"] for r in runs)),
                "mean_ball_distance": float(np.mean([r["ball_distance"] for r in runs])),
                "nominal_ball_distance": nom["ball_distance"], "instability": instability,
                "direction_error": dir_err, "end_direction_error": end_err,
                "fell": bool(nom["fell"]), "fall_time": nom["fall_time"],
                "pushed_falls": None if nom["fell"] else int(falls), "draws": len(runs),
                "max_tilt_deg": math.degrees(tilt), "duration": float(ref.duration),
                "diverged": any(r["diverged"] for r in runs),
            })
        return out

    def replay(self, numbers: list[int], references: list) -> list[dict]:
        measures = self.measure(references, [int(n) for n in numbers])
        for num, m in zip(numbers, measures, strict=True):
            trial = self._pending.pop(int(num))
            trial.set_user_attr("measures", m)
            values = objective_values(m)
            self.study.tell(trial, values)
            self._record(trial, "complete", values)
        self.flush()
        return measures

    def verify(self, reference, episodes: int, push_force: float, seed: int = 0) -> dict:
        """The chosen kick in MuJoCo C: the nominal replay and `episodes` pushed ones (push test draws)."""
        rng = np.random.default_rng([int(seed), 7919])
        draws = [(float(push_force), rng.uniform(0.0, float(reference.duration)), rng.uniform(0.0, 2 * math.pi))
                 for _ in range(int(episodes))]
        res = replay.rollout(self.model, [(reference, None)] + [(reference, d) for d in draws], self.control_hz,
                             self.n_substeps, self.horizon_s, threads=self.threads, push_mode=self.push_mode)
        nominal, pushed = res[0], res[1:]
        launch = nominal["launch_dir"]
        return {
            "nominal": {
                "fell": nominal["fell"], "fall_time": nominal["fall_time"],
                "ball_distance": nominal["ball_distance"],
                "direction_error": None if launch is None else _angle_diff_deg(launch, self.direction),
                "end_direction_error": None if nominal["end_dir"] is None
                else _angle_diff_deg(nominal["end_dir"], self.direction),
                "max_tilt_deg": math.degrees(nominal["max_tilt"]),
            },
            "push": {"force": float(push_force), "mode": self.push_mode, "episodes": len(pushed),
                     "falls": int(sum(r["fell"] for r in pushed))},
        }

    def trials(self) -> list[dict]:
        out = []
        for t in self.study.get_trials(deepcopy=False):
            attrs = dict(t.user_attrs)
            measures = attrs.pop("measures", None)
            state = "fail" if "error" in attrs else t.state.name.lower()
            out.append({
                "number": t.number, "state": state, "params": dict(t.params),
                "error": attrs.pop("error", None),
                "base": bool(attrs.pop("base", False)),
                "measures": measures if state == "complete" else None,
            })
        return out


def mjx_check(reference, config: Config) -> dict:
    """The demonstration replayed in the MJX env that training uses (KickEnv, evaluation from kick time 0):
    ball distance, launch-direction error and fall, to compare with the MuJoCo C measures the study
    optimised (float32 MJX and float64 MuJoCo C part ways where a kick is marginal)."""
    from jax_env.evaluation import evaluate
    from jax_env.env.kick import KickEnv

    env = KickEnv(reference, config)
    env.precompute_resets()  # the rollout gathers its first state: no mjx.forward to compile
    out = evaluate.rollout(env, None, episodes=1, seed=0, demonstration=True)
    ep = out["episode"]
    bq = int(env.mj_model.jnt_qposadr[env.mj_model.joint(scene.BALL_BODY).id])
    disp = out["qpos"][:, 0, bq:bq + 2].astype(np.float64) - np.asarray(reference.ball_start, np.float64)[:2]
    far = np.nonzero(np.linalg.norm(disp, axis=1) >= replay.LAUNCH_DISTANCE)[0]
    launch = None if far.size == 0 else math.atan2(disp[far[0], 1], disp[far[0], 0])
    fall_time = float(ep["fall_time"][0])
    return {"ball_distance": float(ep["dist"][0]), "fell": bool(ep["fallen"][0] > 0),
            "fall_time": fall_time if fall_time >= 0 else None,
            "direction_error": None if launch is None else _angle_diff_deg(launch, config.kick.direction)}
