"""Meta-World envs on copies of MuJoCo models compiled once and kept, rather than compiled for each env.

Gymnasium's ``MujocoEnv`` compiles its XML file each time an env is made, 0.2 s for a Meta-World
task on the 2-core machines here: an MT10 evaluator spends 2 s and an MT50 one 10 s compiling the
same files again, whenever a process builds the same task's env more than once (a sweep's runs, a
collector's training, evaluation and dataset envs). :func:`new_metaworld_env` gives each env its
own copy of a model compiled once and kept instead (a copy takes about 15 ms). The copy belongs to
that env alone, so what an env changes in its model (Meta-World moves goals and objects there)
stays in it.

A compiled model holds about 20 MB (Meta-World's meshes and textures), as much as each env's own
copy. The last ``MAX_COMPILED_MODELS`` (10, one MT10's worth) are kept; building MT50's 36 files
in turn compiles each as Meta-World's own way does, rather than keeping 0.7 GB.

Example:
    >>> env = new_metaworld_env("reach-v3")
    >>> type(env).__name__, env.model.nbody > 0
    ('SawyerReachEnvV3', True)
"""

from __future__ import annotations

import copy
import functools
from typing import Any

import mujoco

MAX_COMPILED_MODELS = 10


@functools.lru_cache(maxsize=MAX_COMPILED_MODELS)
def compiled_model(path: str) -> mujoco.MjModel:
    """The model of the XML file ``path``, compiled unless it is one of the last kept; envs get copies, never it."""
    return mujoco.MjModel.from_xml_path(path)


def _initialize_simulation_from_a_copy(env: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    # gymnasium 1.4's MujocoEnv._initialize_simulation, with a copy of the compiled model in place of a compile
    model = copy.copy(compiled_model(env.fullpath))
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, env.width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, env.height)
    return model, mujoco.MjData(model)


def new_metaworld_env(task: str) -> Any:
    """Meta-World's ``-v3`` env of ``task`` as ``ALL_V3_ENVIRONMENTS[task]()`` makes it, its model copied, not compiled.

    The env is of Meta-World's own class and steps exactly as one made the usual way.
    """
    import metaworld

    cls = metaworld.env_dict.ALL_V3_ENVIRONMENTS[task]
    env = cls.__new__(cls)
    # an instance attribute is found before the class's method, for this env's construction only
    env._initialize_simulation = functools.partial(_initialize_simulation_from_a_copy, env)
    cls.__init__(env)
    del env._initialize_simulation
    return env
