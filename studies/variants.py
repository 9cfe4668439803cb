"""Robot variants for the tests of studies/halfcheetah.py, registered with gymnasium, and a launcher that runs
rest.py with them known:

    python studies/variants.py --env-id HopperNoTermination-v4 --algo diayn     # is `python rest.py ...`

HopperNoTermination-v4  Hopper-v4 whose episodes never end early: falling over no longer ends an episode (gym's
                        terminate_when_unhealthy=False), as on HalfCheetah, which has no termination at all.
HalfCheetahXView-v4     HalfCheetah-v4 whose full observation starts with X_COPIES copies of x: rest.py's one rule
                        (the leading entries that exclude_current_positions_from_observation drops are positions)
                        hands all copies to the reward models and none to the policy, so the RND and the
                        discriminator weigh x X_COPIES times as much beside the 17 joint angles and velocities
                        (each input is normalised on its own), and the policy sees what it sees on HalfCheetah-v4.
                        rest.py's evaluation reads x from the first copy; with more than one leading entry it also
                        reports xy_coverage, here of (x, x), the same count as x_coverage.
"""

import runpy
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the entry points name this module as studies.variants
import code_paths  # noqa: E402,F401  (before numpy and torch: their kernels fixed, as in rest.py)
import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium.envs.mujoco.half_cheetah_v4 import HalfCheetahEnv  # noqa: E402
X_COPIES = 10


class HalfCheetahXView(HalfCheetahEnv):
    def __init__(self, exclude_current_positions_from_observation=True, **kwargs):
        super().__init__(exclude_current_positions_from_observation=exclude_current_positions_from_observation,
                         **kwargs)
        if not exclude_current_positions_from_observation:
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (17 + X_COPIES,), np.float64)

    def _get_obs(self):
        obs = super()._get_obs()
        if self._exclude_current_positions_from_observation:
            return obs
        return np.concatenate([np.repeat(obs[:1], X_COPIES), obs[1:]])


VARIANTS = {
    "HopperNoTermination-v4": dict(entry_point="gymnasium.envs.mujoco.hopper_v4:HopperEnv", max_episode_steps=1000,
                                   kwargs=dict(terminate_when_unhealthy=False)),
    "HalfCheetahXView-v4": dict(entry_point="studies.variants:HalfCheetahXView", max_episode_steps=1000),
}
for env_id, spec in VARIANTS.items():
    if env_id not in gym.registry:
        gym.register(env_id, **spec)


if __name__ == "__main__":
    sys.argv[0] = str(ROOT / "rest.py")
    runpy.run_path(str(ROOT / "rest.py"), run_name="__main__")
