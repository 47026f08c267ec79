"""The scene cache: a structure seen before is rebuilt by updating its spec and compiled into its
model object, and the result is the model a fresh build compiles to, byte for byte."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import door_gym  # noqa: F401
from door_gym.config import EnvConfig
from door_gym.model import compile_into as compile_into_module
from door_gym.model.compile_into import compile_into
from door_gym.model.mechanisms import nominal_params, sample_params
from door_gym.model.scene import SceneCache, build_scene
from door_gym.model.spec_update import RecordingSpec, StructureChanged


def saved(model: mujoco.MjModel) -> bytes:
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf.tobytes()


def fresh_build(env) -> mujoco.MjModel:
    """The episode's scene built and compiled anew, without the env's cache."""
    cfg = env.config
    pos, yaw = env._mech_pose
    model, _ = build_scene(cfg.robot, env.mechanism.params, pos, yaw, cfg.sim.timestep, cfg.sim.impratio, walls=env.walls,
                           end_stops=cfg.sim.end_stops)
    return model


@pytest.mark.parametrize("env_id", ["door_gym/AnyVariant-v2", "door_gym/AnyMechanism-v2", "door_gym/HardAnyMechanism-v2",
                                    "door_gym/OODAnyMechanism-v2", "door_gym/AnyVariant-v3", "door_gym/AnyMechanism-v3"])
def test_cached_scenes_are_the_models_a_fresh_build_compiles(env_id):
    env = gym.make(env_id).unwrapped
    reused = 0
    models = {}
    for seed in range(24):
        env.reset(seed=seed)
        assert saved(env.model) == saved(fresh_build(env)), f"seed {seed}: cached model differs from a fresh build"
        structure = (env.mechanism.family, env.mechanism.params.handle_type, env.walls is not None)
        reused += models.get(structure) is env.model
        models[structure] = env.model
    assert reused >= 10  # most resets compiled into a kept model


def test_a_structure_keeps_its_model_object_and_another_gets_its_own():
    cfg, rng = EnvConfig(), np.random.default_rng(3)
    cache = SceneCache(max_structures=4)
    drawer = [sample_params("drawer", rng) for _ in range(2)]
    door = sample_params("room_door", rng)
    m1, _ = cache.build(cfg.robot, drawer[0], np.zeros(3), 0.0, 0.002, 10.0, None)
    m2, _ = cache.build(cfg.robot, door, np.zeros(3), 0.0, 0.002, 10.0, None)
    m3, _ = cache.build(cfg.robot, drawer[1], np.array([0.1, 0.0, 0.0]), 0.2, 0.002, 10.0, None)
    assert m3 is m1 and m2 is not m1
    expected, _ = build_scene(cfg.robot, drawer[1], np.array([0.1, 0.0, 0.0]), 0.2)
    assert saved(m3) == saved(expected)


def test_end_stops_are_part_of_a_cached_structure():
    """Two end-stop settings in one cache: each gets its own model, with its stops on every limited joint,
    also when a structure seen before is compiled into its model again."""
    from door_gym.model.end_stops import END_STOP_SOLIMP, END_STOP_SOLREF

    cfg, rng = EnvConfig(), np.random.default_rng(5)
    cache = SceneCache(max_structures=4)
    stiff = ((0.01, 1.0), (0.9984, 0.99984, 0.001, 0.5, 2.0))
    for k in range(3):
        params = sample_params("sliding_lid", rng)
        plain, _ = cache.build(cfg.robot, params, np.zeros(3), 0.0, 0.005, 25.0, None)
        scaled, _ = cache.build(cfg.robot, params, np.zeros(3), 0.0, 0.005, 25.0, None, stiff)
        assert scaled is not plain
        limited = np.flatnonzero(plain.jnt_limited)
        np.testing.assert_array_equal(plain.jnt_solref[limited], np.tile(END_STOP_SOLREF, (len(limited), 1)))
        np.testing.assert_array_equal(plain.jnt_solimp[limited], np.tile(END_STOP_SOLIMP, (len(limited), 1)))
        np.testing.assert_array_equal(scaled.jnt_solref[limited], np.tile(stiff[0], (len(limited), 1)))
        np.testing.assert_array_equal(scaled.jnt_solimp[limited], np.tile(stiff[1], (len(limited), 1)))
        fresh, _ = build_scene(cfg.robot, params, np.zeros(3), 0.0, 0.005, 25.0, end_stops=stiff)
        assert saved(fresh) == saved(scaled)
    # the builders' own values given explicitly are the plain structure's
    again, _ = cache.build(cfg.robot, params, np.zeros(3), 0.0, 0.005, 25.0, None, (END_STOP_SOLREF, END_STOP_SOLIMP))
    assert again is plain


def test_the_oldest_structure_is_dropped_and_built_anew():
    cfg, rng = EnvConfig(), np.random.default_rng(4)
    cache = SceneCache(max_structures=2)
    built = {}
    for family in ("drawer", "room_door", "sliding_door", "drawer"):
        p = sample_params(family, rng)
        model, _ = cache.build(cfg.robot, p, np.zeros(3), 0.0, 0.002, 10.0, None)
        expected, _ = build_scene(cfg.robot, p, np.zeros(3), 0.0)
        assert saved(model) == saved(expected)
        built.setdefault(family, []).append(model)
    assert len(cache) == 2
    assert built["drawer"][1] is not built["drawer"][0]  # dropped by the third structure


def test_without_mujocos_library_every_scene_is_compiled_anew(monkeypatch):
    monkeypatch.setattr(compile_into_module, "native_compiler", lambda: None)
    cfg, rng = EnvConfig(), np.random.default_rng(5)
    cache = SceneCache()
    models = []
    for _ in range(2):
        p = sample_params("drawer", rng)
        model, _ = cache.build(cfg.robot, p, np.zeros(3), 0.0, 0.002, 10.0, None)
        expected, _ = build_scene(cfg.robot, p, np.zeros(3), 0.0)
        assert saved(model) == saved(expected)
        models.append(model)
    assert models[1] is not models[0]


def test_compile_into_refuses_a_model_of_another_structure():
    cfg = EnvConfig()
    drawer, _ = build_scene(cfg.robot, nominal_params("drawer"), np.zeros(3), 0.0)
    before = saved(drawer)
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])
    assert compile_into(spec, drawer) is False
    assert saved(drawer) == before


def test_recording_spec_notices_another_structure():
    spec = mujoco.MjSpec()
    rec = RecordingSpec.creating(spec)
    body = rec.worldbody.add_body(name="b", pos=[0, 0, 1])
    body.add_geom(name="g1", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1])
    body.add_geom(name="g2", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1])
    elements = rec.elements
    assert set(elements) == {("body", "b"), ("geom", "g1"), ("geom", "g2")}
    with pytest.raises(StructureChanged, match="g3"):
        RecordingSpec.updating(spec, elements).worldbody.add_body(name="b").add_geom(name="g3")
    partial = RecordingSpec.updating(spec, elements)
    partial.worldbody.add_body(name="b").add_geom(name="g1", size=[0.2, 0.1, 0.1])
    with pytest.raises(StructureChanged, match="1 recorded"):
        partial.finish()
    assert list(spec.geoms[0].size) == [0.2, 0.1, 0.1]


def test_a_number_given_to_a_vector_attribute_is_set_as_add_does():
    spec = mujoco.MjSpec()
    rec = RecordingSpec.creating(spec)
    rec.worldbody.add_body(name="b").add_joint(name="j", stiffness=1.5, damping=0.25)
    upd = RecordingSpec.updating(spec, rec.elements)
    upd.worldbody.add_body(name="b").add_joint(name="j", stiffness=2.5, damping=0.5)
    upd.finish()
    fresh = mujoco.MjSpec().worldbody.add_body(name="b").add_joint(name="j", stiffness=2.5, damping=0.5)
    joint = spec.joints[0]
    assert list(joint.stiffness) == list(fresh.stiffness) and list(joint.damping) == list(fresh.damping)


def test_an_env_without_mujocos_library_keeps_a_bounded_cache(monkeypatch):
    """Every reset then makes a new model object; the env's data cache must not grow with them."""
    import door_gym.env as env_module

    monkeypatch.setattr(compile_into_module, "native_compiler", lambda: None)
    env = gym.make("door_gym/AnyMechanism-v2").unwrapped
    for seed in range(3 * env_module._MAX_STRUCTURES):
        env.reset(seed=seed)
        assert saved(env.model) == saved(fresh_build(env))
    assert len(env._structures) <= 2 * env_module._MAX_STRUCTURES
